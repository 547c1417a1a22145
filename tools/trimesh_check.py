"""trimesh (PyPI), a common client of glb files, loads a built scene folder:
face counts must match scene.json and, for a textured scene, every
primitive must come with its baked texture page (the size scene.json
records) and a UV per vertex.

    python3 tools/trimesh_check.py SCENE_DIR
"""
import json
import sys

import trimesh

root = sys.argv[1]
meta = json.load(open(f"{root}/scene.json"))
scene = trimesh.load(f"{root}/{meta['glb']}", force="scene")
geoms = list(scene.geometry.values())
faces = sum(len(g.faces) for g in geoms)
assert faces == meta["triangles"], (faces, meta["triangles"])
texture = (meta.get("stages") or {}).get("texture")
if texture:
    pages = sorted(tuple(p) for p in texture["pages"])
    seen = []
    for g in geoms:
        assert g.visual.kind == "texture", g.visual.kind
        assert len(g.visual.uv) == len(g.vertices), (len(g.visual.uv), len(g.vertices))
        img = g.visual.material.baseColorTexture
        assert img is not None, "a primitive without its texture"
        seen.append(tuple(img.size))
        # Baked colour, not the grey the pages start as.
        colours = img.convert("RGB").getcolors(maxcolors=1 << 24)
        assert len(colours) > 16, f"a nearly flat texture: {len(colours)} colours"
    assert sorted(seen) == pages, (sorted(seen), pages)
    print(f"trimesh loads {meta['glb']}: {faces} faces on {len(geoms)} textured primitives {seen}")
else:
    mesh = trimesh.load(f"{root}/{meta['glb']}", force="mesh")
    assert len(mesh.vertices) == meta["vertices"], (len(mesh.vertices), meta["vertices"])
    print(f"trimesh loads {meta['glb']}: {len(mesh.vertices)} vertices, {faces} faces")
if meta.get("semantic"):
    sem = trimesh.load(f"{root}/{meta['semantic']['glb']}", force="mesh")
    assert len(sem.faces) == meta["triangles"]
