//! Depth-camera ray casting throughput on one thread, and the same mesh and
//! rays written out for a peer (`bench/raycast_vs_open3d.py` runs Open3D's
//! Embree `RaycastingScene` on them in the same run).
//!
//! `cargo run --release -p sim --example raycast_bench -- SCENE.glb OUT_DIR [POSES] [REPEATS]`

use sim::raycast::Bvh;
use sim::sensors::{camera_pose, CameraSpec};
use std::io::Write;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        args.len() >= 3,
        "usage: raycast_bench SCENE.glb OUT_DIR [POSES] [REPEATS]"
    );
    let poses: usize = args.get(3).map_or(Ok(40), |s| s.parse())?;
    let repeats: usize = args.get(4).map_or(Ok(5), |s| s.parse())?;
    let out = std::path::Path::new(&args[2]);
    std::fs::create_dir_all(out)?;
    let (mesh, _) = ingest::read_mesh(&args[1])?;
    let t0 = Instant::now();
    let bvh = Bvh::build(&mesh.positions, &mesh.triangles);
    let build_s = t0.elapsed().as_secs_f64();
    // Camera poses on navigable floor, spread by a fixed stride.
    let agent = landmarks::body::Body::default();
    let nav = landmarks::nav::build(&mesh, &agent, &Default::default())?;
    let level = &nav.levels[0];
    let cells: Vec<usize> = (0..level.navigable.len())
        .filter(|&i| level.navigable[i])
        .collect();
    anyhow::ensure!(!cells.is_empty(), "no navigable floor");
    let spec = CameraSpec {
        width: 128,
        height: 96,
        hfov_deg: 79.0,
        position: [0.0, 0.88, 0.0],
        stride: 1,
        resampled_to: Vec::new(),
    };
    let mut rays: Vec<([f32; 3], [f32; 3])> = Vec::new();
    for k in 0..poses {
        let c = cells[(k * 7919 + 13) % cells.len()];
        let xz = nav.centre(c);
        let p = [xz[0], level.floor[c] as f64, xz[1]];
        let yaw = k as f64 * 2.399963; // golden angle
        let pose = camera_pose(&spec, p, yaw, 0.0);
        // In the sensors' tiles (one packet each; 128 × 96 tiles exactly).
        let (tw, th) = (sim::sensors::TILE_WIDTH, sim::sensors::TILE_HEIGHT);
        let camera = sim::sensors::CameraRays::new(&spec, &pose);
        for tj in 0..spec.height / th {
            for ti in 0..spec.width / tw {
                for dj in 0..th {
                    for di in 0..tw {
                        rays.push((
                            pose.eye.map(|v| v as f32),
                            camera.ray(ti * tw + di, tj * th + dj),
                        ));
                    }
                }
            }
        }
    }
    let mut times = Vec::new();
    let mut single = Vec::new();
    let mut t_hit = vec![f32::INFINITY; rays.len()];
    let mut t_single = vec![f32::INFINITY; rays.len()];
    for _ in 0..repeats {
        let t = Instant::now();
        for (k, packet) in rays.chunks(sim::raycast::PACKET).enumerate() {
            let dirs: Vec<[f32; 3]> = packet.iter().map(|r| r.1).collect();
            let hits = bvh.cast_packet(packet[0].0, &dirs, f32::INFINITY);
            for (l, h) in hits.iter().take(packet.len()).enumerate() {
                t_hit[k * sim::raycast::PACKET + l] = h.map_or(f32::INFINITY, |h| h.t);
            }
        }
        times.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        for (k, (o, d)) in rays.iter().enumerate() {
            t_single[k] = bvh
                .cast(*o, *d, f32::INFINITY)
                .map_or(f32::INFINITY, |h| h.t);
        }
        single.push(t.elapsed().as_secs_f64());
    }
    // parry3d's TriMesh (its own BVH), the caster the virtual scanner uses.
    let parry_mesh = parry3d::shape::TriMesh::new(
        mesh.positions
            .iter()
            .map(|p| parry3d::math::Point::new(p[0], p[1], p[2]))
            .collect(),
        mesh.triangles.clone(),
    )?;
    let mut parry = Vec::new();
    for _ in 0..repeats.min(3) {
        use parry3d::query::RayCast;
        let t = Instant::now();
        let mut hits = 0usize;
        for (o, d) in &rays {
            let ray = parry3d::query::Ray::new(
                parry3d::math::Point::new(o[0], o[1], o[2]),
                parry3d::math::Vector::new(d[0], d[1], d[2]),
            );
            hits += parry_mesh.cast_local_ray(&ray, f32::MAX, false).is_some() as usize;
        }
        parry.push(t.elapsed().as_secs_f64());
        anyhow::ensure!(hits > 0);
    }
    parry.sort_by(f64::total_cmp);
    let median_parry = parry[parry.len() / 2];
    // Packets and single rays use different triangle tests, so a ray that
    // grazes a shared edge can slip through the crack in one of them (the
    // reconstructed meshes are not watertight everywhere); a handful in a
    // million is that, more is a bug.
    let disagree = t_hit
        .iter()
        .zip(&t_single)
        .filter(|(a, b)| !(a == b || (*a - *b).abs() <= 1e-4 * a.abs().max(1.0)))
        .count();
    anyhow::ensure!(
        disagree * 10_000 <= rays.len(),
        "packets and single rays disagree on {disagree} of {} rays",
        rays.len()
    );
    times.sort_by(f64::total_cmp);
    single.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    let median_single = single[single.len() / 2];
    let mut f = std::io::BufWriter::new(std::fs::File::create(out.join("mesh.bin"))?);
    for p in &mesh.positions {
        for v in p {
            f.write_all(&v.to_le_bytes())?;
        }
    }
    let mut f2 = std::io::BufWriter::new(std::fs::File::create(out.join("triangles.bin"))?);
    for t in &mesh.triangles {
        for v in t {
            f2.write_all(&v.to_le_bytes())?;
        }
    }
    let mut f3 = std::io::BufWriter::new(std::fs::File::create(out.join("rays.bin"))?);
    for (o, d) in &rays {
        for v in o.iter().chain(d) {
            f3.write_all(&v.to_le_bytes())?;
        }
    }
    let mut f4 = std::io::BufWriter::new(std::fs::File::create(out.join("ours_t.bin"))?);
    for v in &t_hit {
        f4.write_all(&v.to_le_bytes())?;
    }
    println!(
        "{}",
        serde_json::json!({
            "triangles": mesh.triangles.len(), "rays": rays.len(), "bvh_build_s": build_s,
            "median_s": median, "mrays_per_s": rays.len() as f64 / median / 1e6,
            "single_ray_mrays_per_s": rays.len() as f64 / median_single / 1e6,
            "parry_mrays_per_s": rays.len() as f64 / median_parry / 1e6,
            "hits": t_hit.iter().filter(|t| t.is_finite()).count(),
            "packet_single_disagree": disagree,
        })
    );
    Ok(())
}
