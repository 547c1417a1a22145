//! Evaluation: a prepared split's episodes (`sim::prepare`), one agent,
//! in parallel over episodes (each with its own seeded agent, so results
//! do not depend on the thread count), with habitat-lab's measures
//! averaged the way habitat-lab's benchmark does (mean over episodes).
//! The agent comes from a factory, so the evaluator knows no agent.

use crate::agent::Agent;
use rayon::prelude::*;
use sim::env::{Env, EpisodeResult, SimConfig};
use sim::prepare::Task;
use sim::record::{episode_file_name, RecordError, Recorder};
use sim::sensors::SensorSuite;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Prepare(#[from] sim::prepare::PrepareError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("the depth network was trained at a {trained}° field of view, but this agent's depth camera has {camera}°: its depths would be read with the wrong geometry")]
    DepthEstimatorFov { trained: f64, camera: f64 },
}

/// A fresh agent for one episode, from the run's seed and the episode's id.
pub type AgentFactory<'a> = dyn Fn(u64, &str) -> Box<dyn Agent> + Sync + 'a;

/// What a run records besides its results: for the first `episodes`
/// episodes, one MCAP each into `mcap` and one top-down PNG each into
/// `pictures`.
#[derive(Clone, Debug, Default)]
pub struct RecordOptions {
    pub mcap: Option<PathBuf>,
    pub pictures: Option<PathBuf>,
    pub episodes: usize,
}

/// Runs every task with the agents `make` makes; results in task order.
pub fn run(
    tasks: &[Task],
    base: &SimConfig,
    make: &AgentFactory,
    record: &RecordOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeResult>, EvalError> {
    let probe = make(base.seed, "");
    let mut config = base.clone();
    config.sensors = probe.sensors();
    if let (Some(est), Some(d)) = (&config.depth_estimator, &config.sensors.depth) {
        let (trained, camera) = (est.0.hfov_deg(), d.camera.hfov_deg);
        if (trained - camera).abs() > 1e-9 {
            return Err(EvalError::DepthEstimatorFov { trained, camera });
        }
    }
    // Cameras sit at the agent model's camera height (a URDF's, or 0.88).
    if let Some(t) = tasks.first() {
        let h = t.scene.agent.camera_height;
        for cam in config.sensors.cameras_mut() {
            cam.position[1] = h;
        }
    }
    let mut recorded = config.clone();
    // Recordings show whole frames.
    recorded.sensors = recorded.sensors.every_pixel();
    if recorded.sensors == SensorSuite::default() {
        // Recordings show what a camera would see even for blind agents.
        recorded.sensors = SensorSuite::objectnav(
            128,
            96,
            tasks.first().map_or(0.88, |t| t.scene.agent.camera_height),
        );
    }
    let (config, recorded) = (Arc::new(config), Arc::new(recorded));
    tasks
        .par_iter()
        .enumerate()
        .map(|(k, t)| {
            let c = if record.mcap.is_some() && k < record.episodes {
                &recorded
            } else {
                &config
            };
            let r = run_episode(t, c, make, record, k);
            progress();
            r
        })
        .collect()
}

fn run_episode(
    t: &Task,
    config: &Arc<SimConfig>,
    make: &AgentFactory,
    record: &RecordOptions,
    index: usize,
) -> Result<EpisodeResult, EvalError> {
    let mut agent = make(config.seed, &t.episode.episode_id);
    let mut env = Env::new(
        t.scene.clone(),
        config.clone(),
        t.episode.clone(),
        t.goal.clone(),
        t.category_id,
    )
    .expect("start checked in prepare");
    let recording = index < record.episodes;
    let mut recorder = match &record.mcap {
        Some(_) if recording => Some(Recorder::new()?),
        _ => None,
    };
    let mut obs = env.observe();
    if let Some(r) = recorder.as_mut() {
        r.start(&env)?;
        r.step(&env, &obs, None)?;
    }
    let mut decisions = Vec::new();
    while !env.done {
        let action = agent.act(&env, &obs);
        let made = agent.decisions();
        env.step(action);
        obs = env.observe();
        if let Some(r) = recorder.as_mut() {
            r.decisions(env.steps, &made)?;
            r.step(&env, &obs, Some(action))?;
        }
        decisions.extend(made);
    }
    let mut result = env.result();
    result.decisions = decisions;
    let stem = episode_file_name(&result);
    if let (Some(r), Some(dir)) = (recorder, &record.mcap) {
        r.finish(&dir.join(format!("{stem}.mcap")))?;
    }
    if let Some(dir) = &record.pictures {
        if recording {
            let img = sim::picture::render(&env, &result);
            let path = dir.join(format!("{stem}.png"));
            scene::output::write_atomic(&path, &scene::draw::png_bytes(&img)).map_err(
                |source| RecordError::Io {
                    path: path.display().to_string(),
                    source,
                },
            )?;
        }
    }
    Ok(result)
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct CategorySummary {
    pub episodes: usize,
    pub success: f64,
    pub spl: f64,
    pub soft_spl: f64,
}

/// The `--json` summary: means over episodes.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    pub agent: String,
    /// "gt", "learned" or "noisy" (the semantic sensor's mode).
    pub semantic: String,
    pub episodes: usize,
    pub success: f64,
    pub spl: f64,
    pub soft_spl: f64,
    pub distance_to_goal: f64,
    pub steps: f64,
    pub collisions: f64,
    pub per_category: BTreeMap<String, CategorySummary>,
    pub skipped: BTreeMap<String, usize>,
}

fn round4(v: f64) -> f64 {
    (v * 1e4).round() / 1e4
}

pub fn summarise(
    agent: &str,
    semantic: &str,
    results: &[EpisodeResult],
    skipped: &BTreeMap<String, usize>,
) -> Summary {
    let n = results.len().max(1) as f64;
    let mean = |f: &dyn Fn(&EpisodeResult) -> f64| round4(results.iter().map(f).sum::<f64>() / n);
    let mut per: BTreeMap<String, CategorySummary> = BTreeMap::new();
    for r in results {
        let c = per.entry(r.category.clone()).or_default();
        c.episodes += 1;
        c.success += r.success;
        c.spl += r.spl;
        c.soft_spl += r.soft_spl;
    }
    for c in per.values_mut() {
        let k = c.episodes as f64;
        c.success = round4(c.success / k);
        c.spl = round4(c.spl / k);
        c.soft_spl = round4(c.soft_spl / k);
    }
    Summary {
        agent: agent.to_string(),
        semantic: semantic.to_string(),
        episodes: results.len(),
        success: mean(&|r| r.success),
        spl: mean(&|r| r.spl),
        soft_spl: mean(&|r| r.soft_spl),
        distance_to_goal: mean(&|r| r.distance_to_goal),
        steps: mean(&|r| r.steps as f64),
        collisions: mean(&|r| r.collisions as f64),
        per_category: per,
        skipped: skipped.clone(),
    }
}

/// The paper's Table 1 shape: per agent, Success / SoftSPL / SPL with
/// ground-truth and with noisy semantics, then per-category success.
pub fn results_markdown(rows: &[Summary]) -> String {
    let mut agents: Vec<&str> = Vec::new();
    for r in rows {
        if !agents.contains(&r.agent.as_str()) {
            agents.push(&r.agent);
        }
    }
    let find = |a: &str, m: &str| rows.iter().find(|r| r.agent == a && r.semantic == m);
    let cell = |r: Option<&Summary>| {
        r.map_or("—".to_string(), |r| {
            format!("{:.3} / {:.3} / {:.3}", r.success, r.soft_spl, r.spl)
        })
    };
    let episodes = rows.first().map_or(0, |r| r.episodes);
    // A learned column only where a segmenter ran, and then a noisy one
    // only where the noise model ran too (tables without a learned column
    // keep their bytes, an empty noisy column included).
    let learned = rows.iter().any(|r| r.semantic == "learned");
    let noisy = rows.iter().any(|r| r.semantic == "noisy");
    let columns: Vec<(&str, &str)> = [
        ("gt", "GT semantic"),
        ("learned", "Learned semantic"),
        ("noisy", "Noisy semantic"),
    ]
    .into_iter()
    .filter(|(m, _)| match *m {
        "learned" => learned,
        "noisy" => noisy || !learned,
        _ => true,
    })
    .collect();
    let mut s = format!(
        "# Results\n\n{episodes} episodes per row. Success / SoftSPL / SPL (habitat-lab's definitions).\n\n| Method |"
    );
    for (_, title) in &columns {
        s += &format!(" {title} |");
    }
    s += &format!("\n|---|{}\n", "---|".repeat(columns.len()));
    for a in &agents {
        s += &format!("| {a} |");
        for (mode, _) in &columns {
            s += &format!(" {} |", cell(find(a, mode)));
        }
        s += "\n";
    }
    let mut cats: Vec<&String> = rows.iter().flat_map(|r| r.per_category.keys()).collect();
    cats.sort();
    cats.dedup();
    s += "\n## Success per category\n\n| Category |";
    for r in rows {
        s += &format!(" {} ({}) |", r.agent, r.semantic);
    }
    s += "\n|---|";
    for _ in rows {
        s += "---|";
    }
    s += "\n";
    for c in cats {
        s += &format!("| {c} |");
        for r in rows {
            match r.per_category.get(c) {
                Some(v) => s += &format!(" {:.2} ({}) |", v.success, v.episodes),
                None => s += " — |",
            }
        }
        s += "\n";
    }
    if let Some((why, n)) = rows.first().and_then(|r| r.skipped.iter().next()) {
        s += &format!("\nSkipped episodes: {n} × {why}");
        for (why, n) in rows[0].skipped.iter().skip(1) {
            s += &format!(", {n} × {why}");
        }
        s += ".\n";
    }
    s
}
