//! `scan2scene build` end to end on a virtual scan, measured against its truth.

use ingest::{ReadOptions, ScanFile};
use mesh::build::{build, BuildParams};
use std::path::PathBuf;

fn truth_points(dir: &std::path::Path) -> Vec<[f32; 3]> {
    let vis = ScanFile::open(dir.join("truth/visible.ply"), &ReadOptions::default()).unwrap();
    let mut pts = Vec::new();
    vis.read_setup(0, 0, &ReadOptions::default(), &mut |c| {
        pts.extend(c.positions.iter().map(|p| p.map(|v| v as f32)));
        Ok(())
    })
    .unwrap();
    pts
}

#[test]
fn a_virtual_house_is_reconstructed_within_2_cm() {
    let d = tempfile::tempdir().unwrap();
    let cfg = scans::Config {
        seed: 8,
        rooms: 4,
        setups: None,
        resolution_mm: 40.0,
        people: 1,
        ptx: false,
        truth_density: 400.0,
    };
    scans::run(&cfg, d.path(), &|_| {}, &|_| {}).unwrap();
    let out = d.path().join("scene");
    let params = BuildParams {
        name: "house".into(),
        objects: Some(d.path().join("truth/objects.json")),
        ..Default::default()
    };
    let report = build(&[d.path().join("scans.e57")], &out, &params).unwrap();
    assert_eq!(report.setups, 4);
    assert!(report.triangles > 100_000, "{}", report.triangles);
    let (ours, _) = ingest::read_mesh(out.join("house.glb")).unwrap();
    assert_eq!(ours.triangles.len(), report.triangles);
    assert_eq!(ours.colors.len(), ours.positions.len());
    let (truth, _) = ingest::read_mesh(d.path().join("truth/mesh.glb")).unwrap();
    let f = mesh::quality::fscore(
        (&ours.positions, &ours.triangles),
        (&truth.positions, &truth.triangles),
        &truth_points(d.path()),
        &[0.01, 0.02],
    );
    eprintln!("{f:?}");
    assert!(f[1].f >= 0.95, "F at 2 cm: {:?}", f[1]);
    assert!(f[0].f >= 0.9, "F at 1 cm: {:?}", f[0]);
    // The scene folder says where it came from and how to load it in Habitat.
    let sj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("scene.json")).unwrap()).unwrap();
    assert_eq!(sj["glb"], "house.glb");
    assert_eq!(sj["habitat_stage"]["up"], serde_json::json!([0, 1, 0]));
    assert!(sj["inputs"][0]["hash"]
        .as_str()
        .unwrap()
        .starts_with("fnv1a64:"));

    // A top-down preview at 2 cm per pixel covering the house.
    let pv = image::open(out.join("preview.png")).unwrap().to_rgb8();
    let (w, h) = pv.dimensions();
    assert!(w > 200 && h > 200, "{w}x{h}");
    let coloured = pv.pixels().filter(|p| p.0 != [255, 255, 255]).count();
    assert!(
        coloured as f64 > 0.3 * (w * h) as f64,
        "the floor plan is drawn: {coloured} of {}",
        w * h
    );
    // Semantics: HM3D table, a face colour per instance, objects copied.
    let txt = std::fs::read_to_string(out.join("house.semantic.txt")).unwrap();
    let mut lines = txt.lines();
    assert_eq!(lines.next(), Some("HM3D Semantic Annotations"));
    let objects: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("truth/objects.json")).unwrap())
            .unwrap();
    let n_objects = objects["objects"].as_array().unwrap().len();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    assert!(
        rows.len() as f64 >= 0.8 * n_objects as f64,
        "{} of {n_objects} objects got faces",
        rows.len()
    );
    for r in &rows {
        let id: usize = r[0].parse().unwrap();
        let o = &objects["objects"][id - 1];
        assert_eq!(r[2], format!("\"{}\"", o["category"].as_str().unwrap()));
        assert_eq!(r[3], o["room"].to_string());
        assert_eq!(r[1].len(), 6);
    }
    let (sem, _) = ingest::read_mesh(out.join("house.semantic.glb")).unwrap();
    assert_eq!(sem.triangles.len(), ours.triangles.len());
    for t in &sem.triangles {
        let c = sem.colors[t[0] as usize];
        assert!(
            t.iter().all(|&v| sem.colors[v as usize] == c),
            "a face mixes two instances"
        );
    }
    assert_eq!(
        std::fs::read(out.join("objects.json")).unwrap(),
        std::fs::read(d.path().join("truth/objects.json")).unwrap()
    );
    assert_eq!(report.labelled_triangles.map(|n| n > 1000), Some(true));

    // Same inputs, same bytes.
    let again = d.path().join("scene2");
    build(&[d.path().join("scans.e57")], &again, &params).unwrap();
    for f in [
        "house.glb",
        "house.semantic.glb",
        "house.semantic.txt",
        "scene.json",
    ] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(again.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn bad_inputs_leave_no_scene_folder() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("scene");
    let missing = build(
        &[PathBuf::from("/nonexistent/scan.e57")],
        &out,
        &BuildParams::default(),
    )
    .unwrap_err();
    assert!(
        missing.to_string().contains("/nonexistent/scan.e57"),
        "{missing}"
    );
    // A handful of points cannot make a surface.
    let few = d.path().join("few.pts");
    std::fs::write(&few, "3\n0 0 0 0\n1 0 0 0\n0 1 0 0\n").unwrap();
    let e = build(&[few], &out, &BuildParams::default()).unwrap_err();
    assert!(e.to_string().contains("too few"), "{e}");
    assert!(!out.exists());
    // An objects file that does not parse fails before any work.
    let bad = d.path().join("objects.json");
    std::fs::write(&bad, r#"{"objects":[{"id":1,"category":"bed"}]}"#).unwrap();
    let e = build(
        &[PathBuf::from("/nonexistent/x.e57")],
        &out,
        &BuildParams {
            objects: Some(bad.clone()),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("objects.json") && e.to_string().contains("object 0"),
        "{e}"
    );
    std::fs::remove_file(&bad).unwrap();
    let left: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 1, "no temporary folders left: {left:?}");
}
