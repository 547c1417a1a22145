#!/usr/bin/env bash
# virtualscan at scale: one 102.8 M-record setup (4 mm at 10 m), E57 only,
# streamed to disk; prints wall time and peak resident memory. Needs ~1.8 GB
# of disk under BENCH_DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
WORK=${BENCH_DIR:-/var/tmp/hlpo-bench}
mkdir -p "$WORK"
cargo build --release --quiet -p scans --bin virtualscan
rm -rf "$WORK/vs100m"
/usr/bin/time -f "%e s elapsed, %M KB peak resident" "$CARGO_TARGET_DIR/release/virtualscan" \
  --seed 11 --rooms 6 --setups 1 --resolution 4 --people 2 --no-ptx --truth-density 100 --out "$WORK/vs100m" --json
ls -la "$WORK/vs100m/scans.e57"
/usr/bin/time -f "inspect: %e s elapsed, %M KB peak resident" "$CARGO_TARGET_DIR/release/scan2scene" inspect "$WORK/vs100m/scans.e57"
