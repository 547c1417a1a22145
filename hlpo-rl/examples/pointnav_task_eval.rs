//! A trained PointNav run on its own task (the trainer's episodes, sensors
//! and success rule: stop within 0.36 m geodesic, 500 steps, actions
//! sampled) on a dataset split's scenes: success overall, by start
//! geodesic and by scene, the action shares by scene, and the depth
//! frames' share of pixels at 0 (nearer than the minimum) and at the
//! range. The skill alone, without HLPO's controller around it: where
//! `hlpo` loses inside a PointNav call, this says whether the skill fails
//! on those buildings.
//!
//!     cargo run --release -p hlpo-rl --example pointnav_task_eval -- RUN DATASET SPLIT SCENES_DIR [EPISODES] [direct|resampled]
//!
//! `resampled` renders the controller's 128 × 96 frames and resamples them
//! as evaluation does (not for a map-reading preset, whose environment map
//! is made from the training camera). `PN_VERBOSE=1` prints every episode.

use hlpo_rl::policy::{LoadedPolicy, PolicyRunner};
use hlpo_rl::tasks::{TaskEnv, TaskParams};
use scene::rng::SplitMix64;
use std::collections::BTreeMap;
use std::sync::Arc;

fn main() {
    if let Err(e) = run() {
        eprintln!("pointnav_task_eval: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 5 {
        return Err(
            "usage: pointnav_task_eval RUN DATASET SPLIT SCENES_DIR [EPISODES] [direct|resampled]"
                .into(),
        );
    }
    let policy = Arc::new(LoadedPolicy::load(a[1].as_ref())?);
    let p = &policy.preset;
    if p.skill != hlpo_rl::presets::Skill::PointNav {
        return Err(format!("{}: a {} run, not pointnav", a[1], p.skill.name()));
    }
    let episodes: usize = match a.get(5) {
        Some(s) => s.parse().map_err(|_| format!("EPISODES {s:?}"))?,
        None => 100,
    };
    let resampled = match a.get(6).map(String::as_str) {
        None | Some("direct") => false,
        Some("resampled") if !p.image.map => true,
        Some(m) => return Err(format!("mode {m:?}: direct, or resampled (no map presets)")),
    };
    let body = landmarks::body::Body::default();
    let data = Arc::new(hlpo_rl::train::load_data(
        a[2].as_ref(),
        &a[3],
        a[4].as_ref(),
        &body,
        p.skill,
    )?);
    let params = TaskParams {
        agent_map: p.image.map,
        ..policy.task.clone()
    };
    let camera_height = data.scenes[0].agent.camera_height;
    let mut sim = hlpo_rl::tasks::sim_config(p, &params, camera_height);
    let (w, h) = if resampled {
        let mut s = agents::agent::trained_sensors();
        for c in s.cameras_mut() {
            c.resampled_to = vec![[p.net.width, p.net.height]];
        }
        s.semantic = None;
        sim.sensors = s;
        (agents::agent::TRAINED_WIDTH, agents::agent::TRAINED_HEIGHT)
    } else {
        (p.net.width, p.net.height)
    };
    let mut env = TaskEnv::new(
        p.skill,
        params,
        Arc::new(sim),
        data.clone(),
        SplitMix64::keyed(7, "pointnav-task-eval"),
    )?;
    // The curriculum's end: the whole geodesic range.
    env.run_steps = u64::MAX / 2;
    let mut obs = env.reset();
    let mut runner = PolicyRunner::new(policy.clone(), 0, "pointnav-task-eval");
    let planes = p.net.width * p.net.height;
    let verbose = std::env::var_os("PN_VERBOSE").is_some();
    let mut by_range = [[0usize; 2]; 4];
    let mut by_scene: BTreeMap<String, [usize; 2]> = BTreeMap::new();
    let mut actions: BTreeMap<String, [usize; 4]> = BTreeMap::new();
    let mut depth: BTreeMap<String, [f64; 3]> = BTreeMap::new();
    let mut start = env.env.start_distance;
    let mut done = 0;
    while done < episodes {
        // The episode's scene (a finished step has already drawn the next).
        let scene = env.env.scene.name.clone();
        if let Some(d) = &obs.depth {
            let f = depth.entry(scene.clone()).or_default();
            let n = d.len() as f64;
            f[0] += d.iter().filter(|&&v| v <= 0.0).count() as f64 / n;
            f[1] += d.iter().filter(|&&v| v >= 1.0).count() as f64 / n;
            f[2] += 1.0;
        }
        let (mut frame, mut vector) = (Vec::new(), Vec::new());
        env.encode(p, &obs, &mut frame, &mut vector);
        // A map-reading preset's crop: the planes after the camera's.
        let crop = if p.image.map {
            &frame[frame.len() - hlpo_rl::mapcrop::MAP_CHANNELS * planes..]
        } else {
            &[][..]
        };
        let act = runner.act(&obs, w, h, &vector, crop, "");
        actions.entry(scene.clone()).or_default()[act as usize] += 1;
        let (_, stats, next) = env.step(act);
        obs = next;
        let Some(s) = stats else { continue };
        let won = (s.success > 0.5) as usize;
        if verbose {
            println!(
                "{scene}: start {start:.2} m, end {:.2} m, {} steps, {} collisions, success {won}",
                s.distance_to_goal, s.steps, s.collisions
            );
        }
        let r = ((start / 2.5) as usize).min(3);
        by_range[r][0] += 1;
        by_range[r][1] += won;
        let e = by_scene.entry(scene).or_default();
        e[0] += 1;
        e[1] += won;
        done += 1;
        runner.restart();
        start = env.env.start_distance;
    }
    let won: usize = by_range.iter().map(|b| b[1]).sum();
    println!(
        "{episodes} episodes, success {:.3}; (episodes, successes) by start geodesic 0-2.5 / 2.5-5 / 5-7.5 / 7.5+ m: {by_range:?}",
        won as f64 / episodes as f64
    );
    println!("(episodes, successes) by scene: {by_scene:?}");
    println!("actions (stop, forward, left, right) by scene: {actions:?}");
    for (scene, f) in &depth {
        println!(
            "{scene}: depth pixels at 0 {:.3}, at the range {:.3} ({} frames)",
            f[0] / f[2],
            f[1] / f[2],
            f[2]
        );
    }
    Ok(())
}
