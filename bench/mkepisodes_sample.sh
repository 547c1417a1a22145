#!/usr/bin/env bash
# 1,000 ObjectNav episodes for the sample scene (issue 6: ≤ 10 s on 2
# cores): median wall time of RUNS runs. Needs the README's main command
# first (sample/scene with landmarks.json).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-5}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-/var/tmp/hlpo-target}
cargo build --quiet --release -p export --bin mkepisodes
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
times=()
for _ in $(seq "$runs"); do
  rm -rf "$out/ds"
  s=$(date +%s.%N)
  "$CARGO_TARGET_DIR/release/mkepisodes" sample/scene --out "$out/ds" --episodes-per-scene 1000 --splits val=1 > /dev/null 2>&1
  e=$(date +%s.%N)
  times+=("$(echo "$e - $s" | bc)")
done
printf '%s\n' "${times[@]}" | sort -n | awk '{a[NR]=$1} END {printf "1000 episodes, sample scene: median %.2f s of %d runs (min %.2f, max %.2f)\n", a[int((NR+1)/2)], NR, a[1], a[NR]}'
