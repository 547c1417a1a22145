"""A real E57 client reads what virtualscan writes.

pye57 (libE57Format) opens DIR/scans.e57 and must find the same number of
scans, records per scan and poses as DIR/truth/truth.json, and the same
valid points (records with cartesianInvalidState 0 and not (0, 0, 0)).

    python3 scans/tests/pye57_check.py DIR
"""
import json
import sys

import numpy as np
import pye57

root = sys.argv[1]
truth = json.load(open(f"{root}/truth/truth.json"))
e57 = pye57.E57(f"{root}/scans.e57")
setups = truth["setups"]
assert e57.scan_count == len(setups), (e57.scan_count, len(setups))
for i, t in enumerate(setups):
    header = e57.get_header(i)
    raw = e57.read_scan_raw(i)
    n = len(raw["cartesianX"])
    assert n == t["records"], (i, n, t["records"])
    assert header.point_count == t["records"]
    assert np.allclose(header.translation, t["translation"], atol=1e-9), (header.translation, t["translation"])
    q = np.asarray(header.rotation)  # w, x, y, z
    assert abs(abs(np.dot(q, t["rotation_wxyz"])) - 1.0) < 1e-9, (q, t["rotation_wxyz"])
    x, y, z = (np.asarray(raw[k]) for k in ("cartesianX", "cartesianY", "cartesianZ"))
    state = np.asarray(raw["cartesianInvalidState"])
    valid = (state == 0) & ~((x == 0) & (y == 0) & (z == 0))
    assert int(valid.sum()) == t["points"], (i, int(valid.sum()), t["points"])
    assert int((state == 2).sum()) == t["flagged_invalid"]
    rows, cols = np.asarray(raw["rowIndex"]), np.asarray(raw["columnIndex"])
    assert rows.max() == t["rows"] - 1 and cols.max() == t["columns"] - 1
    # Column-major record order, as truth.json says.
    assert cols[0] == 0 and rows[1] == 1 and cols[t["rows"]] == 1
print(f"pye57 agrees with truth.json: {len(setups)} scans, {sum(s['records'] for s in setups)} records")
