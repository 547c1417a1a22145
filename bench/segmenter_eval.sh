#!/usr/bin/env bash
# What the learned semantic column costs (issue 25: the segmenter adds
# ≤ 30 % to `hlpo eval`'s time on the sample chain). Runs the sample
# chain's evaluation (oracle, random, HLPO(Map), HLPO(Plan), Planning × 50
# episodes, as bench/eval_sample.sh) with --semantic gt and with --semantic
# learned --segmenter RUN, alternately in the same run, and prints the
# medians, the environment steps each ran (agents act differently on
# another mask, so episodes differ in length) and the ratios of the
# wall time and of the time per step.
#
#   bench/segmenter_eval.sh CHAIN SEGMENTER_RUN [RUNS]
# CHAIN: a `hlpo pipeline` output folder.
set -euo pipefail
cd "$(dirname "$0")/.."
chain=$1
segmenter=$2
runs=${3:-3}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
cargo build --quiet --release -p hlpo --bin hlpo
hlpo="$CARGO_TARGET_DIR/release/hlpo"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
one() { # DIR SEMANTIC [ARGS…]: one evaluation into DIR, prints its wall seconds
  local dir=$1 semantic=$2
  shift 2
  rm -rf "$dir"
  local s e
  s=$(date +%s.%N)
  "$hlpo" eval --dataset "$chain/episodes" --split val \
    --agent oracle,random,hlpo-map,hlpo-plan,planning --semantic "$semantic" "$@" \
    --room-stats "$chain/stats/room_stats.json" --episodes 50 --seed 0 \
    --out "$dir" --json > "$dir.json"
  e=$(date +%s.%N)
  echo "$e - $s" | bc
}
steps() { # the summed episode steps of a --json summary list
  python3 -c 'import json,sys; print(round(sum(r["steps"] * r["episodes"] for r in json.load(open(sys.argv[1])))))' "$1"
}
median() { sort -n | awk '{a[NR]=$1} END {print (NR % 2 ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2)}'; }
gt=()
learned=()
for k in $(seq "$runs"); do
  gt+=("$(one "$out/gt" gt)")
  learned+=("$(one "$out/learned" learned --segmenter "$segmenter")")
done
a=$(printf '%s\n' "${gt[@]}" | median)
b=$(printf '%s\n' "${learned[@]}" | median)
sa=$(steps "$out/gt.json")
sb=$(steps "$out/learned.json")
echo "hlpo eval, sample chain, 5 agents x 50 episodes"
echo "  --semantic gt:      median $a s (${gt[*]}), $sa steps"
echo "  --semantic learned: median $b s (${learned[*]}), $sb steps"
echo "  learned / gt: wall $(echo "scale=3; $b / $a" | bc), per step $(echo "scale=3; ($b / $sb) / ($a / $sa)" | bc)"
