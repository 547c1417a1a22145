//! ObjectNav-v1 dataset splits as habitat-lab's `ObjectNavDatasetV1` reads
//! them: `{split}/{split}.json.gz` (episodes inline, or none and one
//! content file per scene in `{split}/content/*.json.gz`), goals by
//! `"<basename(scene_id)>_<category>"`, view points' agent positions.
//! Our `landmarks`, `body` and `navigation` top-level keys are read when
//! present; every file that records a body must record the same one.

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct DatasetError {
    pub path: PathBuf,
    pub message: String,
}

#[derive(Clone, Debug)]
pub struct GoalObject {
    pub object_id: u64,
    pub category: String,
    pub position: [f64; 3],
    pub view_points: Vec<[f64; 3]>,
}

#[derive(Clone, Debug)]
pub struct Episode {
    pub episode_id: String,
    pub scene_id: String,
    pub start_position: [f64; 3],
    /// (x, y, z, w), habitat's `start_rotation`.
    pub start_rotation: [f64; 4],
    pub object_category: String,
    /// `info.geodesic_distance` as the dataset recorded it.
    pub geodesic_distance: Option<f64>,
    /// The goals of the episode's category, resolved as habitat-lab does:
    /// from the `goals_by_category` known when its file was read (keys are
    /// glb file names, so two scenes may share one; each file's own win).
    pub goals: Option<std::sync::Arc<Vec<GoalObject>>>,
}

/// A landmark as `mkepisodes` puts it beside the episodes.
#[derive(Clone, Debug)]
pub struct Landmark {
    pub id: u64,
    pub room_type: String,
    pub center: [f64; 3],
    pub level: usize,
    pub polygon: Vec<[f64; 2]>,
}

#[derive(Debug, Default)]
pub struct Dataset {
    pub split: String,
    pub episodes: Vec<Episode>,
    /// By `"<glb file name>_<category>"`, the last file's where names
    /// repeat (habitat's `goals_by_category`).
    pub goals: BTreeMap<String, std::sync::Arc<Vec<GoalObject>>>,
    /// By scene id.
    pub landmarks: BTreeMap<String, Vec<Landmark>>,
    /// `category_to_task_category_id`.
    pub categories: BTreeMap<String, u64>,
    /// The robot body and grid settings the episodes were made for (our
    /// `body` and `navigation` keys), with the first file that said so;
    /// `None` for datasets that record none (habitat's own).
    pub body: Option<RecordedBody>,
}

#[derive(Clone, Debug)]
pub struct RecordedBody {
    pub body: landmarks::body::Body,
    pub navigation: landmarks::nav::NavParams,
    pub file: PathBuf,
}

impl Episode {
    /// The goals key habitat-lab uses for this episode.
    pub fn goals_key(&self) -> String {
        let base = self.scene_id.rsplit('/').next().unwrap_or(&self.scene_id);
        format!("{base}_{}", self.object_category)
    }
}

fn num3(v: &Value) -> Option<[f64; 3]> {
    let a = v.as_array().filter(|a| a.len() == 3)?;
    let f: Vec<f64> = a.iter().filter_map(|x| x.as_f64()).collect();
    (f.len() == 3 && f.iter().all(|x| x.is_finite())).then(|| [f[0], f[1], f[2]])
}

fn num4(v: &Value) -> Option<[f64; 4]> {
    let a = v.as_array().filter(|a| a.len() == 4)?;
    let f: Vec<f64> = a.iter().filter_map(|x| x.as_f64()).collect();
    (f.len() == 4 && f.iter().all(|x| x.is_finite())).then(|| [f[0], f[1], f[2], f[3]])
}

impl Dataset {
    /// Reads split `split` of the dataset folder `dir`.
    pub fn read(dir: &Path, split: &str) -> Result<Dataset, DatasetError> {
        let split_file = dir.join(split).join(format!("{split}.json.gz"));
        let mut ds = Dataset {
            split: split.to_string(),
            ..Default::default()
        };
        let top = read_gz(&split_file)?;
        ds.add(&top, &split_file)?;
        let content = dir.join(split).join("content");
        if content.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(&content)
                .map_err(|e| DatasetError {
                    path: content.clone(),
                    message: format!("cannot list: {e}"),
                })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.to_string_lossy().ends_with(".json.gz"))
                .collect();
            files.sort();
            for f in files {
                let v = read_gz(&f)?;
                ds.add(&v, &f)?;
            }
        }
        if ds.episodes.is_empty() {
            return Err(DatasetError {
                path: split_file,
                message: "the split has no episodes".into(),
            });
        }
        Ok(ds)
    }

    /// Adds one file's episodes, goals, category map and landmarks.
    pub fn add(&mut self, v: &Value, path: &Path) -> Result<(), DatasetError> {
        let bad = |message: String| DatasetError {
            path: path.to_owned(),
            message,
        };
        if !v.is_object() {
            return Err(bad("not a JSON object".into()));
        }
        if let Some(m) = v["category_to_task_category_id"].as_object() {
            for (k, id) in m {
                let id = id
                    .as_u64()
                    .ok_or_else(|| bad(format!("category `{k}` has no integer id")))?;
                self.categories.insert(k.clone(), id);
            }
        }
        if let Some(g) = v["goals_by_category"].as_object() {
            for (key, list) in g {
                let list = list
                    .as_array()
                    .ok_or_else(|| bad(format!("goals `{key}` are not a list")))?;
                let mut out = Vec::new();
                for (k, o) in list.iter().enumerate() {
                    let position = num3(&o["position"])
                        .ok_or_else(|| bad(format!("goal {k} of `{key}`: no position")))?;
                    let view_points = o["view_points"]
                        .as_array()
                        .map(|vs| {
                            vs.iter()
                                .filter_map(|vp| num3(&vp["agent_state"]["position"]))
                                .collect()
                        })
                        .unwrap_or_default();
                    out.push(GoalObject {
                        object_id: o["object_id"].as_u64().unwrap_or(k as u64),
                        category: o["object_category"].as_str().unwrap_or_default().into(),
                        position,
                        view_points,
                    });
                }
                self.goals.insert(key.clone(), std::sync::Arc::new(out));
            }
        }
        let eps = v["episodes"]
            .as_array()
            .ok_or_else(|| bad("no `episodes` list".into()))?;
        for (k, e) in eps.iter().enumerate() {
            let field = |name: &str| bad(format!("episode {k}: no valid `{name}`"));
            self.episodes.push(Episode {
                episode_id: match &e["episode_id"] {
                    Value::String(s) => s.clone(),
                    Value::Number(n) => n.to_string(),
                    _ => return Err(field("episode_id")),
                },
                scene_id: e["scene_id"]
                    .as_str()
                    .ok_or_else(|| field("scene_id"))?
                    .to_string(),
                start_position: num3(&e["start_position"])
                    .ok_or_else(|| field("start_position"))?,
                start_rotation: num4(&e["start_rotation"])
                    .ok_or_else(|| field("start_rotation"))?,
                object_category: e["object_category"]
                    .as_str()
                    .ok_or_else(|| field("object_category"))?
                    .to_string(),
                geodesic_distance: e["info"]["geodesic_distance"].as_f64(),
                goals: None,
            });
            let ep = self.episodes.last_mut().expect("just pushed");
            ep.goals = self.goals.get(&ep.goals_key()).cloned();
        }
        self.add_body(v, path)?;
        if let Some(rooms) = v["landmarks"]["rooms"].as_array() {
            let scene = eps
                .first()
                .and_then(|e| e["scene_id"].as_str())
                .unwrap_or_default()
                .to_string();
            let mut out = Vec::new();
            for (k, r) in rooms.iter().enumerate() {
                let center =
                    num3(&r["center"]).ok_or_else(|| bad(format!("landmark {k}: no centre")))?;
                out.push(Landmark {
                    id: r["id"].as_u64().unwrap_or(k as u64),
                    room_type: r["type"].as_str().unwrap_or("unknown").into(),
                    center,
                    level: r["level"].as_u64().unwrap_or(0) as usize,
                    polygon: r["polygon"]
                        .as_array()
                        .map(|p| {
                            p.iter()
                                .filter_map(|q| {
                                    let a = q.as_array()?;
                                    Some([a.first()?.as_f64()?, a.get(1)?.as_f64()?])
                                })
                                .collect()
                        })
                        .unwrap_or_default(),
                });
            }
            if !scene.is_empty() {
                self.landmarks.insert(scene, out);
            }
        }
        Ok(())
    }

    /// A file's `body` and `navigation`: both or neither, checked, and the
    /// same as every earlier file's.
    fn add_body(&mut self, v: &Value, path: &Path) -> Result<(), DatasetError> {
        let bad = |message: String| DatasetError {
            path: path.to_owned(),
            message,
        };
        let (body, navigation) = match (v.get("body"), v.get("navigation")) {
            (None, None) => return Ok(()),
            (Some(b), Some(n)) => (b, n),
            _ => return Err(bad("records only one of `body` and `navigation`".into())),
        };
        let body: landmarks::body::Body = serde_json::from_value(body.clone())
            .map_err(|e| bad(format!("`body` is not a robot body: {e}")))?;
        body.check().map_err(|e| bad(format!("`body`: {e}")))?;
        let navigation: landmarks::nav::NavParams = serde_json::from_value(navigation.clone())
            .map_err(|e| bad(format!("`navigation` is not a grid's settings: {e}")))?;
        navigation
            .check()
            .map_err(|e| bad(format!("`navigation`: {e}")))?;
        match &self.body {
            Some(first) if !first.body.same_body(&body) || first.navigation != navigation => {
                Err(bad(format!(
                    "episodes made for the body {} on a {} m grid, but {} holds episodes for {} on a {} m grid: one dataset is for one body",
                    body.describe(),
                    navigation.cell,
                    first.file.display(),
                    first.body.describe(),
                    first.navigation.cell
                )))
            }
            Some(_) => Ok(()),
            None => {
                self.body = Some(RecordedBody {
                    body,
                    navigation,
                    file: path.to_owned(),
                });
                Ok(())
            }
        }
    }

    /// Scene ids in first-seen order.
    pub fn scene_ids(&self) -> Vec<String> {
        let mut seen = std::collections::BTreeSet::new();
        self.episodes
            .iter()
            .filter(|e| seen.insert(e.scene_id.clone()))
            .map(|e| e.scene_id.clone())
            .collect()
    }
}

fn read_gz(path: &Path) -> Result<Value, DatasetError> {
    // export's messages start with the path; ours adds it once.
    export::habitat::read_gz(path).map_err(|m| DatasetError {
        path: path.to_owned(),
        message: m
            .strip_prefix(&format!("{}: ", path.display()))
            .unwrap_or(&m)
            .to_string(),
    })
}
