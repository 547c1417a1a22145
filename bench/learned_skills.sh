#!/bin/sh
# HLPO with learned skills against the classical rows (issue 22), on
# Table 1's protocol: the skills of a models folder (default: the shipped
# ones, models/, trained by models/train.sh on 6 training buildings, seeds
# 2000-2005, disjoint from every evaluation building and from the
# statistic's 1000-1059), evaluated on bench/table1.sh's 5 held-out
# buildings (seeds 1-5, 120 episodes, geodesic >= 5 m, habitat's success
# rule: stop within 0.1 m of a view point, 500 steps), ground-truth
# semantics (and the noisy column for seed 0), actions sampled (keyed by
# --seed).
#   sh bench/learned_skills.sh [OUT] [SEEDS] [MODELS]
# Prints each seed's results.md and the per-skill hand-over diagnostics.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
out=${1:-/tmp/hlpo-learned}
seeds=${2:-0}
models=${3:-$here/../models}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target}
cargo build --release -q -p hlpo --bin hlpo --example table1_data
bin=$CARGO_TARGET_DIR/release
[ -f "$out/test/ds/test/test.json.gz" ] || "$bin/examples/table1_data" "$out/test" 5 24
agents=hlpo,hlpo-map-rl,2rl,hlpo-map,hlpo-plan,planning
for seed in $seeds; do
  semantic=gt
  [ "$seed" = 0 ] && semantic=gt,noisy
  "$bin/hlpo" eval --dataset "$out/test/ds" --split test --seed "$seed" \
    --agent "$agents" --semantic "$semantic" \
    --room-stats "$out/test/room_stats.json" --models "$models" --out "$out/eval-$seed"
  cat "$out/eval-$seed/results.md"
  python3 "$here/skill_handover.py" "$out/eval-$seed" hlpo hlpo-map-rl 2rl hlpo-map hlpo-plan planning
done
