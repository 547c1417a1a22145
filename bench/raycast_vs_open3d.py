#!/usr/bin/env python3
"""Depth rays (128 x 96, hfov 79) on one thread: our BVH against Open3D's
Embree RaycastingScene, same mesh, same rays, same run. Prints both rates,
the ratio (ours / Embree) and how well the hit distances agree.

    python3 bench/raycast_vs_open3d.py SCENE.glb [POSES] [REPEATS]
(needs `pip install open3d`; Open3D wants apt libgomp1 and libusb-1.0-0)."""
import json, os, subprocess, sys, tempfile, time
import numpy as np
import open3d as o3d

glb = sys.argv[1]
poses = sys.argv[2] if len(sys.argv) > 2 else "40"
repeats = int(sys.argv[3]) if len(sys.argv) > 3 else 5
target = os.environ.get("CARGO_TARGET_DIR", "target")
out = tempfile.mkdtemp()
subprocess.run(["cargo", "build", "--release", "-q", "-p", "sim", "--example", "raycast_bench"], check=True)
ours = json.loads(subprocess.run([f"{target}/release/examples/raycast_bench", glb, out, poses, str(repeats)],
                                 check=True, capture_output=True, text=True).stdout)
pos = np.fromfile(f"{out}/mesh.bin", dtype=np.float32).reshape(-1, 3)
tri = np.fromfile(f"{out}/triangles.bin", dtype=np.uint32).reshape(-1, 3)
rays = np.fromfile(f"{out}/rays.bin", dtype=np.float32).reshape(-1, 6)
ours_t = np.fromfile(f"{out}/ours_t.bin", dtype=np.float32)
scene = o3d.t.geometry.RaycastingScene(nthreads=1) if "nthreads" in o3d.t.geometry.RaycastingScene.__init__.__doc__ else o3d.t.geometry.RaycastingScene()
scene.add_triangles(o3d.core.Tensor(pos), o3d.core.Tensor(tri))
r = o3d.core.Tensor(rays)
scene.cast_rays(r, nthreads=1)  # builds the BVH
times = []
for _ in range(repeats):
    t = time.perf_counter()
    ans = scene.cast_rays(r, nthreads=1)
    times.append(time.perf_counter() - t)
embree_t = ans["t_hit"].numpy()
med = sorted(times)[len(times) // 2]
embree_rate = len(rays) / med / 1e6
both = np.isfinite(embree_t) & np.isfinite(ours_t)
agree = np.mean(np.isfinite(embree_t) == np.isfinite(ours_t))
close = np.mean(np.abs(embree_t[both] - ours_t[both]) < 1e-3) if both.any() else 0.0
print(json.dumps({
    "triangles": ours["triangles"], "rays": ours["rays"],
    "ours_mrays_per_s": round(ours["mrays_per_s"], 3), "embree_mrays_per_s": round(embree_rate, 3),
    "ours_single_ray_mrays_per_s": round(ours["single_ray_mrays_per_s"], 3),
    "parry_mrays_per_s": round(ours["parry_mrays_per_s"], 3),
    "ratio": round(ours["mrays_per_s"] / embree_rate, 3),
    "hit_or_miss_agree": round(float(agree), 6), "t_within_1mm": round(float(close), 6),
}))
