//! Multi-setup E57 files written with the `e57` writer and read back:
//! poses, ScaledInteger XYZ at 0.1 mm, invalid states, unflagged zeros,
//! intensity, RGB, row/column, and setups whose fields differ.

mod common;
use common::*;
use ingest::e57_write::{write_e57, RawPoint, SetupSpec, INTENSITY_MAX};
use ingest::{ReadOptions, ScanFile};
use nalgebra::{UnitQuaternion, Vector3};

fn grid_points(n: u32) -> Vec<RawPoint> {
    (0..n)
        .map(|i| {
            let (row, column) = (i % 10, i / 10);
            let mut p = RawPoint {
                xyz: [
                    1.0 + 0.01 * i as f64,
                    -2.0 + 0.003 * row as f64,
                    0.5 + 0.0123 * column as f64,
                ],
                invalid_state: 0,
                intensity: (i % 100) as f32 / 99.0,
                color: [(i % 256) as u8, (i * 3 % 256) as u8, (i * 7 % 256) as u8],
                row,
                column,
            };
            match i % 17 {
                3 => p.invalid_state = 2,
                5 => p.invalid_state = 1,
                // An unflagged missing return, as RTC360 exports contain.
                7 => p.xyz = [0.0; 3],
                _ => {}
            }
            p
        })
        .collect()
}

#[test]
fn setups_round_trip_with_poses_and_reasons() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.e57");
    let pts = grid_points(1000);
    let mut a = SetupSpec::new("Setup A");
    // 30° about Z, then translated.
    let half = 15f64.to_radians();
    a.rotation_wxyz = [half.cos(), 0.0, 0.0, half.sin()];
    a.translation = [10.0, -4.0, 1.5];
    let mut b = SetupSpec::new("Setup B");
    b.color = false;
    b.row_column = false;
    b.xyz_resolution = None;
    b.translation = [-3.0, 2.0, 0.25];
    write_e57(
        &path,
        vec![
            (
                a.clone(),
                Box::new(pts.clone().into_iter()) as Box<dyn Iterator<Item = RawPoint>>,
            ),
            (b.clone(), Box::new(pts.clone().into_iter())),
        ],
    )
    .unwrap();

    let f = ScanFile::open(
        &path,
        &ReadOptions {
            check_crc: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(f.setups.len(), 2);
    assert_eq!(f.setups[0].name, "Setup A");
    assert!(f.setups[0].fields.color && f.setups[0].fields.row_column);
    assert!(
        !f.setups[1].fields.color && !f.setups[1].fields.row_column && f.setups[1].fields.intensity
    );
    let q = f.setups[0].pose.rotation_xyzw();
    assert!((q[2] - half.sin()).abs() < 1e-12 && (q[3] - half.cos()).abs() < 1e-12);

    let flagged = pts.iter().filter(|p| p.invalid_state == 2).count() as u64;
    let direction = pts.iter().filter(|p| p.invalid_state == 1).count() as u64;
    let zeros = pts
        .iter()
        .filter(|p| p.invalid_state == 0 && p.xyz == [0.0; 3])
        .count() as u64;
    let valid: Vec<&RawPoint> = pts
        .iter()
        .filter(|p| p.invalid_state == 0 && p.xyz != [0.0; 3])
        .collect();

    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 2.0 * half);
    for (i, spec) in [a, b].iter().enumerate() {
        let (got, stats) = read_setup(&f, i);
        assert_eq!(stats.dropped.flagged_invalid, flagged);
        assert_eq!(stats.dropped.direction_only, direction);
        // Zeros are dropped before the pose: none lands on the scanner origin.
        assert_eq!(stats.dropped.missing_return, zeros);
        assert_eq!(stats.valid as usize, valid.len());
        let t = Vector3::from(spec.translation);
        let tol = spec.xyz_resolution.map_or(1e-9, |r| r);
        for (p, want) in got.positions.iter().zip(&valid) {
            let w = if i == 0 {
                rot * Vector3::from(want.xyz) + t
            } else {
                Vector3::from(want.xyz) + t
            };
            assert!(close(*p, [w.x, w.y, w.z], tol), "{p:?} vs {w:?}");
            assert!(!close(*p, spec.translation, 1e-6));
        }
        for (g, want) in got.intensity.iter().zip(&valid) {
            assert!((g - want.intensity).abs() <= 0.5 / INTENSITY_MAX as f32 + 1e-6);
        }
        if i == 0 {
            assert_eq!(got.color, valid.iter().map(|p| p.color).collect::<Vec<_>>());
            assert_eq!(
                got.row_column,
                valid.iter().map(|p| [p.row, p.column]).collect::<Vec<_>>()
            );
        } else {
            assert!(got.color.is_empty() && got.row_column.is_empty());
        }
    }
}

#[test]
fn the_writer_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str| {
        let path = dir.path().join(name);
        let pts = grid_points(300);
        write_e57(
            &path,
            vec![(
                SetupSpec::new("s"),
                Box::new(pts.into_iter()) as Box<dyn Iterator<Item = RawPoint>>,
            )],
        )
        .unwrap();
        std::fs::read(&path).unwrap()
    };
    // Same file name (guids derive from it) in two folders: same bytes.
    let a = write("x.e57");
    let sub = dir.path().join("again");
    std::fs::create_dir(&sub).unwrap();
    let b = {
        let path = sub.join("x.e57");
        write_e57(
            &path,
            vec![(
                SetupSpec::new("s"),
                Box::new(grid_points(300).into_iter()) as Box<dyn Iterator<Item = RawPoint>>,
            )],
        )
        .unwrap();
        std::fs::read(&path).unwrap()
    };
    assert_eq!(a, b);
}

#[test]
fn parallel_reading_of_setups_returns_them_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("many.e57");
    let setups: Vec<(SetupSpec, Box<dyn Iterator<Item = RawPoint>>)> = (0..6)
        .map(|s| {
            let mut spec = SetupSpec::new(format!("S{s}"));
            spec.translation = [s as f64 * 100.0, 0.0, 0.0];
            (
                spec,
                Box::new(grid_points(200 + 50 * s).into_iter())
                    as Box<dyn Iterator<Item = RawPoint>>,
            )
        })
        .collect();
    write_e57(&path, setups).unwrap();
    let files = vec![ScanFile::open(&path, &ReadOptions::default()).unwrap()];
    let refs = ingest::all_setups(&files);
    let results = ingest::for_each_setup_parallel(&files, &refs, |f, r| {
        let mut n = 0u64;
        let mut xs = 0.0;
        f.read_setup(
            r.setup,
            r.id,
            &ReadOptions {
                chunk_size: 37,
                ..Default::default()
            },
            &mut |c| {
                assert_eq!(c.setup, r.id);
                assert!(c.len() <= 37);
                n += c.len() as u64;
                xs += c.positions.iter().map(|p| p[0]).sum::<f64>();
                Ok(())
            },
        )?;
        Ok((n, xs / n as f64))
    });
    for (s, r) in results.into_iter().enumerate() {
        let (n, mean_x) = r.unwrap();
        let expect = grid_points(200 + 50 * s as u32)
            .iter()
            .filter(|p| p.invalid_state == 0 && p.xyz != [0.0; 3])
            .count() as u64;
        assert_eq!(n, expect);
        // Each setup's pose moved it by 100 m in x.
        assert!((mean_x - s as f64 * 100.0).abs() < 10.0, "{mean_x}");
    }
}
