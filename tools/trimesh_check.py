"""trimesh (PyPI), a common client of glb files, loads a built scene folder:
the face and vertex counts must match scene.json.

    python3 tools/trimesh_check.py SCENE_DIR
"""
import json
import sys

import trimesh

root = sys.argv[1]
meta = json.load(open(f"{root}/scene.json"))
mesh = trimesh.load(f"{root}/{meta['glb']}", force="mesh")
assert len(mesh.faces) == meta["triangles"], (len(mesh.faces), meta["triangles"])
assert len(mesh.vertices) == meta["vertices"], (len(mesh.vertices), meta["vertices"])
if meta.get("semantic"):
    sem = trimesh.load(f"{root}/{meta['semantic']['glb']}", force="mesh")
    assert len(sem.faces) == meta["triangles"]
print(f"trimesh loads {meta['glb']}: {len(mesh.vertices)} vertices, {len(mesh.faces)} faces")
