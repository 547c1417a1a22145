#!/bin/sh
# Reproduces the shipped cpu-small skills (models/cpu-small/*) byte for byte:
# the 6 training buildings (virtual seeds 2000-2005, 40 episodes each, split
# train: disjoint from Table 1's held-out buildings 1-5 and from the
# statistic's 1000-1059), then each skill with `hlpo train` (2 DD-PPO
# workers as 2 processes, seed 0: the bytes 2 worker threads write, in
# about 0.7-0.8 of their time), then the run folders' config.json, model.bpk and
# curves.png copied into OUT with their SHA256SUMS.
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
train() {
  skill=$1
  shift
  run=$work/runs/$skill
  resume=
  [ -f "$run/config.json" ] && resume=--resume
  "$bin/hlpo" train "$skill" --dataset "$work/train/ds" --split train --workers 2 --worker-processes --seed 0 \
    --out "$run" $resume "$@"
}
# The recorded settings of every shipped skill (models/README.md).
train reacher --steps 600000 --teacher-coef 1 --teacher-steps 300000
train explore --steps 120000
train pointnav --steps 800000 --teacher-coef 1 --teacher-steps 400000
for skill in reacher explore pointnav; do
  mkdir -p "$out/cpu-small/$skill"
  for f in config.json model.bpk curves.png; do
    cp "$work/runs/$skill/$f" "$out/cpu-small/$skill/$f"
  done
done
(cd "$out" && sha256sum cpu-small/*/config.json cpu-small/*/model.bpk cpu-small/*/curves.png > SHA256SUMS)
echo "shipped skills written to $out (SHA256SUMS)"
