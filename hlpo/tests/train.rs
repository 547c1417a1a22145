//! The trainer: skill rewards worked out by hand in the box room, DD-PPO
//! replicas that stay identical, resuming to the numbers of an
//! uninterrupted run, byte-identical runs per seed, and bad input.

mod common;

use hlpo_rl::presets::{self, Skill};
use hlpo_rl::tasks::{TaskData, TaskEnv, TaskParams, TaskState};
use hlpo_rl::train::{self, RunOptions, TrainConfig, Trainer};
use sim::env::Action;
use sim::world::SimScene;
use std::path::Path;
use std::sync::Arc;

fn box_data(dir: &Path) -> Arc<TaskData> {
    let folder = common::box_room(dir);
    let scene = SimScene::load(&folder, &landmarks::body::Body::default()).unwrap();
    Arc::new(TaskData::new(vec![Arc::new(scene)], Vec::new(), 4))
}

/// A point-goal state in the box room: start and position (x, z), facing
/// +X (yaw −90°), goal at `goal`.
fn pointnav_state(at: [f64; 2], goal: [f64; 2]) -> TaskState {
    TaskState {
        rng: 1,
        scene: 0,
        task: None,
        start: [at[0], 0.0, at[1]],
        start_rotation: export::yaw_rotation(-std::f64::consts::FRAC_PI_2),
        goal: [goal[0], 0.0, goal[1]],
        position: [at[0], 0.0, at[1]],
        yaw: -std::f64::consts::FRAC_PI_2,
        steps: 0,
        collisions: 0,
        path_length: 0.0,
        start_distance: (goal[0] - at[0]).hypot(goal[1] - at[1]),
        reward: 0.0,
        seen: Vec::new(),
        seen_cells: 0,
        prev_action: 0,
        actions: Vec::new(),
    }
}

fn small(skill: Skill) -> presets::Preset {
    small_preset("cpu-small", skill)
}

fn small_preset(name: &str, skill: Skill) -> presets::Preset {
    let mut p = presets::preset_for(name, skill).unwrap();
    p.envs = 2;
    p.ppo.rollout = 8;
    p
}

fn env_for(data: &Arc<TaskData>, skill: Skill, s: &TaskState) -> TaskEnv {
    restored(data, &small(skill), s).unwrap()
}

/// The environment of `preset`'s task saved as `s`.
fn restored(data: &Arc<TaskData>, p: &presets::Preset, s: &TaskState) -> Result<TaskEnv, String> {
    let params = TaskParams::for_preset(p);
    let cam = data.scenes[0].agent.camera_height;
    let sim = Arc::new(hlpo_rl::tasks::sim_config(p, &params, cam));
    TaskEnv::restore(p.skill, params, sim, data.clone(), s)
}

#[test]
fn a_map_keeping_environment_maps_the_room_and_restores_its_map_by_replay() {
    use agents::mapping::{FREE, OBSTACLE};
    let dir = tempfile::tempdir().unwrap();
    let data = box_data(dir.path());
    let p = small_preset("cpu-small-map", Skill::PointNav);
    // At (2, 2) of the 10 × 4 m room facing +X, goal far off; the yaw
    // bit for bit as the simulator reads it from the start rotation (as
    // in every state a run saves).
    let mut start = pointnav_state([2.0, 2.0], [8.0, 1.0]);
    start.yaw = sim::env::yaw_of(start.start_rotation);
    let mut env = restored(&data, &p, &start).unwrap();
    for _ in 0..12 {
        env.step(Action::TurnLeft);
    }
    // The start frame: a to the right (+Z here), b forward (+X).
    let world = |q: [f64; 2]| [2.0 + q[1], 2.0 + q[0]];
    let map = env.agent_map().expect("the task keeps a map");
    let (mut obstacles, mut free) = (0, 0);
    for (c, &st) in map.state.iter().enumerate() {
        let [x, z] = world(map.centre(c));
        // The walls within the depth range (x = 0, z = 0, z = 4; x = 10
        // and the bed are 6.5–8 m away).
        let to_wall = x.abs().min(z.abs()).min((4.0 - z).abs());
        if st == OBSTACLE {
            obstacles += 1;
            assert!(to_wall < 0.1, "obstacle at ({x:.2}, {z:.2})");
        } else if st == FREE {
            free += 1;
            assert!(
                (-0.05..10.05).contains(&x) && (-0.05..4.05).contains(&z),
                "free at ({x:.2}, {z:.2}) outside the room"
            );
        }
    }
    // Metres of wall within the 5 m range (x = 0 all 4 m of it, z = 0 and
    // z = 4 out to x ≈ 6.6) at 5 cm cells: hundreds; 12 m² of floor at least.
    assert!(obstacles > 150, "{obstacles} obstacle cells");
    assert!(free as f64 * 0.0025 > 12.0, "{free} free cells");
    // Into the x = 0 wall: half a turn, then forwards until blocked.
    for _ in 0..6 {
        env.step(Action::TurnLeft);
    }
    for _ in 0..12 {
        env.step(Action::MoveForward);
    }
    let s = env.state();
    assert!(s.collisions > 0, "the walk never hit the wall");
    assert_eq!(s.actions.len(), 30);
    let back = restored(&data, &p, &s).unwrap();
    assert!(
        back.agent_map().unwrap().state == env.agent_map().unwrap().state,
        "the replayed map differs"
    );
    let encode = |e: &TaskEnv| {
        let (mut f, mut v) = (Vec::new(), Vec::new());
        e.encode(&p, &e.observe(), &mut f, &mut v);
        (f, v)
    };
    let (frame, vector) = encode(&env);
    assert_eq!(frame.len(), p.net.frame_size());
    assert_eq!(encode(&back), (frame, vector));
    // Actions that do not lead to the saved pose are refused.
    let mut bad = s.clone();
    bad.actions.truncate(20);
    let e = restored(&data, &p, &bad).err().unwrap();
    assert!(e.contains("do not lead"), "{e}");
    bad.actions = vec![9; 30];
    let e = restored(&data, &p, &bad).err().unwrap();
    assert!(e.contains("action 9"), "{e}");
}

#[test]
fn pointnav_reward_is_progress_plus_success_minus_slack_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    let data = box_data(dir.path());
    // 4 m straight ahead of the start, in the open.
    let mut env = env_for(
        &data,
        Skill::PointNav,
        &pointnav_state([2.0, 2.0], [6.0, 2.0]),
    );
    let (r, done, _) = env.step(Action::MoveForward);
    // Forward 0.25 m along the straight geodesic: 0.25 − 0.01.
    assert!(done.is_none());
    assert!((r - 0.24).abs() < 0.02, "{r}");
    // Turning makes no progress: −0.01.
    let (r, _, _) = env.step(Action::TurnLeft);
    assert!((r + 0.01).abs() < 1e-9, "{r}");
    // Stopping 3.75 m away ends the episode without success.
    let (r, stats, _) = env.step(Action::Stop);
    let stats = stats.expect("stop ends the episode");
    assert!((r + 0.01).abs() < 1e-9, "{r}");
    assert_eq!(stats.success, 0.0);
    assert_eq!(stats.steps, 3);
    // Stopping 0.3 m from the goal (< 0.36 m): +2.5.
    let mut env = env_for(
        &data,
        Skill::PointNav,
        &pointnav_state([5.7, 2.0], [6.0, 2.0]),
    );
    let (r, stats, _) = env.step(Action::Stop);
    assert!((r - 2.49).abs() < 1e-6, "{r}");
    let stats = stats.unwrap();
    assert_eq!(stats.success, 1.0);
    assert!((stats.spl - 1.0).abs() < 1e-9);
}

#[test]
fn explore_reward_is_new_navigable_area_seen_minus_slack() {
    let dir = tempfile::tempdir().unwrap();
    let data = box_data(dir.path());
    let nav = &data.scenes[0].nav;
    let cell = nav.cell;
    let navigable = nav.levels[0].navigable.iter().filter(|&&b| b).count() as f64 * cell * cell;
    let mut s = pointnav_state([1.0, 2.0], [1.0, 2.0]);
    s.seen = vec![0; (nav.width * nav.height).div_ceil(64)];
    let mut env = env_for(&data, Skill::Explore, &s);
    let mut total = 0.0;
    let mut stats = None;
    for k in 0..12 {
        // Look around: twelve 30° turns see the whole 10 × 4 m room.
        let (r, st, _) = env.step(Action::TurnLeft);
        assert!(r >= -0.01 - 1e-9, "step {k}: {r}");
        total += r;
        stats = st;
    }
    assert!(stats.is_none());
    let seen = total + 12.0 * 0.01;
    // From x = 1 m the depth range (5 m) covers about half the room's
    // navigable floor, and never more than all of it.
    assert!(
        seen > 0.3 * navigable && seen <= navigable + 1e-9,
        "{seen} of {navigable}"
    );
    // A second look-around sees nothing new: −slack per step only.
    for _ in 0..12 {
        let (r, _, _) = env.step(Action::TurnLeft);
        assert!(r < 0.01, "{r}");
    }
}

#[test]
fn goal_reacher_starts_are_hlpo_hand_overs_within_the_depth_range() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[3], 20);
    let agent = landmarks::body::Body::default();
    let data = Arc::new(train::load_data(&ds, "val", dir.path(), &agent, Skill::Reacher).unwrap());
    let p = small(Skill::Reacher);
    let params = TaskParams::for_skill(Skill::Reacher);
    let sim = Arc::new(hlpo_rl::tasks::sim_config(&p, &params, agent.camera_height));
    let half_fov = sim
        .sensors
        .depth
        .as_ref()
        .unwrap()
        .camera
        .hfov_deg
        .to_radians()
        / 2.0;
    let (mut widest, mut farthest) = (0.0f64, 0.0f64);
    for k in 0..20 {
        let env = TaskEnv::new(
            Skill::Reacher,
            params.clone(),
            sim.clone(),
            data.clone(),
            scene::rng::SplitMix64::keyed(k, "reacher"),
        )
        .unwrap();
        let obs = env.observe();
        let seen = obs.goal_mask.unwrap().iter().filter(|&&b| b).count();
        assert!(seen >= 2, "episode {k}: the goal is not in view");
        let d = env.env.start_distance;
        assert!((0.4..=5.2).contains(&d), "episode {k}: {d} m");
        farthest = farthest.max(d);
        // The nearest goal object's bearing off the heading: within the
        // camera's half field of view, not always dead ahead.
        let at = env.env.position;
        let to = hlpo_rl::tasks::nearest_goal_object(&env.env.episode, at).unwrap();
        let yaw = env.env.yaw;
        let (fx, fz) = (-yaw.sin(), -yaw.cos());
        let (dx, dz) = (to[0] - at[0], to[2] - at[2]);
        let off = (fx * dz - fz * dx).atan2(fx * dx + fz * dz).abs();
        assert!(
            off <= half_fov + 1e-6,
            "episode {k}: {off} rad off the heading"
        );
        widest = widest.max(off);
    }
    assert!(widest > 0.15, "every start faces its goal ({widest} rad)");
    assert!(farthest > 3.0, "no start beyond the old 3 m ({farthest} m)");
}

#[test]
fn several_datasets_are_trained_on_together_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[3], 20);
    let agent = landmarks::body::Body::default();
    let one = train::load_data(&ds, "val", dir.path(), &agent, Skill::Reacher).unwrap();
    let pair = [(ds.as_path(), dir.path()), (ds.as_path(), dir.path())];
    let two = train::load_datasets(&pair, "val", &agent, Skill::Reacher).unwrap();
    // Each dataset's scenes and episodes, the first's then the second's.
    let n = one.tasks.len();
    assert!(n >= 10, "{n} episodes");
    assert_eq!((one.scenes.len(), two.scenes.len()), (1, 2));
    assert_eq!(two.tasks.len(), 2 * n);
    for k in 0..n {
        for t in [&two.tasks[k], &two.tasks[n + k]] {
            assert_eq!(t.episode.episode_id, one.tasks[k].episode.episode_id);
            assert_eq!(
                t.episode.start_position,
                one.tasks[k].episode.start_position
            );
        }
        assert!(Arc::ptr_eq(&two.tasks[k].scene, &two.scenes[0]));
        assert!(Arc::ptr_eq(&two.tasks[n + k].scene, &two.scenes[1]));
    }
    // PointNav keeps the scenes only.
    let pn = train::load_datasets(&pair, "val", &agent, Skill::PointNav).unwrap();
    assert_eq!((pn.scenes.len(), pn.tasks.len()), (2, 0));
    // A bad second dataset is the one named.
    let missing = dir.path().join("missing");
    let bad = [(ds.as_path(), dir.path()), (missing.as_path(), dir.path())];
    let Err((which, why)) = train::load_datasets(&bad, "val", &agent, Skill::Reacher) else {
        panic!("a missing dataset must be refused");
    };
    assert_eq!(which, missing.as_path());
    assert!(!why.is_empty());
}

#[test]
fn the_oracle_teacher_drives_pointnav_and_goal_reacher_episodes_to_success() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[3], 20);
    let agent = landmarks::body::Body::default();
    for skill in [Skill::PointNav, Skill::Reacher, Skill::Explore] {
        let data = skill_data(&ds, dir.path(), skill);
        let p = small(skill);
        let params = TaskParams::for_skill(skill);
        let sim = Arc::new(hlpo_rl::tasks::sim_config(&p, &params, agent.camera_height));
        let mut successes = 0;
        for k in 0..10 {
            let rng = scene::rng::SplitMix64::keyed(k, skill.name());
            let mut env =
                TaskEnv::new(skill, params.clone(), sim.clone(), data.clone(), rng).unwrap();
            let Some(_) = env.teacher_action() else {
                assert_eq!(skill, Skill::Explore, "{skill:?} has no teacher");
                continue;
            };
            let stats = loop {
                let a = env.teacher_action().unwrap();
                if let (_, Some(stats), _) = env.step(a) {
                    break stats;
                }
            };
            successes += stats.success as usize;
        }
        // The simulator's own success rule judges the teacher's episodes.
        if skill != Skill::Explore {
            assert!(
                successes >= 9,
                "{skill:?}: teacher succeeded {successes} of 10"
            );
        }
    }
}

#[test]
fn the_frontier_teacher_of_a_map_reading_explore_uncovers_the_building() {
    // Building 3's episodes; each environment's own map, 500-step episodes.
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[3], 20);
    let agent = landmarks::body::Body::default();
    let data = skill_data(&ds, dir.path(), Skill::Explore);
    let p = small_preset("cpu-small-map", Skill::Explore);
    assert_eq!(TaskParams::for_preset(&p).explore_budget, 500);
    // A shorter episode than the 500 steps: in this small building random
    // turns and steps see most of the floor in 500.
    let params = TaskParams {
        explore_budget: 150,
        ..TaskParams::for_preset(&p)
    };
    let sim = Arc::new(hlpo_rl::tasks::sim_config(&p, &params, agent.camera_height));
    // The navigable floor of the main island: what there is to see.
    let nav = &data.scenes[0].nav;
    let island: usize = data.main_cells[0].iter().map(|c| c.len()).sum();
    let floor = island as f64 * nav.cell * nav.cell;
    let mut turns = scene::rng::SplitMix64::keyed(9, "random");
    let (mut taught, mut random) = (Vec::new(), Vec::new());
    for k in 0..3 {
        for teacher in [true, false] {
            let rng = scene::rng::SplitMix64::keyed(k, "explore");
            let mut env = TaskEnv::new(
                Skill::Explore,
                params.clone(),
                sim.clone(),
                data.clone(),
                rng,
            )
            .unwrap();
            let stats = loop {
                let a = if teacher {
                    env.teacher_action()
                        .expect("a map-keeping Explore has a teacher")
                } else {
                    hlpo_rl::tasks::ACTIONS[1 + turns.below(3)]
                };
                if let (_, Some(stats), _) = env.step(a) {
                    break stats;
                }
            };
            if teacher { &mut taught } else { &mut random }.push(stats.area_m2);
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    eprintln!("floor {floor:.1} m², teacher {taught:?}, random {random:?}");
    assert!(
        mean(&taught) >= 0.7 * floor,
        "teacher {taught:?} of {floor:.1} m²"
    );
    assert!(
        mean(&taught) > mean(&random),
        "{taught:?} against {random:?}"
    );
    // A plain Explore (no map) still has none.
    let env = paper_input_env(Skill::Explore, data, agent.camera_height);
    assert!(env.teacher_action().is_none());
}

/// `hlpo train --semantic-noise`: the training environment's goal masks
/// carry the evaluator's noise model, while the teacher, the rewards and
/// the success still read the true goal; off, a run's `config.json` holds
/// no trace of it (the shipped runs keep their bytes).
#[test]
fn a_noisy_training_environment_sees_noisy_masks_and_is_rewarded_by_the_true_goal() {
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[3], 20);
    let data = skill_data(&ds, dir.path(), Skill::Reacher);
    let p = small_preset("cpu-small-map", Skill::Reacher);
    let plain = TaskParams::for_preset(&p);
    let json = serde_json::to_value(&plain).unwrap();
    assert!(json.get("semantic_noise").is_none(), "{json}");
    let noisy = TaskParams {
        semantic_noise: Some(sim::noise::SemanticNoise::default()),
        ..plain.clone()
    };
    let back: TaskParams = serde_json::from_str(&serde_json::to_string(&noisy).unwrap()).unwrap();
    assert_eq!(back, noisy);
    let cam = data.scenes[0].agent.camera_height;
    let sim_of = |params: &TaskParams| Arc::new(hlpo_rl::tasks::sim_config(&p, params, cam));
    let (mut frames, mut differing) = (0usize, 0usize);
    for k in 0..4 {
        // A start drawn with the noise (its hand-over needs two goal
        // pixels of the noisy mask), then that episode with and without.
        let rng = scene::rng::SplitMix64::keyed(k, "noisy masks");
        let sim = sim_of(&noisy);
        let drawn = TaskEnv::new(Skill::Reacher, noisy.clone(), sim, data.clone(), rng)
            .unwrap()
            .state();
        let restore = |params: &TaskParams| {
            TaskEnv::restore(
                Skill::Reacher,
                params.clone(),
                sim_of(params),
                data.clone(),
                &drawn,
            )
            .unwrap()
        };
        let (mut truth, mut noised) = (restore(&plain), restore(&noisy));
        frames += follow_both(&mut truth, &mut noised, &mut differing);
    }
    eprintln!("{differing} of {frames} frames showing the goal changed by the noise");
    assert!(frames >= 10, "{frames} frames showed the goal");
    assert_eq!(differing, frames, "goal frames changed by the noise");
}

/// Steps both environments by the teacher of the first until its episode
/// ends, checking that they move, are rewarded and end alike; counts the
/// frames whose true mask shows the goal (returned) and those of them
/// whose noisy mask differs (`differing`).
fn follow_both(truth: &mut TaskEnv, noised: &mut TaskEnv, differing: &mut usize) -> usize {
    let mut frames = 0;
    loop {
        let a = truth.teacher_action().expect("GoalReacher has a teacher");
        assert_eq!(noised.teacher_action(), Some(a));
        let (r0, end0, o0) = truth.step(a);
        let (r1, end1, o1) = noised.step(a);
        assert_eq!(
            r0.to_bits(),
            r1.to_bits(),
            "the reward follows the true goal"
        );
        if let (Some(e0), Some(e1)) = (&end0, &end1) {
            assert_eq!(e0.success, e1.success, "the success reads the true goal");
            return frames;
        }
        assert_eq!(end0.is_some(), end1.is_some());
        let (m0, m1) = (o0.goal_mask.unwrap(), o1.goal_mask.unwrap());
        if m0.contains(&true) {
            // A goal in view is missed, or eroded by a pixel: its mask
            // always changes.
            frames += 1;
            *differing += (m0 != m1) as usize;
        }
    }
}

/// The first environment of `skill`'s task for the paper's inputs
/// (`cpu-small`, no map) on `data`.
fn paper_input_env(skill: Skill, data: Arc<TaskData>, camera_height: f64) -> TaskEnv {
    let plain = small(skill);
    let params = TaskParams::for_preset(&plain);
    let sim = Arc::new(hlpo_rl::tasks::sim_config(&plain, &params, camera_height));
    let rng = scene::rng::SplitMix64::keyed(0, skill.name());
    TaskEnv::new(skill, params, sim, data, rng).unwrap()
}

#[test]
fn the_teacher_of_a_map_reading_e2e_explores_then_finds_the_goal() {
    // Building 3's ObjectNav episodes as they are, each environment's own
    // map: the teacher explores (the frontier explorer after a look
    // around) until the map holds a goal cell, and only then follows the
    // oracle, which would otherwise head for a goal the map-reading network
    // has not seen.
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[3], 20);
    let agent = landmarks::body::Body::default();
    let data = skill_data(&ds, dir.path(), Skill::E2e);
    let p = small_preset("cpu-small-map", Skill::E2e);
    let params = TaskParams::for_preset(&p);
    let sim = Arc::new(hlpo_rl::tasks::sim_config(&p, &params, agent.camera_height));
    let (mut successes, mut oracle_like, mut stops_far) = (0, 0, 0);
    let episodes = 10;
    for k in 0..episodes {
        let rng = scene::rng::SplitMix64::keyed(k as u64, "e2e");
        let mut env =
            TaskEnv::new(Skill::E2e, params.clone(), sim.clone(), data.clone(), rng).unwrap();
        let mut agreed = 0;
        let mut steps = 0;
        let (mut looked_around, mut mapped_early) = (0, false);
        let stats = loop {
            let a = env
                .teacher_action()
                .expect("a map-keeping E2E has a teacher");
            agreed += (a == agents::classical::oracle_action(&env.env)) as usize;
            // The look around: 12 turns of 30° while no goal is mapped.
            let mapped = !env.agent_map().unwrap().goal.is_empty();
            mapped_early |= mapped && steps < 12;
            if steps == looked_around && !mapped && a == hlpo_rl::tasks::ACTIONS[2] {
                looked_around += 1;
            }
            steps += 1;
            if let (_, Some(stats), _) = env.step(a) {
                break stats;
            }
        };
        successes += stats.success as usize;
        // A stop it made more than 1 m from every view point: a goal taken
        // for reached that was not (the habitat rule wants 0.1 m).
        stops_far += (stats.steps < params.max_steps && stats.distance_to_goal > 1.0) as usize;
        oracle_like += (agreed == steps) as usize;
        assert!(
            looked_around >= 12 || mapped_early,
            "episode {k}: {looked_around} turns first"
        );
    }
    eprintln!("teacher: {successes} of {episodes} successes, {stops_far} stops far");
    // The simulator's own success rule judges it; the Planning baseline
    // scores 0.44 on Table 1's held-out buildings, a random walk 0.
    assert!(successes >= 5, "{successes} of {episodes}");
    assert!(stops_far <= 2, "{stops_far} stops far from the goal");
    // It explores: not the oracle's shortest path in every episode.
    assert!(
        oracle_like < episodes,
        "{oracle_like} episodes all the oracle's"
    );
    // The paper's E2E (no map) keeps the oracle.
    let env = paper_input_env(Skill::E2e, data, agent.camera_height);
    assert_eq!(
        env.teacher_action(),
        Some(agents::classical::oracle_action(&env.env))
    );
}

#[test]
fn the_teacher_term_pulls_the_policy_towards_the_teacher() {
    let dir = tempfile::tempdir().unwrap();
    let data = pointnav_data(dir.path());
    let mut plain = Trainer::new(
        config(Skill::PointNav, 1, 8),
        data.clone(),
        burn::tensor::Device::flex(),
    )
    .unwrap();
    let mut c = config(Skill::PointNav, 1, 8);
    c.preset.ppo.teacher_coef = 5.0;
    c.preset.ppo.teacher_steps = c.steps * 100;
    let mut taught = Trainer::new(c, data, burn::tensor::Device::flex()).unwrap();
    let (mut first, mut last) = (0.0, 0.0);
    for u in 0..8 {
        assert_eq!(
            plain.step().teacher_loss,
            0.0,
            "no teacher, no teacher term"
        );
        let m = taught.step();
        // At the start the stop bias (−5) and 4 actions: about ln 3.
        if u == 0 {
            first = m.teacher_loss;
            assert!((0.8..1.6).contains(&first), "{first}");
        }
        last = m.teacher_loss;
    }
    assert!(last < 0.8 * first, "teacher loss {first} → {last}");
}

fn config(skill: Skill, workers: usize, updates: u64) -> TrainConfig {
    config_for("cpu-small", skill, workers, updates)
}

fn config_for(preset: &str, skill: Skill, workers: usize, updates: u64) -> TrainConfig {
    let mut preset = small_preset(preset, skill);
    let per = (workers * preset.envs * preset.ppo.rollout) as u64;
    if preset.image.map && matches!(skill, Skill::Explore | Skill::E2e) {
        // The frontier teacher on for the whole run: a resume must rebuild
        // its state (look around, plan, follower, where the agent stood)
        // exactly too.
        preset.ppo.teacher_coef = 1.0;
        preset.ppo.teacher_steps = 1_000_000;
    }
    TrainConfig {
        task: TaskParams::for_preset(&preset),
        preset,
        workers,
        seed: 3,
        steps: updates * per,
        checkpoint_every: 2,
        window: 100,
        init_sha256: None,
    }
}

fn pointnav_data(dir: &Path) -> Arc<TaskData> {
    let ds = common::virtual_dataset(dir, &[4], 5);
    skill_data(&ds, dir, Skill::PointNav)
}

/// `skill`'s training data from the dataset `ds` of the scenes in `dir`.
fn skill_data(ds: &Path, dir: &Path, skill: Skill) -> Arc<TaskData> {
    let agent = landmarks::body::Body::default();
    Arc::new(train::load_data(ds, "val", dir, &agent, skill).unwrap())
}

#[test]
fn dd_ppo_workers_keep_identical_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let data = pointnav_data(dir.path());
    let mut t = Trainer::new(
        config(Skill::PointNav, 2, 3),
        data,
        burn::tensor::Device::flex(),
    )
    .unwrap();
    let start = t.workers[0].params.clone();
    assert_eq!(start, t.workers[1].params);
    for _ in 0..3 {
        t.step();
    }
    let (a, b) = (&t.workers[0], &t.workers[1]);
    assert_ne!(a.params, start, "the updates changed nothing");
    assert_eq!(a.params, b.params, "replicas diverged");
    assert_eq!(a.opt, b.opt);
    // The model each worker runs is its parameter vector.
    assert_eq!(hlpo_rl::flat::params(&a.model), a.params);
    assert_eq!(hlpo_rl::flat::params(&b.model), b.params);
    // Their environments differ (their own seeds), so without the
    // all-reduce the replicas would not agree.
    assert_ne!(a.envs[0].state(), b.envs[0].state());
}

fn run(dir: &Path, data: &Arc<TaskData>, updates: u64, resume: bool) -> Trainer {
    run_skill("cpu-small", Skill::PointNav, dir, data, updates, resume)
}

fn run_skill(
    preset: &str,
    skill: Skill,
    dir: &Path,
    data: &Arc<TaskData>,
    updates: u64,
    resume: bool,
) -> Trainer {
    let opts = RunOptions {
        config: config_for(preset, skill, 1, updates),
        out: dir.to_owned(),
        resume,
        device: burn::tensor::Device::flex(),
        processes: None,
        init: None,
    };
    train::run(opts, data.clone(), &mut |_| {}).unwrap()
}

#[test]
fn resume_continues_to_the_numbers_of_an_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let data = pointnav_data(dir.path());
    for (preset, skill) in [
        ("cpu-small", Skill::PointNav),
        ("cpu-small", Skill::Explore),
        // The map is rebuilt from the checkpoint's actions.
        ("cpu-small-map", Skill::PointNav),
        // The map and the seen area both.
        ("cpu-small-map", Skill::Explore),
    ] {
        let folder = dir.path().join(format!("{preset}-{}", skill.name()));
        resumes_exactly(preset, skill, &folder, &data);
    }
    // The ObjectNav episodes, the map and the teacher's look around.
    let ds = dir.path().join("ds");
    let e2e = skill_data(&ds, dir.path(), Skill::E2e);
    let folder = dir.path().join("cpu-small-map-e2e");
    resumes_exactly("cpu-small-map", Skill::E2e, &folder, &e2e);
}

fn resumes_exactly(preset: &str, skill: Skill, dir: &Path, data: &Arc<TaskData>) {
    let run = |dir: &Path, data: &Arc<TaskData>, updates, resume| {
        run_skill(preset, skill, dir, data, updates, resume)
    };
    let straight = dir.join("straight");
    let again = dir.join("again");
    let parts = dir.join("parts");
    run(&straight, data, 4, false);
    run(&again, data, 4, false);
    // Stopped after its checkpoint at update 2, with a half-written next
    // checkpoint left behind (as by kill -9 mid-write), then resumed.
    run(&parts, data, 2, false);
    std::fs::create_dir_all(parts.join("checkpoint.tmp")).unwrap();
    std::fs::write(parts.join("checkpoint.tmp/state.json"), b"{trunc").unwrap();
    let resumed = run(&parts, data, 4, true);
    assert_eq!(resumed.update, 4);
    for f in [
        "metrics.jsonl",
        "metrics.csv",
        "model.bpk",
        "checkpoint/optimizer.bin",
        "checkpoint/state.json",
    ] {
        let a = std::fs::read(straight.join(f)).unwrap();
        assert!(
            a == std::fs::read(again.join(f)).unwrap(),
            "{f}: same seed, other bytes"
        );
        let b = std::fs::read(parts.join(f)).unwrap();
        if a != b {
            let (ta, tb) = (String::from_utf8_lossy(&a), String::from_utf8_lossy(&b));
            let first = ta.lines().zip(tb.lines()).position(|(x, y)| x != y);
            panic!(
                "{f}: resumed run differs (first at line {first:?}):\n{}\n{}",
                first.map(|i| ta.lines().nth(i).unwrap()).unwrap_or(""),
                first.map(|i| tb.lines().nth(i).unwrap()).unwrap_or("")
            );
        }
    }
    let rows = std::fs::read_to_string(parts.join("metrics.jsonl")).unwrap();
    assert_eq!(rows.lines().count(), 4);
    assert!(parts.join("curves.png").is_file());
    // The timings (not in the reproducible metrics): each rollout's
    // shares in the policy's forward, rendering and the rest add up.
    let timings = std::fs::read_to_string(straight.join("throughput.jsonl")).unwrap();
    assert_eq!(timings.lines().count(), 4);
    assert!(!rows.contains("share"), "timings leaked into metrics.jsonl");
    for line in timings.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        let share = |k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k} in {line}"));
        let (f, r, e) = (
            share("rollout_forward_share"),
            share("rollout_render_share"),
            share("rollout_env_share"),
        );
        assert!(f > 0.0 && r > 0.0 && e >= -1e-3, "{line}");
        assert!((f + r + e - 1.0).abs() < 2e-3, "{line}");
    }
}

/// `hlpo train --init-from`: a run that starts from another run's weights
/// begins with exactly them (its update-0 model is the other's file, byte
/// for byte), learns from there (not from the seed's weights), names them
/// in its config and resumes exactly; a run of another skill is refused.
#[test]
fn a_run_started_from_another_runs_weights_begins_with_them_and_resumes_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let data = pointnav_data(dir.path());
    let preset = "cpu-small-map";
    let first = dir.path().join("first");
    let trained = run_skill(preset, Skill::PointNav, &first, &data, 2, false);
    let net = &trained.config.preset;
    let w = train::initial_weights(&first, net).unwrap();
    assert_eq!(w.params, trained.workers[0].params);
    let model = std::fs::read(first.join("model.bpk")).unwrap();
    assert_eq!(w.sha256, scene::checksums::sha256_hex(&model));
    let fine_tune = |out: &Path, updates: u64, resume: bool| {
        let mut config = config_for(preset, Skill::PointNav, 1, updates);
        config.init_sha256 = Some(w.sha256.clone());
        let opts = RunOptions {
            config,
            out: out.to_owned(),
            resume,
            device: burn::tensor::Device::flex(),
            processes: None,
            init: Some(w.params.clone()),
        };
        train::run(opts, data.clone(), &mut |_| {}).unwrap()
    };
    // No update: the weights written are the ones it started from.
    let zero = dir.path().join("zero");
    fine_tune(&zero, 0, false);
    assert!(std::fs::read(zero.join("model.bpk")).unwrap() == model);
    let saved = TrainConfig::read_run(&zero).unwrap();
    assert_eq!(saved.init_sha256.as_deref(), Some(w.sha256.as_str()));
    // Two updates from them: not the first run's weights, nor what two
    // updates from the seed give (the first run's own file holds those).
    let straight = dir.path().join("straight");
    let tuned = fine_tune(&straight, 2, false);
    assert_ne!(tuned.workers[0].params, w.params);
    let from_seed = dir.path().join("from-seed");
    run_skill(preset, Skill::PointNav, &from_seed, &data, 2, false);
    let tuned_model = std::fs::read(straight.join("model.bpk")).unwrap();
    assert!(tuned_model != std::fs::read(from_seed.join("model.bpk")).unwrap());
    // Killed after update 1 and resumed: the same bytes.
    let parts = dir.path().join("parts");
    fine_tune(&parts, 1, false);
    fine_tune(&parts, 2, true);
    for f in ["model.bpk", "metrics.jsonl", "checkpoint/state.json"] {
        assert!(
            std::fs::read(straight.join(f)).unwrap() == std::fs::read(parts.join(f)).unwrap(),
            "{f}: the resumed fine-tune differs"
        );
    }
    // Weights of another skill, and a folder without weights.
    let explore = presets::preset_for(preset, Skill::Explore).unwrap();
    let e = train::initial_weights(&first, &explore).err().unwrap();
    assert!(
        e.contains("first/config.json") && e.contains("a run of pointnav"),
        "{e}"
    );
    std::fs::remove_file(zero.join("model.bpk")).unwrap();
    let e = train::initial_weights(&zero, net).err().unwrap();
    assert!(e.contains("zero/model.bpk"), "{e}");
}

#[test]
fn bad_runs_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let data = pointnav_data(dir.path());
    let out = dir.path().join("run");
    run(&out, &data, 1, false);
    // A second fresh run into the same folder.
    let opts = RunOptions {
        config: config(Skill::PointNav, 1, 1),
        out: out.clone(),
        resume: false,
        device: burn::tensor::Device::flex(),
        processes: None,
        init: None,
    };
    let e = train::run(opts, data.clone(), &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("already holds a run"), "{e}");
    // Resuming with other settings.
    let mut c = config(Skill::PointNav, 1, 2);
    c.seed = 9;
    let opts = RunOptions {
        config: c,
        out: out.clone(),
        resume: true,
        device: burn::tensor::Device::flex(),
        processes: None,
        init: None,
    };
    let e = train::run(opts, data.clone(), &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("config.json") && e.contains("other settings"),
        "{e}"
    );
    // Resuming with no run there.
    let opts = RunOptions {
        config: config(Skill::PointNav, 1, 2),
        out: dir.path().join("none"),
        resume: true,
        device: burn::tensor::Device::flex(),
        processes: None,
        init: None,
    };
    let e = train::run(opts, data.clone(), &mut |_| {})
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("none/config.json"), "{e}");
    // A map input on a task that keeps no map (or the other way round).
    let mut c = config_for("cpu-small-map", Skill::PointNav, 1, 1);
    c.task.agent_map = false;
    let e = Trainer::new(c, data.clone(), burn::tensor::Device::flex())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("must agree"), "{e}");
    let mut c = config(Skill::PointNav, 1, 1);
    c.task.agent_map = true;
    let e = Trainer::new(c, data, burn::tensor::Device::flex())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("must agree"), "{e}");
}

#[test]
fn the_cli_names_unknown_skills_presets_devices_and_bad_teacher_terms() {
    let bin = env!("CARGO_BIN_EXE_hlpo");
    let dir = tempfile::tempdir().unwrap();
    for (args, want) in [
        (vec!["train", "fly"], "invalid value 'fly' for '<SKILL>'"),
        (
            vec!["train", "pointnav", "--preset", "huge"],
            "invalid value 'huge' for '--preset <PRESET>'",
        ),
        (
            vec!["train", "pointnav", "--device", "tpu"],
            "invalid value 'tpu' for '--device <DEVICE>'",
        ),
        (
            vec![
                "train",
                "explore",
                "--teacher-coef",
                "1",
                "--teacher-steps",
                "9",
            ],
            "explore has no goal field for a teacher",
        ),
        (
            vec!["train", "pointnav", "--teacher-coef", "1"],
            "without --teacher-steps",
        ),
        (
            vec!["train", "pointnav", "--dataset", "other", "--scenes", "s"],
            "--scenes with several --dataset",
        ),
        (
            vec!["train", "pointnav", "--epochs", "3"],
            "--held-out, --epochs, --decoder-kernel and --base-channels are the segmenter's",
        ),
        (
            vec!["train", "reacher", "--base-channels", "16"],
            "--base-channels are the segmenter's and the depth network's",
        ),
        (
            vec!["train", "depth", "--held-out", "h", "--base-channels", "6"],
            "segmenter base channels 6: a multiple of 4 from 4 to 256",
        ),
        (
            vec!["train", "depth", "--held-out", "h", "--steps", "9"],
            "--steps is for the RL skills; the depth network trains for --epochs",
        ),
        (
            vec!["train", "segmenter", "--held-out", "h", "--resume"],
            "--resume is for the RL skills",
        ),
        (
            vec![
                "train",
                "segmenter",
                "--held-out",
                "h",
                "--decoder-kernel",
                "5",
            ],
            "segmenter decoder kernel 5: 1 or 3",
        ),
        (
            vec![
                "train",
                "pointnav",
                "--teacher-coef",
                "NaN",
                "--teacher-steps",
                "9",
            ],
            "--teacher-coef NaN",
        ),
    ] {
        let mut cmd = std::process::Command::new(bin);
        cmd.args(&args)
            .args(["--dataset", "nowhere", "--out"])
            .arg(dir.path().join("r"));
        let out = cmd.output().unwrap();
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

/// Under mpirun (its variables set) a build without MPI would train N
/// separate copies into one folder: it refuses before reading anything.
#[cfg(not(feature = "mpi"))]
#[test]
fn a_build_without_mpi_refuses_to_run_under_an_mpi_launcher() {
    let bin = env!("CARGO_BIN_EXE_hlpo");
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("r");
    let out = std::process::Command::new(bin)
        .args(["train", "pointnav", "--dataset", "nowhere", "--out"])
        .arg(&run)
        .env("OMPI_COMM_WORLD_SIZE", "2")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("OMPI_COMM_WORLD_SIZE is set") && err.contains("--features mpi"),
        "{err}"
    );
    assert!(!run.exists());
}

#[test]
fn eval_runs_trained_policies_as_the_rl_agents() {
    let bin = env!("CARGO_BIN_EXE_hlpo");
    let dir = tempfile::tempdir().unwrap();
    let ds = common::virtual_dataset(dir.path(), &[4], 6);
    let mut policies = Vec::new();
    for (skill, preset) in [
        ("pointnav", "cpu-small"),
        ("explore", "cpu-small"),
        ("reacher", "cpu-small"),
        ("e2e", "cpu-small"),
        ("explore", "cpu-small-map"),
        ("pointnav", "cpu-small-map"),
        ("reacher", "cpu-small-map"),
        ("e2e", "cpu-small-map"),
    ] {
        let run = dir.path().join(format!("run-{skill}-{preset}"));
        let out = std::process::Command::new(bin)
            .args([
                "train",
                skill,
                "--preset",
                preset,
                "--split",
                "val",
                "--envs",
                "2",
                "--steps",
                "1",
                "--dataset",
            ])
            .arg(&ds)
            .arg("--out")
            .arg(&run)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{skill}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        policies.push(format!("{skill}={}", run.display()));
    }
    // Only the runs given: a models folder with nothing shipped.
    let no_models = dir.path().join("no-models");
    let eval = |agents: &str, policies: &[String]| {
        let mut cmd = std::process::Command::new(bin);
        cmd.args([
            "eval",
            "--split",
            "val",
            "--episodes",
            "3",
            "--json",
            "--agent",
            agents,
            "--dataset",
        ])
        .arg(&ds)
        .arg("--models")
        .arg(&no_models);
        for p in policies {
            cmd.args(["--policy", p]);
        }
        cmd.output().unwrap()
    };
    let map_e2e = policies.pop().unwrap();
    let map_reacher = policies.pop().unwrap();
    let map_pointnav = policies.pop().unwrap();
    let map_explore = policies.pop().unwrap();
    let out = eval("e2e-rl,2rl,hlpo,hlpo-map-rl", &policies);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 4);
    for (r, name) in rows.iter().zip(["e2e-rl", "2rl", "hlpo", "hlpo-map-rl"]) {
        assert_eq!(r["agent"], name);
        assert_eq!(r["episodes"], 3);
        let steps = r["steps"].as_f64().unwrap();
        assert!((1.0..=500.0).contains(&steps), "{name}: {steps}");
    }
    // PointNav and GoalReacher reading a crop of the controller's map:
    // `hlpo-mapcrop` needs the runs given as `pointnav-map` and
    // `reacher-map` and no plain ones (it plays those runs as its PointNav
    // and GoalReacher), beside `hlpo` with the plain ones.
    let with_map = [
        map_pointnav.replacen("pointnav=", "pointnav-map=", 1),
        policies[1].clone(),
        map_reacher.replacen("reacher=", "reacher-map=", 1),
    ];
    // One agent's run: its single row, for all 3 episodes.
    let one_agent = |agent: &str, policies: &[String]| {
        let out = eval(agent, policies);
        assert!(
            out.status.success(),
            "{agent}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let row: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(row["agent"], agent, "{row}");
        assert_eq!(row["episodes"], 3, "{row}");
    };
    one_agent("hlpo-mapcrop", &with_map);
    // 2RL with the map-reading Explore and GoalReacher.
    one_agent(
        "2rl-mapcrop",
        &[
            map_explore.replacen("explore=", "explore-map=", 1),
            with_map[2].clone(),
        ],
    );
    // E2E keeping its own map (its crop and the goal mask).
    one_agent("e2e-mapcrop", &[map_e2e.replacen("e2e=", "e2e-map=", 1)]);
    let all = [
        with_map.to_vec(),
        vec![policies[0].clone(), policies[2].clone()],
    ]
    .concat();
    let out = eval("hlpo,hlpo-mapcrop,hlpo-map-rl-mapcrop", &all);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A map-reading run as the plain skill is the user's choice (the
    // weights table names its preset); a plain run under a `-map` key is
    // refused: that key promises the map input.
    let out = eval(
        "hlpo",
        &[
            map_pointnav.clone(),
            policies[1].clone(),
            map_reacher.clone(),
        ],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for (plain, want) in [
        (
            policies[0].replacen("pointnav=", "pointnav-map=", 1),
            "is the pointnav skill reading its own map, but that run's preset cpu-small has no map input",
        ),
        (
            policies[2].replacen("reacher=", "reacher-map=", 1),
            "is the reacher skill reading its own map, but that run's preset cpu-small has no map input",
        ),
        (
            policies[1].replacen("explore=", "explore-map=", 1),
            "is the explore skill reading its own map, but that run's preset cpu-small has no map input",
        ),
        (
            policies[3].replacen("e2e=", "e2e-map=", 1),
            "is the e2e skill reading its own map, but that run's preset cpu-small has no map input",
        ),
    ] {
        let out = eval("hlpo-mapcrop,2rl-mapcrop,e2e-mapcrop", &[plain]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success() && err.contains(want), "{err}");
    }
    // The hlpo agent without its PointNav policy, and a run given as the
    // wrong skill.
    let out = eval("hlpo", &policies[1..]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--policy pointnav=RUN") && err.contains("ships none"),
        "{err}"
    );
    let wrong = vec![policies[1].replacen("explore=", "reacher=", 1)];
    let out = eval("2rl", &wrong);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("trained explore, not reacher"),
        "{err}"
    );
}

/// The source tree's models folder and its `SHA256SUMS` (path → digest).
fn shipped_models() -> (
    std::path::PathBuf,
    std::collections::BTreeMap<String, String>,
) {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let sums =
        scene::checksums::parse(&std::fs::read_to_string(shipped.join("SHA256SUMS")).unwrap())
            .unwrap();
    (shipped, sums)
}

/// Copies the shipped models folder (`models/`) into `to`.
fn copy_models(to: &Path) -> std::path::PathBuf {
    let (from, sums) = shipped_models();
    for f in sums.keys().map(String::as_str).chain(["SHA256SUMS"]) {
        std::fs::create_dir_all(to.join(f).parent().unwrap()).unwrap();
        std::fs::copy(from.join(f), to.join(f)).unwrap();
    }
    to.to_owned()
}

/// Puts the run `from` of a models folder in `to`'s place, resealed.
fn replace_run(models: &Path, from: &str, to: &str) {
    for f in ["config.json", "model.bpk"] {
        std::fs::copy(models.join(from).join(f), models.join(to).join(f)).unwrap();
    }
    reseal(models);
}

/// Rewrites `models/SHA256SUMS` for the files as they are now.
fn reseal(models: &Path) {
    let sums =
        scene::checksums::parse(&std::fs::read_to_string(models.join("SHA256SUMS")).unwrap())
            .unwrap();
    let text: String = sums
        .keys()
        .map(|f| {
            format!(
                "{}  {f}\n",
                scene::checksums::sha256_hex(&std::fs::read(models.join(f)).unwrap())
            )
        })
        .collect();
    std::fs::write(models.join("SHA256SUMS"), text).unwrap();
}

#[test]
fn the_shipped_skills_run_without_policy_and_broken_ones_are_named() {
    let bin = env!("CARGO_BIN_EXE_hlpo");
    let dir = tempfile::tempdir().unwrap();
    // Every shipped file is the one its SHA256SUMS records.
    let (shipped, sums) = shipped_models();
    let files: Vec<&str> = sums.keys().map(String::as_str).collect();
    scene::checksums::verify(&shipped, &files).unwrap();
    assert_eq!(
        scene::checksums::listed_runs(&shipped, "cpu-small").unwrap(),
        ["explore", "pointnav", "reacher"]
    );
    assert_eq!(
        scene::checksums::listed_runs(&shipped, "cpu-small-map").unwrap(),
        ["e2e", "explore", "pointnav", "reacher"]
    );
    let ds = common::virtual_dataset(dir.path(), &[4], 4);
    let eval = |models: &Path, agents: &str, out: &Path| {
        std::process::Command::new(bin)
            .args([
                "eval",
                "--split",
                "val",
                "--episodes",
                "2",
                "--agent",
                agents,
                "--dataset",
            ])
            .arg(&ds)
            .arg("--models")
            .arg(models)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    // No --policy: the shipped skills, named with their digests in results.md.
    let out = eval(
        &shipped,
        "hlpo,2rl,hlpo-map-rl,hlpo-mapcrop,hlpo-map-rl-mapcrop,2rl-mapcrop,e2e-mapcrop",
        &dir.path().join("eval"),
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(dir.path().join("eval/results.md")).unwrap();
    // Each policy with its preset and inputs as models/README.md lists them.
    for (key, dir, inputs) in [
        ("pointnav", "cpu-small/pointnav", "RGBD 40 × 30; point goal"),
        (
            "explore",
            "cpu-small/explore",
            "RGBD 40 × 30; GPS + compass",
        ),
        (
            "reacher",
            "cpu-small/reacher",
            "depth + goal mask 32 × 24; GPS + compass",
        ),
        (
            "pointnav-map",
            "cpu-small-map/pointnav",
            "depth + own-map crop 40 × 30; point goal",
        ),
        (
            "explore-map",
            "cpu-small-map/explore",
            "depth + own-map crop 40 × 30; GPS + compass",
        ),
        (
            "reacher-map",
            "cpu-small-map/reacher",
            "depth + goal mask + own-map crop 32 × 24; GPS + compass",
        ),
        (
            "e2e-map",
            "cpu-small-map/e2e",
            "depth + goal mask + own-map crop 40 × 30; GPS + compass, goal category",
        ),
    ] {
        let sha = &sums[&format!("{dir}/model.bpk")];
        let preset = dir.split('/').next().unwrap();
        assert!(
            md.contains(&format!(
                "| {key} | {preset} | {inputs} | shipped models/{dir} | `{sha}` |"
            )),
            "{md}"
        );
    }
    // The paper-input E2E is not shipped: it still needs --policy.
    let out = eval(&shipped, "e2e-rl", &dir.path().join("e2e"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--policy e2e=RUN"),
        "{err}"
    );
    // A truncated model, a missing config, a run of another skill or
    // preset in a skill's place: refused before any episode, naming it.
    let broken = |name: &str, edit: &dyn Fn(&Path), want: &[&str]| {
        let models = copy_models(&dir.path().join(name));
        edit(&models);
        let agent = if name.ends_with("-map") {
            "hlpo-mapcrop"
        } else {
            "hlpo"
        };
        let out = eval(&models, agent, &dir.path().join(format!("out-{name}")));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{name}: accepted");
        for w in want {
            assert!(err.contains(w), "{name}: {err}");
        }
        assert!(
            !dir.path().join(format!("out-{name}/results.md")).exists(),
            "{name}: partial output"
        );
    };
    broken(
        "truncated",
        &|m| {
            let f = m.join("cpu-small/pointnav/model.bpk");
            let bytes = std::fs::read(&f).unwrap();
            std::fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
        },
        &["cpu-small/pointnav/model.bpk", "truncated or replaced"],
    );
    broken(
        "missing",
        &|m| std::fs::remove_file(m.join("cpu-small/explore/config.json")).unwrap(),
        &["cpu-small/explore/config.json"],
    );
    broken(
        "other-skill",
        &|m| replace_run(m, "cpu-small/reacher", "cpu-small/pointnav"),
        &[
            "cpu-small/pointnav/config.json",
            "a reacher run of preset cpu-small, shipped as cpu-small/pointnav",
        ],
    );
    broken(
        "other-preset-map",
        &|m| replace_run(m, "cpu-small/pointnav", "cpu-small-map/pointnav"),
        &[
            "cpu-small-map/pointnav/config.json",
            "a pointnav run of preset cpu-small, shipped as cpu-small-map/pointnav",
        ],
    );
    broken(
        "other-preset",
        &|m| {
            let f = m.join("cpu-small/explore/config.json");
            let mut cfg: serde_json::Value =
                serde_json::from_slice(&std::fs::read(&f).unwrap()).unwrap();
            cfg["preset"]["name"] = "paper".into();
            std::fs::write(&f, serde_json::to_vec(&cfg).unwrap()).unwrap();
            reseal(m);
        },
        &["cpu-small/explore/config.json", "of preset paper"],
    );
}

#[test]
fn the_shipped_segmenter_gives_the_learned_column_and_a_broken_one_is_named() {
    let bin = env!("CARGO_BIN_EXE_hlpo");
    let dir = tempfile::tempdir().unwrap();
    let (shipped, sums) = shipped_models();
    let ds = common::virtual_dataset(dir.path(), &[4], 4);
    let eval = |models: &Path, extra: &[&std::ffi::OsStr], out: &Path| {
        std::process::Command::new(bin)
            .args(["eval", "--split", "val", "--episodes", "2"])
            .args(["--agent", "planning", "--semantic", "learned", "--dataset"])
            .arg(&ds)
            .arg("--models")
            .arg(models)
            .args(extra)
            .arg("--out")
            .arg(out)
            .output()
            .unwrap()
    };
    // No --segmenter: the shipped one, at the confidence chosen for it,
    // named with its digest in the weights table.
    let by_default = dir.path().join("default");
    let out = eval(&shipped, &[], &by_default);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let md = std::fs::read_to_string(by_default.join("results.md")).unwrap();
    let row = format!(
        "| segmenter | - | RGB 64 × 48, goal classes at p ≥ 0.8 | shipped models/segmenter | `{}` |",
        sums["segmenter/model.bpk"]
    );
    assert!(md.contains(&row), "{md}");
    // The same episodes as naming that run folder and that confidence.
    let named = dir.path().join("named");
    let folder = shipped.join("segmenter");
    let out = eval(
        &shipped,
        &[
            "--segmenter".as_ref(),
            folder.as_os_str(),
            "--segmenter-confidence".as_ref(),
            "0.8".as_ref(),
        ],
        &named,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let episodes = |d: &Path| std::fs::read(d.join("episodes_planning-learned.jsonl")).unwrap();
    assert_eq!(episodes(&by_default), episodes(&named));
    // A truncated segmenter is refused before any episode, named; a models
    // folder without one says what to pass.
    let models = copy_models(&dir.path().join("truncated"));
    let f = models.join("segmenter/model.bpk");
    let bytes = std::fs::read(&f).unwrap();
    std::fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
    let out = eval(&models, &[], &dir.path().join("out-truncated"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a truncated segmenter was accepted");
    for w in ["segmenter/model.bpk", "truncated or replaced"] {
        assert!(err.contains(w), "{err}");
    }
    assert!(!dir.path().join("out-truncated/results.md").exists());
    let none = copy_models(&dir.path().join("none"));
    std::fs::remove_dir_all(none.join("segmenter")).unwrap();
    let manifest = none.join("SHA256SUMS");
    let kept: String = std::fs::read_to_string(&manifest)
        .unwrap()
        .lines()
        .filter(|l| !l.contains("  segmenter/"))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(&manifest, kept).unwrap();
    let out = eval(&none, &[], &dir.path().join("out-none"));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains("--segmenter RUN")
            && err.contains("ships no segmenter"),
        "{err}"
    );
}
