#!/usr/bin/env bash
# E57 read throughput: scan2scene inspect vs pye57 (libE57Format) on the same
# generated 8 M-point, 5-setup file (ScaledInteger XYZ, intensity, RGB,
# row/column, poses), in the same run. Prints medians and the ratio.
#   bench/e57_read.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${1:-5}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
WORK=${BENCH_DIR:-/var/tmp/hlpo-bench}
mkdir -p "$WORK"
python3 -c "import pye57" 2>/dev/null || pip install --quiet pye57 numpy
cargo build --release --quiet -p mesh --bin scan2scene -p ingest --example synth_e57
BIN=$CARGO_TARGET_DIR/release
FILE=$WORK/bench_8m_5setups.e57
[ -f "$FILE" ] || "$BIN/examples/synth_e57" "$FILE" 8000000 5
python3 - "$FILE" "$BIN/scan2scene" "$RUNS" <<'PY'
import subprocess, sys, time, statistics
import pye57
path, exe, runs = sys.argv[1], sys.argv[2], int(sys.argv[3])
def ours():
    t = time.perf_counter()
    subprocess.run([exe, "inspect", path], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t
def peer():
    t = time.perf_counter()
    e = pye57.E57(path)
    n = 0
    for i in range(e.scan_count):
        n += len(e.read_scan_raw(i)["cartesianX"])
    assert n == 8_000_000, n
    return time.perf_counter() - t
a, b = [], []
for _ in range(runs):
    a.append(ours()); b.append(peer())
ma, mb = statistics.median(a), statistics.median(b)
print(f"scan2scene inspect : median {ma:.3f} s  {8.0/ma:.2f} Mpts/s")
print(f"pye57 read_scan_raw: median {mb:.3f} s  {8.0/mb:.2f} Mpts/s")
print(f"ratio (ours / pye57 throughput): {mb/ma:.2f}x")
PY
