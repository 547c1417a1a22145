//! `scan2scene build` options on small virtual scans: reruns that find the
//! scene folder current, cropping and the scanner's own neighbourhood,
//! levelling a tilted export.

use ingest::e57_write::{write_e57, RawPoint, SetupSpec};
use ingest::{ReadOptions, ScanFile};
use mesh::build::{build, BuildParams};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use std::path::Path;

mod common;
use common::truth_points;

fn scan(dir: &Path) {
    let cfg = scans::Config {
        seed: 11,
        rooms: 4,
        setups: None,
        resolution_mm: 60.0,
        people: 0,
        ptx: false,
        truth_density: 400.0,
    };
    scans::run(&cfg, dir, &|_| {}, &|_| {}).unwrap();
}

fn fscore_2cm(scene_glb: &Path, dir: &Path) -> mesh::quality::FScore {
    let (ours, _) = ingest::read_mesh(scene_glb).unwrap();
    let (truth, _) = ingest::read_mesh(dir.join("truth/mesh.glb")).unwrap();
    mesh::quality::fscore(
        (&ours.positions, &ours.triangles),
        (&truth.positions, &truth.triangles),
        &truth_points(dir),
        &[0.02],
    )[0]
}

#[test]
fn a_rerun_on_a_current_folder_does_nothing_and_a_changed_one_rebuilds() {
    let d = tempfile::tempdir().unwrap();
    scan(d.path());
    let input = [d.path().join("scans.e57")];
    let out = d.path().join("scene");
    let p = BuildParams {
        texture: None,
        ..Default::default()
    };
    let first = build(&input, &out, &p).unwrap();
    assert!(!first.up_to_date);
    let bytes = std::fs::read(out.join("scene.json")).unwrap();
    let again = build(&input, &out, &p).unwrap();
    assert!(again.up_to_date);
    assert_eq!(again.triangles, first.triangles);
    assert_eq!(again.carved, first.carved);
    assert_eq!(std::fs::read(out.join("scene.json")).unwrap(), bytes);
    // timings.json is the one file outside the byte-identical set.
    let t: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("timings.json")).unwrap()).unwrap();
    assert!(t["seconds"].as_array().unwrap().len() >= 6);

    // A damaged output is rebuilt …
    std::fs::write(out.join("scene.glb"), b"not a glb").unwrap();
    assert!(!build(&input, &out, &p).unwrap().up_to_date);
    assert_eq!(std::fs::read(out.join("scene.json")).unwrap(), bytes);
    // … and so is a folder built with other parameters, or when forced.
    let other = BuildParams {
        cleanup: mesh::cleanup::CleanupParams {
            max_hole_perimeter: 0.0,
            ..Default::default()
        },
        ..p.clone()
    };
    assert!(!build(&input, &out, &other).unwrap().up_to_date);
    assert_ne!(std::fs::read(out.join("scene.json")).unwrap(), bytes);
    let forced = BuildParams {
        force: true,
        ..other
    };
    assert!(!build(&input, &out, &forced).unwrap().up_to_date);
}

#[test]
fn the_crop_box_and_the_scanner_neighbourhood_are_left_out() {
    let d = tempfile::tempdir().unwrap();
    scan(d.path());
    let input = [d.path().join("scans.e57")];
    let f = ScanFile::open(&input[0], &ReadOptions::default()).unwrap();
    let o = f.setups[0].pose.translation();
    // A 3 m box around the first scanner, from 0.5 m above the floor.
    let b = [o[0] - 1.5, o[1] - 1.5, 0.5, o[0] + 1.5, o[1] + 1.5, 3.5];
    let p = BuildParams {
        crop: Some(b),
        min_range: 0.8,
        texture: None,
        ..Default::default()
    };
    let out = d.path().join("cropped");
    let r = build(&input, &out, &p).unwrap();
    // Counted here by hand: within 0.8 m of the point's own scanner first,
    // then outside the box.
    let (mut near, mut outside) = (0u64, 0u64);
    for (i, s) in f.setups.iter().enumerate() {
        let so = s.pose.translation();
        f.read_setup(i, i as u32, &ReadOptions::default(), &mut |c| {
            for w in &c.positions {
                let d: f64 = (0..3).map(|k| (w[k] - so[k]).powi(2)).sum::<f64>().sqrt();
                if d < 0.8 {
                    near += 1;
                } else if (0..3).any(|k| w[k] < b[k] || w[k] > b[k + 3]) {
                    outside += 1;
                }
            }
            Ok(())
        })
        .unwrap();
    }
    assert!(near > 0 && outside > r.points_in / 2);
    assert_eq!((r.near_scanner, r.cropped), (near, outside));
    let (m, _) = ingest::read_mesh(out.join("scene.glb")).unwrap();
    assert!(!m.triangles.is_empty());
    // Scene frame: x = file x, y = file z, z = −file y. Vertices lie in the
    // box (plus the TSDF's reach of one cell).
    let slack = 0.03;
    for q in &m.positions {
        let file = [q[0] as f64, -(q[2] as f64), q[1] as f64];
        for k in 0..3 {
            assert!(
                file[k] >= b[k] - slack && file[k] <= b[k + 3] + slack,
                "{file:?}"
            );
        }
    }
}

/// The virtual export rewritten with every pose tilted by `tilt` about the
/// file origin: the same scan as if the tripod had not been levelled.
fn tilted_copy(src: &Path, dst: &Path, tilt: Rotation3<f64>) {
    let opts = ReadOptions::default();
    let f = ScanFile::open(src, &opts).unwrap();
    let mut setups = Vec::new();
    for (i, s) in f.setups.iter().enumerate() {
        let q = s.pose.rotation_xyzw();
        let old =
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]));
        let t = Vector3::from(s.pose.translation());
        let mut pts = Vec::new();
        f.read_setup(i, i as u32, &opts, &mut |c| {
            for (k, w) in c.positions.iter().enumerate() {
                let local = old.inverse() * (Vector3::from(*w) - t);
                pts.push(RawPoint {
                    xyz: [local.x, local.y, local.z],
                    invalid_state: 0,
                    intensity: 0.5,
                    color: c.color.get(k).copied().unwrap_or([128; 3]),
                    row: 0,
                    column: 0,
                });
            }
            Ok(())
        })
        .unwrap();
        let new = UnitQuaternion::from_rotation_matrix(&tilt) * old;
        let nt = tilt * t;
        let mut spec = SetupSpec::new(format!("tilted {i}"));
        spec.rotation_wxyz = [new.w, new.i, new.j, new.k];
        spec.translation = [nt.x, nt.y, nt.z];
        spec.row_column = false;
        spec.xyz_resolution = None;
        setups.push((spec, pts));
    }
    write_e57(
        dst,
        setups.into_iter().map(|(s, p)| {
            (
                s,
                Box::new(p.into_iter()) as Box<dyn Iterator<Item = RawPoint>>,
            )
        }),
    )
    .unwrap();
}

#[test]
fn a_tilted_export_is_levelled_back_onto_its_truth() {
    let d = tempfile::tempdir().unwrap();
    scan(d.path());
    // 2.5° about a horizontal axis through the file origin.
    let tilt = Rotation3::from_axis_angle(&Vector3::y_axis(), 2.5f64.to_radians());
    let tilted = d.path().join("tilted.e57");
    tilted_copy(&d.path().join("scans.e57"), &tilted, tilt);
    let p = BuildParams {
        texture: None,
        ..Default::default()
    };
    let out = d.path().join("levelled");
    let r = build(&[tilted], &out, &p).unwrap();
    assert!(r.levelled);
    let l = r.levelling.unwrap();
    assert!((l.tilt_deg - 2.5).abs() < 0.05, "{}", l.tilt_deg);
    // Levelling undoes the tilt: the scene lies on the untilted truth as
    // well as the build of the untilted export does (this coarse 60 mm
    // scan reaches F ≈ 0.80 either way; recall is what it lacks).
    let f = fscore_2cm(&out.join("scene.glb"), d.path());
    let straight = d.path().join("straight");
    build(&[d.path().join("scans.e57")], &straight, &p).unwrap();
    let f0 = fscore_2cm(&straight.join("scene.glb"), d.path());
    assert!(
        f.precision >= 0.99 && f.f >= f0.f - 0.01,
        "{f:?} vs untilted {f0:?}"
    );
    let sj: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("scene.json")).unwrap()).unwrap();
    let rot = &sj["levelling_rotation"];
    let inv = tilt.inverse();
    for i in 0..3 {
        for j in 0..3 {
            let got = rot[i][j].as_f64().unwrap();
            assert!((got - inv[(i, j)]).abs() < 1e-3, "{rot}");
        }
    }
}
