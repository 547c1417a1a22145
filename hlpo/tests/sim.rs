//! The simulator against hand computations in a box room (moves, no
//! sliding, GPS/compass, planar depth, colour, semantics, habitat-lab's
//! SPL and SoftSPL), and on virtual buildings through `hlpo eval`: the
//! oracle/random acceptance pair, agreement with the dataset's geodesic
//! distances, determinism, recordings, bad input.

mod common;

use hlpo::dataset::{Episode, GoalObject};
use hlpo::scene::SimScene;
use hlpo::sensors::{CameraSpec, DepthSpec, SensorSuite};
use hlpo::sim::{yaw_quaternion, Action, Env, GoalField, SimConfig};
use std::f64::consts::FRAC_PI_2;
use std::path::Path;
use std::process::Command;
use std::sync::Arc;

fn room_env(dir: &Path, start: [f64; 3], yaw: f64, config: SimConfig) -> Env {
    let folder = common::box_room(dir);
    let scene = Arc::new(SimScene::load(&folder, &Default::default()).unwrap());
    // View points: a 0.3 m square of cells around (7.5, 2).
    let mut vps = Vec::new();
    for i in -3..=3 {
        for j in -3..=3 {
            vps.push([7.5 + 0.05 * i as f64, 0.0, 2.0 + 0.05 * j as f64]);
        }
    }
    let goals = [GoalObject {
        object_id: 7,
        category: "bed".into(),
        position: [9.0, 0.3, 2.0],
        view_points: vps,
    }];
    let field = Arc::new(GoalField::new(&scene, &goals, 0).unwrap());
    let episode = Episode {
        episode_id: "0".into(),
        scene_id: "room/room.glb".into(),
        start_position: start,
        start_rotation: yaw_quaternion(yaw),
        object_category: "bed".into(),
        geodesic_distance: None,
        goals: None,
    };
    Env::new(scene, Arc::new(config), episode, field, 3).unwrap()
}

#[test]
fn moves_gps_compass_and_habitats_measures_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    // Facing +X (yaw −90°), 5.15 m from the view points' near edge at 7.35.
    let mut env = room_env(
        dir.path(),
        [2.0, 0.0, 2.0],
        -FRAC_PI_2,
        SimConfig::default(),
    );
    assert!(
        (env.start_distance - 5.35).abs() < 0.05,
        "d0 {}",
        env.start_distance
    );
    for _ in 0..4 {
        env.step(Action::MoveForward);
    }
    assert!((env.position[0] - 3.0).abs() < 1e-9 && (env.position[2] - 2.0).abs() < 1e-9);
    assert!((env.path_length - 1.0).abs() < 1e-9);
    let o = env.observe();
    assert!(
        (o.gps[0] - 1.0).abs() < 1e-6 && o.gps[1].abs() < 1e-6,
        "{:?}",
        o.gps
    );
    assert!(o.compass.abs() < 1e-6);
    assert_eq!(o.objectgoal, 3);
    env.step(Action::TurnLeft);
    assert!((env.observe().compass - 30f32.to_radians()).abs() < 1e-6);
    env.step(Action::TurnRight);
    env.step(Action::Stop);
    assert!(env.done && env.stop_called);
    let r = env.result();
    assert_eq!(r.steps, 7, "habitat counts the stop as a step");
    assert_eq!(r.success, 0.0);
    assert_eq!(r.spl, 0.0);
    // SoftSPL = max(0, 1 − d/d0) · d0 / max(d0, path), d = d0 − 1 here.
    let want = (1.0 - r.distance_to_goal / r.start_distance) * r.start_distance
        / r.start_distance.max(1.0);
    assert!((r.soft_spl - want).abs() < 1e-12);
    assert!(
        (r.distance_to_goal - (r.start_distance - 1.0)).abs() < 0.03,
        "{}",
        r.distance_to_goal
    );
    // Steps after the end change nothing.
    env.step(Action::MoveForward);
    assert_eq!(env.result().steps, 7);
}

#[test]
fn a_blocked_step_is_a_collision_without_sliding() {
    let dir = tempfile::tempdir().unwrap();
    // 0.3 m from the wall at x = 0, facing it (yaw +90° faces −X): the
    // agent's 0.18 m radius leaves no room for a 0.25 m step.
    let mut env = room_env(dir.path(), [0.3, 0.0, 2.0], FRAC_PI_2, SimConfig::default());
    env.step(Action::MoveForward);
    assert_eq!(env.collisions, 1);
    assert!(env.last_collided);
    assert_eq!(env.position, [0.3, 0.0, 2.0]);
    assert_eq!(env.path_length, 0.0);
    // Turned along the wall (facing −Z... +Z is yaw 180°): free.
    env.step(Action::TurnLeft);
    env.step(Action::TurnLeft);
    env.step(Action::TurnLeft);
    env.step(Action::MoveForward);
    assert_eq!(env.collisions, 1);
    assert!((env.position[2] - 2.25).abs() < 1e-9, "{:?}", env.position);
}

#[test]
fn cameras_see_planar_depth_colours_and_instances() {
    let dir = tempfile::tempdir().unwrap();
    let camera = CameraSpec {
        width: 65,
        height: 49,
        hfov_deg: 60.0,
        position: [0.0, 0.88, 0.0],
    };
    let sensors = SensorSuite {
        depth: Some(DepthSpec {
            camera: camera.clone(),
            min_depth: 0.5,
            max_depth: 5.0,
            normalize: true,
        }),
        rgb: Some(camera.clone()),
        semantic: Some(camera),
    };
    let config = SimConfig {
        sensors,
        ..Default::default()
    };
    // 2 m from the wall x = 0, facing it: every pixel sees that wall (the
    // view spans ±1.15 m sideways and 0.01–1.75 m up there), and planar
    // depth is 2 m everywhere: (2 − 0.5) / 4.5 normalised.
    let env = room_env(dir.path(), [2.0, 0.0, 2.0], FRAC_PI_2, config.clone());
    let o = env.observe();
    let depth = o.depth.unwrap();
    assert_eq!(depth.len(), 65 * 49);
    for d in &depth {
        assert!((d - 1.5 / 4.5).abs() < 1e-4, "{d}");
    }
    // Wall colour (0.5, 0.25, 1.0) → (128, 64, 255); no instance there.
    assert!(o.rgb.unwrap().iter().all(|c| *c == [128, 64, 255]));
    assert!(o.semantic.unwrap().iter().all(|&s| s == 0));
    // Facing the bed from x = 7.5: the centre pixel sees it (instance
    // id 7 + 1), green, in the goal mask; the top row sees the far wall.
    let env = room_env(dir.path(), [7.5, 0.0, 2.0], -FRAC_PI_2, config);
    let o = env.observe();
    let (sem, rgb, mask) = (o.semantic.unwrap(), o.rgb.unwrap(), o.goal_mask.unwrap());
    let centre = 48 * 65 + 32; // bottom row, centre column: looks down at the bed
    assert_eq!(sem[centre], 8);
    assert_eq!(rgb[centre], [0, 255, 0]);
    assert!(mask[centre]);
    assert_eq!(sem[32], 0);
    assert!(!mask[32]);
    // The far wall is 2.5 m ahead: planar depth at the top row.
    assert!((o.depth.unwrap()[32] - 2.0 / 4.5).abs() < 1e-4);
}

#[test]
fn the_oracle_walks_straight_to_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    let mut env = room_env(
        dir.path(),
        [2.0, 0.0, 2.0],
        -FRAC_PI_2,
        SimConfig::default(),
    );
    let mut agent = hlpo::agents::make("oracle", 0, "0").unwrap();
    while !env.done {
        let o = env.observe();
        let a = agent.act(&env, &o);
        env.step(a);
    }
    let r = env.result();
    assert_eq!(r.success, 1.0);
    assert!(r.distance_to_goal < 0.1);
    // 22 steps of 0.25 m cover 5.5 m ≥ d0 = 5.35: SPL = 5.35 / 5.5.
    assert_eq!(r.steps, 23);
    assert!((r.spl - r.start_distance / 5.5).abs() < 1e-6, "{}", r.spl);
    assert_eq!(r.collisions, 0);
}

fn hlpo(args: &[&str], threads: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hlpo"))
        .args(args)
        .env("RAYON_NUM_THREADS", threads)
        .output()
        .unwrap()
}

#[test]
fn oracle_and_random_on_virtual_buildings() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4, 9], 40);
    let ds_s = ds.to_str().unwrap();
    let run = |out: &str, threads: &str| {
        let out = dir.path().join(out);
        let o = hlpo(
            &[
                "eval",
                "--dataset",
                ds_s,
                "--split",
                "val",
                "--agent",
                "oracle,random",
                "--seed",
                "1",
                "--json",
                "--out",
                out.to_str().unwrap(),
            ],
            threads,
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (
            serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap(),
            out,
        )
    };
    let (summary, out1) = run("out1", "2");
    let oracle = &summary[0];
    let random = &summary[1];
    assert_eq!(oracle["agent"], "oracle");
    assert_eq!(oracle["episodes"], 80);
    assert!(oracle["success"].as_f64().unwrap() >= 0.95, "{oracle}");
    assert!(oracle["spl"].as_f64().unwrap() >= 0.9, "{oracle}");
    assert!(random["success"].as_f64().unwrap() <= 0.05, "{random}");
    assert!(oracle["per_category"].as_object().unwrap().len() >= 5);
    // d0 at reset agrees with the geodesic distance mkepisodes recorded.
    let ds_reader = hlpo::dataset::Dataset::read(&ds, "val").unwrap();
    let rows: Vec<serde_json::Value> = std::fs::read_to_string(out1.join("episodes_oracle.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for (e, r) in ds_reader.episodes.iter().zip(&rows) {
        assert_eq!(r["episode_id"], e.episode_id.as_str());
        let d0 = r["start_distance"].as_f64().unwrap();
        let g = e.geodesic_distance.unwrap();
        assert!(
            (d0 - g).abs() < 0.15,
            "episode {}: d0 {d0} vs dataset {g}",
            e.episode_id
        );
    }
    // The same results whatever the thread count.
    let (again, out2) = run("out2", "1");
    assert_eq!(summary, again);
    for f in [
        "episodes_oracle.jsonl",
        "episodes_random.jsonl",
        "summary.json",
    ] {
        assert_eq!(
            std::fs::read(out1.join(f)).unwrap(),
            std::fs::read(out2.join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn recordings_are_mcap_with_every_topic_and_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4], 4);
    let rec = |name: &str| {
        let d = dir.path().join(name);
        let o = hlpo(
            &[
                "eval",
                "--dataset",
                ds.to_str().unwrap(),
                "--split",
                "val",
                "--agent",
                "oracle",
                "--episodes",
                "2",
                "--record",
                d.to_str().unwrap(),
            ],
            "2",
        );
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        d.join("oracle")
    };
    let a = rec("a");
    let b = rec("b");
    let mut files: Vec<_> = std::fs::read_dir(&a)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    files.sort();
    assert_eq!(
        files.len(),
        4,
        "{files:?}: one MCAP and one picture per episode"
    );
    for f in &files {
        let bytes = std::fs::read(a.join(f)).unwrap();
        assert_eq!(
            bytes,
            std::fs::read(b.join(f)).unwrap(),
            "{f:?} differs between runs"
        );
        if f.to_string_lossy().ends_with(".mcap") {
            assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
            let text = String::from_utf8_lossy(&bytes);
            for (topic, schema) in hlpo::record::TOPICS {
                assert!(
                    text.contains(topic) && text.contains(schema),
                    "{topic} missing"
                );
            }
        } else {
            assert_eq!(&bytes[..4], b"\x89PNG");
        }
    }
}

#[test]
fn bad_datasets_give_errors_or_counted_skips() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4], 6);
    let content = ds.join("val/content/house4.json.gz");
    let good = export::habitat::read_gz(&content).unwrap();
    let eval = |dataset: &Path, extra: &[&str]| {
        let mut args = vec![
            "eval",
            "--dataset",
            dataset.to_str().unwrap(),
            "--split",
            "val",
            "--json",
        ];
        args.extend_from_slice(extra);
        if !extra.contains(&"--agent") {
            args.extend_from_slice(&["--agent", "oracle"]);
        }
        hlpo(&args, "2")
    };
    // An unknown category and a start inside a wall are counted skips.
    let mut v = good.clone();
    v["episodes"][0]["object_category"] = "unicorn".into();
    v["episodes"][1]["start_position"] = serde_json::json!([-50.0, 0.0, -50.0]);
    export::habitat::write_gz(&content, &v).unwrap();
    let o = eval(&ds, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(s["episodes"], 4);
    assert_eq!(s["skipped"]["unknown category"], 1);
    assert_eq!(s["skipped"]["start not navigable"], 1);
    // Every episode bad: an error, not an empty success.
    let mut v = good.clone();
    for e in v["episodes"].as_array_mut().unwrap() {
        e["object_category"] = "unicorn".into();
    }
    export::habitat::write_gz(&content, &v).unwrap();
    let o = eval(&ds, &[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no episode could be run"));
    // A missing scene names the path it looked for.
    let mut v = good.clone();
    for e in v["episodes"].as_array_mut().unwrap() {
        e["scene_id"] = "nowhere/nothing.glb".into();
    }
    export::habitat::write_gz(&content, &v).unwrap();
    let o = eval(&ds, &[]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("nowhere/nothing.glb") && err.contains("missing"),
        "{err}"
    );
    // Not gzip: the file is named.
    std::fs::write(&content, b"{}").unwrap();
    let o = eval(&ds, &[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("house4.json.gz"));
    // An unknown agent.
    export::habitat::write_gz(&content, &good).unwrap();
    let o = eval(&ds, &["--agent", "telepathy"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("unknown agent `telepathy`"));
    // The real HM3D v2 fixture (export's, MIT) reads, but its scenes are
    // not here: a clear error naming the first one.
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../export/tests/fixtures/habitat/objectnav_hm3d_v2_val_mini");
    let hm3d = dir.path().join("hm3d");
    std::fs::create_dir_all(hm3d.join("val_mini/content")).unwrap();
    std::fs::copy(
        fixture.join("val_mini.json.gz"),
        hm3d.join("val_mini/val_mini.json.gz"),
    )
    .unwrap();
    std::fs::copy(
        fixture.join("content/TEEsavR23oF.json.gz"),
        hm3d.join("val_mini/content/TEEsavR23oF.json.gz"),
    )
    .unwrap();
    let d = hlpo::dataset::Dataset::read(&hm3d, "val_mini").unwrap();
    assert_eq!(d.episodes.len(), 15);
    assert!(
        d.goals
            .keys()
            .all(|k| k.starts_with("TEEsavR23oF.basis.glb_")),
        "{:?}",
        d.goals.keys()
    );
    assert!(d.episodes.iter().all(|e| e.goals.is_some()));
    let o = hlpo(
        &[
            "eval",
            "--dataset",
            hm3d.to_str().unwrap(),
            "--split",
            "val_mini",
            "--agent",
            "oracle",
        ],
        "2",
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("TEEsavR23oF.basis.glb") && err.contains("is missing"),
        "{err}"
    );
}
