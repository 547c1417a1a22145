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

/// A house 12 m (x) × 4 m (z) × 2.5 m of three rooms in a row: A (x 0–4)
/// with a toilet, B (x 4.1–8) with a chair, C (x 8.1–12) with the only bed.
/// A and B are joined by a 1.5 m opening (z 1.25–2.75), B and C by a 0.9 m
/// gap (z 1.55–2.45): Habitat's agent (0.36 m wide) passes both, the Husky
/// (1.16 m) only the opening. Walls are 0.1 m thick and full height.
pub fn two_gap_house(dir: &Path) -> PathBuf {
    let folder = dir.join("house");
    std::fs::create_dir_all(&folder).unwrap();
    let mut m = scene::Mesh {
        materials: vec![scene::Material {
            name: "walls".into(),
            base_color: [0.7, 0.7, 0.7, 1.0],
            texture: None,
        }],
        ..Default::default()
    };
    add_box(&mut m, [0.0, 0.0, 0.0], [12.0, 2.5, 4.0], 0, true);
    for (x, gap) in [(4.0, [1.25, 2.75]), (8.0, [1.55, 2.45])] {
        add_box(&mut m, [x, 0.0, 0.0], [x + 0.1, 2.5, gap[0]], 0, false);
        add_box(&mut m, [x, 0.0, gap[1]], [x + 0.1, 2.5, 4.0], 0, false);
    }
    let furniture = [
        (1, "toilet", [1.0, 0.0, 1.7], [1.6, 0.8, 2.3]),
        (2, "chair", [6.0, 0.0, 0.3], [6.5, 0.9, 0.8]),
        (3, "bed", [10.0, 0.0, 1.5], [11.5, 0.6, 2.5]),
    ];
    let mut objects = Vec::new();
    for (id, category, lo, hi) in furniture {
        add_box(&mut m, lo, hi, 0, false);
        let centre = [0, 1, 2].map(|k| ((lo[k] + hi[k]) / 2.0) as f64);
        let half = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / 2.0) as f64);
        objects.push(serde_json::json!({
            "id": id, "category": category,
            "obb": {"center": centre, "half_extents": half, "rotation_xyzw": [0.0, 0.0, 0.0, 1.0]},
        }));
    }
    scene::glb::write_glb(&folder.join("house.glb"), &m).unwrap();
    scene::output::write_json(
        &folder.join("objects.json"),
        &serde_json::json!({ "objects": objects }),
    )
    .unwrap();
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
        let input = export::read_scene(&folder, None).unwrap();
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

/// A command that must have succeeded (its output shown if not).
pub fn ok(out: std::process::Output, what: &str) {
    assert!(
        out.status.success(),
        "{what}: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
}

/// The files of a run folder that hold its steps.
pub fn run_files(run: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    [
        "model.bpk",
        "metrics.jsonl",
        "config.json",
        "checkpoint/model.bpk",
        "checkpoint/optimizer.bin",
        "checkpoint/state.json",
    ]
    .iter()
    .map(|f| (PathBuf::from(f), std::fs::read(run.join(f)).unwrap()))
    .collect()
}

/// Two runs that took the same steps: their models, metrics, configs and
/// checkpoints (parameters, moments, every environment) byte for byte.
pub fn assert_same_run(a: &Path, b: &Path) {
    for ((name, x), (_, y)) in run_files(a).into_iter().zip(run_files(b)) {
        assert!(
            x == y,
            "{}: {} and {} differ",
            name.display(),
            a.display(),
            b.display()
        );
    }
}

/// A 2-worker run's checkpoint holds both workers' environments, and they
/// differ (each worker had its own experience).
pub fn assert_two_workers_apart(run: &Path) {
    let state: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("checkpoint/state.json")).unwrap()).unwrap();
    let workers = state["workers"].as_array().unwrap();
    assert_eq!(workers.len(), 2);
    assert_ne!(workers[0]["envs"], workers[1]["envs"]);
}
