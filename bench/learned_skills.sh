#!/bin/sh
# HLPO with learned skills against the classical rows (issue 22), on
# Table 1's protocol: the skills of a models folder (default: the shipped
# ones, models/, trained by models/train.sh on training buildings, seeds
# 2000-2005 and for the map-reading skills (`-map` keys) 2020-2049,
# disjoint from every evaluation building and from the statistic's
# 1000-1059), evaluated on bench/table1.sh's 5 held-out
# buildings (seeds 1-5, 120 episodes, geodesic >= 5 m, habitat's success
# rule: stop within 0.1 m of a view point, 500 steps), ground-truth
# semantics (and the noisy column for seed 0), actions sampled (keyed by
# --seed).
# SET `reconstructed` evaluates the same 5 buildings freshly reconstructed
# instead (bench/reconstructed_data.sh: virtualscan -> scan2scene build ->
# mklandmarks auto --stats -> mkepisodes, 24 episodes each), into
# OUT/eval-rec-SEED.
# Prints each seed's results.md and the per-skill hand-over diagnostics.
#   sh bench/learned_skills.sh [OUT] [SEEDS] [MODELS] [truth|reconstructed]
set -eu
here=$(cd "$(dirname "$0")" && pwd)
out=${1:-/tmp/hlpo-learned}
seeds=${2:-0}
models=${3:-$here/../models}
set=${4:-truth}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target}
cargo build --release -q -p hlpo --bin hlpo --example table1_data
bin=$CARGO_TARGET_DIR/release
# The statistic (and the truth-mesh split) come from table1_data either way.
[ -f "$out/test/ds/test/test.json.gz" ] || "$bin/examples/table1_data" "$out/test" 5 24
case $set in
  truth) ds=$out/test/ds tag= ;;
  reconstructed)
    cargo build --release -q --workspace --bins
    sh "$here/reconstructed_data.sh" "$out/rec" 1 5 24 test "$out/test/room_stats.json" > /dev/null
    ds=$out/rec/ds tag=rec- ;;
  *) echo "SET must be truth or reconstructed, not $set" >&2; exit 2 ;;
esac
agents=hlpo,hlpo-mapcrop,hlpo-map-rl,hlpo-map-rl-mapcrop,2rl,2rl-mapcrop,e2e-mapcrop,hlpo-map,hlpo-plan,planning
for seed in $seeds; do
  semantic=gt
  [ "$seed" = 0 ] && semantic=gt,noisy
  "$bin/hlpo" eval --dataset "$ds" --split test --seed "$seed" \
    --agent "$agents" --semantic "$semantic" \
    --room-stats "$out/test/room_stats.json" --models "$models" --out "$out/eval-$tag$seed"
  cat "$out/eval-$tag$seed/results.md"
  # shellcheck disable=SC2046 # one argument per agent
  python3 "$here/skill_handover.py" "$out/eval-$tag$seed" $(echo "$agents" | tr , ' ')
done
