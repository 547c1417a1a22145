//! Evaluation: a dataset split's episodes on their scenes, one agent, in
//! parallel over episodes (each with its own seeded agent, so results do
//! not depend on the thread count), with habitat-lab's measures averaged
//! the way habitat-lab's benchmark does (mean over episodes).

use crate::agents;
use crate::dataset::{Dataset, Episode};
use crate::record::{episode_file_name, Recorder};
use crate::scene::SimScene;
use crate::sensors::SensorSuite;
use crate::sim::{Env, EpisodeResult, GoalField, ResetError, SimConfig};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error("{}: scene `{scene_id}` of the dataset is missing (scenes are looked up under {})", path.display(), dir.display())]
    MissingScene {
        scene_id: String,
        path: PathBuf,
        dir: PathBuf,
    },
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("unknown agent `{0}` (known: {1})")]
    UnknownAgent(String, String),
    #[error("no episode could be run: {0}")]
    NothingToRun(String),
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// The run's body is not the one the episodes were made for.
    #[error(transparent)]
    Body(#[from] Box<landmarks::agent::BodyMismatch>),
    #[error("{}: the episodes were made on the grid {dataset}, but scene `{scene_id}`'s landmarks.json now records {scene}: make the episodes again", file.display())]
    GridMismatch {
        file: PathBuf,
        scene_id: String,
        /// The two grids' settings, as JSON.
        dataset: String,
        scene: String,
    },
}

/// An episode ready to run.
pub struct Task {
    pub scene: Arc<SimScene>,
    pub episode: Episode,
    pub goal: Arc<GoalField>,
    pub category_id: u32,
}

pub struct Prepared {
    pub tasks: Vec<Task>,
    /// Episodes left out, by reason.
    pub skipped: BTreeMap<String, usize>,
}

/// Loads the scenes of the first `limit` episodes of `ds` from
/// `scenes_dir` (habitat's `scenes_dir` + `scene_id`), computes one
/// geodesic field per goal category and level, and checks every start.
/// `agent` must be the body the dataset records (and each scene's
/// landmarks.json), and the scenes' grids the dataset's.
pub fn prepare(
    ds: &Dataset,
    scenes_dir: &Path,
    agent: &landmarks::agent::Agent,
    limit: Option<usize>,
) -> Result<Prepared, EvalError> {
    if let Some(r) = &ds.body {
        if !r.body.same_body(agent) {
            return Err(Box::new(landmarks::agent::BodyMismatch {
                recorded_in: r.file.clone(),
                what: "the episodes were made for the body",
                recorded: r.body.clone(),
                given: agent.clone(),
                remedy: format!(
                    "pass that body (--urdf {}), or make episodes for this one",
                    r.body.source
                ),
            })
            .into());
        }
    }
    let episodes: Vec<&Episode> = ds
        .episodes
        .iter()
        .take(limit.unwrap_or(usize::MAX))
        .collect();
    let mut scene_ids: Vec<String> = Vec::new();
    for e in &episodes {
        if !scene_ids.contains(&e.scene_id) {
            scene_ids.push(e.scene_id.clone());
        }
    }
    for id in &scene_ids {
        let path = scenes_dir.join(id);
        if !path.is_file() {
            return Err(EvalError::MissingScene {
                scene_id: id.clone(),
                path,
                dir: scenes_dir.to_owned(),
            });
        }
    }
    let loaded: Result<Vec<(String, Arc<SimScene>)>, EvalError> = scene_ids
        .par_iter()
        .map(|id| {
            let glb = scenes_dir.join(id);
            let folder = scene::output::folder_of(&glb).to_owned();
            Ok((id.clone(), Arc::new(SimScene::load(&folder, agent)?)))
        })
        .collect();
    let scenes: BTreeMap<String, Arc<SimScene>> = loaded?.into_iter().collect();
    if let Some(r) = &ds.body {
        for (id, s) in &scenes {
            if s.nav_params != r.navigation {
                return Err(EvalError::GridMismatch {
                    file: r.file.clone(),
                    scene_id: id.clone(),
                    dataset: serde_json::to_string(&r.navigation).unwrap_or_default(),
                    scene: serde_json::to_string(&s.nav_params).unwrap_or_default(),
                });
            }
        }
    }
    let mut skipped: BTreeMap<String, usize> = BTreeMap::new();
    let mut skip = |why: &str| *skipped.entry(why.to_string()).or_default() += 1;
    // (scene, goals key, level) → field, computed in parallel.
    let mut wanted: BTreeMap<(String, String, usize), Arc<Vec<crate::dataset::GoalObject>>> =
        BTreeMap::new();
    let mut plan = Vec::new();
    for e in &episodes {
        let scene = &scenes[&e.scene_id];
        let Some(&category_id) = ds.categories.get(&e.object_category) else {
            skip("unknown category");
            continue;
        };
        let key = e.goals_key();
        let Some(goals) = e.goals.clone() else {
            skip("no goals for the category");
            continue;
        };
        let heights = scene.nav.levels.iter().map(|l| l.height);
        let Some(level) = landmarks::nav::level_for(heights, e.start_position[1]) else {
            skip("scene has no navigable level");
            continue;
        };
        wanted.insert((e.scene_id.clone(), key.clone(), level), goals);
        plan.push((*e, key, level, category_id as u32));
    }
    let fields: BTreeMap<(String, String, usize), Option<Arc<GoalField>>> = wanted
        .into_iter()
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|((scene, key, level), goals)| {
            let f = GoalField::new(&scenes[&scene], &goals, level).map(Arc::new);
            ((scene, key, level), f)
        })
        .collect();
    let mut tasks = Vec::new();
    for (e, key, level, category_id) in plan {
        let Some(goal) = fields[&(e.scene_id.clone(), key, level)].clone() else {
            skip("no goal view point on the start's level");
            continue;
        };
        let scene = scenes[&e.scene_id].clone();
        // Checked here so a bad start is a counted skip, not a run.
        match Env::new(
            scene.clone(),
            Arc::new(SimConfig::default()),
            e.clone(),
            goal.clone(),
            category_id,
        ) {
            Ok(_) => tasks.push(Task {
                scene,
                episode: e.clone(),
                goal,
                category_id,
            }),
            Err(ResetError::StartNotNavigable(_)) => skip("start not navigable"),
            Err(ResetError::Unreachable(_)) => skip("goal unreachable from the start"),
        }
    }
    if tasks.is_empty() {
        let why: Vec<String> = skipped.iter().map(|(k, v)| format!("{v} × {k}")).collect();
        return Err(EvalError::NothingToRun(if why.is_empty() {
            "the split has no episodes".into()
        } else {
            why.join(", ")
        }));
    }
    Ok(Prepared { tasks, skipped })
}

/// What a run records besides its results: for the first `episodes`
/// episodes, one MCAP each into `mcap` and one top-down PNG each into
/// `pictures`.
#[derive(Clone, Debug, Default)]
pub struct RecordOptions {
    pub mcap: Option<PathBuf>,
    pub pictures: Option<PathBuf>,
    pub episodes: usize,
}

/// Runs every task with agent `name`; results in task order.
pub fn run(
    tasks: &[Task],
    base: &SimConfig,
    name: &str,
    ctx: &agents::AgentContext,
    record: &RecordOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<EpisodeResult>, EvalError> {
    let seed = base.seed;
    let probe = agents::make(name, seed, "", ctx)
        .ok_or_else(|| EvalError::UnknownAgent(name.to_string(), agents::names()))?;
    let mut config = base.clone();
    config.sensors = probe.sensors();
    // Cameras sit at the agent model's camera height (a URDF's, or 0.88).
    if let Some(t) = tasks.first() {
        let h = t.scene.agent.camera_height;
        let s = &mut config.sensors;
        for cam in [
            s.depth.as_mut().map(|d| &mut d.camera),
            s.rgb.as_mut(),
            s.semantic.as_mut(),
        ]
        .into_iter()
        .flatten()
        {
            cam.position[1] = h;
        }
    }
    let mut recorded = config.clone();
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
            let r = run_episode(t, c, name, ctx, record, k);
            progress();
            r
        })
        .collect()
}

fn run_episode(
    t: &Task,
    config: &Arc<SimConfig>,
    name: &str,
    ctx: &agents::AgentContext,
    record: &RecordOptions,
    index: usize,
) -> Result<EpisodeResult, EvalError> {
    let mut agent =
        agents::make(name, config.seed, &t.episode.episode_id, ctx).expect("agent checked");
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
            let img = crate::picture::render(&env, &result);
            let path = dir.join(format!("{stem}.png"));
            scene::output::write_atomic(&path, &scene::draw::png_bytes(&img)).map_err(
                |source| crate::record::RecordError::Io {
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
    /// "gt" or "noisy" (the semantic sensor's mode).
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
    let mut s = format!(
        "# Results\n\n{episodes} episodes per row. Success / SoftSPL / SPL (habitat-lab's definitions).\n\n| Method | GT semantic | Noisy semantic |\n|---|---|---|\n"
    );
    for a in &agents {
        s += &format!(
            "| {a} | {} | {} |\n",
            cell(find(a, "gt")),
            cell(find(a, "noisy"))
        );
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
