#!/usr/bin/env python3
"""Geodesic distance fields, ours vs scikit-fmm, same 800 × 800 walled grid
(5 cm cells, rooms of 8 m with 1 m doors, a 0.3 m disc source), same run:
medians of RUNS and the ratio (issue 5: ≤ 1/2 of scikit-fmm's time).

    python3 bench/fmm_vs_skfmm.py [RUNS]
Needs: pip install scikit-fmm numpy
"""
import json, os, statistics, subprocess, sys, tempfile, time

import numpy as np
import skfmm

runs = int(sys.argv[1]) if len(sys.argv) > 1 else 11
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
target = os.environ.get("CARGO_TARGET_DIR", "/var/tmp/hlpo-target")
subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "landmarks", "--example", "fmm_grid"], cwd=root, check=True)
size = 800
with tempfile.TemporaryDirectory() as d:
    info = json.loads(subprocess.run([f"{target}/release/examples/fmm_grid", d, str(size), str(runs)], check=True, capture_output=True, text=True).stdout)
    phi = np.fromfile(f"{d}/phi.f64", dtype="<f8").reshape(size, size)
    free = np.fromfile(f"{d}/free.u8", dtype=np.uint8).reshape(size, size).astype(bool)
masked = np.ma.MaskedArray(phi, ~free)
times = []
for _ in range(runs):
    t = time.perf_counter()
    skfmm.distance(masked, dx=info["cell"], order=2)
    times.append((time.perf_counter() - t) * 1e3)
theirs = statistics.median(times)
ours = info["median_ms"]
print(f"800 x 800, order 2: ours {ours:.1f} ms, scikit-fmm {skfmm.__version__} {theirs:.1f} ms, ours/scikit-fmm {ours / theirs:.2f}")
