#!/bin/sh
# The paper's "learned semantic" column (issue 25) on Table 1's protocol:
# bench/table1.sh's 5 held-out buildings (seeds 1-5, 120 episodes,
# geodesic >= 5 m, habitat's success rule, 500 steps), as truth meshes or
# freshly reconstructed (SET reconstructed: bench/reconstructed_data.sh),
# every agent with ground-truth semantics, the goal mask of the segmenter
# SEGMENTER (a `hlpo train segmenter` run trained on other buildings) and
# the noisy model, evaluation seed(s) SEEDS; the shipped skills (models/).
# Prints each seed's results.md; OUT/learned-SET-SEED holds the run.
# With CONFIDENCE, the segmenter's goal classes only at that softmax
# probability or more (--segmenter-confidence; chosen on validation
# buildings), the learned column only (the others do not read the
# segmenter), into OUT/learned-SET-SEED-pCONFIDENCE.
#   sh bench/learned_semantic.sh OUT SEGMENTER [SEEDS] [truth|reconstructed] [CONFIDENCE]
set -eu
here=$(cd "$(dirname "$0")" && pwd)
out=$1
segmenter=$2
seeds=${3:-0}
set=${4:-truth}
confidence=${5:-}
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
  run=$out/learned-$set-$seed
  extra=
  modes=gt,learned,noisy
  if [ -n "$confidence" ]; then
    run=$run-p$confidence
    extra="--segmenter-confidence $confidence"
    modes=learned
  fi
  # shellcheck disable=SC2086
  "$bin/hlpo" eval --dataset "$ds" --split test --seed "$seed" \
    --agent hlpo-mapcrop,hlpo-map-rl-mapcrop,hlpo-map,hlpo-plan,planning \
    --semantic "$modes" --segmenter "$segmenter" $extra \
    --room-stats "$out/test/room_stats.json" --out "$run"
  cat "$run/results.md"
done
