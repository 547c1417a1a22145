//! The object-to-room statistic over many scene folders (bin `roomstats`,
//! issue 6): counts of object instances per (room type, category) from
//! each folder's `landmarks.json` rooms and the objects they list in
//! `objects.json`, the presence variant (rooms of a type holding the
//! category at least once), and both conditional probabilities with
//! Laplace smoothing α:
//!
//! P(category c | room type t) = (n(t, c) + α) / (Σ_c' n(t, c') + α·C),
//! P(room type t | category c) = (n(t, c) + α) / (Σ_t' n(t', c) + α·T).
//!
//! Vocabulary: the 21 ObjectNav categories and Matterport3D's region types
//! (all of them, so files from different scene sets line up). Rooms typed
//! `unknown` and objects outside the 21 categories are counted apart.
//!
//! Besides scene folders, room lists without geometry count too: BEHAVIOR-1K's
//! (`behavior`), mapped onto the same vocabulary.

pub mod behavior;

use landmarks::file::Landmarks;
use scene::folder::SceneFolder;
use scene::objects::SceneObject;
use scene::room_stats::{RoomStats, RoomStatsFile};
use scene::vocab;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    #[error("no scene folders and no room lists given")]
    NoScenes,
    #[error(transparent)]
    Behavior(#[from] behavior::BehaviorError),
    #[error("{path}: {message}")]
    Scene { path: PathBuf, message: String },
    #[error("alpha must be a finite number ≥ 0, got {0}")]
    Alpha(f64),
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct SceneSummary {
    pub scene: String,
    pub rooms: usize,
    pub unknown_rooms: usize,
    pub objects_counted: usize,
    pub other_objects: usize,
    /// Object ids a room lists that objects.json does not hold.
    pub missing_objects: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct Collected {
    pub stats: RoomStats,
    /// Instances per category in rooms typed `unknown` (kept apart).
    pub unknown_counts: Vec<f64>,
    pub unknown_rooms: usize,
    /// Instances of categories outside the 21, by name.
    pub other_categories: BTreeMap<String, usize>,
    /// Rooms of room lists whose type maps to no region, by their type.
    pub unmapped_room_types: BTreeMap<String, usize>,
    /// One per scene folder, then one per room list (its rooms over all
    /// its scenes).
    pub per_scene: Vec<SceneSummary>,
}

/// The room types of the statistic: Matterport3D's regions, without
/// `unknown`.
pub fn room_types() -> Vec<String> {
    vocab::room_types()
        .filter(|t| *t != vocab::UNKNOWN)
        .map(String::from)
        .collect()
}

pub fn categories() -> Vec<String> {
    scene::vocab::OBJECTNAV_CATEGORIES
        .iter()
        .map(|(c, _)| c.to_string())
        .collect()
}

/// Rooms (type, categories of the objects inside) of one scene folder.
fn scene_rooms(
    folder: &Path,
    cats: &[String],
    summary: &mut SceneSummary,
    other: &mut BTreeMap<String, usize>,
) -> Result<Vec<(String, Vec<String>)>, StatsError> {
    let err = |path: PathBuf, message: String| StatsError::Scene { path, message };
    let opened = SceneFolder::open(folder).map_err(|e| err(e.path, e.message))?;
    let lm_path = opened.landmarks_path();
    if !lm_path.exists() {
        return Err(err(
            lm_path,
            "no landmarks; run `mklandmarks auto` or an import first".into(),
        ));
    }
    let marks = Landmarks::read(&lm_path).map_err(|e| err(lm_path.clone(), e.to_string()))?;
    let Some(obj_path) = opened.objects_path() else {
        return Err(err(
            folder.join(scene::folder::OBJECTS),
            "no objects: the statistic counts objects per room".into(),
        ));
    };
    let objects: Vec<SceneObject> =
        scene::objects::read(&obj_path).map_err(|e| err(obj_path.clone(), e.message))?;
    let by_id: BTreeMap<u32, &SceneObject> = objects.iter().map(|o| (o.id, o)).collect();
    let mut out = Vec::new();
    for r in &marks.rooms {
        summary.rooms += 1;
        let t = vocab::normalise(&r.room_type)
            .unwrap_or(vocab::UNKNOWN)
            .to_string();
        if t == vocab::UNKNOWN {
            summary.unknown_rooms += 1;
        }
        let mut inside = Vec::new();
        for id in &r.objects {
            let Some(o) = by_id.get(id) else {
                summary.missing_objects += 1;
                continue;
            };
            if cats.contains(&o.category) {
                summary.objects_counted += 1;
                inside.push(o.category.clone());
            } else {
                summary.other_objects += 1;
                *other.entry(o.category.clone()).or_default() += 1;
            }
        }
        out.push((t, inside));
    }
    Ok(out)
}

/// The statistic over scene folders and BEHAVIOR room lists together.
pub fn collect(
    scenes: &[PathBuf],
    behavior_lists: &[PathBuf],
    alpha: f64,
) -> Result<Collected, StatsError> {
    if scenes.is_empty() && behavior_lists.is_empty() {
        return Err(StatsError::NoScenes);
    }
    if !(alpha.is_finite() && alpha >= 0.0) {
        return Err(StatsError::Alpha(alpha));
    }
    let (types, cats) = (room_types(), categories());
    let mut rooms = Vec::new();
    let mut per_scene = Vec::new();
    let mut other = BTreeMap::new();
    for folder in scenes {
        let mut s = SceneSummary {
            scene: folder.display().to_string(),
            ..Default::default()
        };
        rooms.extend(scene_rooms(folder, &cats, &mut s, &mut other)?);
        per_scene.push(s);
    }
    let mut scene_count = scenes.len();
    let mut unmapped_room_types = BTreeMap::new();
    for path in behavior_lists {
        let list = behavior::read(path)?;
        scene_count += list.scenes;
        let mut s = SceneSummary {
            scene: path.display().to_string(),
            // Like a folder's: every room, the unmapped ones too.
            rooms: list.rooms.len() + list.unmapped_rooms.values().sum::<usize>(),
            other_objects: list.other_objects.values().sum(),
            objects_counted: list.rooms.iter().map(|(_, c)| c.len()).sum(),
            ..Default::default()
        };
        for (kind, n) in list.unmapped_rooms {
            *unmapped_room_types.entry(kind).or_default() += n;
            s.unknown_rooms += n;
        }
        for (cat, n) in list.other_objects {
            *other.entry(cat).or_default() += n;
        }
        rooms.extend(list.rooms);
        per_scene.push(s);
    }
    let mut unknown_counts = vec![0.0; cats.len()];
    let mut unknown_rooms = 0;
    for (t, inside) in &rooms {
        if t == vocab::UNKNOWN {
            unknown_rooms += 1;
            for c in inside {
                let k = cats
                    .iter()
                    .position(|x| x == c)
                    .expect("counted categories only");
                unknown_counts[k] += 1.0;
            }
        }
    }
    let stats = RoomStats::from_rooms(
        &types,
        &cats,
        rooms
            .iter()
            .filter(|(t, _)| t != vocab::UNKNOWN)
            .map(|(t, c)| (t.as_str(), c.iter().map(String::as_str).collect())),
        scene_count,
        alpha,
    );
    Ok(Collected {
        stats,
        unknown_counts,
        unknown_rooms,
        other_categories: other,
        unmapped_room_types,
        per_scene,
    })
}

/// room_stats.json: the statistic, plus what was kept apart.
pub fn to_json(c: &Collected) -> serde_json::Value {
    let round = |x: f64| (x * 1e6).round() / 1e6;
    let round_all = |m: &[Vec<f64>]| -> Vec<Vec<f64>> {
        m.iter()
            .map(|row| row.iter().map(|&x| round(x)).collect())
            .collect()
    };
    let mut stats = c.stats.clone();
    stats.p_category_given_room = round_all(&stats.p_category_given_room);
    stats.p_room_given_category = round_all(&stats.p_room_given_category);
    // The presence variant as shares: rooms of a type holding the category.
    let presence_share: Vec<Vec<f64>> = c
        .stats
        .presence
        .iter()
        .zip(&c.stats.rooms)
        .map(|(row, &n)| {
            row.iter()
                .map(|&p| if n > 0.0 { round(p / n) } else { 0.0 })
                .collect()
        })
        .collect();
    let file = RoomStatsFile {
        stats,
        presence_share,
        mpcat40: scene::vocab::OBJECTNAV_CATEGORIES
            .iter()
            .map(|(_, m)| *m)
            .collect(),
        unknown_rooms: c.unknown_rooms,
        unknown_counts: c.unknown_counts.clone(),
        other_categories: c.other_categories.clone(),
        unmapped_room_types: c.unmapped_room_types.clone(),
    };
    serde_json::to_value(&file).expect("plain data")
}

/// One line per (room type, category) for spreadsheets.
pub fn to_csv(s: &RoomStats) -> String {
    let mut out = String::from(
        "room_type,category,count,rooms_with,p_category_given_room,p_room_given_category\n",
    );
    for (t, name) in s.room_types.iter().enumerate() {
        for (c, cat) in s.categories.iter().enumerate() {
            out.push_str(&format!(
                "{name},{cat},{},{},{:.6},{:.6}\n",
                s.counts[t][c],
                s.presence[t][c],
                s.p_category_given_room[t][c],
                s.p_room_given_category[t][c]
            ));
        }
    }
    out
}

/// The heat map (like the paper's Fig. 3): rows the room types seen,
/// columns the categories, cells P(room type | category) in per cent over
/// the room types seen (α-smoothed like the file's, which spreads over
/// all 30 types), dark for likely.
pub fn heat_map(s: &RoomStats) -> image::RgbImage {
    use scene::font;
    let rows: Vec<usize> = (0..s.room_types.len())
        .filter(|&t| s.rooms.get(t).copied().unwrap_or(0.0) > 0.0)
        .collect();
    let (cw, ch) = (30u32, 16u32);
    let left = 6 * 13 + 8;
    let longest = s.categories.iter().map(|c| c.len()).max().unwrap_or(0) as u32;
    let top = longest * 9 + 8 + 14;
    let w = left + cw * s.categories.len() as u32 + 4;
    let h = top + ch * rows.len().max(1) as u32 + 4;
    let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
    font::draw(&mut img, 4, 4, "P(ROOM TYPE | CATEGORY) %", 1, [0, 0, 0]);
    for (c, cat) in s.categories.iter().enumerate() {
        // Column names run down, a letter per line.
        for (k, ch_) in cat.replace('_', " ").chars().enumerate() {
            font::draw(
                &mut img,
                (left + c as u32 * cw + 12) as i64,
                18 + k as i64 * 9,
                &ch_.to_string(),
                1,
                [0, 0, 0],
            );
        }
    }
    for (r, &t) in rows.iter().enumerate() {
        let y0 = top + r as u32 * ch;
        let name: String = s.room_types[t].chars().take(13).collect();
        font::draw(&mut img, 4, (y0 + 4) as i64, &name, 1, [0, 0, 0]);
        for c in 0..s.categories.len() {
            let column: f64 = rows.iter().map(|&u| s.counts[u][c]).sum();
            let p = (s.counts[t][c] + s.alpha) / (column + s.alpha * rows.len() as f64).max(1e-12);
            let shade = (255.0 * (1.0 - p.clamp(0.0, 1.0))) as u8;
            let colour = [shade, shade, 255u8.saturating_sub(((1.0 - p) * 60.0) as u8)];
            for y in y0..y0 + ch - 1 {
                for x in left + c as u32 * cw..left + (c as u32 + 1) * cw - 1 {
                    img.put_pixel(x, y, image::Rgb(colour));
                }
            }
            let pct = format!("{:.0}", p * 100.0);
            let ink = if p > 0.5 { [255, 255, 255] } else { [0, 0, 0] };
            font::draw(
                &mut img,
                (left + c as u32 * cw + 4) as i64,
                (y0 + 4) as i64,
                &pct,
                1,
                ink,
            );
        }
    }
    img
}
