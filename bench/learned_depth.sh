#!/bin/sh
# Depth from RGB (issue 25, part 2) on Table 1's protocol:
# bench/table1.sh's 5 held-out buildings (seeds 1-5, 120 episodes,
# geodesic >= 5 m, habitat's success rule, 500 steps), as truth meshes or
# freshly reconstructed (SET reconstructed: bench/reconstructed_data.sh),
# every agent with ground-truth semantics, once with the depth camera and
# once with the depth DEPTHNET (a `hlpo train depth` run trained on other
# buildings) estimates from the RGB frame, evaluation seed(s) SEEDS; the
# shipped skills (models/). Prints each run's results.md; OUT/depth-SET-
# {gt,learned}-SEED holds the runs.
#   sh bench/learned_depth.sh OUT DEPTHNET [SEEDS] [truth|reconstructed]
set -eu
here=$(cd "$(dirname "$0")" && pwd)
out=$1
net=$2
seeds=${3:-0}
set=${4:-truth}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target}
cargo build --release -q -p hlpo --bin hlpo --example table1_data
bin=$CARGO_TARGET_DIR/release
[ -f "$out/test/ds/test/test.json.gz" ] || "$bin/examples/table1_data" "$out/test" 5 24
case $set in
  truth) ds=$out/test/ds ;;
  reconstructed)
    cargo build --release -q --workspace --bins
    [ -f "$out/rec/ds/test/test.json.gz" ] ||
      sh "$here/reconstructed_data.sh" "$out/rec" 1 5 24 test "$out/test/room_stats.json" > /dev/null
    ds=$out/rec/ds ;;
  *) echo "SET must be truth or reconstructed, not $set" >&2; exit 2 ;;
esac
for seed in $seeds; do
  for depth in gt learned; do
    extra=
    [ "$depth" = learned ] && extra="--depth-net $net"
    # shellcheck disable=SC2086
    "$bin/hlpo" eval --dataset "$ds" --split test --seed "$seed" \
      --agent hlpo-mapcrop,hlpo-map,hlpo-plan,planning \
      --semantic gt --depth "$depth" $extra \
      --room-stats "$out/test/room_stats.json" --out "$out/depth-$set-$depth-$seed"
    cat "$out/depth-$set-$depth-$seed/results.md"
  done
done
