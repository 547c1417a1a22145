//! The virtual buildings and their scans checked against their own ground
//! truth, through the project's readers.

use ingest::{ReadOptions, ScanFile};
use parry3d::math::{Isometry, Point};
use parry3d::query::PointQuery;
use parry3d::shape::TriMesh;
use scans::building::{self, Rect};
use scans::furniture;
use serde_json::Value;
use std::collections::VecDeque;
use std::path::Path;

fn overlap(a: &Rect, b: &Rect) -> f64 {
    let w = (a.x1.min(b.x1) - a.x0.max(b.x0)).max(0.0);
    let h = (a.y1.min(b.y1) - a.y0.max(b.y0)).max(0.0);
    w * h
}

#[test]
fn buildings_are_consistent_for_many_seeds() {
    for seed in 0..24u64 {
        let n = 4 + (seed as usize % 9);
        let mut b = building::generate(seed, n);
        let objects = furniture::furnish(seed, &mut b);
        assert!(
            (4..=12).contains(&b.rooms.len()),
            "seed {seed}: {} rooms",
            b.rooms.len()
        );
        // Rooms tile the footprint: areas add up, no two rectangles overlap.
        let rects: Vec<Rect> = b.rooms.iter().flat_map(|r| r.rects.clone()).collect();
        let total: f64 = rects.iter().map(Rect::area).sum();
        assert!(
            (total - b.footprint.area()).abs() < 1e-6,
            "seed {seed}: {total} vs {}",
            b.footprint.area()
        );
        for i in 0..rects.len() {
            for j in i + 1..rects.len() {
                assert!(
                    overlap(&rects[i], &rects[j]) < 1e-9,
                    "seed {seed}: rectangles {i} and {j} overlap"
                );
            }
        }
        // Each floor polygon encloses its room's area (shoelace, counter-clockwise).
        for r in &b.rooms {
            let p = &r.polygon;
            let a: f64 = (0..p.len())
                .map(|i| p[i][0] * p[(i + 1) % p.len()][1] - p[(i + 1) % p.len()][0] * p[i][1])
                .sum::<f64>()
                / 2.0;
            assert!(
                (a - r.area()).abs() < 1e-6,
                "seed {seed}: room {} polygon area {a} vs {}",
                r.id,
                r.area()
            );
            assert!(r.contains(r.centre(), 0.0));
        }
        // Every room is reachable from every other through doorways.
        let mut seen = vec![false; b.rooms.len()];
        let mut q = VecDeque::from([0usize]);
        seen[0] = true;
        while let Some(a) = q.pop_front() {
            for o in b.openings.iter().filter(|o| o.door) {
                if let [Some(x), Some(y)] = o.rooms {
                    for (p, c) in [(x, y), (y, x)] {
                        if p == a && !seen[c] {
                            seen[c] = true;
                            q.push_back(c);
                        }
                    }
                }
            }
        }
        assert!(
            seen.iter().all(|&s| s),
            "seed {seed}: rooms not reachable: {seen:?}"
        );
        assert!(
            b.openings.iter().any(|o| o.door && o.rooms[1].is_none()),
            "seed {seed}: no entrance"
        );
        // Objects inside their rooms, floor objects apart, things on hosts above them.
        for o in &objects {
            let f = o.footprint();
            let room = &b.rooms[o.room];
            assert!(
                room.rects.iter().any(|r| f[0] >= r.x0 - 1e-9
                    && f[2] <= r.x1 + 1e-9
                    && f[1] >= r.y0 - 1e-9
                    && f[3] <= r.y1 + 1e-9),
                "seed {seed}: {} outside room {}",
                o.category,
                o.room
            );
            assert!(
                o.center[2] - o.half[2] >= -1e-9
                    && o.center[2] + o.half[2] <= building::WALL_HEIGHT + 1e-9
            );
        }
        let floor: Vec<_> = objects
            .iter()
            .filter(|o| o.center[2] - o.half[2] < 1e-9)
            .collect();
        for (i, a) in floor.iter().enumerate() {
            for c in &floor[i + 1..] {
                let (fa, fc) = (a.footprint(), c.footprint());
                let ov = fa[0] < fc[2] && fc[0] < fa[2] && fa[1] < fc[3] && fc[1] < fa[3];
                assert!(
                    !ov,
                    "seed {seed}: {} and {} intersect",
                    a.category, c.category
                );
            }
        }
        // Priors: every bedroom has a bed, every bathroom a sink.
        for r in &b.rooms {
            let has = |c: &str| objects.iter().any(|o| o.room == r.id && o.category == c);
            if r.kind == "bathroom" {
                assert!(has("sink"), "seed {seed}: bathroom {} without a sink", r.id);
            }
            if r.kind == "bedroom" && r.area() > 9.0 {
                assert!(has("bed"), "seed {seed}: bedroom {} without a bed", r.id);
            }
        }
    }
}

fn generate(dir: &Path) -> scans::Summary {
    scans::run(&scans::Config::tiny(), dir, &|_| {}, &|_| {}).unwrap()
}

fn read_json(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

#[test]
fn readers_agree_with_the_truth_file() {
    let d = tempfile::tempdir().unwrap();
    let s = generate(d.path());
    let truth = read_json(&d.path().join("truth/truth.json"));
    let setups = truth["setups"].as_array().unwrap();
    assert_eq!(setups.len(), s.setups);
    for (name, tol) in [("scans.e57", 1e-12), ("scans.ptx", 1e-6)] {
        let f = ScanFile::open(d.path().join(name), &ReadOptions::default()).unwrap();
        assert_eq!(f.setups.len(), setups.len(), "{name}");
        for (i, t) in setups.iter().enumerate() {
            let mut n = 0u64;
            let st = f
                .read_setup(i, i as u32, &ReadOptions::default(), &mut |c| {
                    n += c.len() as u64;
                    Ok(())
                })
                .unwrap();
            assert_eq!(st.valid, t["points"].as_u64().unwrap(), "{name} setup {i}");
            assert_eq!(n, st.valid);
            let dropped = t["no_return"].as_u64().unwrap() + t["flagged_invalid"].as_u64().unwrap();
            assert_eq!(st.dropped.total(), dropped, "{name} setup {i}");
            if name.ends_with("e57") {
                assert_eq!(st.dropped.missing_return, t["no_return"].as_u64().unwrap());
                assert_eq!(
                    st.dropped.flagged_invalid,
                    t["flagged_invalid"].as_u64().unwrap()
                );
                assert_eq!(f.setups[i].name, t["name"].as_str().unwrap());
            }
            let tr = f.setups[i].pose.translation();
            let want: Vec<f64> = t["translation"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert!(
                (0..3).all(|k| (tr[k] - want[k]).abs() < tol),
                "{name}: {tr:?} vs {want:?}"
            );
            let q = f.setups[i].pose.rotation_xyzw();
            let w: Vec<f64> = t["rotation_wxyz"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let dot = (q[3] * w[0] + q[0] * w[1] + q[1] * w[2] + q[2] * w[3]).abs();
            assert!(
                (dot - 1.0).abs() < tol.max(1e-9),
                "{name}: rotation {q:?} vs {w:?}"
            );
            let runs: u64 = t["people_runs"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| r[1].as_u64().unwrap())
                .sum();
            assert_eq!(runs, t["people_points"].as_u64().unwrap());
        }
    }
}

#[test]
fn scan_points_lie_on_the_truth_mesh() {
    let d = tempfile::tempdir().unwrap();
    generate(d.path());
    let (mesh, _) = ingest::read_mesh(d.path().join("truth/mesh.glb")).unwrap();
    let verts: Vec<Point<f32>> = mesh
        .positions
        .iter()
        .map(|p| Point::new(p[0], p[1], p[2]))
        .collect();
    let tm = TriMesh::new(verts, mesh.triangles.clone()).unwrap();
    let f = ScanFile::open(d.path().join("scans.e57"), &ReadOptions::default()).unwrap();
    let mut dist = Vec::new();
    for i in 0..f.setups.len() {
        f.read_setup(i, i as u32, &ReadOptions::default(), &mut |c| {
            for p in c.positions.iter().step_by(7) {
                let q = scene::scan_to_scene(*p);
                let pt = Point::new(q[0] as f32, q[1] as f32, q[2] as f32);
                dist.push(
                    tm.project_point(&Isometry::identity(), &pt, false)
                        .point
                        .coords
                        .metric_distance(&pt.coords) as f64,
                );
            }
            Ok(())
        })
        .unwrap();
    }
    dist.sort_by(f64::total_cmp);
    let median = dist[dist.len() / 2];
    let within_1cm = dist.iter().filter(|&&x| x < 0.01).count() as f64 / dist.len() as f64;
    // Range noise is 0.5 mm + 0.2 mm/m; mixed pixels and people are off the mesh.
    assert!(median < 0.003, "median {median}");
    assert!(within_1cm > 0.9, "{within_1cm}");
    // The noise-free truth points lie on it exactly.
    let vis = ScanFile::open(d.path().join("truth/visible.ply"), &ReadOptions::default()).unwrap();
    assert!(vis.setups[0].fields.label && vis.setups[0].fields.instance);
    vis.read_setup(0, 0, &ReadOptions::default(), &mut |c| {
        for p in c.positions.iter().step_by(5) {
            let pt = Point::new(p[0] as f32, p[1] as f32, p[2] as f32);
            let e = tm
                .project_point(&Isometry::identity(), &pt, false)
                .point
                .coords
                .metric_distance(&pt.coords);
            assert!(e < 1e-4, "{p:?} is {e} m off the mesh");
        }
        Ok(())
    })
    .unwrap();
}

#[test]
fn same_seed_same_bytes() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    generate(a.path());
    generate(b.path());
    for f in [
        "scans.e57",
        "scans.ptx",
        "truth/mesh.glb",
        "truth/objects.json",
        "truth/rooms.json",
        "truth/truth.json",
        "truth/visible.ply",
    ] {
        assert_eq!(
            std::fs::read(a.path().join(f)).unwrap(),
            std::fs::read(b.path().join(f)).unwrap(),
            "{f} differs"
        );
    }
    // Another seed, another building.
    let c = tempfile::tempdir().unwrap();
    scans::run(
        &scans::Config {
            seed: 4,
            ..scans::Config::tiny()
        },
        c.path(),
        &|_| {},
        &|_| {},
    )
    .unwrap();
    assert_ne!(
        std::fs::read(a.path().join("truth/rooms.json")).unwrap(),
        std::fs::read(c.path().join("truth/rooms.json")).unwrap()
    );
}
