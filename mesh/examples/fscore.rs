//! F-score of a built scene against virtualscan's truth:
//! `fscore SCENE.glb TRUTH_DIR` → JSON at 1, 2 and 5 cm.

use ingest::{ReadOptions, ScanFile};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    assert!(args.len() == 3, "usage: fscore SCENE.glb TRUTH_DIR");
    let (ours, _) = ingest::read_mesh(&args[1]).unwrap_or_else(|e| panic!("{e}"));
    let (truth, _) =
        ingest::read_mesh(format!("{}/mesh.glb", args[2])).unwrap_or_else(|e| panic!("{e}"));
    let vis = ScanFile::open(format!("{}/visible.ply", args[2]), &ReadOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let mut pts = Vec::new();
    vis.read_setup(0, 0, &ReadOptions::default(), &mut |c| {
        pts.extend(c.positions.iter().map(|p| p.map(|v| v as f32)));
        Ok(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    // Our glb is relative to its offset; virtual scans have none.
    let s = mesh::quality::fscore(
        (&ours.positions, &ours.triangles),
        (&truth.positions, &truth.triangles),
        &pts,
        &[0.01, 0.02, 0.05],
    );
    println!("{}", serde_json::to_string_pretty(&s).expect("plain data"));
}
