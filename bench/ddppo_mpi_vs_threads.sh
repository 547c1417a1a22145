#!/bin/sh
# DD-PPO with 2 workers as threads of one process and as 2 MPI processes
# (`mpirun -np 2`), same seed and steps, on the sample's episodes: wall time
# of each (median of RUNS), their ratio, and a check that both wrote the same
# model and metrics bytes.
#   sh bench/ddppo_mpi_vs_threads.sh [RUNS=3] [STEPS=5120]
# Needs: apt install libopenmpi-dev openmpi-bin libclang-dev; the sample's
# episodes (the README's main command writes sample/episodes).
set -eu
cd "$(dirname "$0")/.."
runs=${1:-3}
steps=${2:-5120}
target=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
cargo build --release --quiet -p hlpo --features mpi
bin="$target/release/hlpo"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export OMPI_MCA_btl=self,vader OMPI_MCA_btl_vader_single_copy_mechanism=none
seconds() { python3 -c 'import subprocess, sys, time; t = time.perf_counter(); subprocess.run(sys.argv[1:], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); print(time.perf_counter() - t)' "$@"; }
args="train pointnav --dataset sample/episodes --split val --steps $steps --seed 0"
t_threads=""
t_mpi=""
for i in $(seq "$runs"); do
    rm -rf "$work/threads" "$work/mpi"
    t_threads="$t_threads $(seconds "$bin" $args --workers 2 --out "$work/threads")"
    t_mpi="$t_mpi $(seconds mpirun --allow-run-as-root --oversubscribe -np 2 "$bin" $args --out "$work/mpi")"
    cmp "$work/threads/model.bpk" "$work/mpi/model.bpk"
    cmp "$work/threads/metrics.jsonl" "$work/mpi/metrics.jsonl"
done
python3 - "$t_threads" "$t_mpi" <<'PY'
import statistics, sys
th, mp = ([float(x) for x in a.split()] for a in sys.argv[1:])
print(f"threads: {statistics.median(th):.1f} s {th}")
print(f"mpi:     {statistics.median(mp):.1f} s {mp}")
print(f"ratio mpi / threads: {statistics.median(mp) / statistics.median(th):.2f}; model.bpk and metrics.jsonl identical")
PY
