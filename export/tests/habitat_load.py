#!/usr/bin/env python3
"""habitat-lab's own loader, ObjectNavDatasetV1.from_json, on every split and
content file of our datasets (and of the real HM3D v2 val_mini fixture, which
shows this harness loads what habitat loads).

    python3 export/tests/habitat_load.py DATASET_DIR [DATASET_DIR ...]

Runs in the virtual environment `habitat_stubs.py` describes.
"""
import glob, gzip, os, sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import habitat_stubs  # noqa: E402,F401  (before any habitat module)

from habitat.datasets.object_nav.object_nav_dataset import ObjectNavDatasetV1  # noqa: E402

failed = 0
for top in sys.argv[1:]:
    files = sorted(glob.glob(os.path.join(top, "**", "*.json.gz"), recursive=True))
    if not files:
        print(f"{top}: no .json.gz files")
        failed += 1
    for f in files:
        ds = ObjectNavDatasetV1()
        try:
            with gzip.open(f, "rt") as fh:
                ds.from_json(fh.read())
        except Exception as e:  # the loader's verdict, whatever it raises
            print(f"FAIL {f}: {type(e).__name__}: {e}")
            failed += 1
            continue
        goals = sum(len(v) for v in ds.goals_by_category.values())
        for ep in ds.episodes:
            assert ep.goals, f"{f}: episode {ep.episode_id} without goals"
            assert len(ep.start_position) == 3 and len(ep.start_rotation) == 4
        print(f"ok {f}: {len(ds.episodes)} episodes, {goals} goals")
sys.exit(1 if failed else 0)
