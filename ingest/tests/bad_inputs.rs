//! One test per class of bad input: a clear error naming the file, no panic.

mod common;
use common::*;
use ingest::{read_mesh, Error, ErrorKind, ReadOptions, ScanFile};
use std::path::{Path, PathBuf};

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Open and stream everything; the first error.
fn read_all(path: &Path) -> Result<u64, Error> {
    let f = ScanFile::open(path, &ReadOptions::default())?;
    let mut n = 0;
    for i in 0..f.setups.len() {
        n += f
            .read_setup(i, i as u32, &ReadOptions::default(), &mut |_| Ok(()))?
            .valid;
    }
    Ok(n)
}

fn assert_names_file(e: &Error, name: &str) {
    assert!(
        e.to_string().contains(name),
        "error does not name {name}: {e}"
    );
}

#[test]
fn empty_files_of_every_format() {
    let d = tempfile::tempdir().unwrap();
    for ext in [
        "e57", "ptx", "pts", "las", "laz", "ply", "obj", "gltf", "glb",
    ] {
        let p = write(d.path(), &format!("empty.{ext}"), b"");
        let e = match ext {
            "obj" | "gltf" | "glb" => read_mesh(&p).unwrap_err(),
            _ => read_all(&p).unwrap_err(),
        };
        assert!(matches!(e.kind, ErrorKind::Empty), "{ext}: {e}");
        assert_names_file(&e, &format!("empty.{ext}"));
    }
    // A well-formed E57 without any Data3D has no setups (pye57: scan_count 0).
    assert!(
        ScanFile::open(fixture("e57/empty.e57"), &ReadOptions::default())
            .unwrap()
            .setups
            .is_empty()
    );
}

#[test]
fn wrong_magic() {
    let d = tempfile::tempdir().unwrap();
    for ext in ["e57", "las", "laz", "ply", "glb"] {
        let p = write(
            d.path(),
            &format!("junk.{ext}"),
            b"this is not a scan file at all\n",
        );
        let e = read_all(&p).err().or_else(|| read_mesh(&p).err()).unwrap();
        assert!(
            matches!(&e.kind, ErrorKind::Malformed { detail, .. } if detail.contains("magic")),
            "{ext}: {e}"
        );
        assert_names_file(&e, &format!("junk.{ext}"));
    }
    let p = write(d.path(), "notes.txt", b"hello");
    assert!(matches!(
        read_all(&p).unwrap_err().kind,
        ErrorKind::Unsupported(_)
    ));
}

#[test]
fn truncated_files() {
    let d = tempfile::tempdir().unwrap();
    let e57 = std::fs::read(fixture("e57/bunnyInt19.e57")).unwrap();
    let p = write(d.path(), "cut.e57", &e57[..e57.len() / 2]);
    assert_names_file(&read_all(&p).unwrap_err(), "cut.e57");

    let ptx = std::fs::read_to_string(fixture("ptx/no-color.ptx")).unwrap();
    let keep: Vec<&str> = ptx.lines().take(ptx.lines().count() - 3).collect();
    let p = write(d.path(), "cut.ptx", keep.join("\n").as_bytes());
    let e = read_all(&p).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");
    assert_names_file(&e, "cut.ptx");

    let las = std::fs::read(fixture("las/1.2-with-color.las")).unwrap();
    let p = write(d.path(), "cut.las", &las[..las.len() - 500]);
    assert_names_file(&read_all(&p).unwrap_err(), "cut.las");

    let laz = std::fs::read(fixture("las/autzen_trim.laz")).unwrap();
    let p = write(d.path(), "cut.laz", &laz[..laz.len() / 2]);
    assert_names_file(&read_all(&p).unwrap_err(), "cut.laz");

    let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    ply.extend_from_slice(&[0u8; 12 * 4]);
    let p = write(d.path(), "cut.ply", &ply[..ply.len() - 7]);
    // The count check catches it before reading.
    assert_names_file(&read_all(&p).unwrap_err(), "cut.ply");
}

#[test]
fn headers_claiming_absurd_counts() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "huge.ply",
        b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\nproperty float z\nend_header\n0000",
    );
    let e = read_all(&p).unwrap_err();
    assert!(e.to_string().contains("more than the"), "{e}");
    assert_names_file(&e, "huge.ply");

    let p = write(d.path(), "huge.ptx", b"1000000000\n1000000000\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n1 2 3 0.5\n");
    let e = read_all(&p).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");

    let p = write(d.path(), "overflow.ptx", b"18446744073709551615\n2\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
    assert!(read_all(&p).unwrap_err().to_string().contains("overflow"));

    // LAS 1.2: the point count lives at byte 107.
    let mut las = std::fs::read(fixture("las/1.2-with-color.las")).unwrap();
    las[107..111].copy_from_slice(&u32::MAX.to_le_bytes());
    let p = write(d.path(), "huge.las", &las);
    let e = read_all(&p).unwrap_err();
    assert!(e.to_string().contains("header claims"), "{e}");
    assert_names_file(&e, "huge.las");
}

#[test]
fn nan_and_inf_coordinates_are_dropped_and_counted() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "n.pts",
        b"4\n1 2 3 0\nnan 2 3 0\n1 inf 3 0\n4 5 6 0\n",
    );
    let f = ScanFile::open(&p, &ReadOptions::default()).unwrap();
    let (pts, s) = read_setup(&f, 0);
    assert_eq!(s.valid, 2);
    assert_eq!(s.dropped.non_finite, 2);
    assert!(pts
        .positions
        .iter()
        .all(|q| q.iter().all(|v| v.is_finite())));

    let mut ply = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n".to_vec();
    for v in [0f32, 0., 0., f32::NAN, 1., 1., 2., 2., f32::NEG_INFINITY] {
        ply.extend_from_slice(&v.to_le_bytes());
    }
    let p = write(d.path(), "n.ply", &ply);
    let f = ScanFile::open(&p, &ReadOptions::default()).unwrap();
    let (_, s) = read_setup(&f, 0);
    assert_eq!((s.valid, s.dropped.non_finite), (1, 2));
}

#[test]
fn unknown_ply_property_types_and_bad_structure() {
    let d = tempfile::tempdir().unwrap();
    let p = write(
        d.path(),
        "t.ply",
        b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n1\n",
    );
    let e = read_all(&p).unwrap_err();
    assert!(
        e.to_string().contains("unknown property type 'float128'"),
        "{e}"
    );
    let p = write(d.path(), "noz.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n1 2\n");
    assert!(read_all(&p).unwrap_err().to_string().contains("no 'z'"));
    // Unknown property names are read past, with a warning naming them.
    let p = write(d.path(), "extra.ply", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\nproperty float curvature\nend_header\n1 2 3 0.5\n");
    let f = ScanFile::open(&p, &ReadOptions::default()).unwrap();
    assert!(
        f.warnings.iter().any(|w| w.contains("curvature")),
        "{:?}",
        f.warnings
    );
    assert_eq!(read_all(&p).unwrap(), 1);
}

#[test]
fn garbage_in_a_point_line_names_the_point() {
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "g.ptx", b"1\n3\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n1 2 3 0.5\n1 2 x 0.5\n1 2 3 0.5\n");
    let e = read_all(&p).unwrap_err();
    assert!(e.to_string().contains("scan 1, point 2"), "{e}");
    let p = write(d.path(), "g.pts", b"2\n1 2 3 4\n1 2 3\n");
    assert!(read_all(&p).unwrap_err().to_string().contains("point 2"));
}

#[test]
fn invalid_e57_headers() {
    let e = read_all(&fixture("e57/self_InvalidCVHeader.e57")).unwrap_err();
    assert_names_file(&e, "self_InvalidCVHeader.e57");
}

#[test]
fn las_record_lengths_are_checked_before_allocation() {
    // Found by fuzzing: a LAS 1.4 header whose EVLR claims ~2^54 bytes made
    // the las crate allocate that much.
    let mut las = std::fs::read(fixture("las/1.2-with-color.las")).unwrap();
    las[25] = 4; // version 1.4
    let n = las.len() as u64;
    las.resize(las.len().max(400), 0);
    las[235..243].copy_from_slice(&(n - 70).to_le_bytes());
    las[243..247].copy_from_slice(&1u32.to_le_bytes());
    let evlr = (n - 70) as usize + 52;
    las[evlr..evlr + 8].copy_from_slice(&0x3f80_0000_0000_0000u64.to_le_bytes());
    let d = tempfile::tempdir().unwrap();
    let p = write(d.path(), "evlr.las", &las);
    let e = read_all(&p).unwrap_err();
    assert!(e.to_string().contains("EVLR 0 claims"), "{e}");
    // The fuzzer's own input.
    let p = write(
        d.path(),
        "crash.las",
        include_bytes!("fixtures/las_evlr_crash.bin"),
    );
    assert!(read_all(&p).is_err());
}
