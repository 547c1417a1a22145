//! Shared by the quality test and example: virtual buildings' truth as
//! scenes, and a room statistic over other seeds' truth.
#![allow(dead_code)]

use landmarks::auto::{self, AutoParams, AutoResult};
use landmarks::body::Body;
use landmarks::quality::{evaluate, truth_rooms, Quality};
use scene::room_stats::RoomStats;
use scene::vocab;

/// P(category | room type) etc. from the truth of the buildings `seeds`
/// (what `roomstats` over those scenes would give).
pub fn truth_stats(seeds: std::ops::Range<u64>) -> RoomStats {
    let types: Vec<String> = vocab::room_types().map(String::from).collect();
    let cats: Vec<String> = scans::furniture::CATEGORIES
        .iter()
        .map(|(c, _)| c.to_string())
        .collect();
    let mut rooms: Vec<(String, Vec<String>)> = Vec::new();
    let n = seeds.end - seeds.start;
    for seed in seeds {
        rooms.extend(scans::truth_plan(seed, 6 + (seed as usize % 5)));
    }
    RoomStats::from_rooms(
        &types,
        &cats,
        rooms
            .iter()
            .map(|(t, c)| (t.as_str(), c.iter().map(String::as_str).collect())),
        n as usize,
        1.0,
    )
}

/// `mklandmarks auto` on the truth mesh of building `seed`, against its
/// truth rooms.
pub fn truth_quality(seed: u64, rooms: usize, stats: &RoomStats) -> (Quality, AutoResult) {
    let t = scans::truth_scene(seed, rooms);
    let objects = scene::objects::parse(t.objects.to_string().as_bytes()).unwrap();
    let r = auto::run(
        &t.mesh,
        &Body::default(),
        &objects,
        Some(stats),
        &AutoParams::default(),
    )
    .unwrap();
    let q = evaluate(&r, &r.rooms, &truth_rooms(&t.rooms).unwrap());
    (q, r)
}

/// A scene folder holding building `seed`'s truth mesh and objects (what
/// `scan2scene build` writes, without the reconstruction).
pub fn scene_folder(dir: &std::path::Path, seed: u64, rooms: usize) -> std::path::PathBuf {
    let t = scans::truth_scene(seed, rooms);
    let folder = dir.join(format!("scene{seed}"));
    std::fs::create_dir_all(&folder).unwrap();
    scene::glb::write_glb(&folder.join("mesh.glb"), &t.mesh).unwrap();
    scene::output::write_json(&folder.join("objects.json"), &t.objects).unwrap();
    folder
}
