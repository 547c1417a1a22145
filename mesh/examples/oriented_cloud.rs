//! The cloud `scan2scene build` fuses, with normals, for peers to
//! reconstruct from (`bench/poisson_vs_build.py`):
//! `oriented_cloud SCANS.e57 OUT.ply` → binary PLY `x y z nx ny nz` in the
//! scene frame (Y-up): per-setup 1 cm voxels, PCA normals (5 cm, ≤ 30
//! neighbours) oriented towards each point's own scanner.

use ingest::{ReadOptions, ScanFile};
use mesh::{normals, voxel::VoxelGrid};
use std::io::Write;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    assert!(args.len() == 3, "usage: oriented_cloud SCANS.e57 OUT.ply");
    let f = ScanFile::open(&args[1], &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let mut out: Vec<([f32; 3], [f32; 3])> = Vec::new();
    for s in 0..f.setups.len() {
        let mut grid = VoxelGrid::centred(0.01);
        f.read_setup(s, s as u32, &ReadOptions::default(), &mut |c| {
            for p in &c.positions {
                grid.add(*p, 0.0, [0; 3], 0);
            }
            Ok(())
        })
        .unwrap_or_else(|e| panic!("{e}"));
        let pts: Vec<[f32; 3]> = grid
            .centroids()
            .iter()
            .map(|c| c.0.map(|v| v as f32))
            .collect();
        let o = f.setups[s].pose.translation().map(|v| v as f32);
        let n = normals::estimate(&pts, 0.05, 30, &|_| o);
        for (p, n) in pts.iter().zip(n) {
            if n != [0.0; 3] {
                let q = scene::scan_to_scene(p.map(|v| v as f64)).map(|v| v as f32);
                let m = scene::scan_to_scene(n.map(|v| v as f64)).map(|v| v as f32);
                out.push((q, m));
            }
        }
    }
    let mut w =
        std::io::BufWriter::new(std::fs::File::create(&args[2]).unwrap_or_else(|e| panic!("{e}")));
    write!(w, "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty float nx\nproperty float ny\nproperty float nz\nend_header\n", out.len()).unwrap();
    for (p, n) in &out {
        for v in p.iter().chain(n) {
            w.write_all(&v.to_le_bytes()).unwrap();
        }
    }
    w.flush().unwrap();
    eprintln!("{} oriented points", out.len());
}
