#!/usr/bin/env python3
"""Per-skill diagnostics of HLPO's hand-overs from `hlpo eval`'s episode
logs (OUT/episodes_AGENT.jsonl, their `decisions`): how often GoalReacher
was handed control, how often an episode that reached it succeeded, how its
calls ended, and PointNav's and Explore's hand-backs.

    python3 bench/skill_handover.py EVAL_DIR [AGENT ...]
"""
import json
import pathlib
import sys


def main():
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    out = pathlib.Path(sys.argv[1])
    names = sys.argv[2:] or sorted(
        p.name[len("episodes_"):-len(".jsonl")] for p in out.glob("episodes_*.jsonl")
    )
    print("| agent | episodes | success | reached GoalReacher | success given GoalReacher | "
          "reacher budget spent | PointNav failed | PointNav stops short | Explore left its room |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name in names:
        path = out / f"episodes_{name}.jsonl"
        rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
        if not rows:
            sys.exit(f"{path}: no episodes")
        n = len(rows)
        success = sum(r["success"] for r in rows)
        reached = [r for r in rows if any("goal reacher" in d and "seen" in d for d in r.get("decisions", []))]
        given = sum(r["success"] for r in reached) / len(reached) if reached else float("nan")
        count = lambda text: sum(sum(text in d for d in r.get("decisions", [])) for r in rows)
        pointnav_failed = sum(
            sum(d.split(": ", 1)[-1].startswith("landmark ") and ("not reached" in d or "stopped short" in d)
                for d in r.get("decisions", []))
            for r in rows
        )
        print(f"| {name} | {n} | {success / n:.3f} | {len(reached)} | {given:.3f} | "
              f"{count('goal not reached in budget')} | {pointnav_failed} | "
              f"{count('pointnav stopped short')} | {count('explore left its room')} |")


if __name__ == "__main__":
    main()
