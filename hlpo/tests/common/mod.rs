//! Scenes for the simulator's tests: a hand-built box room whose answers
//! are worked out by hand, and virtual buildings (truth meshes) turned into
//! an ObjectNav dataset by `export`, as `mkepisodes` writes it.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// Room 10 m (x) × 4 m (z) × 2.5 m, a bed box x 8.5–9.5, z 1.5–2.5,
/// y 0–0.6 (object id 7). Walls have material 0 (colour 0.5, 0.25, 1.0),
/// the bed material 1.
pub fn box_room(dir: &Path) -> PathBuf {
    let folder = dir.join("room");
    std::fs::create_dir_all(&folder).unwrap();
    let mut m = scene::Mesh {
        materials: vec![
            scene::Material {
                name: "walls".into(),
                base_color: [0.5, 0.25, 1.0, 1.0],
                texture: None,
            },
            scene::Material {
                name: "bed".into(),
                base_color: [0.0, 1.0, 0.0, 1.0],
                texture: None,
            },
        ],
        ..Default::default()
    };
    add_box(&mut m, [0.0, 0.0, 0.0], [10.0, 2.5, 4.0], 0, true);
    add_box(&mut m, [8.5, 0.0, 1.5], [9.5, 0.6, 2.5], 1, false);
    scene::glb::write_glb(&folder.join("room.glb"), &m).unwrap();
    let objects = serde_json::json!({"objects": [{
        "id": 7, "category": "bed", "mpcat40": 11, "room": 0,
        "obb": {"center": [9.0, 0.3, 2.0], "half_extents": [0.5, 0.3, 0.5], "rotation_xyzw": [0.0, 0.0, 0.0, 1.0]},
    }]});
    scene::output::write_json(&folder.join("objects.json"), &objects).unwrap();
    folder
}

/// The six faces of an axis-aligned box, facing in (a room: the floor
/// faces up) or out (furniture).
fn add_box(m: &mut scene::Mesh, lo: [f32; 3], hi: [f32; 3], material: u32, inward: bool) {
    let c = |x: usize, y: usize, z: usize| {
        [
            if x == 0 { lo[0] } else { hi[0] },
            if y == 0 { lo[1] } else { hi[1] },
            if z == 0 { lo[2] } else { hi[2] },
        ]
    };
    let faces = [
        [c(0, 0, 0), c(1, 0, 0), c(1, 0, 1), c(0, 0, 1)],
        [c(0, 1, 0), c(0, 1, 1), c(1, 1, 1), c(1, 1, 0)],
        [c(0, 0, 0), c(0, 1, 0), c(1, 1, 0), c(1, 0, 0)],
        [c(0, 0, 1), c(1, 0, 1), c(1, 1, 1), c(0, 1, 1)],
        [c(0, 0, 0), c(0, 0, 1), c(0, 1, 1), c(0, 1, 0)],
        [c(1, 0, 0), c(1, 1, 0), c(1, 1, 1), c(1, 0, 1)],
    ];
    let mid = [0, 1, 2].map(|k| (lo[k] + hi[k]) / 2.0);
    for mut f in faces {
        let e1 = [0, 1, 2].map(|k| f[1][k] - f[0][k]);
        let e2 = [0, 1, 2].map(|k| f[2][k] - f[0][k]);
        let n = [
            e1[1] * e2[2] - e1[2] * e2[1],
            e1[2] * e2[0] - e1[0] * e2[2],
            e1[0] * e2[1] - e1[1] * e2[0],
        ];
        let out: f32 = (0..3).map(|k| n[k] * (f[0][k] - mid[k])).sum();
        if (out > 0.0) == inward {
            f.reverse();
        }
        let base = m.positions.len() as u32;
        m.positions.extend_from_slice(&f);
        m.triangles.push([base, base + 1, base + 2]);
        m.triangles.push([base, base + 2, base + 3]);
        m.triangle_material.push(material);
        m.triangle_material.push(material);
    }
}

/// Truth scenes of virtual buildings `seeds` under `dir`, and an
/// ObjectNav-v1 split `val` of `per_scene` episodes each in `dir/ds`.
pub fn virtual_dataset(dir: &Path, seeds: &[u64], per_scene: usize) -> PathBuf {
    let ds = dir.join("ds");
    for &seed in seeds {
        let t = scans::truth_scene(seed, 6);
        let folder = dir.join(format!("house{seed}"));
        std::fs::create_dir_all(&folder).unwrap();
        scene::glb::write_glb(&folder.join("mesh.glb"), &t.mesh).unwrap();
        scene::output::write_json(&folder.join("objects.json"), &t.objects).unwrap();
        let input = export::read_scene(&folder).unwrap();
        let params = export::EpisodeParams {
            episodes_per_scene: per_scene,
            min_geodesic: 3.0,
            max_geodesic: 30.0,
            seed: 5,
        };
        let (content, _) = export::scene_content(&input, &params).unwrap();
        export::habitat::write_gz(
            &ds.join("val/content")
                .join(format!("{}.json.gz", input.name)),
            &content,
        )
        .unwrap();
    }
    export::habitat::write_gz(&ds.join("val/val.json.gz"), &export::habitat::split_file()).unwrap();
    ds
}
