#![allow(dead_code)]
use ingest::{ReadOptions, ScanFile, SetupStats};
use scene::PointChunk;
use std::path::PathBuf;

pub fn fixture(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures")
        .join(rel)
}

/// Every chunk of one setup, concatenated (small test files only).
pub fn read_setup(f: &ScanFile, i: usize) -> (PointChunk, SetupStats) {
    let mut all = PointChunk::default();
    let stats = f
        .read_setup(i, i as u32, &ReadOptions::default(), &mut |c| {
            all.setup = c.setup;
            all.positions.extend_from_slice(&c.positions);
            all.intensity.extend_from_slice(&c.intensity);
            all.color.extend_from_slice(&c.color);
            all.row_column.extend_from_slice(&c.row_column);
            all.label.extend_from_slice(&c.label);
            all.instance.extend_from_slice(&c.instance);
            Ok(())
        })
        .unwrap();
    (all, stats)
}

pub fn open(rel: &str) -> ScanFile {
    ScanFile::open(fixture(rel), &ReadOptions::default()).unwrap()
}

pub fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
    (0..3).all(|k| (a[k] - b[k]).abs() <= tol)
}
