//! The data for the paper's Table 1 on our scenes: a room statistic from
//! the truth of training buildings, held-out buildings made into scene
//! folders (truth mesh + objects), their landmarks found and typed by
//! `mklandmarks auto`'s library with that statistic, and an ObjectNav
//! split `test` of episodes with geodesic ≥ 5 m (`bench/table1.sh` runs
//! `hlpo eval` on it).
//!
//! `cargo run --release -p hlpo --example table1_data -- OUT [SCENES] [EPISODES_PER_SCENE] [FIRST_SEED] [SPLIT]`
//!
//! The held-out buildings are seeds 1…SCENES, split `test`; a first seed
//! and split name make other buildings the same way (training buildings
//! for the skills: seeds 2000 and up, disjoint from every evaluation and
//! from the statistic's 1000…1059).

use scene::room_stats::RoomStats;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        a.len() >= 2,
        "usage: table1_data OUT [SCENES] [EPISODES_PER_SCENE] [FIRST_SEED] [SPLIT]"
    );
    let out = Path::new(&a[1]);
    let scenes: u64 = a.get(2).map_or(Ok(5), |s| s.parse())?;
    let per_scene: usize = a.get(3).map_or(Ok(24), |s| s.parse())?;
    let first: u64 = a.get(4).map_or(Ok(1), |s| s.parse())?;
    let split = a.get(5).map_or("test", String::as_str);
    anyhow::ensure!(
        !(first..first + scenes).any(|s| (1000..1060).contains(&s)),
        "seeds {first}… overlap the statistic's training buildings 1000…1059"
    );
    std::fs::create_dir_all(out)?;
    // Training: the truth of 60 other buildings (seeds 1000…1059).
    let types: Vec<String> = scene::vocab::room_types().map(String::from).collect();
    let cats: Vec<String> = scene::vocab::OBJECTNAV_CATEGORIES
        .iter()
        .map(|(c, _)| c.to_string())
        .collect();
    let mut rooms: Vec<(String, Vec<String>)> = Vec::new();
    for seed in 1000..1060u64 {
        rooms.extend(scans::truth_plan(seed, 6 + (seed as usize % 5)));
    }
    let stats = RoomStats::from_rooms(
        &types,
        &cats,
        rooms
            .iter()
            .map(|(t, c)| (t.as_str(), c.iter().map(String::as_str).collect())),
        60,
        1.0,
    );
    scene::output::write_json(&out.join("room_stats.json"), &serde_json::to_value(&stats)?)?;
    // Held out (by default): buildings 1…SCENES, 8 rooms each.
    let agent = landmarks::body::Body::default();
    let ds = out.join("ds");
    let mut total = 0;
    for seed in first..first + scenes {
        let t = scans::truth_scene(seed, 8);
        let folder = out.join(format!("house{seed}"));
        std::fs::create_dir_all(&folder)?;
        scene::glb::write_glb(&folder.join("house.glb"), &t.mesh).map_err(anyhow::Error::msg)?;
        scene::output::write_json(&folder.join("objects.json"), &t.objects)?;
        let objs = landmarks::auto::read_objects(&folder.join("objects.json"))?;
        let result =
            landmarks::auto::run(&t.mesh, &agent, &objs, Some(&stats), &Default::default())?;
        let mut marks = landmarks::file::Landmarks::default();
        marks.merge_auto(
            result.rooms.clone(),
            result.levels.clone(),
            serde_json::json!({"tool": "table1_data"}),
        );
        marks.write(&folder.join(landmarks::file::FILE_NAME))?;
        let input = export::read_scene(&folder, None)?;
        let params = export::EpisodeParams {
            episodes_per_scene: per_scene,
            min_geodesic: 5.0,
            max_geodesic: 30.0,
            seed: 11,
        };
        let (content, report) = export::scene_content(&input, &params)?;
        total += report.episodes;
        export::habitat::write_gz(
            &ds.join(split)
                .join("content")
                .join(format!("{}.json.gz", input.name)),
            &content,
        )?;
        eprintln!(
            "house{seed}: {} rooms, {} episodes",
            marks.rooms.len(),
            report.episodes
        );
    }
    export::habitat::write_gz(
        &ds.join(split).join(format!("{split}.json.gz")),
        &export::habitat::split_file(),
    )?;
    println!(
        "{}",
        serde_json::json!({"scenes": scenes, "episodes": total, "dataset": ds, "room_stats": out.join("room_stats.json")})
    );
    Ok(())
}
