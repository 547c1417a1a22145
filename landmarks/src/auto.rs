//! From a scene folder to automatic landmarks: navigability, rooms per
//! level, a navigable centre per room, types from the objects inside.

use crate::agent::Agent;
use crate::file::{LevelInfo, Room, Source};
use crate::nav::{self, NavGrid, NavParams};
use crate::room_stats::RoomStats;
use crate::rooms::{self, RoomParams};
use crate::vocab;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{path}: {source}")]
    Nav {
        path: PathBuf,
        source: nav::NavError,
    },
}

impl SceneError {
    /// What is wrong, without the path (for callers that name it).
    pub fn message(&self) -> String {
        match self {
            SceneError::File { message, .. } => message.clone(),
            SceneError::Nav { source, .. } => source.to_string(),
        }
    }
}

/// An object of `objects.json`: what typing and episodes need.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneObject {
    pub id: u32,
    pub category: String,
    pub center: [f64; 3],
}

/// The scene mesh file of a folder: scene.json's `glb`, else its one glb.
pub fn scene_mesh_path(folder: &Path) -> Result<PathBuf, SceneError> {
    let err = |path: &Path, message: String| SceneError::File {
        path: path.to_owned(),
        message,
    };
    if !folder.is_dir() {
        return Err(err(folder, "not a scene folder (no such directory)".into()));
    }
    let manifest = folder.join("scene.json");
    if manifest.exists() {
        let text =
            std::fs::read(&manifest).map_err(|e| err(&manifest, format!("cannot read: {e}")))?;
        let v: serde_json::Value =
            serde_json::from_slice(&text).map_err(|e| err(&manifest, format!("not JSON: {e}")))?;
        let glb = v["glb"]
            .as_str()
            .ok_or_else(|| err(&manifest, "no `glb` entry naming the scene mesh".into()))?;
        if glb.contains('/') || glb.contains('\\') {
            return Err(err(
                &manifest,
                format!("`glb` must name a file in the folder, got `{glb}`"),
            ));
        }
        return Ok(folder.join(glb));
    }
    let mut glbs: Vec<PathBuf> = std::fs::read_dir(folder)
        .map_err(|e| err(folder, format!("cannot list: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            n.ends_with(".glb") && !n.ends_with(".semantic.glb")
        })
        .collect();
    glbs.sort();
    match glbs.len() {
        1 => Ok(glbs.remove(0)),
        0 => Err(err(folder, "no scene.json and no .glb scene mesh".into())),
        _ => Err(err(
            folder,
            "no scene.json and several .glb files; which is the scene?".into(),
        )),
    }
}

/// `objects.json` (ours, or the virtual scanner's truth): `{"objects":
/// [{"id", "category", "obb": {"center": [x, y, z], …}}]}`.
pub fn read_objects(path: &Path) -> Result<Vec<SceneObject>, SceneError> {
    let err = |message: String| SceneError::File {
        path: path.to_owned(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
    parse_objects(&bytes).map_err(err)
}

pub fn parse_objects(bytes: &[u8]) -> Result<Vec<SceneObject>, String> {
    let v: serde_json::Value =
        serde_json::from_slice(bytes).map_err(|e| format!("not JSON: {e}"))?;
    let list = v["objects"].as_array().ok_or("no `objects` list")?;
    list.iter()
        .enumerate()
        .map(|(k, o)| {
            let id = o["id"]
                .as_u64()
                .and_then(|i| u32::try_from(i).ok())
                .ok_or(format!("object {k}: no integer `id`"))?;
            let category = o["category"]
                .as_str()
                .ok_or(format!("object {id}: no `category`"))?
                .to_string();
            let c = &o["obb"]["center"];
            let center = [0, 1, 2].map(|i| c[i].as_f64());
            let [Some(x), Some(y), Some(z)] = center else {
                return Err(format!("object {id}: no `obb.center` [x, y, z]"));
            };
            if !(x.is_finite() && y.is_finite() && z.is_finite()) {
                return Err(format!("object {id}: centre is not finite"));
            }
            Ok(SceneObject {
                id,
                category,
                center: [x, y, z],
            })
        })
        .collect()
}

#[derive(Default)]
pub struct AutoParams {
    pub nav: NavParams,
    pub rooms: RoomParams,
}

/// Everything `auto` found: the grid (for the picture and later stages),
/// room labels per level, the rooms.
pub struct AutoResult {
    pub nav: NavGrid,
    /// Per level: room index (into `rooms`) per cell, `u32::MAX` outside.
    pub labels: Vec<Vec<u32>>,
    pub rooms: Vec<Room>,
    pub levels: Vec<LevelInfo>,
}

/// The nearest labelled cell to `cell` within `reach` cells (ring search).
fn nearest_label(nav: &NavGrid, label: &[u32], cell: usize, reach: usize) -> Option<u32> {
    let (w, h) = (nav.width as isize, nav.height as isize);
    let (cx, cy) = ((cell % nav.width) as isize, (cell / nav.width) as isize);
    let mut best: Option<(isize, usize, u32)> = None;
    for dy in -(reach as isize)..=reach as isize {
        for dx in -(reach as isize)..=reach as isize {
            let (x, y) = (cx + dx, cy + dy);
            if x < 0 || y < 0 || x >= w || y >= h {
                continue;
            }
            let j = (y * w + x) as usize;
            let d = dx * dx + dy * dy;
            if label[j] != u32::MAX
                && d <= (reach * reach) as isize
                && best.is_none_or(|b| (d, j) < (b.0, b.1))
            {
                best = Some((d, j, label[j]));
            }
        }
    }
    best.map(|b| b.2)
}

pub fn run(
    mesh: &scene::Mesh,
    agent: &Agent,
    objects: &[SceneObject],
    stats: Option<&RoomStats>,
    params: &AutoParams,
) -> Result<AutoResult, nav::NavError> {
    let nav = nav::build(mesh, agent, &params.nav)?;
    let cell = nav.cell;
    let mut rooms_out = Vec::new();
    let mut labels = Vec::new();
    let mut levels = Vec::new();
    for level in &nav.levels {
        let (local, count) = rooms::segment(
            nav.width,
            nav.height,
            cell,
            &level.room_space,
            &params.rooms,
        );
        let first = rooms_out.len() as u32;
        let label: Vec<u32> = local
            .iter()
            .map(|&l| if l == u32::MAX { l } else { first + l })
            .collect();
        let mut cells: Vec<Vec<usize>> = vec![Vec::new(); count];
        for (i, &l) in local.iter().enumerate() {
            if l != u32::MAX {
                cells[l as usize].push(i);
            }
        }
        for (k, room_cells) in cells.iter().enumerate() {
            let n = room_cells.len() as f64;
            let mut c = [0.0, 0.0];
            for &i in room_cells {
                let p = nav.centre(i);
                c[0] += p[0] / n;
                c[1] += p[1] / n;
            }
            let d2 = |i: usize| {
                let p = nav.centre(i);
                (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2)
            };
            // The centre: the centroid, or the room's cell nearest it (an
            // L-shaped room's centroid may lie outside). Its navigable
            // stand-in: the nearest cell on the main island if the room
            // reaches it, else anywhere navigable in the room.
            let nearest = |keep: &dyn Fn(usize) -> bool| {
                room_cells
                    .iter()
                    .copied()
                    .filter(|&i| keep(i))
                    .min_by(|&a, &b| d2(a).total_cmp(&d2(b)).then(a.cmp(&b)))
            };
            let inside = nav.cell_of(c).is_some_and(|i| local[i] == k as u32);
            let centre_xz = if inside {
                c
            } else {
                nav.centre(nearest(&|_| true).expect("a room has cells"))
            };
            // On the floor: not on a bed or table that covers the centre.
            let centre_y = nav
                .cell_of(centre_xz)
                .map(|i| level.floor[i] as f64)
                .filter(|h| (h - level.height).abs() <= agent.max_climb)
                .unwrap_or(level.height);
            let on_main = nearest(&|i| level.island[i] == 0);
            let navigable_center = on_main
                .or_else(|| nearest(&|i| level.navigable[i]))
                .map(|i| {
                    let p = nav.centre(i);
                    [
                        round_mm(p[0]),
                        round_mm(level.floor[i] as f64),
                        round_mm(p[1]),
                    ]
                });
            let outline = rooms::outline(nav.width, nav.height, &local, k as u32, 1.0);
            let polygon = outline
                .iter()
                .map(|q| {
                    let p = nav.to_scene([q[0] * cell, q[1] * cell]);
                    [round_mm(p[0]), round_mm(p[1])]
                })
                .collect();
            rooms_out.push(Room {
                id: first + k as u32,
                room_type: vocab::UNKNOWN.into(),
                center: [
                    round_mm(centre_xz[0]),
                    round_mm(centre_y),
                    round_mm(centre_xz[1]),
                ],
                navigable_center,
                polygon,
                level: level.index,
                area_m2: round_mm(n * cell * cell),
                source: Source::Auto,
                navigable: Some(on_main.is_some()),
                objects: Vec::new(),
                type_probability: None,
            });
        }
        labels.push(label);
        let navigable_m2 = level.navigable.iter().filter(|&&b| b).count() as f64 * cell * cell;
        levels.push(LevelInfo {
            index: level.index,
            height: round_mm(level.height),
            navigable_m2: round_mm(navigable_m2),
            islands_m2: level.islands.iter().map(|i| round_mm(i.area_m2)).collect(),
        });
    }
    // Objects into rooms: the room under the box centre, else the nearest
    // room cell within 1 m (wall-mounted and tall things stand in walls).
    let reach = (1.0 / cell).ceil() as usize;
    for o in objects {
        let Some(level) = nav.level_at(o.center[1]) else {
            continue;
        };
        let Some(i) = nav.cell_of([o.center[0], o.center[2]]) else {
            continue;
        };
        let label = &labels[level.index];
        let found = if label[i] != u32::MAX {
            Some(label[i])
        } else {
            nearest_label(&nav, label, i, reach)
        };
        if let Some(r) = found {
            rooms_out[r as usize].objects.push(o.id);
        }
    }
    if let Some(stats) = stats {
        for r in &mut rooms_out {
            let cats: Vec<&str> = r
                .objects
                .iter()
                .filter_map(|id| objects.iter().find(|o| o.id == *id))
                .map(|o| o.category.as_str())
                .collect();
            if let Some((t, p)) = stats.classify(&cats) {
                r.room_type = vocab::normalise(t).unwrap_or(vocab::UNKNOWN).to_string();
                r.type_probability = Some((p * 1000.0).round() / 1000.0);
            }
        }
    }
    Ok(AutoResult {
        nav,
        labels,
        rooms: rooms_out,
        levels,
    })
}

/// `landmarks.json`'s `made_with`: which tool made the automatic rooms, from
/// which mesh, with how many objects, whether a statistic typed them, and
/// the agent and parameters (the annotation server rebuilds its grid from
/// these).
pub fn made_with(
    tool: &str,
    mesh_path: &Path,
    objects: usize,
    stats: bool,
    agent: &Agent,
    params: &AutoParams,
) -> serde_json::Value {
    serde_json::json!({
        "tool": tool,
        "mesh": mesh_path.file_name().and_then(|n| n.to_str()),
        "objects": objects,
        "stats": stats,
        "agent": agent,
        "navigation": params.nav,
        "rooms": params.rooms,
    })
}

/// Millimetres are what a landmark needs, and they keep files short and
/// byte-stable.
pub fn round_mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}
