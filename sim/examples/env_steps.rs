//! Environment steps per second: `N` environments with depth + semantic
//! cameras stepped together (`VecEnv`, rayon over the machine's cores),
//! random actions, a new episode as soon as one ends.
//!
//! `cargo run --release -p sim --example env_steps -- DATASET SPLIT [ENVS] [STEPS] [WIDTH HEIGHT]`

use sim::env::{Action, Env, SimConfig, VecEnv};
use sim::sensors::SensorSuite;
use std::sync::Arc;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        a.len() >= 3,
        "usage: env_steps DATASET SPLIT [ENVS] [STEPS] [WIDTH HEIGHT]"
    );
    let dataset = std::path::Path::new(&a[1]);
    let n: usize = a.get(3).map_or(Ok(16), |s| s.parse())?;
    let steps: usize = a.get(4).map_or(Ok(200), |s| s.parse())?;
    let w: usize = a.get(5).map_or(Ok(128), |s| s.parse())?;
    let h: usize = a.get(6).map_or(Ok(96), |s| s.parse())?;
    let ds = sim::dataset::Dataset::read(dataset, &a[2])?;
    let scenes = dataset.canonicalize()?.parent().unwrap().to_owned();
    let t = Instant::now();
    let prep = sim::prepare::prepare(&ds, &scenes, &Default::default(), Some(4 * n))?;
    let load_s = t.elapsed().as_secs_f64();
    let mut suite = SensorSuite::objectnav(w, h, 0.88);
    suite.rgb = None;
    let config = Arc::new(SimConfig {
        sensors: suite,
        ..Default::default()
    });
    let make = |k: usize| -> Env {
        let task = &prep.tasks[k % prep.tasks.len()];
        Env::new(
            task.scene.clone(),
            config.clone(),
            task.episode.clone(),
            task.goal.clone(),
            task.category_id,
        )
        .expect("checked")
    };
    let mut next = n;
    let mut envs = VecEnv {
        envs: (0..n).map(make).collect(),
    };
    let mut state = 0x2545F4914F6CDD1Du64;
    let t = Instant::now();
    let mut pixels = 0usize;
    for _ in 0..steps {
        let actions: Vec<Action> = (0..n)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                [Action::MoveForward, Action::TurnLeft, Action::TurnRight][(state % 3) as usize]
            })
            .collect();
        let obs = envs.step(&actions);
        pixels += obs
            .iter()
            .map(|o| o.depth.as_ref().map_or(0, |d| d.len()))
            .sum::<usize>();
        for e in envs.envs.iter_mut() {
            if e.done {
                *e = make(next);
                next += 1;
            }
        }
    }
    let secs = t.elapsed().as_secs_f64();
    println!(
        "{}",
        serde_json::json!({
            "envs": n, "steps": steps * n, "threads": rayon::current_num_threads(),
            "triangles": prep.tasks[0].scene.mesh.triangles.len(), "resolution": [w, h],
            "load_s": load_s, "env_steps_per_s": (steps * n) as f64 / secs, "depth_pixels": pixels,
        })
    );
    Ok(())
}
