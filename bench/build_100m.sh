#!/bin/sh
# `scan2scene build` peak resident memory on an export of more than 100 M
# points (issue 4: ≤ 8 GB): a 12-room virtual house scanned from 12 setups
# at 12 mm at 10 m, E57 only, built with default parameters.
#   sh bench/build_100m.sh
set -eu
cd "$(dirname "$0")/.."
target=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
work=${BENCH_DIR:-/var/tmp/hlpo-bench}/build100m
cargo build --release --quiet -p scans --bin virtualscan -p mesh --bin scan2scene
if [ ! -f "$work/scans.e57" ]; then
    "$target/release/virtualscan" --seed 12 --rooms 12 --setups 12 --resolution 12 --people 1 --no-ptx --truth-density 50 --out "$work" --json | grep -E '"(records|points)"' || true
fi
"$target/release/scan2scene" inspect "$work/scans.e57" --json | python3 -c 'import json,sys; d=json.load(sys.stdin); print("points:", sum(s["points"] for f in d["files"] for s in f["setups"]))'
/usr/bin/time -f "build: %e s wall, %M KB peak RSS" "$target/release/scan2scene" build "$work/scans.e57" --out "$work/scene" --force --json > "$work/report.json"
python3 -c 'import json; d=json.load(open("'"$work"'/report.json")); print("after voxel:", d["after_voxel"], "triangles:", d["triangles"], "timings:", d["timings"])'
