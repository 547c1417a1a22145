//! Landmarks against the truth rooms of virtual buildings: segmentation
//! precision/recall, centre errors and type accuracy, on truth meshes of
//! many seeds (types from a statistic over other seeds) and, given a scene
//! folder built by `scan2scene` with its truth folder, on the real pipeline.
//!
//! `--stats room_stats.json` types rooms with that statistic instead (e.g.
//! the pipeline's default, built from no virtual building).
//!
//! `cargo run --release -p landmarks --example landmarks_quality -- [--stats FILE] [SCENE TRUTH]`

use landmarks::auto::{self, AutoParams};
use landmarks::body::Body;
use landmarks::quality::{evaluate, truth_rooms, Quality};
use scene::room_stats::RoomStats;
use std::path::Path;

#[path = "../tests/common/mod.rs"]
mod common;

fn report(name: &str, q: &Quality) {
    let errs: Vec<f64> = q.matches.iter().filter_map(|m| m.centre_error).collect();
    let worst = errs.iter().cloned().fold(0.0, f64::max);
    println!(
        "{name:>8}: {} segments / {} rooms, precision {:.3}, recall {:.3} (over truth {:.3}), centres ≤ 0.5 m {}/{} (worst {:.2} m), types {}/{}",
        q.segments, q.truth_rooms, q.precision, q.recall, q.recall_over_truth, q.centres_within_half_metre, q.truth_rooms, worst, q.types_correct, q.truth_rooms
    );
}

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let stats = match args.iter().position(|a| a == "--stats") {
        Some(k) if k + 1 < args.len() => {
            let file = args.remove(k + 1);
            args.remove(k);
            let bytes = std::fs::read(&file).unwrap_or_else(|e| panic!("{file}: {e}"));
            RoomStats::parse(&bytes).unwrap_or_else(|e| panic!("{file}: {e}"))
        }
        Some(_) => panic!("--stats needs a file"),
        None => common::truth_stats(1000..1060),
    };
    let mut total = (0.0, 0.0, 0usize, 0usize, 0usize, 0usize);
    let seeds: Vec<u64> = (1..=24).collect();
    // (truth type, typed as) of every mistyped room, over all seeds.
    let mut confusions: std::collections::BTreeMap<(String, String), usize> = Default::default();
    for &seed in &seeds {
        let (q, _) = common::truth_quality(seed, 6 + (seed as usize % 5), &stats);
        report(&format!("seed {seed}"), &q);
        for m in &q.matches {
            let typed = m.room_type.clone().unwrap_or_else(|| "(no segment)".into());
            if typed != m.truth_type {
                *confusions.entry((m.truth_type.clone(), typed)).or_default() += 1;
            }
        }
        total.0 += q.precision;
        total.1 += q.recall;
        total.2 += q.centres_within_half_metre;
        total.3 += q.types_correct;
        total.4 += q.truth_rooms;
        total.5 += q.segments;
    }
    let k = seeds.len() as f64;
    println!(
        "{} seeds: mean precision {:.3}, mean recall {:.3}, centres ≤ 0.5 m {}/{}, types {}/{}",
        seeds.len(),
        total.0 / k,
        total.1 / k,
        total.2,
        total.4,
        total.3,
        total.4
    );
    for ((truth, typed), n) in &confusions {
        println!("  mistyped: {n} × {truth} as {typed}");
    }
    if let [scene, truth] = args.as_slice() {
        let auto::SceneInputs { mesh, objects, .. } =
            auto::read_inputs(Path::new(scene), None).unwrap();
        let r = auto::run(
            &mesh,
            &Body::default(),
            &objects,
            Some(&stats),
            &AutoParams::default(),
        )
        .unwrap();
        let truth: serde_json::Value =
            serde_json::from_slice(&std::fs::read(Path::new(truth).join("rooms.json")).unwrap())
                .unwrap();
        let q = evaluate(&r, &r.rooms, &truth_rooms(&truth).unwrap());
        report("sample", &q);
        for m in &q.matches {
            println!("  {m:?}");
        }
    }
}
