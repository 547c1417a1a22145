//! `scan2scene build` end to end on a virtual scan, measured against its truth.

use mesh::build::{build, BuildParams};
use std::path::PathBuf;

mod common;
use common::truth_points;

fn linear_to_srgb(c: f32) -> f32 {
    let s = if c <= 0.0031308 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    s * 255.0
}

/// The baked texture under each face's centre against the flat colour of
/// the truth surface nearest to it (the virtual scanner's RGB is that colour
/// with σ 3 noise).
fn texture_matches_truth_colours(ours: &scene::Mesh, truth: &scene::Mesh) {
    use parry3d::math::{Isometry, Point};
    use parry3d::query::PointQueryWithLocation;
    assert!(ours.colors.is_empty() && ours.uvs.len() == ours.positions.len());
    assert!(!ours.materials.is_empty());
    let pages: Vec<&image::RgbaImage> = ours
        .materials
        .iter()
        .map(|m| &m.texture.as_ref().expect("every page is textured").image)
        .collect();
    let tm = parry3d::shape::TriMesh::new(
        truth.positions.iter().map(|p| Point::from(*p)).collect(),
        truth.triangles.clone(),
    )
    .unwrap();
    let mut errors = Vec::new();
    for (f, t) in ours.triangles.iter().enumerate().step_by(7) {
        let c = [0, 1, 2].map(|k| {
            t.iter()
                .map(|&v| ours.positions[v as usize][k])
                .sum::<f32>()
                / 3.0
        });
        let uv = [0, 1].map(|k| t.iter().map(|&v| ours.uvs[v as usize][k]).sum::<f32>() / 3.0);
        let img = pages[ours.triangle_material[f] as usize];
        let x = ((uv[0] * img.width() as f32) as u32).min(img.width() - 1);
        let y = ((uv[1] * img.height() as f32) as u32).min(img.height() - 1);
        let got = img.get_pixel(x, y).0;
        let (proj, (face, _)) =
            tm.project_point_and_get_location(&Isometry::identity(), &Point::from(c), false);
        if (proj.point - Point::from(c)).norm() > 0.005 {
            continue; // Off the truth surface (a person, a filled hole's edge).
        }
        let want = truth.materials[truth.triangle_material[face as usize] as usize].base_color;
        let e = (0..3)
            .map(|k| (got[k] as f32 - linear_to_srgb(want[k])).abs())
            .fold(0f32, f32::max);
        errors.push(e);
    }
    errors.sort_by(f32::total_cmp);
    let q = |p: f64| errors[((errors.len() - 1) as f64 * p) as usize];
    eprintln!(
        "texture colour error over {} faces: median {}, 90th percentile {}",
        errors.len(),
        q(0.5),
        q(0.9)
    );
    assert!(errors.len() > 10_000, "{}", errors.len());
    assert!(q(0.5) <= 4.0, "median colour error {}", q(0.5));
    assert!(q(0.9) <= 12.0, "90th percentile colour error {}", q(0.9));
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
    let (truth, _) = ingest::read_mesh(d.path().join("truth/mesh.glb")).unwrap();
    texture_matches_truth_colours(&ours, &truth);
    let f = mesh::quality::fscore(
        (&ours.positions, &ours.triangles),
        (&truth.positions, &truth.triangles),
        &truth_points(d.path()),
        &[0.01, 0.02],
    );
    eprintln!("{f:?}");
    assert!(f[1].f >= 0.95, "F at 2 cm: {:?}", f[1]);
    assert!(f[0].f >= 0.9, "F at 1 cm: {:?}", f[0]);
    // The floor under every scanner (which none of them saw) is surface:
    // points of the truth floor (y = 0) within 0.8 m of each setup's foot
    // lie within 1 cm of our mesh — those not under furniture (whose
    // outline stops the cap; an agent cannot stand there either).
    let caps = report.tripod_caps;
    assert_eq!(caps.capped_setups + caps.already_closed, 4, "{caps:?}");
    assert!(caps.capped_setups >= 3, "{caps:?}");
    let tj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("truth/truth.json")).unwrap()).unwrap();
    let ours_tm = parry3d::shape::TriMesh::new(
        ours.positions
            .iter()
            .map(|p| parry3d::math::Point::from(*p))
            .collect(),
        ours.triangles.clone(),
    )
    .unwrap();
    let boxes: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("truth/objects.json")).unwrap())
            .unwrap();
    let under_furniture = |x: f32, z: f32| {
        boxes["objects"].as_array().unwrap().iter().any(|o| {
            let f = |v: &serde_json::Value| {
                v.as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap() as f32)
                    .collect::<Vec<f32>>()
            };
            let (c, h, q) = (
                f(&o["obb"]["center"]),
                f(&o["obb"]["half_extents"]),
                f(&o["obb"]["rotation_xyzw"]),
            );
            let rot = parry3d::na::UnitQuaternion::from_quaternion(parry3d::na::Quaternion::new(
                q[3], q[0], q[1], q[2],
            ));
            let local = rot.inverse() * parry3d::na::Vector3::new(x - c[0], 0.0, z - c[2]);
            c[1] - h[1] < 1.8 && local.x.abs() <= h[0] + 0.05 && local.z.abs() <= h[2] + 0.05
        })
    };
    let (mut near, mut total) = (0, 0);
    for setup in tj["setups"].as_array().unwrap() {
        let at = setup["position_scene"].as_array().unwrap();
        let (x, z) = (
            at[0].as_f64().unwrap() as f32,
            at[2].as_f64().unwrap() as f32,
        );
        for k in 0..200 {
            let (r, a) = (0.8 * (k as f32 / 200.0).sqrt(), k as f32 * 2.39996);
            let (px, pz) = (x + r * a.cos(), z + r * a.sin());
            if under_furniture(px, pz) {
                continue;
            }
            let q = parry3d::math::Point::new(px, 0.0, pz);
            use parry3d::query::PointQuery;
            let d = ours_tm.distance_to_point(&parry3d::math::Isometry::identity(), &q, false);
            total += 1;
            near += (d <= 0.01) as usize;
        }
    }
    eprintln!(
        "floor under the scanners, not under furniture: {near} of {total} points within 1 cm"
    );
    assert!(total > 600, "{total} points left");
    assert!(near as f64 >= 0.95 * total as f64, "{near} of {total}");
    // The next stage on what we built: rooms and centres against the truth.
    let objects = landmarks::auto::read_objects(&d.path().join("truth/objects.json")).unwrap();
    let marks = landmarks::auto::run(
        &ours,
        &landmarks::body::Body::default(),
        &objects,
        None,
        &Default::default(),
    )
    .unwrap();
    let truth_rooms: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("truth/rooms.json")).unwrap()).unwrap();
    let q = landmarks::quality::evaluate(
        &marks,
        &marks.rooms,
        &landmarks::quality::truth_rooms(&truth_rooms).unwrap(),
    );
    eprintln!(
        "landmarks: {} segments / {} rooms, P {:.3} R {:.3}, centres {}",
        q.segments, q.truth_rooms, q.precision, q.recall, q.centres_within_half_metre
    );
    assert_eq!(q.segments, q.truth_rooms);
    assert!(q.precision >= 0.9 && q.recall >= 0.9, "{q:?}");
    assert_eq!(
        q.centres_within_half_metre, q.truth_rooms,
        "{:?}",
        q.matches
    );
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

    // `scan2scene semantic` on the mesh as built gives the build's own
    // semantic bytes and leaves scene.json as it was; after a relabel, the
    // table follows and the folder stays current for `build`.
    let built: Vec<Vec<u8>> = ["house.semantic.glb", "house.semantic.txt", "scene.json"]
        .iter()
        .map(|f| std::fs::read(out.join(f)).unwrap())
        .collect();
    let files = mesh::build::rewrite_semantics(&out).unwrap();
    assert_eq!(files.labelled_triangles, report.labelled_triangles.unwrap());
    for (f, b) in ["house.semantic.glb", "house.semantic.txt", "scene.json"]
        .iter()
        .zip(&built)
    {
        assert_eq!(&std::fs::read(out.join(f)).unwrap(), b, "{f}");
    }
    let mut edited = objects.clone();
    edited["objects"][0]["category"] = "mirror".into();
    scene::output::write_json(&out.join("objects.json"), &edited).unwrap();
    mesh::build::rewrite_semantics(&out).unwrap();
    let txt = std::fs::read_to_string(out.join("house.semantic.txt")).unwrap();
    assert!(
        txt.lines()
            .any(|l| l.starts_with("1,") && l.contains("\"mirror\"")),
        "{txt}"
    );
    let again_report = build(&[d.path().join("scans.e57")], &out, &params).unwrap();
    assert_eq!(again_report.triangles, report.triangles);
    assert!(
        std::fs::read_to_string(out.join("house.semantic.txt"))
            .unwrap()
            .contains("\"mirror\""),
        "the edited folder is current: build reuses it"
    );

    // A rebuild over a folder keeps what a person made there: landmarks
    // and an objects.json the build did not write.
    let bare = BuildParams {
        name: "house".into(),
        ..Default::default()
    };
    build(&[d.path().join("scans.e57")], &again, &bare).unwrap();
    assert!(
        !again.join("objects.json").exists(),
        "no objects given, none kept from a build"
    );
    std::fs::write(again.join("landmarks.json"), b"{\"rooms\": []}\n").unwrap();
    std::fs::write(again.join("objects.json"), b"{\"objects\": []}\n").unwrap();
    let other = BuildParams {
        voxel: 0.012,
        ..bare
    };
    build(&[d.path().join("scans.e57")], &again, &other).unwrap();
    assert_eq!(
        std::fs::read(again.join("landmarks.json")).unwrap(),
        b"{\"rooms\": []}\n"
    );
    assert_eq!(
        std::fs::read(again.join("objects.json")).unwrap(),
        b"{\"objects\": []}\n"
    );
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
        e.to_string().contains("objects.json")
            && e.to_string().contains("object 1: no `obb.center`"),
        "{e}"
    );
    std::fs::remove_file(&bad).unwrap();
    let left: Vec<_> = std::fs::read_dir(d.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left.len(), 1, "no temporary folders left: {left:?}");
}

#[test]
fn a_textured_mesh_export_is_simplified_with_its_textures() {
    let d = tempfile::tempdir().unwrap();
    // A 4 × 2 m wall, finely tessellated (40 × 20 quads), two materials: the
    // left half textured, the right half plain red.
    let mut obj = String::from("mtllib w.mtl\n");
    let (nx, ny) = (40, 20);
    for j in 0..=ny {
        for i in 0..=nx {
            obj += &format!(
                "v {} {} 0\nvt {} {}\n",
                i as f64 * 0.1,
                j as f64 * 0.1,
                i as f64 / nx as f64,
                j as f64 / ny as f64
            );
        }
    }
    let id = |i: usize, j: usize| j * (nx + 1) + i + 1;
    for (mat, range) in [("wood", 0..nx / 2), ("red", nx / 2..nx)] {
        obj += &format!("usemtl {mat}\n");
        for j in 0..ny {
            for i in range.clone() {
                let (a, b, c, e) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
                obj += &format!("f {a}/{a} {b}/{b} {c}/{c} {e}/{e}\n");
            }
        }
    }
    std::fs::write(d.path().join("w.obj"), obj).unwrap();
    std::fs::write(
        d.path().join("w.mtl"),
        "newmtl wood\nKd 1 1 1\nmap_Kd wood.png\nnewmtl red\nKd 1 0 0\n",
    )
    .unwrap();
    image::RgbaImage::from_pixel(8, 8, image::Rgba([120, 80, 40, 255]))
        .save(d.path().join("wood.png"))
        .unwrap();
    let out = d.path().join("scene");
    let params = BuildParams {
        simplify: mesh::simplify::SimplifyParams {
            max_triangles: 50,
            max_error: 0.001,
        },
        ..Default::default()
    };
    let r = build(&[d.path().join("w.obj")], &out, &params).unwrap();
    assert_eq!(r.extracted_triangles, 1600);
    // Material borders are locked (texture seams stay), and an open wall is
    // all border: its 120 rim vertices stay, the inside collapses.
    assert!(r.triangles <= 200 && r.triangles >= 4, "{}", r.triangles);
    let (m, _) = ingest::read_mesh(out.join("scene.glb")).unwrap();
    // Still the same flat wall, Y-up as the OBJ was, both materials, the texture kept.
    assert!(m
        .positions
        .iter()
        .all(|p| p[2] == 0.0 && (0.0..=4.0).contains(&p[0]) && (0.0..=2.0).contains(&p[1])));
    let area: f64 = m
        .triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            0.5 * (((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])) as f64).abs()
        })
        .sum();
    assert!((area - 8.0).abs() < 1e-4, "the wall keeps its area: {area}");
    let wood = m.materials.iter().find(|x| x.name == "wood").unwrap();
    assert_eq!(
        wood.texture.as_ref().unwrap().image.get_pixel(3, 3).0,
        [120, 80, 40, 255]
    );
    assert!(m
        .materials
        .iter()
        .any(|x| x.name == "red" && x.base_color[0] == 1.0 && x.base_color[1] == 0.0));
    // UVs still map positions: u = x / 4, v (top-left origin) = 1 − y / 2.
    for (p, uv) in m.positions.iter().zip(&m.uvs) {
        assert!(
            (uv[0] - p[0] / 4.0).abs() < 1e-5 && (uv[1] - (1.0 - p[1] / 2.0)).abs() < 1e-5,
            "{p:?} {uv:?}"
        );
    }
    // A Z-up PLY becomes Y-up.
    std::fs::write(d.path().join("t.ply"), "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 0 2\n3 0 1 2\n").unwrap();
    build(
        &[d.path().join("t.ply")],
        &d.path().join("ply"),
        &BuildParams::default(),
    )
    .unwrap();
    let (t, _) = ingest::read_mesh(d.path().join("ply/scene.glb")).unwrap();
    assert!(t.positions.contains(&[0.0, 2.0, 0.0]), "{:?}", t.positions);
}
