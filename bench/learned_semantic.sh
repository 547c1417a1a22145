#!/bin/sh
# The paper's "learned semantic" column (issue 25) on Table 1's protocol:
# bench/table1.sh's 5 held-out buildings (seeds 1-5, 120 episodes,
# geodesic >= 5 m, habitat's success rule, 500 steps), as truth meshes or
# freshly reconstructed (SET reconstructed: bench/reconstructed_data.sh),
# every agent with ground-truth semantics, the goal mask of the segmenter
# SEGMENTER (a `hlpo train segmenter` run trained on other buildings) and
# the noisy model, evaluation seed(s) SEEDS; the shipped skills (models/).
# Prints each seed's results.md; OUT/learned-SET-SEED holds the run.
#   sh bench/learned_semantic.sh OUT SEGMENTER [SEEDS] [truth|reconstructed]
set -eu
here=$(cd "$(dirname "$0")" && pwd)
out=$1
segmenter=$2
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
  "$bin/hlpo" eval --dataset "$ds" --split test --seed "$seed" \
    --agent hlpo-mapcrop,hlpo-map-rl-mapcrop,hlpo-map,hlpo-plan,planning \
    --semantic gt,learned,noisy --segmenter "$segmenter" \
    --room-stats "$out/test/room_stats.json" --out "$out/learned-$set-$seed"
  cat "$out/learned-$set-$seed/results.md"
done
