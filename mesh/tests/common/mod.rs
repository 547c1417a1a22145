//! Shared by the build tests: what a virtual scan's truth holds.

use ingest::{ReadOptions, ScanFile};
use std::path::Path;

/// The truth points the scanner could see (`truth/visible.ply`), the
/// recall reference of the F-score.
pub fn truth_points(dir: &Path) -> Vec<[f32; 3]> {
    let vis = ScanFile::open(dir.join("truth/visible.ply"), &ReadOptions::default()).unwrap();
    let mut pts = Vec::new();
    vis.read_setup(0, 0, &ReadOptions::default(), &mut |c| {
        pts.extend(c.positions.iter().map(|p| p.map(|v| v as f32)));
        Ok(())
    })
    .unwrap();
    pts
}
