#!/usr/bin/env python3
"""Surface reconstruction quality and time: `scan2scene build` vs Open3D's
screened Poisson (depth 9, density-trimmed at the 5th percentile) on the
sample house, both scored against virtualscan's truth (F-score at 1 and 2 cm,
mesh::quality via the `fscore` example). Open3D gets the same per-setup 1 cm
voxel cloud our build fuses, with our normals oriented towards each point's
scanner (`oriented_cloud` example).

    python3 bench/poisson_vs_build.py            # the sample house
    python3 bench/poisson_vs_build.py clean8m    # the 8 M-point 5-setup export
                                                 # of bench/clean_vs_open3d.py
Needs: pip install open3d-cpu (and Debian's libusb-1.0-0, libgomp1).
"""
import json, os, subprocess, sys, time

import numpy as np
import open3d as o3d

root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
target = os.environ.get("CARGO_TARGET_DIR", "/var/tmp/hlpo-target")
work = os.environ.get("BENCH_DIR", "/var/tmp/hlpo-bench")
os.makedirs(work, exist_ok=True)
subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "scans", "--bin", "virtualscan", "-p", "mesh", "--bin", "scan2scene", "--example", "oriented_cloud", "--example", "fscore"], cwd=root, check=True)
b = f"{target}/release"
which = sys.argv[1] if len(sys.argv) > 1 else "sample"
sample = f"{work}/{which}"
if not os.path.exists(f"{sample}/scans.e57"):
    make = {
        "sample": ["--sample"],
        # The issue's "8 M-point, 5-setup export" (as bench/clean_vs_open3d.py).
        "clean8m": ["--seed", "5", "--rooms", "5", "--setups", "5", "--resolution", "32", "--truth-density", "100"],
    }[which]
    subprocess.run([f"{b}/virtualscan", *make, "--no-ptx", "--out", sample], check=True, stdout=subprocess.DEVNULL)

def fscore(mesh):
    out = subprocess.run([f"{b}/examples/fscore", mesh, f"{sample}/truth"], check=True, capture_output=True, text=True).stdout
    return {f"{r['threshold'] * 100:.0f}cm": round(r["f"], 4) for r in json.loads(out)}

t = time.perf_counter()
subprocess.run([f"{b}/scan2scene", "build", f"{sample}/scans.e57", "--out", f"{work}/built-{which}", "--force"], check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
t_ours = time.perf_counter() - t
f_ours = fscore(f"{work}/built-{which}/scene.glb")

subprocess.run([f"{b}/examples/oriented_cloud", f"{sample}/scans.e57", f"{work}/oriented-{which}.ply"], check=True)
pcd = o3d.io.read_point_cloud(f"{work}/oriented-{which}.ply")
t = time.perf_counter()
mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=9)
dens = np.asarray(dens)
mesh.remove_vertices_by_mask(dens < np.quantile(dens, 0.05))
t_poisson = time.perf_counter() - t
o3d.io.write_triangle_mesh(f"{work}/poisson-{which}.ply", mesh)
f_poisson = fscore(f"{work}/poisson-{which}.ply")
stage = dict(json.load(open(f"{work}/built-{which}/timings.json"))["seconds"])
t_surface = stage["tsdf"] + stage["extract"]
print(f"scan2scene build (whole command): {t_ours:.1f} s  F {f_ours}")
print(f"  surface reconstruction (tsdf {stage['tsdf']:.1f} s + extract {stage['extract']:.1f} s): {t_surface:.1f} s")
print(f"Open3D Poisson depth 9 (reconstruction only, {len(pcd.points):,} oriented points): {t_poisson:.1f} s  F {f_poisson}")
print(f"ratio surface reconstruction / Poisson: {t_surface / t_poisson:.2f} (target <= 1)")
