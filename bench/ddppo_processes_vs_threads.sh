#!/bin/sh
# DD-PPO with 2 workers as threads of one process and as 2 processes of
# this machine (`--worker-processes`, no MPI), same seed and steps: wall
# time of each (median of RUNS), their ratio, and a check that both wrote
# the same model, metrics and checkpoint bytes.
#   sh bench/ddppo_processes_vs_threads.sh [RUNS=3] [STEPS=5120] [SKILL=pointnav] [DATASET=sample/episodes] [SPLIT=val]
# The default dataset is the sample's (the README's main command writes
# sample/episodes); models/train.sh's buildings are WORK/train/ds, split train.
set -eu
cd "$(dirname "$0")/.."
runs=${1:-3}
steps=${2:-5120}
skill=${3:-pointnav}
dataset=${4:-sample/episodes}
split=${5:-val}
target=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
cargo build --release --quiet -p hlpo --bin hlpo
bin="$target/release/hlpo"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
seconds() { python3 -c 'import subprocess, sys, time; t = time.perf_counter(); subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); print(time.perf_counter() - t)' "$@"; }
args="train $skill --dataset $dataset --split $split --steps $steps --seed 0 --workers 2"
t_threads=""
t_procs=""
for i in $(seq "$runs"); do
    rm -rf "$work/threads" "$work/procs"
    t_threads="$t_threads $(seconds "$bin" $args --out "$work/threads")"
    t_procs="$t_procs $(seconds "$bin" $args --worker-processes --out "$work/procs")"
    for f in model.bpk metrics.jsonl checkpoint/model.bpk checkpoint/optimizer.bin checkpoint/state.json; do
        cmp "$work/threads/$f" "$work/procs/$f"
    done
done
python3 - "$t_threads" "$t_procs" "$work/threads/throughput.jsonl" "$work/procs/throughput.jsonl" <<'PY'
import json, statistics, sys
th, pr = ([float(x) for x in a.split()] for a in sys.argv[1:3])
def rates(path, key):
    return statistics.median(json.loads(l)[key] for l in open(path))
print(f"threads:   {statistics.median(th):.1f} s {th}; median update samples/s {rates(sys.argv[3], 'update_samples_per_s'):.0f}, rollout env steps/s {rates(sys.argv[3], 'env_steps_per_s'):.0f} (last run)")
print(f"processes: {statistics.median(pr):.1f} s {pr}; median update samples/s {rates(sys.argv[4], 'update_samples_per_s'):.0f}, rollout env steps/s {rates(sys.argv[4], 'env_steps_per_s'):.0f} (last run)")
print(f"ratio processes / threads: {statistics.median(pr) / statistics.median(th):.2f}; model, metrics and checkpoint identical")
PY
