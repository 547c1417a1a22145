//! Episodes made ready to run: a dataset split's scenes loaded once, one
//! geodesic field per goal category and level, every start checked, and
//! the run's body and grid checked against what the episodes were made
//! for. The evaluator and the trainer both start here.

use crate::dataset::{Dataset, Episode};
use crate::env::{Env, GoalField, ResetError, SimConfig};
use crate::world::SimScene;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
pub enum PrepareError {
    #[error("{}: scene `{scene_id}` of the dataset is missing (scenes are looked up under {})", path.display(), dir.display())]
    MissingScene {
        scene_id: String,
        path: PathBuf,
        dir: PathBuf,
    },
    #[error(transparent)]
    Scene(#[from] crate::world::SceneError),
    #[error(transparent)]
    Dataset(#[from] crate::dataset::DatasetError),
    #[error("no episode could be run: {0}")]
    NothingToRun(String),
    /// The run's body is not the one the episodes were made for.
    #[error(transparent)]
    Body(#[from] Box<landmarks::body::BodyMismatch>),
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
    agent: &landmarks::body::Body,
    limit: Option<usize>,
) -> Result<Prepared, PrepareError> {
    if let Some(r) = &ds.body {
        if !r.body.same_body(agent) {
            return Err(Box::new(landmarks::body::BodyMismatch {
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
            return Err(PrepareError::MissingScene {
                scene_id: id.clone(),
                path,
                dir: scenes_dir.to_owned(),
            });
        }
    }
    let loaded: Result<Vec<(String, Arc<SimScene>)>, PrepareError> = scene_ids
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
                return Err(PrepareError::GridMismatch {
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
        return Err(PrepareError::NothingToRun(if why.is_empty() {
            "the split has no episodes".into()
        } else {
            why.join(", ")
        }));
    }
    Ok(Prepared { tasks, skipped })
}
