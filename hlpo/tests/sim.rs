//! The simulator against hand computations in a box room (moves, no
//! sliding, GPS/compass, planar depth, colour, semantics, habitat-lab's
//! SPL and SoftSPL), and on virtual buildings through `hlpo eval`: the
//! oracle/random acceptance pair, agreement with the dataset's geodesic
//! distances, determinism, recordings, bad input.

mod common;

use export::yaw_rotation;
use sim::dataset::{Episode, GoalObject};
use sim::env::{Action, Env, GoalField, SimConfig};
use sim::sensors::{CameraSpec, DepthSpec, SensorSuite};
use sim::world::SimScene;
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
        start_rotation: yaw_rotation(yaw),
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

/// A step that leaves the pose as it was sees the frames it saw (kept, not
/// rendered again): the same as a fresh render from that pose; a turn
/// renders anew.
#[test]
fn a_blocked_step_sees_what_a_fresh_render_sees() {
    let dir = tempfile::tempdir().unwrap();
    let config = SimConfig {
        sensors: SensorSuite::objectnav(64, 48, 0.88),
        ..Default::default()
    };
    let mut env = room_env(dir.path(), [0.3, 0.0, 2.0], FRAC_PI_2, config);
    let fresh = |env: &Env| {
        sim::sensors::observe(
            &env.scene,
            &env.config.sensors,
            env.position,
            env.yaw,
            env.pitch,
            &env.episode.object_category,
        )
    };
    let same = |a: &sim::sensors::Observation, b: &sim::sensors::Observation| {
        a.depth == b.depth
            && a.rgb == b.rgb
            && a.semantic == b.semantic
            && a.goal_mask == b.goal_mask
    };
    let before = env.observe();
    assert!(before.depth.is_some() && before.rgb.is_some() && before.semantic.is_some());
    env.step(Action::MoveForward);
    assert!(env.last_collided);
    let blocked = env.observe();
    assert!(same(&blocked, &fresh(&env)) && same(&blocked, &before));
    env.step(Action::TurnLeft);
    let turned = env.observe();
    assert!(same(&turned, &fresh(&env)));
    assert!(!same(&turned, &before), "a turn sees something else");
}

/// A 60° camera at habitat's 0.88 m, every pixel.
fn box_room_camera(width: usize, height: usize) -> CameraSpec {
    CameraSpec {
        width,
        height,
        hfov_deg: 60.0,
        position: [0.0, 0.88, 0.0],
        stride: 1,
        resampled_to: Vec::new(),
    }
}

#[test]
fn cameras_see_planar_depth_colours_and_instances() {
    let dir = tempfile::tempdir().unwrap();
    let camera = box_room_camera(65, 49);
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
fn strided_cameras_render_the_same_bits_at_their_pixels() {
    let dir = tempfile::tempdir().unwrap();
    let full = SensorSuite::objectnav(65, 49, 0.88);
    let mut strided = full.clone();
    for cam in strided.cameras_mut() {
        cam.stride = 2;
    }
    assert!(strided.strided() && !full.strided());
    assert_eq!(strided.every_pixel(), full);
    // Facing the bed from x = 7.5: bed, floor and the far wall in view.
    let at = |sensors: &SensorSuite, noise| {
        let config = SimConfig {
            sensors: sensors.clone(),
            semantic_noise: noise,
            ..Default::default()
        };
        room_env(dir.path(), [7.5, 0.0, 2.0], -FRAC_PI_2, config).observe()
    };
    let (a, b) = (at(&full, None), at(&strided, None));
    let (da, db) = (a.depth.unwrap(), b.depth.unwrap());
    let (sa, sb) = (a.semantic.unwrap(), b.semantic.unwrap());
    let (ma, mb) = (a.goal_mask.unwrap(), b.goal_mask.unwrap());
    let (ra, rb) = (a.rgb.unwrap(), b.rgb.unwrap());
    let mut rendered = 0;
    for j in 0..49 {
        for i in 0..65 {
            let k = j * 65 + i;
            if i % 2 == 0 && j % 2 == 0 {
                assert_eq!(da[k].to_bits(), db[k].to_bits(), "depth at ({i}, {j})");
                assert_eq!((sa[k], ma[k], ra[k]), (sb[k], mb[k], rb[k]), "({i}, {j})");
                rendered += 1;
            } else {
                // Not rendered: no hit (depth clipped to its minimum).
                assert_eq!((db[k], sb[k], mb[k], rb[k]), (0.0, 0, false, [0, 0, 0]));
            }
        }
    }
    assert_eq!(rendered, 33 * 25);
    assert!(ma.iter().any(|&m| m), "the bed must be in view");
    // The trained agents' cameras: the stride's pixels and each policy's
    // nearest-neighbour resample, (2k + 1)·from / (2·to) rounded down, in
    // integers here.
    let sizes = [[40, 30], [32, 24]];
    let mut resampled = strided.clone();
    for cam in resampled.cameras_mut() {
        cam.resampled_to = sizes.to_vec();
    }
    let picks = |k: usize, from: usize, to: usize| (2 * k + 1) * from / (2 * to);
    let mut wanted = vec![false; 65 * 49];
    for [tw, th] in sizes {
        for j in 0..th {
            for i in 0..tw {
                wanted[picks(j, 49, th) * 65 + picks(i, 65, tw)] = true;
            }
        }
    }
    let c = at(&resampled, None);
    let (dc, sc, mc, rc) = (
        c.depth.unwrap(),
        c.semantic.unwrap(),
        c.goal_mask.unwrap(),
        c.rgb.unwrap(),
    );
    let mut off_grid = 0;
    for j in 0..49 {
        for i in 0..65 {
            let k = j * 65 + i;
            if wanted[k] || (i % 2 == 0 && j % 2 == 0) {
                assert_eq!(da[k].to_bits(), dc[k].to_bits(), "depth at ({i}, {j})");
                assert_eq!((sa[k], ma[k], ra[k]), (sc[k], mc[k], rc[k]), "({i}, {j})");
                off_grid += (i % 2 != 0 || j % 2 != 0) as usize;
            } else {
                assert_eq!((dc[k], sc[k], mc[k], rc[k]), (0.0, 0, false, [0, 0, 0]));
            }
        }
    }
    assert!(
        off_grid > 100,
        "{off_grid} resampled pixels off the stride's grid"
    );
    // The noise reads whole frames: with it, strided cameras render all.
    let noise = Some(sim::noise::SemanticNoise::default());
    let (a, b) = (at(&full, noise.clone()), at(&strided, noise));
    assert_eq!(a.depth, b.depth);
    assert_eq!(a.goal_mask, b.goal_mask);
}

#[test]
fn the_classical_agents_act_the_same_on_strided_and_whole_frames() {
    // The classical map reads every second pixel, so its agents ask for
    // stride-2 cameras: the same episode with whole frames must give the
    // same actions, step for step.
    let dir = tempfile::tempdir().unwrap();
    for name in ["planning", "hlpo-plan"] {
        let run = |whole: bool| {
            let mut agent = agents::registry::make(name, 0, "0", &Default::default()).unwrap();
            let sensors = agent.sensors();
            assert!(sensors.strided(), "{name} renders what its map reads");
            let config = SimConfig {
                sensors: if whole {
                    sensors.every_pixel()
                } else {
                    sensors
                },
                ..Default::default()
            };
            let mut env = room_env(dir.path(), [2.0, 0.0, 2.5], 0.3, config);
            let mut actions = Vec::new();
            while !env.done {
                let o = env.observe();
                let a = agent.act(&env, &o);
                actions.push(a);
                env.step(a);
            }
            (actions, env.result().success)
        };
        let (strided, whole) = (run(false), run(true));
        assert!(strided.0.len() > 10, "{name}: {} steps", strided.0.len());
        assert_eq!(strided, whole, "{name}");
    }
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
    let mut agent = agents::registry::make("oracle", 0, "0", &Default::default()).unwrap();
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
    let ds_reader = sim::dataset::Dataset::read(&ds, "val").unwrap();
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
            for (topic, schema) in sim::record::TOPICS {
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
    let d = sim::dataset::Dataset::read(&hm3d, "val_mini").unwrap();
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

#[test]
fn the_agent_map_sees_the_wall_ahead_and_the_floor_before_it() {
    use agents::mapping::{AgentMap, MapPose, FREE, OBSTACLE};
    let dir = tempfile::tempdir().unwrap();
    let config = SimConfig {
        sensors: SensorSuite::objectnav(128, 96, 0.88),
        ..Default::default()
    };
    // 2 m from the wall x = 0, facing it (yaw +90°).
    let env = room_env(dir.path(), [2.0, 0.0, 2.0], FRAC_PI_2, config);
    let o = env.observe();
    let mut m = AgentMap::new(Default::default());
    let spec = env.config.sensors.depth.clone().unwrap();
    m.update(&o, &spec, 0.88, MapPose::from_obs(&o));
    // Start frame: forward is b. The wall is 2 m ahead, the floor between.
    let at = |a: f64, b: f64| m.state[m.cell_of([a, b]).unwrap()];
    let wall: Vec<u8> = (0..5).map(|k| at(0.0, 1.95 + 0.025 * k as f64)).collect();
    assert!(wall.contains(&OBSTACLE), "{wall:?}");
    assert_eq!(at(0.0, 1.0), FREE);
    assert_eq!(at(0.3, 1.5), FREE);
    // Nothing is known behind the wall.
    assert_eq!(at(0.0, 2.5), agents::mapping::UNKNOWN);
}

#[test]
fn the_noise_model_misses_erodes_and_invents_by_its_rates() {
    use sim::noise::{frame_rng, SemanticNoise};
    let dir = tempfile::tempdir().unwrap();
    let folder = common::box_room(dir.path());
    let scene = SimScene::load(&folder, &Default::default()).unwrap();
    // A 7 × 7 frame: the bed (instance 8) as a 5 × 5 block in the middle.
    let w = 7;
    let mut sem = vec![0u32; 49];
    for j in 1..6 {
        for i in 1..6 {
            sem[j * w + i] = 8;
        }
    }
    let mask: Vec<bool> = sem.iter().map(|&s| s == 8).collect();
    let none = SemanticNoise {
        miss: 0.0,
        false_positive: 0.0,
        blob_px: 0,
        erode_px: 0,
        confusion: 0.0,
    };
    let mut rng = frame_rng(1, "e", 0);
    assert_eq!(
        none.apply(&scene, &sem, &mask, w, "bed", "e", 1, &mut rng),
        mask
    );
    // Erosion by one pixel leaves the inner 3 × 3.
    let erode = SemanticNoise {
        erode_px: 1,
        ..none.clone()
    };
    let out = erode.apply(&scene, &sem, &mask, w, "bed", "e", 1, &mut rng);
    assert_eq!(out.iter().filter(|&&m| m).count(), 9);
    assert!(out[3 * w + 3] && !out[w + 1]);
    // Always missed: nothing left.
    let miss = SemanticNoise {
        miss: 1.0,
        ..none.clone()
    };
    assert!(miss
        .apply(&scene, &sem, &mask, w, "bed", "e", 1, &mut rng)
        .iter()
        .all(|&m| !m));
    // Confusion: looking for a chair, the bed is taken for one for the
    // whole episode at rate 1, never at rate 0.
    let nothing = vec![false; 49];
    let confused = SemanticNoise {
        confusion: 1.0,
        ..none.clone()
    };
    assert_eq!(
        confused.apply(&scene, &sem, &nothing, w, "chair", "e", 1, &mut rng),
        mask
    );
    assert!(none
        .apply(&scene, &sem, &nothing, w, "chair", "e", 1, &mut rng)
        .iter()
        .all(|&m| !m));
    // The miss rate holds over many frames (0.3 ± 0.05 of 2,000).
    let noisy = SemanticNoise { miss: 0.3, ..none };
    let missed = (0..2000)
        .filter(|&k| {
            let mut r = frame_rng(7, "e", k);
            noisy
                .apply(&scene, &sem, &mask, w, "bed", "e", 7, &mut r)
                .iter()
                .all(|&m| !m)
        })
        .count();
    assert!((missed as f64 / 2000.0 - 0.3).abs() < 0.05, "{missed}");
}

#[test]
fn hlpo_agents_see_the_goal_and_stop_beside_it() {
    let dir = tempfile::tempdir().unwrap();
    let config = SimConfig {
        sensors: agents::controller::Hlpo::new(
            agents::controller::Variant::Plan,
            None,
            Default::default(),
        )
        .sensors_for_test(),
        ..Default::default()
    };
    // Facing away from the bed (−X) at x = 5: the look-around finds it.
    for name in ["hlpo-plan", "planning"] {
        let mut env = room_env(dir.path(), [5.0, 0.0, 2.0], FRAC_PI_2, config.clone());
        let mut agent = agents::registry::make(name, 0, "0", &Default::default()).unwrap();
        let mut log = Vec::new();
        while !env.done {
            let o = env.observe();
            let a = agent.act(&env, &o);
            log.extend(agent.decisions());
            env.step(a);
        }
        assert!(env.stop_called, "{name}: {log:?}");
        assert!(
            log.iter().any(|d| d.contains("bed seen")),
            "{name}: {log:?}"
        );
        // Stopped beside the bed box (x ≥ 8.5, z 1.5–2.5), within 1 m.
        let p = env.position;
        let dx = (8.5 - p[0]).max(p[0] - 9.5).max(0.0);
        let dz = (1.5 - p[2]).max(p[2] - 2.5).max(0.0);
        assert!(dx.hypot(dz) < 1.0, "{name} stopped at {p:?}: {log:?}");
        assert!(env.steps < 100, "{name}: {} steps", env.steps);
    }
}

#[test]
fn the_report_has_the_papers_table_with_both_semantic_columns() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4], 4);
    // Both semantic modes of two agents into `out` on `threads` threads.
    let report = |out: &std::path::Path, threads: &str| {
        hlpo(
            &[
                "eval",
                "--dataset",
                ds.to_str().unwrap(),
                "--split",
                "val",
                "--agent",
                "hlpo-plan,planning",
                "--semantic",
                "gt,noisy",
                "--out",
                out.to_str().unwrap(),
                "--episodes",
                "2",
                "--json",
            ],
            threads,
        )
    };
    let out = dir.path().join("report");
    let o = report(&out, "2");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(out.join("results.json")).unwrap()).unwrap();
    let keys: Vec<(String, String)> = rows
        .iter()
        .map(|r| {
            (
                r["agent"].as_str().unwrap().into(),
                r["semantic"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert_eq!(
        keys,
        [
            ("hlpo-plan", "gt"),
            ("planning", "gt"),
            ("hlpo-plan", "noisy"),
            ("planning", "noisy")
        ]
        .map(|(a, b)| (a.to_string(), b.to_string()))
    );
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    assert!(
        md.contains("| Method | GT semantic | Noisy semantic |"),
        "{md}"
    );
    let r = &rows[0];
    let line = format!(
        "| hlpo-plan | {:.3} / {:.3} / {:.3} |",
        r["success"].as_f64().unwrap(),
        r["soft_spl"].as_f64().unwrap(),
        r["spl"].as_f64().unwrap()
    );
    assert!(md.contains(&line), "{line} not in {md}");
    // The same rows (decisions included) on one thread.
    let out1 = dir.path().join("report1");
    let o = report(&out1, "1");
    assert!(o.status.success());
    for f in [
        "episodes_hlpo-plan.jsonl",
        "episodes_planning-noisy.jsonl",
        "results.md",
    ] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(out1.join(f)).unwrap(),
            "{f}"
        );
    }
    // Decisions are logged per episode.
    let first = std::fs::read_to_string(out.join("episodes_hlpo-plan.jsonl")).unwrap();
    let row: serde_json::Value = serde_json::from_str(first.lines().next().unwrap()).unwrap();
    assert!(row["decisions"].as_array().is_some_and(|d| !d.is_empty()));
}

/// The semantic mode of each row of `out/results.json`, in order.
fn semantic_modes(out: &Path) -> Vec<String> {
    let rows: Vec<serde_json::Value> =
        serde_json::from_slice(&std::fs::read(out.join("results.json")).unwrap()).unwrap();
    rows.iter()
        .map(|r| r["semantic"].as_str().unwrap().to_string())
        .collect()
}

/// A segmenter that knows one colour: the box room's bed is green.
struct GreenIsBed([usize; 2]);

impl sim::segment::Segmenter for GreenIsBed {
    fn input_size(&self) -> [usize; 2] {
        self.0
    }
    fn classify(&self, rgb: &[[u8; 3]]) -> Vec<u8> {
        let bed = sim::segment::class_of("bed").unwrap();
        rgb.iter()
            .map(|&c| if c == [0, 255, 0] { bed } else { 0 })
            .collect()
    }
}

#[test]
fn a_segmenter_gives_the_goal_mask_from_the_rgb_frame() {
    let dir = tempfile::tempdir().unwrap();
    let camera = box_room_camera(64, 48);
    let sensors = SensorSuite {
        depth: None,
        rgb: None,
        semantic: Some(camera),
    };
    let gt = SimConfig {
        sensors,
        ..Default::default()
    };
    let with = |size: [usize; 2]| SimConfig {
        segmenter: Some(sim::segment::SegmenterHandle(Arc::new(GreenIsBed(size)))),
        ..gt.clone()
    };
    // Facing the bed: only the bed is green, so a segmenter at the
    // camera's size marks exactly the semantic camera's goal pixels.
    let at_bed = |config: SimConfig| {
        room_env(dir.path(), [7.5, 0.0, 2.0], -FRAC_PI_2, config)
            .observe()
            .goal_mask
            .unwrap()
    };
    let truth = at_bed(gt.clone());
    assert!(truth.iter().filter(|&&m| m).count() > 100);
    assert_eq!(at_bed(with([64, 48])), truth);
    // At half the size each mask pixel reads its 2 × 2 block's class:
    // the mask differs from the truth only on the bed's outline.
    let half = at_bed(with([32, 24]));
    assert_eq!(half.len(), 64 * 48);
    let differ = half.iter().zip(&truth).filter(|(a, b)| a != b).count();
    assert!(
        differ > 0 && differ < truth.iter().filter(|&&m| m).count() / 4,
        "{differ}"
    );
    // Facing the wall: no green, no goal.
    let wall = room_env(dir.path(), [2.0, 0.0, 2.0], FRAC_PI_2, with([64, 48]));
    assert!(wall.observe().goal_mask.unwrap().iter().all(|&m| !m));
    // The same rule as an ONNX model run by tract (2g − r − b > 1.5 is
    // bed, NHWC input, its own ArgMax): the semantic camera's mask again.
    let onnx = onnx_model_at(dir.path(), 64, 48);
    let seg = onnx_segmenter::OnnxSegmenter::load(&onnx).unwrap();
    let config = SimConfig {
        segmenter: Some(sim::segment::SegmenterHandle(Arc::new(seg))),
        ..gt.clone()
    };
    assert_eq!(at_bed(config.clone()), truth);
    let wall = room_env(dir.path(), [2.0, 0.0, 2.0], FRAC_PI_2, config);
    assert!(wall.observe().goal_mask.unwrap().iter().all(|&m| !m));
}

/// A depth "network" that reads depth off the box room's colours: the
/// wall (128, 64, 255) at 2 m, the green bed at 1 m, anything else 9 m.
struct DepthFromColour([usize; 2]);

impl sim::segment::DepthEstimator for DepthFromColour {
    fn input_size(&self) -> [usize; 2] {
        self.0
    }
    fn hfov_deg(&self) -> f64 {
        60.0
    }
    fn estimate(&self, rgb: &[[u8; 3]]) -> Vec<f32> {
        assert_eq!(rgb.len(), self.0[0] * self.0[1], "a frame of its size");
        rgb.iter()
            .map(|&c| match c {
                [128, 64, 255] => 2.0,
                [0, 255, 0] => 1.0,
                _ => 9.0,
            })
            .collect()
    }
}

#[test]
fn a_depth_estimator_gives_the_depth_frame_from_the_rgb_frame() {
    let dir = tempfile::tempdir().unwrap();
    let camera = box_room_camera(64, 48);
    let sensors = SensorSuite {
        depth: Some(DepthSpec {
            camera,
            min_depth: 0.5,
            max_depth: 5.0,
            normalize: true,
        }),
        rgb: None,
        semantic: None,
    };
    let gt = SimConfig {
        sensors,
        ..Default::default()
    };
    let with = |size: [usize; 2]| SimConfig {
        depth_estimator: Some(sim::segment::DepthEstimatorHandle(Arc::new(
            DepthFromColour(size),
        ))),
        ..gt.clone()
    };
    let depth_at = |config: SimConfig, position: [f64; 3], yaw: f64| {
        room_env(dir.path(), position, yaw, config)
            .observe()
            .depth
            .unwrap()
    };
    // 2 m from the wall, facing it: the estimate is the camera's (2 m,
    // (2 − 0.5) / 4.5 normalised) on every pixel, at any input size.
    let camera = depth_at(gt.clone(), [2.0, 0.0, 2.0], FRAC_PI_2);
    for size in [[64, 48], [16, 12]] {
        let est = depth_at(with(size), [2.0, 0.0, 2.0], FRAC_PI_2);
        assert_eq!(est.len(), 64 * 48);
        for (a, b) in est.iter().zip(&camera) {
            assert!((a - 1.5 / 4.5).abs() < 1e-6 && (b - 1.5 / 4.5).abs() < 1e-4);
        }
    }
    // Facing the bed: its pixels read 1 m ((1 − 0.5) / 4.5), the floor's
    // 9 m clipped to 5 (1.0), exactly where the RGB frame shows them.
    let est = depth_at(with([64, 48]), [7.5, 0.0, 2.0], -FRAC_PI_2);
    let rgb = room_env(
        dir.path(),
        [7.5, 0.0, 2.0],
        -FRAC_PI_2,
        SimConfig {
            sensors: SensorSuite {
                rgb: Some(box_room_camera(64, 48)),
                ..Default::default()
            },
            ..Default::default()
        },
    )
    .observe()
    .rgb
    .unwrap();
    let bed = rgb.iter().filter(|&&c| c == [0, 255, 0]).count();
    assert!(bed > 100);
    for (d, c) in est.iter().zip(&rgb) {
        let want = match c {
            [128, 64, 255] => 1.5 / 4.5,
            [0, 255, 0] => 0.5 / 4.5,
            _ => 1.0,
        };
        assert!((d - want).abs() < 1e-6, "{c:?}: {d}");
    }
}

/// onnx-segmenter's green-is-bed test model in `dir`, its JSON at
/// `width × height`.
fn onnx_model_at(dir: &Path, width: usize, height: usize) -> std::path::PathBuf {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("../onnx-segmenter/tests/fixtures");
    let model = dir.join("green_bed.onnx");
    std::fs::copy(fixtures.join("green_bed_nhwc.onnx"), &model).unwrap();
    let json = format!(
        r#"{{"input": {{"width": {width}, "height": {height}, "layout": "nhwc"}}, "classes": ["background", "bed"]}}"#
    );
    std::fs::write(dir.join("green_bed.json"), json).unwrap();
    model
}

#[test]
fn an_onnx_segmenter_is_the_learned_semantic_column() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(&dir.path().join("ds"), &[5], 2);
    let model = onnx_model_at(dir.path(), 48, 36);
    let (ds_s, model_s) = (ds.to_str().unwrap(), model.to_str().unwrap());
    let eval = |semantic: &str, out: &Path| {
        hlpo(
            &[
                "eval",
                "--dataset",
                ds_s,
                "--split",
                "val",
                "--agent",
                "planning",
                "--semantic",
                semantic,
                "--segmenter",
                model_s,
                "--episodes",
                "2",
                "--out",
                out.to_str().unwrap(),
            ],
            "2",
        )
    };
    let out = dir.path().join("report");
    let o = eval("gt,learned", &out);
    common::ok(o, "hlpo eval --segmenter MODEL.onnx");
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    let sha = scene::checksums::sha256_hex(&std::fs::read(&model).unwrap());
    let json_sha =
        scene::checksums::sha256_hex(&std::fs::read(dir.path().join("green_bed.json")).unwrap());
    assert!(
        // No noisy column where the noise model did not run.
        md.contains("| Method | GT semantic | Learned semantic |\n")
            && md.contains(&format!(
                "| segmenter | - | RGB 48 × 36 (ONNX, 2 classes; JSON SHA-256 {}) | --segmenter | `{sha}` |",
                &json_sha[..16]
            )),
        "{md}"
    );
    let modes = semantic_modes(&out);
    assert_eq!(modes, ["gt", "learned"]);
    // A confidence needs logits: an ONNX model's scores may be anything.
    let o = hlpo(
        &[
            "eval",
            "--dataset",
            ds_s,
            "--split",
            "val",
            "--agent",
            "planning",
            "--semantic",
            "learned",
            "--segmenter",
            model_s,
            "--segmenter-confidence",
            "0.5",
        ],
        "2",
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("--segmenter-confidence is for a `hlpo train segmenter` run"),
        "{err}"
    );
    // A JSON that contradicts the model: refused before any episode.
    std::fs::write(
        dir.path().join("green_bed.json"),
        r#"{"input": {"width": 48, "height": 36, "layout": "nchw"}, "classes": ["background", "bed"]}"#,
    )
    .unwrap();
    let out2 = dir.path().join("report2");
    let o = eval("learned", &out2);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("but its JSON says 1 × 3 × 36 × 48"),
        "{err}"
    );
    assert!(!out2.exists());
}

#[test]
fn a_trained_depth_network_is_every_agents_depth() {
    let dir = tempfile::tempdir().unwrap();
    let train_ds = common::virtual_dataset(&dir.path().join("train"), &[4], 4);
    let held_out = common::virtual_dataset(&dir.path().join("held"), &[5], 2);
    let run = dir.path().join("depth");
    let path = |p: &Path| p.to_str().unwrap().to_string();
    let (train_s, held_s, run_s) = (path(&train_ds), path(&held_out), path(&run));
    let trained = hlpo(
        &[
            "train",
            "depth",
            "--dataset",
            &train_s,
            "--split",
            "val",
            "--held-out",
            &held_s,
            "--epochs",
            "1",
            "--out",
            &run_s,
        ],
        "2",
    );
    common::ok(trained, "hlpo train depth");
    let scores: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("scores.json")).unwrap()).unwrap();
    assert!(scores["pixels"].as_u64().unwrap() > 0, "{scores}");
    let abs_rel = scores["abs_rel"].as_f64().unwrap();
    assert!(abs_rel > 0.0 && abs_rel < 2.0, "{scores}");
    let eval = |extra: &[&str], out: Option<&Path>, threads: &str| {
        let mut args = vec![
            "eval",
            "--dataset",
            &held_s,
            "--split",
            "val",
            "--agent",
            "planning",
            "--episodes",
            "2",
        ];
        args.extend(extra);
        let out_s = out.map(path);
        if let Some(o) = &out_s {
            args.extend(["--out", o.as_str()]);
        }
        hlpo(&args, threads)
    };
    let learned = ["--depth", "learned", "--depth-net", run_s.as_str()];
    let out = dir.path().join("report");
    common::ok(eval(&learned, Some(&out), "2"), "hlpo eval --depth learned");
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    let sha = scene::checksums::sha256_hex(&std::fs::read(run.join("model.bpk")).unwrap());
    assert!(
        md.contains("Depth: estimated from the RGB frame by the depth network of --depth-net")
            && md.contains(&format!(
                "| depth | - | RGB 64 × 48 → depth 0.5–5 m | --depth-net | `{sha}` |"
            )),
        "{md}"
    );
    // The network's depths do not depend on the thread count.
    let out1 = dir.path().join("report1");
    common::ok(eval(&learned, Some(&out1), "1"), "the same on one thread");
    for f in ["episodes_planning.jsonl", "results.md"] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(out1.join(f)).unwrap(),
            "{f}"
        );
    }
    // A network trained at another field of view than the agents'
    // cameras (79°) is refused before any episode.
    let wide = dir.path().join("wide");
    std::fs::create_dir(&wide).unwrap();
    std::fs::copy(run.join("model.bpk"), wide.join("model.bpk")).unwrap();
    let config = std::fs::read_to_string(run.join("config.json")).unwrap();
    assert!(config.contains("\"hfov_deg\": 79.0"), "{config}");
    std::fs::write(
        wide.join("config.json"),
        config.replace("\"hfov_deg\": 79.0", "\"hfov_deg\": 90.0"),
    )
    .unwrap();
    let wide_s = path(&wide);
    let out2 = dir.path().join("report2");
    for (args, out, want) in [
        (
            vec!["--depth", "learned", "--depth-net", wide_s.as_str()],
            Some(out2.as_path()),
            "trained at a 90° field of view, but this agent's depth camera has 79°",
        ),
        (
            vec!["--depth", "learned"],
            None,
            "--depth learned needs --depth-net",
        ),
        (
            vec!["--depth-net", run_s.as_str()],
            None,
            "--depth-net without --depth learned",
        ),
        (
            vec!["--depth", "learned", "--depth-net", held_s.as_str()],
            None,
            "config.json",
        ),
    ] {
        let o = eval(&args, out, "2");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
    }
    assert!(!out2.exists());
}

#[test]
fn a_trained_segmenter_is_the_learned_semantic_column() {
    let dir = tempfile::tempdir().unwrap();
    let train_ds = common::virtual_dataset(&dir.path().join("train"), &[4], 4);
    let held_out = common::virtual_dataset(&dir.path().join("held"), &[5], 2);
    let run = dir.path().join("segmenter");
    let path = |p: &Path| p.to_str().unwrap().to_string();
    let (train_s, held_s, run_s) = (path(&train_ds), path(&held_out), path(&run));
    let trained = hlpo(
        &[
            "train",
            "segmenter",
            "--dataset",
            &train_s,
            "--split",
            "val",
            "--held-out",
            &held_s,
            "--epochs",
            "1",
            "--out",
            &run_s,
        ],
        "2",
    );
    common::ok(trained, "hlpo train segmenter");
    for f in [
        "config.json",
        "model.bpk",
        "metrics.jsonl",
        "scores.json",
        "curves.png",
    ] {
        assert!(run.join(f).is_file(), "{f}");
    }
    let scores: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("scores.json")).unwrap()).unwrap();
    assert_eq!(scores["iou"].as_array().unwrap().len(), 22);
    assert!(scores["frames"].as_u64().unwrap() > 0);
    let report = |out: &Path, threads: &str| {
        let out_s = path(out);
        hlpo(
            &[
                "eval",
                "--dataset",
                &held_s,
                "--split",
                "val",
                "--agent",
                "hlpo-plan,planning",
                "--semantic",
                "gt,learned",
                "--segmenter",
                &run_s,
                "--episodes",
                "2",
                "--out",
                &out_s,
            ],
            threads,
        )
    };
    let out = dir.path().join("report");
    common::ok(report(&out, "2"), "hlpo eval --semantic learned");
    let md = std::fs::read_to_string(out.join("results.md")).unwrap();
    // No noisy column: the noise model did not run.
    assert!(
        md.contains("| Method | GT semantic | Learned semantic |\n"),
        "{md}"
    );
    assert!(
        md.contains("| segmenter | - | RGB 64 × 48 | --segmenter |"),
        "{md}"
    );
    let modes = semantic_modes(&out);
    assert_eq!(modes, ["gt", "gt", "learned", "learned"]);
    // A confidence no pixel reaches leaves no goal: the learned rows
    // never stop at one.
    let sure = dir.path().join("report-sure");
    let o = hlpo(
        &[
            "eval",
            "--dataset",
            &held_s,
            "--split",
            "val",
            "--agent",
            "planning",
            "--semantic",
            "learned",
            "--segmenter",
            &run_s,
            "--segmenter-confidence",
            "0.9999999",
            "--episodes",
            "2",
            "--out",
            &path(&sure),
        ],
        "2",
    );
    common::ok(o, "hlpo eval --segmenter-confidence");
    let md = std::fs::read_to_string(sure.join("results.md")).unwrap();
    assert!(
        md.contains("| segmenter | - | RGB 64 × 48, goal classes at p ≥ 0.9999999 | --segmenter |"),
        "{md}"
    );
    let rows = std::fs::read_to_string(sure.join("episodes_planning-learned.jsonl")).unwrap();
    for row in rows.lines() {
        let r: serde_json::Value = serde_json::from_str(row).unwrap();
        assert_eq!(r["success"], 0.0, "{row}");
    }
    // The network's masks do not depend on the thread count.
    let out1 = dir.path().join("report1");
    common::ok(report(&out1, "1"), "the same on one thread");
    for f in [
        "episodes_hlpo-plan-learned.jsonl",
        "episodes_planning-learned.jsonl",
        "results.md",
    ] {
        assert_eq!(
            std::fs::read(out.join(f)).unwrap(),
            std::fs::read(out1.join(f)).unwrap(),
            "{f}"
        );
    }
    // Misuse and bad runs: one clear error each, before any episode.
    let no_models = dir.path().join("no-models");
    std::fs::create_dir_all(&no_models).unwrap();
    let no_models_s = path(&no_models);
    for (args, want) in [
        (
            // Neither --segmenter nor a models folder that ships one.
            vec!["--semantic", "learned", "--models", no_models_s.as_str()],
            "--semantic learned needs --segmenter",
        ),
        (
            vec!["--segmenter", run_s.as_str()],
            "--segmenter without --semantic learned",
        ),
        (
            vec!["--semantic", "learned", "--segmenter", held_s.as_str()],
            "config.json",
        ),
        (
            vec![
                "--semantic",
                "learned",
                "--segmenter",
                run_s.as_str(),
                "--segmenter-confidence",
                "1.5",
            ],
            "--segmenter-confidence: segmenter confidence 1.5: a probability in [0, 1)",
        ),
        (
            vec!["--segmenter-confidence", "0.5"],
            "--segmenter-confidence without --semantic learned",
        ),
    ] {
        let mut all = vec![
            "eval",
            "--dataset",
            &held_s,
            "--split",
            "val",
            "--agent",
            "planning",
        ];
        all.extend(args.iter().copied());
        let o = hlpo(&all, "2");
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
    let truncated = dir.path().join("truncated");
    std::fs::create_dir_all(&truncated).unwrap();
    std::fs::copy(run.join("config.json"), truncated.join("config.json")).unwrap();
    let model = std::fs::read(run.join("model.bpk")).unwrap();
    std::fs::write(truncated.join("model.bpk"), &model[..model.len() / 2]).unwrap();
    let t = path(&truncated);
    let o = hlpo(
        &[
            "eval",
            "--dataset",
            &held_s,
            "--split",
            "val",
            "--agent",
            "planning",
            "--semantic",
            "learned",
            "--segmenter",
            &t,
        ],
        "2",
    );
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("model.bpk"), "{err}");
    // The segmenter's own flags: the RL ones are refused, a held-out set required.
    for (args, want) in [
        (
            vec!["--held-out", held_s.as_str(), "--steps", "9"],
            "--steps is for the RL skills",
        ),
        (vec![], "needs --held-out"),
    ] {
        let mut all = vec![
            "train",
            "segmenter",
            "--dataset",
            &train_s,
            "--split",
            "val",
            "--out",
        ];
        let again = path(&dir.path().join("again"));
        all.push(&again);
        all.extend(args.iter().copied());
        let o = hlpo(&all, "2");
        assert!(!o.status.success(), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
}
