#!/usr/bin/env python3
"""Cleaning stages, ours vs Open3D 0.20, on the same cloud in the same run.

A virtual 5-setup export of about 8 M points (virtualscan, 32 mm at 10 m)
is merged by `scan2scene cloud` into raw.ply; both sides then run voxel
down-sampling at 1 cm, statistical outlier removal (k 20, std ratio 2) and
normals (radius 5 cm, at most 30 neighbours). Medians of RUNS runs and the
ratios. A second pass runs both outlier removals on Open3D's own voxel
output, to compare the kept counts under the same definition.

    python3 bench/clean_vs_open3d.py [RUNS]
Needs: pip install open3d-cpu (and Debian's libusb-1.0-0, libgomp1).
"""
import json, os, statistics, subprocess, sys, time

import open3d as o3d

runs = int(sys.argv[1]) if len(sys.argv) > 1 else 3
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
target = os.environ.get("CARGO_TARGET_DIR", "/var/tmp/hlpo-target")
work = os.environ.get("BENCH_DIR", "/var/tmp/hlpo-bench")
os.makedirs(work, exist_ok=True)
subprocess.run(["cargo", "build", "--release", "--quiet", "-p", "scans", "--bin", "virtualscan", "-p", "mesh", "--bin", "scan2scene", "--example", "clean_bench"], cwd=root, check=True)
bin_ = f"{target}/release"
scan = f"{work}/clean8m"
if not os.path.exists(f"{scan}/raw.ply"):
    subprocess.run([f"{bin_}/virtualscan", "--seed", "5", "--rooms", "5", "--setups", "5", "--resolution", "32", "--no-ptx", "--truth-density", "100", "--out", scan], check=True, stdout=subprocess.DEVNULL)
    subprocess.run([f"{bin_}/scan2scene", "cloud", f"{scan}/scans.e57", "--out", f"{scan}/raw.ply"], check=True, stdout=subprocess.DEVNULL)

def ours(path, *extra):
    out = subprocess.run([f"{bin_}/examples/clean_bench", path, *extra], check=True, capture_output=True, text=True).stdout
    return json.loads(out)

def open3d_run(path, voxel=True):
    pcd = o3d.io.read_point_cloud(path)
    n_in = len(pcd.points)
    t = time.perf_counter()
    down = pcd.voxel_down_sample(0.01) if voxel else pcd
    tv = time.perf_counter() - t
    t = time.perf_counter()
    kept, _ = down.remove_statistical_outlier(nb_neighbors=20, std_ratio=2.0)
    ts = time.perf_counter() - t
    t = time.perf_counter()
    kept.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.05, max_nn=30))
    tn = time.perf_counter() - t
    return {"points_in": n_in, "voxel_s": tv, "after_voxel": len(down.points), "sor_s": ts, "after_sor": len(kept.points), "normals_s": tn}

a = [ours(f"{scan}/raw.ply") for _ in range(runs)]
b = [open3d_run(f"{scan}/raw.ply") for _ in range(runs)]
med = lambda rs, k: statistics.median(r[k] for r in rs)
print(f"input: {a[0]['points_in']:,} points (Open3D read {b[0]['points_in']:,})")
for stage, count in [("voxel_s", "after_voxel"), ("sor_s", "after_sor"), ("normals_s", None)]:
    x, y = med(a, stage), med(b, stage)
    extra = f"  points out: ours {a[0][count]:,}, Open3D {b[0][count]:,}" if count else ""
    print(f"{stage[:-2]:8s} ours {x:7.2f} s   Open3D {y:7.2f} s   ours/Open3D {x / y:5.2f}{extra}")

# The same definition on the same points: Open3D's voxel output through both.
pcd = o3d.io.read_point_cloud(f"{scan}/raw.ply").voxel_down_sample(0.01)
same = f"{work}/clean8m_o3d_voxel.ply"
o3d.io.write_point_cloud(same, pcd, write_ascii=False)
x = ours(same, "--no-voxel")
y = open3d_run(same, voxel=False)
print(f"statistical outliers on Open3D's voxel output: ours keep {x['after_sor']:,}, Open3D keeps {y['after_sor']:,} of {x['points_in']:,}")
