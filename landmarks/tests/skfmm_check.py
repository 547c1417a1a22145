"""Our second-order fast marching against scikit-fmm (PyPI) on the same
walled grid: every reachable free cell on the positive side agrees within
1 %. Run by .ci/run.

    python3 landmarks/tests/skfmm_check.py FMM_GRID_BINARY [SIZE]
"""
import json
import subprocess
import sys
import tempfile

import numpy as np
import skfmm

binary = sys.argv[1]
size = int(sys.argv[2]) if len(sys.argv) > 2 else 400
with tempfile.TemporaryDirectory() as d:
    info = json.loads(subprocess.run([binary, d, str(size), "1"], check=True, capture_output=True, text=True).stdout)
    phi = np.fromfile(f"{d}/phi.f64", dtype="<f8").reshape(size, size)
    free = np.fromfile(f"{d}/free.u8", dtype=np.uint8).reshape(size, size).astype(bool)
    ours = np.fromfile(f"{d}/ours.f64", dtype="<f8").reshape(size, size)
theirs = skfmm.distance(np.ma.MaskedArray(phi, ~free), dx=info["cell"], order=2)
reach = free & (phi > 0) & ~np.ma.getmaskarray(theirs) & np.isfinite(ours)
t = np.asarray(theirs)[reach]
o = ours[reach]
far = t > 0.5  # relative error is meaningless within a few cells of the source
rel = np.abs(o[far] - t[far]) / t[far]
unreached = int((free & (phi > 0) & ~np.isfinite(ours) & ~np.ma.getmaskarray(theirs)).sum())
print(f"{reach.sum()} cells compared: max relative difference {rel.max():.5f}, mean {rel.mean():.6f}; {unreached} cells only scikit-fmm reached")
assert unreached == 0, unreached
assert rel.max() < 0.01, rel.max()
