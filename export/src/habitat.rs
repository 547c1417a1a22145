//! Habitat ObjectNav-v1 files, exactly as habitat-lab's
//! `ObjectNavDatasetV1.from_json` loads them: a split file
//! `{split}/{split}.json.gz` (`episodes: []` and the category maps) and a
//! content file per scene `{split}/content/{scene}.json.gz` (`episodes`,
//! `goals_by_category` keyed `"<glb file name>_<category>"`, the maps, and
//! our `landmarks`, `body` (the robot body the episodes were made for) and
//! `navigation` (its grid's settings) beside them: the loader reads known
//! keys only, while an episode or goal with an unknown key would fail it).
//! Floats to 5 decimals; gzip without a timestamp, so files are
//! byte-identical.

use crate::{category_maps, round5, round5_all, Episode, Goal};
use landmarks::body::Body;
use landmarks::file::Landmarks;
use landmarks::nav::NavParams;
use serde_json::{json, Value};
use std::io::{Read, Write};
use std::path::Path;

pub const SCENE_DATASET_CONFIG: &str = "scene_dataset_config.json";

pub fn content(
    scene_id: &str,
    glb_name: &str,
    goals: &[Goal],
    episodes: &[Episode],
    marks: Option<&Landmarks>,
    body: &Body,
    navigation: &NavParams,
) -> Value {
    let (task, mp3d) = category_maps();
    let mut by_cat: serde_json::Map<String, Value> = serde_json::Map::new();
    let task_ids = task.as_object().expect("map").clone();
    for g in goals {
        let key = format!("{glb_name}_{}", g.object.category);
        let entry = by_cat.entry(key).or_insert_with(|| json!([]));
        entry.as_array_mut().expect("list").push(json!({
            "position": round5_all(g.object.center),
            "radius": null,
            "object_id": g.object.id,
            "object_name": format!("{}_{}", g.object.category, g.object.id),
            "object_name_id": null,
            "object_category": g.object.category,
            "room_id": g.room.as_ref().map(|r| r.0.to_string()),
            "room_name": g.room.as_ref().map(|r| r.1.clone()),
            "view_points": g.view_points.iter().map(|v| json!({
                "agent_state": {"position": round5_all(v.position), "rotation": round5_all(v.rotation)},
                "iou": round5(v.iou),
            })).collect::<Vec<_>>(),
        }));
    }
    let eps: Vec<Value> = episodes
        .iter()
        .enumerate()
        .map(|(k, e)| {
            debug_assert!(task_ids.contains_key(&e.category));
            json!({
                "episode_id": k.to_string(),
                "scene_id": scene_id,
                "scene_dataset_config": SCENE_DATASET_CONFIG,
                "additional_obj_config_paths": [],
                "start_position": round5_all(e.start),
                "start_rotation": round5_all(e.rotation),
                "info": {
                    "geodesic_distance": round5(e.geodesic),
                    "euclidean_distance": round5(e.euclidean),
                    "closest_goal_object_id": e.closest_goal,
                },
                "goals": [],
                "start_room": e.start_room.map(|r| r.to_string()),
                "shortest_paths": null,
                "object_category": e.category,
            })
        })
        .collect();
    let rooms: Vec<Value> = marks
        .map(|m| {
            m.rooms
                .iter()
                .map(|r| {
                    json!({
                        "id": r.id, "type": r.room_type, "center": round5_all(r.center),
                        "level": r.level, "area_m2": r.area_m2,
                        "polygon": r.polygon.iter().map(|p| round5_all(*p)).collect::<Vec<_>>(),
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    json!({
        "episodes": eps,
        "goals_by_category": by_cat,
        "category_to_task_category_id": task,
        "category_to_mp3d_category_id": mp3d,
        "landmarks": {"frame": "scene, Y-up, metres", "rooms": rooms},
        "body": body,
        "navigation": navigation,
    })
}

pub fn split_file() -> Value {
    let (task, mp3d) = category_maps();
    json!({"episodes": [], "category_to_task_category_id": task, "category_to_mp3d_category_id": mp3d})
}

/// A scene dataset config so habitat-sim loads our Y-up glb stages with
/// the right up and front.
pub fn scene_dataset_config() -> Value {
    json!({
        "stages": {"default_attributes": {"up": [0, 1, 0], "front": [0, 0, -1], "units_to_meters": 1.0, "requires_lighting": false}, "paths": {".glb": ["*"]}},
        "objects": {"default_attributes": {}},
        "light_setups": {},
    })
}

/// gzip (no name, no time stamp) of `v`, written atomically.
pub fn write_gz(path: &Path, v: &Value) -> std::io::Result<()> {
    let text = serde_json::to_vec(v).map_err(std::io::Error::other)?;
    let mut enc = flate2::GzBuilder::new()
        .mtime(0)
        .write(Vec::new(), flate2::Compression::new(6));
    enc.write_all(&text)?;
    let bytes = enc.finish()?;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    scene::output::write_atomic(path, &bytes)
}

pub fn read_gz(path: &Path) -> Result<Value, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    let mut text = Vec::new();
    flate2::read::GzDecoder::new(&bytes[..])
        .read_to_end(&mut text)
        .map_err(|e| format!("{}: not gzip: {e}", path.display()))?;
    serde_json::from_slice(&text).map_err(|e| format!("{}: not JSON: {e}", path.display()))
}

/// What a reader of a content file checks (the loader's own rules):
/// category maps with the same keys, every episode's goals key present,
/// only the keys `ObjectGoalNavEpisode` and `ObjectGoal` take.
pub fn check_content(v: &Value) -> Result<usize, String> {
    const EPISODE_KEYS: &[&str] = &[
        "episode_id",
        "scene_id",
        "scene_dataset_config",
        "additional_obj_config_paths",
        "start_position",
        "start_rotation",
        "info",
        "goals",
        "start_room",
        "shortest_paths",
        "object_category",
    ];
    const GOAL_KEYS: &[&str] = &[
        "position",
        "radius",
        "object_id",
        "object_name",
        "object_name_id",
        "object_category",
        "room_id",
        "room_name",
        "view_points",
    ];
    let task = v["category_to_task_category_id"]
        .as_object()
        .ok_or("no category_to_task_category_id")?;
    let other = v["category_to_mp3d_category_id"]
        .as_object()
        .or(v["category_to_scene_annotation_category_id"].as_object())
        .ok_or("no category_to_mp3d_category_id")?;
    let mut a: Vec<&String> = task.keys().collect();
    let mut b: Vec<&String> = other.keys().collect();
    a.sort();
    b.sort();
    if a != b {
        return Err("the two category maps have different keys".into());
    }
    let eps = v["episodes"].as_array().ok_or("no episodes list")?;
    let goals = v["goals_by_category"].as_object();
    for (k, e) in eps.iter().enumerate() {
        let obj = e
            .as_object()
            .ok_or(format!("episode {k} is not an object"))?;
        if let Some(bad) = obj.keys().find(|key| !EPISODE_KEYS.contains(&key.as_str())) {
            return Err(format!("episode {k}: unknown key `{bad}`"));
        }
        let scene = e["scene_id"]
            .as_str()
            .ok_or(format!("episode {k}: no scene_id"))?;
        let base = scene.rsplit('/').next().unwrap_or(scene);
        let key = format!("{base}_{}", e["object_category"].as_str().unwrap_or(""));
        let list = goals
            .and_then(|g| g.get(&key))
            .and_then(|l| l.as_array())
            .ok_or(format!("episode {k}: no goals under `{key}`"))?;
        for g in list {
            if let Some(bad) = g
                .as_object()
                .and_then(|o| o.keys().find(|key| !GOAL_KEYS.contains(&key.as_str())))
            {
                return Err(format!("goal of `{key}`: unknown key `{bad}`"));
            }
        }
    }
    Ok(eps.len())
}
