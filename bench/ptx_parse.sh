#!/usr/bin/env bash
# PTX parsing throughput of `scan2scene inspect` (index pass + parallel parse)
# on a generated multi-scan PTX; prints the median MB/s.
#   bench/ptx_parse.sh [POINTS] [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
POINTS=${1:-20000000}
RUNS=${2:-5}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
WORK=${BENCH_DIR:-/var/tmp/hlpo-bench}
mkdir -p "$WORK"
cargo build --release --quiet -p mesh --bin scan2scene -p ingest --example synth_ptx
BIN=$CARGO_TARGET_DIR/release
FILE=$WORK/bench_${POINTS}.ptx
[ -f "$FILE" ] || "$BIN/examples/synth_ptx" "$FILE" "$POINTS" 3
python3 - "$FILE" "$BIN/scan2scene" "$RUNS" <<'PY'
import os, subprocess, sys, time, statistics
path, exe, runs = sys.argv[1], sys.argv[2], int(sys.argv[3])
size = os.path.getsize(path) / 1e6
subprocess.run(["cat", path], stdout=subprocess.DEVNULL)  # warm the page cache
ts = []
for _ in range(runs):
    t = time.perf_counter()
    subprocess.run([exe, "inspect", path], check=True, stdout=subprocess.DEVNULL)
    ts.append(time.perf_counter() - t)
m = statistics.median(ts)
print(f"PTX {size:.0f} MB: median {m:.3f} s  {size/m:.0f} MB/s (target >= 150 MB/s)")
PY
