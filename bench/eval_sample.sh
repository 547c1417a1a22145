#!/usr/bin/env bash
# `hlpo eval` of the sample chain exactly as `hlpo pipeline` runs it
# (oracle, random, HLPO(Map), HLPO(Plan), Planning × GT/noisy semantics ×
# 50 episodes, 5 recorded each), issue 23's third figure (≤ 120 s on 2
# cores, results byte-identical). Prints the median wall time of RUNS runs;
# with BASELINE (another build's `hlpo` binary, e.g. one built from an
# older commit) it runs that one on the same input in the same run, checks
# that every output file (results, per-episode logs, MCAP recordings,
# pictures) is byte-identical and prints the ratio.
#
#   bench/eval_sample.sh [CHAIN] [RUNS] [BASELINE]
# CHAIN: a `hlpo pipeline` output folder (default: made here when missing,
# by the pipeline with its defaults but a 1-episode evaluation, so the
# README's own `sample` folder is left alone).
set -euo pipefail
cd "$(dirname "$0")/.."
chain=${1:-/var/tmp/hlpo-bench-sample}
runs=${2:-3}
baseline=${3:-}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
cargo build --quiet --release -p hlpo --bin hlpo
ours="$CARGO_TARGET_DIR/release/hlpo"
if [ ! -f "$chain/episodes/val/val.json.gz" ]; then
  "$ours" pipeline --out "$chain" --eval-episodes 1 > /dev/null
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
one() { # BINARY DIR: one evaluation into DIR, prints its wall seconds
  rm -rf "$2"
  local s e
  s=$(date +%s.%N)
  "$1" eval --dataset "$chain/episodes" --split val \
    --agent oracle,random,hlpo-map,hlpo-plan,planning --semantic gt,noisy \
    --room-stats "$chain/stats/room_stats.json" --episodes 50 --seed 0 \
    --record "$2/recordings" --record-episodes 5 --out "$2/eval" --json > "$2.json"
  e=$(date +%s.%N)
  echo "$e - $s" | bc
}
median() { sort -n | awk '{a[NR]=$1} END {print (NR % 2 ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2)}'; }
ours_t=()
base_t=()
for k in $(seq "$runs"); do
  ours_t+=("$(one "$ours" "$out/ours")")
  if [ -n "$baseline" ]; then
    base_t+=("$(one "$baseline" "$out/base")")
    diff -r "$out/ours" "$out/base" > /dev/null || { echo "run $k: outputs differ from the baseline's" >&2; exit 1; }
    cmp -s "$out/ours.json" "$out/base.json" || { echo "run $k: --json output differs" >&2; exit 1; }
  fi
done
o=$(printf '%s\n' "${ours_t[@]}" | median)
echo "hlpo eval, sample chain, 5 agents x 2 semantics x 50 episodes: median $o s of $runs runs (${ours_t[*]})"
if [ -n "$baseline" ]; then
  b=$(printf '%s\n' "${base_t[@]}" | median)
  echo "baseline $baseline: median $b s (${base_t[*]}); outputs byte-identical; ours/baseline = $(echo "scale=3; $o / $b" | bc)"
fi
