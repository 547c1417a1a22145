#!/bin/sh
# The validation split every "chosen on validation" figure of issue 22 and
# 25 in BENCHMARKS.md was measured on, as one command: the buildings of
# bench/validation_data.sh (truth meshes of virtual seeds 2014-2015,
# reconstructed 2012-2013), 84 episodes in all, evaluation seed 0, GT and
# noisy semantics (SEMANTIC, default gt,noisy: e.g. gt,learned for the
# segmenter's threshold). None of these buildings trains a shipped skill or
# is one of Table 1's held-out buildings (1-5), so runs can be compared
# and chosen here without touching the test sets.
#   sh bench/validate_skills.sh OUT AGENTS [hlpo eval options...]
# e.g. sh bench/validate_skills.sh /tmp/val 2rl-mapcrop,planning --policy explore-map=RUN
# Writes OUT/eval-<set>-<tag>/ (per-episode rows) and prints the successes
# per set and agent, and over both sets. TAG (environment, default
# "run") names the evaluation folders, so runs can sit side by side.
set -eu
[ $# -ge 2 ] || { echo "usage: $0 OUT AGENTS [hlpo eval options...]" >&2; exit 2; }
here=$(cd "$(dirname "$0")" && pwd)
out=$1 agents=$2
shift 2
tag=${TAG:-run}
semantic=${SEMANTIC:-gt,noisy}
export CARGO_TARGET_DIR=${CARGO_TARGET_DIR:-$here/../target}
(cd "$here/.." && cargo build --release -q --workspace --bins && cargo build --release -q -p hlpo --example table1_data)
bin=$CARGO_TARGET_DIR/release
sh "$here/validation_data.sh" "$out"
stats=$out/valtruth/room_stats.json
for set in valtruth valrec; do
  "$bin/hlpo" eval --dataset "$out/$set/ds" --split val --seed 0 --agent "$agents" --semantic "$semantic" \
    --room-stats "$stats" --out "$out/eval-$set-$tag" --json "$@" > "$out/eval-$set-$tag.json"
done
python3 - "$out" "$tag" <<'PY'
import json, sys
out, tag = sys.argv[1:]
totals = {}
print("set       agent                  semantic  successes")
for s in ["valtruth", "valrec"]:
    rows = json.load(open(f"{out}/eval-{s}-{tag}.json"))
    # One agent and one column print one object, not a list.
    for r in rows if isinstance(rows, list) else [rows]:
        wins = round(r["success"] * r["episodes"])
        key = (r["agent"], r["semantic"])
        t = totals.setdefault(key, [0, 0])
        t[0] += wins
        t[1] += r["episodes"]
        print(f"{s:9} {r['agent']:22} {r['semantic']:9} {wins} / {r['episodes']}")
for (agent, semantic), (wins, n) in totals.items():
    print(f"{'both':9} {agent:22} {semantic:9} {wins} / {n} ({wins / n:.3f})")
PY
