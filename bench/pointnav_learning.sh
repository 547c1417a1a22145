#!/bin/sh
# PointNav on the CPU: the cpu-small preset trained with PPO on the sample
# scene (the README's main command must have built sample/), two DD-PPO
# worker threads, 600 k environment steps (about 30 min here). Prints the wall time and the
# training window's SPL / success at the start and the end, and writes
# OUT/curves.png (SPL and success against steps, as the paper's Fig. 5).
#   sh bench/pointnav_learning.sh [OUT] [STEPS]
set -eu
out=${1:-/tmp/hlpo-pointnav}
steps=${2:-600000}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-target}
cargo build --release -q -p hlpo --bin hlpo
rm -rf "$out"
start=$(date +%s)
"$CARGO_TARGET_DIR/release/hlpo" train pointnav --dataset sample/episodes \
  --split val --preset cpu-small --workers 2 --steps "$steps" --out "$out"
end=$(date +%s)
python3 - "$out" $((end - start)) <<'PY'
import json, sys
rows = [json.loads(l) for l in open(sys.argv[1] + "/metrics.jsonl")]
t = [json.loads(l) for l in open(sys.argv[1] + "/throughput.jsonl")]
env = sorted(r["env_steps_per_s"] for r in t)[len(t) // 2]
upd = sorted(r["update_samples_per_s"] for r in t)[len(t) // 2]
first = next(r for r in rows if r["episodes"] >= 20)
best = max(rows, key=lambda r: r["spl"])
last = rows[-1]
print(f"{sys.argv[2]} s wall, {last['env_steps']} steps; rollout {env:.0f} env steps/s, update {upd:.0f} samples/s (medians)")
for name, r in (("first", first), ("best", best), ("last", last)):
    print(f"{name}: update {r['update']} ({r['env_steps']} steps): SPL {r['spl']:.3f} success {r['success']:.3f} SoftSPL {r['soft_spl']:.3f} distance {r['distance_to_goal']:.2f} m")
PY
