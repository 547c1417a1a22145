#!/bin/sh
# Reproduces the shipped skills (models/cpu-small/*, models/cpu-small-map/*;
# the segmenter is train_segmenter.sh's)
# byte for byte: the 6 training buildings (virtual seeds 2000-2005, 40
# episodes each, split train) for the cpu-small skills and 30 more
# (2020-2049) for the map-reading PointNav, GoalReacher, Explore and E2E, all disjoint
# from Table 1's held-out buildings 1-5, the validation buildings
# 2012-2015 and the statistic's 1000-1059; then each skill with `hlpo train` (2 DD-PPO
# workers as 2 processes, seed 0: the bytes 2 worker threads write, in
# about 0.7-0.8 of their time), then the run folders' config.json,
# model.bpk and curves.png copied into OUT with their SHA256SUMS.
#   sh models/train.sh [WORK] [OUT]
# WORK (default /tmp/hlpo-models) keeps the buildings and run folders; a
# killed run resumes where its checkpoint left it. OUT defaults to this
# folder: afterwards `git status models/` shows nothing when the bytes match.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
work=${1:-/tmp/hlpo-models}
out=${2:-$here}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$here/../target}
(cd "$here/.." && cargo build --release -q -p hlpo --bin hlpo --example table1_data)
bin=$CARGO_TARGET_DIR/release
[ -f "$work/train/ds/train/train.json.gz" ] || "$bin/examples/table1_data" "$work/train" 6 40 2000 train
[ -f "$work/train30/ds/train/train.json.gz" ] || "$bin/examples/table1_data" "$work/train30" 30 40 2020 train
# train PRESET SKILL BUILDINGS [hlpo train options]: the run folder is
# WORK/runs/PRESET/SKILL.
train() {
  preset=$1 skill=$2 buildings=$3
  shift 3
  run=$work/runs/$preset/$skill
  resume=
  [ -f "$run/config.json" ] && resume=--resume
  "$bin/hlpo" train "$skill" --preset "$preset" --dataset "$work/$buildings/ds" --split train \
    --workers 2 --worker-processes --seed 0 --out "$run" $resume "$@"
}
# The recorded settings of every shipped skill (models/README.md).
train cpu-small reacher train --steps 600000 --teacher-coef 1 --teacher-steps 300000
train cpu-small explore train --steps 120000
train cpu-small pointnav train --steps 800000 --teacher-coef 1 --teacher-steps 400000
train cpu-small-map pointnav train30 --steps 1600000 --teacher-coef 1 --teacher-steps 400000
train cpu-small-map reacher train30 --steps 600000 --teacher-coef 1 --teacher-steps 300000
train cpu-small-map explore train30 --steps 600000 --teacher-coef 1 --teacher-steps 600000
train cpu-small-map e2e train30 --steps 600000 --teacher-coef 1 --teacher-steps 300000
for run in cpu-small/reacher cpu-small/explore cpu-small/pointnav cpu-small-map/pointnav cpu-small-map/reacher cpu-small-map/explore cpu-small-map/e2e; do
  mkdir -p "$out/$run"
  for f in config.json model.bpk curves.png; do
    cp "$work/runs/$run/$f" "$out/$run/$f"
  done
done
sh "$here/sha256sums.sh" "$out"
echo "shipped skills written to $out (SHA256SUMS)"
