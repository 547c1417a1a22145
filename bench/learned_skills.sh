#!/bin/sh
# HLPO with learned skills against the classical rows (issue 22), on
# Table 1's protocol: the skills trained on 6 training buildings (seeds
# 2000-2005, 40 episodes each, split train: disjoint from every evaluation
# building and from the statistic's 1000-1059), evaluated on bench/table1.sh's
# 5 held-out buildings (seeds 1-5, 120 episodes, geodesic >= 5 m, habitat's
# success rule: stop within 0.1 m of a view point, 500 steps), ground-truth
# semantics, cpu-small skills, actions sampled (keyed by --seed).
#   sh bench/learned_skills.sh [OUT] [SEEDS] [REACHER_STEPS] [EXPLORE_STEPS] [POINTNAV_STEPS]
# Prints each seed's results.md and the per-skill hand-over diagnostics.
set -eu
out=${1:-/tmp/hlpo-learned}
seeds=${2:-0}
reacher=${3:-600000}
explore=${4:-120000}
pointnav=${5:-800000}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target}
cargo build --release -q -p hlpo --bin hlpo --example table1_data
bin=$CARGO_TARGET_DIR/release
[ -f "$out/train/ds/train/train.json.gz" ] || "$bin/examples/table1_data" "$out/train" 6 40 2000 train
[ -f "$out/test/ds/test/test.json.gz" ] || "$bin/examples/table1_data" "$out/test" 5 24
for skill in reacher explore pointnav; do
  eval steps=\$$skill
  [ -f "$out/runs/$skill/model.bpk" ] || "$bin/hlpo" train "$skill" --dataset "$out/train/ds" \
    --split train --workers 2 --steps "$steps" --out "$out/runs/$skill"
done
for seed in $seeds; do
  "$bin/hlpo" eval --dataset "$out/test/ds" --split test --seed "$seed" \
    --agent hlpo,hlpo-map-rl,2rl,hlpo-map,hlpo-plan,planning --semantic gt \
    --room-stats "$out/test/room_stats.json" \
    --policy pointnav="$out/runs/pointnav" --policy explore="$out/runs/explore" \
    --policy reacher="$out/runs/reacher" --out "$out/eval-$seed"
  cat "$out/eval-$seed/results.md"
  python3 "$(dirname "$0")/skill_handover.py" "$out/eval-$seed" hlpo hlpo-map-rl 2rl hlpo-map hlpo-plan planning
done
