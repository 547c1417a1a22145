//! The cleaning stages on one cloud, timed, for `bench/clean_vs_open3d.py`:
//! `clean_bench IN.ply [--no-voxel]` → JSON with each stage's seconds and
//! point counts (`--no-voxel`: the input is already down-sampled).
//! Voxel 1 cm → statistical outliers (k 20, σ 2) → normals (5 cm, 30 nn),
//! the parameters the Open3D side uses.

use ingest::{ReadOptions, ScanFile};
use mesh::voxel::VoxelGrid;
use mesh::{clean, normals};
use std::time::Instant;

fn main() {
    let path = std::env::args()
        .nth(1)
        .expect("usage: clean_bench IN.ply [--no-voxel]");
    let voxel = !std::env::args().any(|a| a == "--no-voxel");
    let f = ScanFile::open(&path, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let mut pts: Vec<[f64; 3]> = Vec::new();
    for i in 0..f.setups.len() {
        f.read_setup(i, i as u32, &ReadOptions::default(), &mut |c| {
            pts.extend_from_slice(&c.positions);
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
    }
    let n_in = pts.len();
    let t = Instant::now();
    let down: Vec<[f32; 3]> = if voxel {
        let mut grid = VoxelGrid::centred(0.01);
        grid.add_many(pts.len(), 0, |i| (pts[i], 0.0, [0, 0, 0]));
        grid.centroids()
            .into_iter()
            .map(|(p, ..)| p.map(|v| v as f32))
            .collect()
    } else {
        pts.iter().map(|p| p.map(|v| v as f32)).collect()
    };
    let t_voxel = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let keep = clean::statistical_outliers(&down, 20, 2.0, 0.01);
    let kept = clean::apply(&down, &keep);
    let t_sor = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let n = normals::estimate(&kept, 0.05, 30, &|_| [0.0, 0.0, 10.0]);
    let t_normals = t.elapsed().as_secs_f64();
    let with_normal = n.iter().filter(|v| **v != [0.0; 3]).count();
    println!(
        "{{\"points_in\": {n_in}, \"voxel_s\": {t_voxel:.3}, \"after_voxel\": {}, \"sor_s\": {t_sor:.3}, \"after_sor\": {}, \"normals_s\": {t_normals:.3}, \"with_normal\": {with_normal}}}",
        down.len(),
        kept.len()
    );
}
