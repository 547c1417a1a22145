#!/bin/sh
# The paper's Table 1 on our scenes: 5 held-out virtual buildings (8 rooms,
# truth meshes made into scene folders, landmarks typed by a statistic of 60
# other buildings), 120 episodes with geodesic >= 5 m, every classical agent
# with ground-truth and noisy semantics. Writes OUT/report/results.{json,md}.
#   sh bench/table1.sh [OUT]
set -eu
out=${1:-/tmp/hlpo-table1}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target}
cargo build --release -q -p hlpo --bin hlpo --example table1_data
"$CARGO_TARGET_DIR/release/examples/table1_data" "$out" 5 24
"$CARGO_TARGET_DIR/release/hlpo" eval --dataset "$out/ds" --split test \
  --agent hlpo-map,hlpo-plan,planning,oracle,random --semantic gt,noisy \
  --room-stats "$out/room_stats.json" --out "$out/report" \
  --record "$out/report/pictures" --record-episodes 3
cat "$out/report/results.md"
