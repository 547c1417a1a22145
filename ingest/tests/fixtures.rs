//! Real third-party files, with expectations from their projects (PDAL) or
//! from pye57 (libE57Format) reading the same files.

mod common;
use common::*;
use ingest::{ErrorKind, Format, ReadOptions, ScanFile};
use scene::{ImageProjection, SetupMatch};

#[test]
fn ptx_complex_transform_matches_pdal() {
    let f = open("ptx/complex-transform.ptx");
    assert_eq!(f.format, Format::Ptx);
    assert_eq!(f.setups.len(), 1);
    let (pts, stats) = read_setup(&f, 0);
    // PDAL: 4 valid of 12 (2 × 6 grid, 8 written as `0 0 0 0.5`).
    assert_eq!(stats.valid, 4);
    assert_eq!(stats.dropped.missing_return, 8);
    assert_eq!(stats.dropped.total(), 8);
    // PDAL's expectation for one scan point after the header's 4×4.
    let want = [-3.034408, -3.173781, -1.823750];
    assert!(
        pts.positions.iter().any(|p| close(*p, want, 2e-6)),
        "{:?}",
        pts.positions
    );
    let got = f.setups[0].pose.apply([-0.005630, 0.645218, -0.440506]);
    assert!(close(got, want, 2e-6), "{got:?}");
    // Row/column from the column-major grid: 2 columns × 6 rows.
    for rc in &pts.row_column {
        assert!(rc[0] < 6 && rc[1] < 2, "{rc:?}");
    }
    assert!(f.warnings.is_empty(), "{:?}", f.warnings);
}

#[test]
fn ptx_multiple_scans_and_non_rigid_transform() {
    let f = open("ptx/multiple-and-transform.ptx");
    assert_eq!(f.setups.len(), 2);
    // Scan 1 carries a z-scale of 2 in its 4×4: applied, with a warning.
    assert_eq!(f.warnings.len(), 1, "{:?}", f.warnings);
    assert!(f.warnings[0].contains("scan 1") && f.warnings[0].contains("not rigid"));
    let (a, _) = read_setup(&f, 0);
    let (b, _) = read_setup(&f, 1);
    assert_eq!(a.len(), 4);
    assert_eq!(b.len(), 4);
    // PDAL's test file: scan 1 transformed lands on scan 2 as written.
    for (p, q) in a.positions.iter().zip(&b.positions) {
        assert!(close(*p, *q, 1e-6), "{p:?} vs {q:?}");
    }
    assert_eq!(a.setup, 0);
    assert_eq!(b.setup, 1);
}

#[test]
fn ptx_grid_matches_the_las_it_was_made_from() {
    // PDAL made 1.2-with-color.ptx (15 × 71) from 1.2-with-color.las.
    let ptx = open("ptx/1.2-with-color.ptx");
    let las = open("las/1.2-with-color.las");
    let (a, _) = read_setup(&ptx, 0);
    let (b, sb) = read_setup(&las, 0);
    assert_eq!(a.len(), 1065);
    assert_eq!(sb.valid, 1065);
    let key = |p: &[f64; 3]| [p[0], p[1], p[2]].map(|v| (v * 100.0).round() as i64);
    let mut ka: Vec<_> = a.positions.iter().map(key).collect();
    let mut kb: Vec<_> = b.positions.iter().map(key).collect();
    ka.sort();
    kb.sort();
    assert_eq!(ka, kb);
    // Colours agree too (LAS stores them 8-bit here).
    let mut ca: Vec<_> = a
        .positions
        .iter()
        .map(key)
        .zip(a.color.iter().copied())
        .collect();
    let mut cb: Vec<_> = b
        .positions
        .iter()
        .map(key)
        .zip(b.color.iter().copied())
        .collect();
    ca.sort();
    cb.sort();
    assert_eq!(ca, cb);
    // 15 columns × 71 rows, column-major: the first 71 points are column 0.
    assert_eq!(ptx.setups[0].records, Some(15 * 71));
    assert_eq!(a.row_column[0], [0, 0]);
    assert_eq!(a.row_column[70], [70, 0]);
    assert_eq!(a.row_column[71], [0, 1]);
    assert_eq!(a.row_column[1064], [70, 14]);
}

#[test]
fn pts_leica_intensity_and_colour() {
    let f = open("pts/autzen.pts");
    let (p, s) = read_setup(&f, 0);
    assert_eq!(s.valid, 10);
    // First line: 636110.300003 849345.050003 512.139999 -1613 52 70 64
    assert_eq!(p.positions[0], [636110.300003, 849345.050003, 512.139999]);
    assert!((p.intensity[0] - (-1613.0 + 2048.0) / 4095.0).abs() < 1e-6);
    assert_eq!(p.color[0], [52, 70, 64]);
    let f = open("pts/site_56_8.pts");
    assert!(f.setups[0].fields.intensity && !f.setups[0].fields.color);
    let (p, _) = read_setup(&f, 0);
    assert_eq!(p.len(), 8);
    assert!((p.intensity[0] - (-255.0 + 2048.0) / 4095.0).abs() < 1e-6);
}

#[test]
fn pts_count_line_decides_how_many_points_are_read() {
    // bunny_8.pts declares 8 points and holds 9 lines; PDAL reads 8.
    let f = open("pts/bunny_8.pts");
    let (p, _) = read_setup(&f, 0);
    assert_eq!(p.len(), 8);
    assert!(
        f.warnings.iter().any(|w| w.contains("ignored")),
        "{:?}",
        f.warnings
    );
    assert_eq!(open("pts/test.pts").setups[0].records, Some(19));
}

#[test]
fn las_and_laz_counts_from_their_headers() {
    let f = open("las/autzen_trim.laz");
    assert_eq!(f.format, Format::Laz);
    let (_, s) = read_setup(&f, 0);
    assert_eq!(s.valid, 110_000);
    assert!(f.setups[0].fields.color);
}

#[test]
fn e57_bunny_has_the_libe57_point_count_in_both_encodings() {
    let int19 = open("e57/bunnyInt19.e57");
    let dbl = open("e57/bunnyDouble.e57");
    let (a, sa) = read_setup(&int19, 0);
    let (b, _) = read_setup(&dbl, 0);
    assert_eq!(sa.valid, 30_571);
    assert_eq!(b.len(), 30_571);
    // pye57: first x is -0.07063 in both.
    assert!((a.positions[0][0] + 0.07063).abs() < 1e-6);
    assert!((b.positions[0][0] + 0.07063).abs() < 1e-9);
    // Int19 is the double bunny quantised: every point within its step.
    let step = (sa.bounds.max[0] - sa.bounds.min[0]) / f64::from(1 << 19) * 4.0;
    for (p, q) in a.positions.iter().zip(&b.positions) {
        assert!(close(*p, *q, step.max(1e-5)), "{p:?} {q:?}");
    }
}

#[test]
fn e57_setups_may_differ_in_fields() {
    let f = open("e57/A_B_different_dims.e57");
    assert_eq!(f.setups.len(), 2);
    assert!(f.setups[0].fields.intensity && !f.setups[0].fields.color);
    assert!(!f.setups[1].fields.intensity && f.setups[1].fields.color);
    let (a, _) = read_setup(&f, 0);
    let (b, _) = read_setup(&f, 1);
    // pye57: x = 84.17402648925781 and 83.19784545898438.
    assert!((a.positions[0][0] - 84.17402648925781).abs() < 1e-9);
    assert!((b.positions[0][0] - 83.19784545898438).abs() < 1e-9);
    assert!(a.color.is_empty() && b.intensity.is_empty());
    assert_eq!(open("e57/A_B.e57").setups.len(), 2);
}

#[test]
fn e57_invalid_states_and_zero_returns_by_reason() {
    // pye57: states 0, 1, 2 once each.
    let f = open("e57/cartesian_invalid_state_single.e57");
    let (_, s) = read_setup(&f, 0);
    assert_eq!(
        (s.valid, s.dropped.direction_only, s.dropped.flagged_invalid),
        (1, 1, 1)
    );
    // pye57: 360 spherical records, 180 with sphericalInvalidState = 1.
    let f = open("e57/tiny_spherical.e57");
    let (p, s) = read_setup(&f, 0);
    assert_eq!((s.valid, s.dropped.direction_only), (180, 180));
    // Converted from spherical: ranges are 1 m here.
    for q in &p.positions {
        let r = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2]).sqrt();
        assert!(r > 0.0 && r < 10.0);
    }
    // pye57: all 2651 ranges of read_error.e57 are 0, none flagged.
    let f = open("e57/read_error.e57");
    let (_, s) = read_setup(&f, 0);
    assert_eq!((s.valid, s.dropped.missing_return), (0, 2651));
}

#[test]
fn e57_images_with_models_and_setups() {
    let f = open("e57/tiny_pc_and_images.e57");
    assert_eq!(f.images.len(), 4);
    let by = |n: &str| f.images.iter().find(|i| i.name == n).unwrap();
    assert!(
        matches!(by("pinhole").projection, ImageProjection::Pinhole { focal_length, .. } if focal_length == 123.0)
    );
    assert!(matches!(
        by("spherical").projection,
        ImageProjection::Spherical { .. }
    ));
    assert!(
        matches!(by("cylindrical").projection, ImageProjection::Cylindrical { radius, .. } if radius == 666.0)
    );
    assert_eq!(by("visual").projection, ImageProjection::Visual);
    assert_eq!(by("spherical").setup_match, SetupMatch::Guid);
    assert_eq!(by("pinhole").setup_match, SetupMatch::Nearest);
    assert!(f
        .images
        .iter()
        .all(|i| i.setup == Some(0) && i.width == 100 && i.height == 100));
}

#[test]
fn e57_crc_is_checked_on_request() {
    let path = fixture("e57/corrupt_crc.e57");
    let err = ScanFile::open(
        &path,
        &ReadOptions {
            check_crc: true,
            ..Default::default()
        },
    )
    .err()
    .expect("corrupt");
    assert!(matches!(err.kind, ErrorKind::Corrupt(_)), "{err}");
    assert!(err.to_string().contains("corrupt_crc.e57"));
    let err = ScanFile::open(
        fixture("e57/self_bad-crc.e57"),
        &ReadOptions {
            check_crc: true,
            ..Default::default()
        },
    )
    .err()
    .expect("bad crc");
    assert!(
        matches!(
            err.kind,
            ErrorKind::Corrupt(_) | ErrorKind::Malformed { .. }
        ),
        "{err}"
    );
}

#[test]
fn e57_intensity_is_normalised_from_the_limits() {
    let f = open("e57/integer_intensity.e57");
    let (p, _) = read_setup(&f, 0);
    // pye57 raw values are -66 and 66; normalised they span [0, 1] within the limits.
    assert_eq!(p.len(), 2);
    assert!(p.intensity.iter().all(|i| (0.0..=1.0).contains(i)));
    assert!(p.intensity[0] < p.intensity[1]);
    // No grey colour was made up from intensity.
    assert!(p.color.is_empty());
}
