#!/usr/bin/env bash
# Peak resident memory of `scan2scene inspect` on a generated 100 M-point
# single-setup E57 (target < 1 GB). Needs ~1.7 GB of disk under BENCH_DIR.
#   bench/inspect_memory.sh [POINTS]
set -euo pipefail
cd "$(dirname "$0")/.."
POINTS=${1:-100000000}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
WORK=${BENCH_DIR:-/var/tmp/hlpo-bench}
mkdir -p "$WORK"
cargo build --release --quiet -p mesh --bin scan2scene -p ingest --example synth_e57
BIN=$CARGO_TARGET_DIR/release
FILE=$WORK/bench_${POINTS}_1setup.e57
[ -f "$FILE" ] || "$BIN/examples/synth_e57" "$FILE" "$POINTS" 1
/usr/bin/time -f "%e s elapsed, %M KB peak resident" "$BIN/scan2scene" inspect "$FILE"
