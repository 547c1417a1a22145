#!/bin/sh
# DD-PPO with 2 workers as threads of one process, as 2 processes of this
# machine (`--worker-processes`, no MPI) and, with MPI=1, as 2 MPI processes
# (`mpirun -np 2`, a build with `--features mpi`): same seed and steps, wall
# time of each (median of RUNS), the ratios to the threads, and a check that
# all wrote the same model, metrics and checkpoint bytes.
#   [MPI=1] sh bench/ddppo_vs_threads.sh [RUNS=3] [STEPS=5120] [SKILL=pointnav] [DATASET=sample/episodes] [SPLIT=val]
# The default dataset is the sample's (the README's main command writes
# sample/episodes); models/train.sh's buildings are WORK/train/ds, split
# train. MPI=1 needs: apt install libopenmpi-dev openmpi-bin libclang-dev.
set -eu
cd "$(dirname "$0")/.."
runs=${1:-3}
steps=${2:-5120}
skill=${3:-pointnav}
dataset=${4:-sample/episodes}
split=${5:-val}
mpi=${MPI:-0}
target=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
if [ "$mpi" = 1 ]; then
    cargo build --release --quiet -p hlpo --features mpi
else
    cargo build --release --quiet -p hlpo --bin hlpo
fi
bin="$target/release/hlpo"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export OMPI_MCA_btl=self,vader OMPI_MCA_btl_vader_single_copy_mechanism=none
seconds() { python3 -c 'import subprocess, sys, time; t = time.perf_counter(); subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); print(time.perf_counter() - t)' "$@"; }
args="train $skill --dataset $dataset --split $split --steps $steps --seed 0"
same() {
    for f in model.bpk metrics.jsonl checkpoint/model.bpk checkpoint/optimizer.bin checkpoint/state.json; do
        cmp "$work/threads/$f" "$work/$1/$f"
    done
}
t_threads=""
t_procs=""
t_mpi=""
for i in $(seq "$runs"); do
    rm -rf "$work/threads" "$work/procs" "$work/mpi"
    t_threads="$t_threads $(seconds "$bin" $args --workers 2 --out "$work/threads")"
    t_procs="$t_procs $(seconds "$bin" $args --workers 2 --worker-processes --out "$work/procs")"
    same procs
    if [ "$mpi" = 1 ]; then
        t_mpi="$t_mpi $(seconds mpirun --allow-run-as-root --oversubscribe -np 2 "$bin" $args --out "$work/mpi")"
        same mpi
    fi
done
python3 - "$work" "$t_threads" "$t_procs" "$t_mpi" <<'PY'
import json, statistics, sys
work = sys.argv[1]
def rates(name, key):
    return statistics.median(json.loads(l)[key] for l in open(f"{work}/{name}/throughput.jsonl"))
base = None
for name, label, times in zip(["threads", "procs", "mpi"], ["threads", "processes", "mpi"], sys.argv[2:]):
    t = [float(x) for x in times.split()]
    if not t:
        continue
    m = statistics.median(t)
    base = base or m
    print(f"{label:10} {m:.1f} s {t}; ratio to threads {m / base:.2f}; median update samples/s {rates(name, 'update_samples_per_s'):.0f}, rollout env steps/s {rates(name, 'env_steps_per_s'):.0f} (last run, rank 0)")
print("model, metrics and checkpoint identical in every run")
PY
