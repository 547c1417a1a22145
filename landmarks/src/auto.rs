//! From a scene folder to automatic landmarks: navigability, rooms per
//! level, a navigable centre per room, types from the objects inside.

use crate::body::Body;
use crate::file::{Landmarks, LevelInfo, Room, Source};
use crate::nav::{self, NavGrid, NavParams};
use crate::rooms::{self, RoomParams};
use scene::folder::{FolderError, SceneFolder};
use scene::room_stats::RoomStats;
use scene::vocab;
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
    /// A body given on the command line is not the one recorded.
    #[error(transparent)]
    Body(Box<crate::body::BodyMismatch>),
}

impl From<FolderError> for SceneError {
    fn from(e: FolderError) -> SceneError {
        SceneError::File {
            path: e.path,
            message: e.message,
        }
    }
}

impl SceneError {
    /// What is wrong, without the path (for callers that name it).
    pub fn message(&self) -> String {
        match self {
            SceneError::File { message, .. } => message.clone(),
            SceneError::Nav { source, .. } => source.to_string(),
            SceneError::Body(m) => m.explain(),
        }
    }
}

/// An object of `objects.json` (the schema is `scene::objects`'s).
pub use scene::objects::SceneObject;

/// `objects.json` through `scene::objects`, its error as ours.
pub fn read_objects(path: &Path) -> Result<Vec<SceneObject>, SceneError> {
    scene::objects::read(path).map_err(|e| SceneError::File {
        path: e.path,
        message: e.message,
    })
}

/// What `auto` runs on in a scene folder: its mesh (path and triangles)
/// and its objects (`objects`, else the folder's objects.json if there is
/// one). `mklandmarks auto`, the annotation page and the quality example
/// all open a folder through this.
pub struct SceneInputs {
    pub mesh_path: PathBuf,
    pub mesh: scene::Mesh,
    pub objects: Vec<SceneObject>,
}

pub fn read_inputs(scene: &Path, objects: Option<&Path>) -> Result<SceneInputs, SceneError> {
    let folder = SceneFolder::open(scene)?;
    let mesh_path = folder.mesh_path()?.to_owned();
    let (mesh, _) = ingest::read_mesh(&mesh_path).map_err(|e| SceneError::File {
        path: mesh_path.clone(),
        message: e.to_string(),
    })?;
    let objects_path = objects
        .map(Path::to_path_buf)
        .or_else(|| folder.objects_path());
    let objects = match &objects_path {
        Some(p) => read_objects(p)?,
        None => Vec::new(),
    };
    Ok(SceneInputs {
        mesh_path,
        mesh,
        objects,
    })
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
    agent: &Body,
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
    agent: &Body,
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

/// Which body `auto` derives the rooms for.
#[derive(Clone, Debug)]
pub enum BodyChoice {
    /// The body (and grid) landmarks.json records, else Habitat's agent.
    Recorded,
    /// This body, replacing a recorded one (`--urdf`, `--default-agent`).
    Derive(Body),
}

pub struct FolderOptions<'a> {
    pub body: BodyChoice,
    /// The grid cell (m); `None`: the recorded one, else the default.
    pub cell: Option<f64>,
    pub stats: Option<&'a RoomStats>,
    /// Objects file (default: the folder's objects.json, if any).
    pub objects: Option<&'a Path>,
    /// Who writes `made_with` ("mklandmarks 0.1.0").
    pub tool: &'a str,
}

/// What `auto_folder` wrote and found.
pub struct FolderOutcome {
    pub marks: Landmarks,
    pub result: AutoResult,
    pub objects: usize,
    pub landmarks_path: PathBuf,
    pub picture_path: PathBuf,
}

/// `mklandmarks auto` on a scene folder: automatic rooms for the chosen
/// body and grid, merged with the hand edits of its landmarks.json (under
/// the folder lock), written with the body and grid in `made_with` and the
/// picture `landmarks.png`.
pub fn auto_folder(scene: &Path, opts: &FolderOptions) -> Result<FolderOutcome, SceneError> {
    let file_err = |path: &Path, message: String| SceneError::File {
        path: path.to_owned(),
        message,
    };
    if let Some(cell) = opts.cell {
        if !(cell.is_finite() && nav::CELL_RANGE.contains(&cell)) {
            return Err(file_err(
                scene,
                format!(
                    "--cell must be between {} and {} m, got {cell}",
                    nav::CELL_RANGE.start(),
                    nav::CELL_RANGE.end()
                ),
            ));
        }
    }
    let SceneInputs {
        mesh_path,
        mesh,
        objects,
    } = read_inputs(scene, opts.objects)?;
    // Hand edits first: a broken landmarks.json must stop us, not vanish.
    let path = scene.join(crate::file::FILE_NAME);
    let _lock = scene::output::lock_folder_of(&path)
        .map_err(|e| file_err(scene, format!("cannot lock: {e}")))?;
    let mut marks = if path.exists() {
        Landmarks::read(&path).map_err(|e| file_err(&path, e.message()))?
    } else {
        Landmarks::default()
    };
    let recorded = marks.recorded_settings().map_err(|m| file_err(&path, m))?;
    let (body, mut params) = match (&opts.body, recorded) {
        (BodyChoice::Derive(b), recorded) => (
            b.clone(),
            AutoParams {
                nav: recorded.as_ref().map(|r| r.nav.clone()).unwrap_or_default(),
                rooms: recorded.map(|r| r.rooms).unwrap_or_default(),
            },
        ),
        (BodyChoice::Recorded, Some(r)) => (
            r.body,
            AutoParams {
                nav: r.nav,
                rooms: r.rooms,
            },
        ),
        (BodyChoice::Recorded, None) => (Body::default(), AutoParams::default()),
    };
    if let Some(cell) = opts.cell {
        params.nav.cell = cell;
    }
    let result = run(&mesh, &body, &objects, opts.stats, &params)
        .map_err(|e| file_err(&mesh_path, e.to_string()))?;
    let made = made_with(
        opts.tool,
        &mesh_path,
        objects.len(),
        opts.stats.is_some(),
        &body,
        &params,
    );
    marks.merge_auto(result.rooms.clone(), result.levels.clone(), made);
    marks
        .write(&path)
        .map_err(|e| file_err(&path, format!("cannot write: {e}")))?;
    let png = scene.join("landmarks.png");
    scene::output::write_atomic(
        &png,
        &scene::draw::png_bytes(&crate::render::render(
            &result.nav,
            &result.labels,
            &marks.rooms,
        )),
    )
    .map_err(|e| file_err(&png, format!("cannot write: {e}")))?;
    Ok(FolderOutcome {
        marks,
        result,
        objects: objects.len(),
        landmarks_path: path,
        picture_path: png,
    })
}

/// The body and grid a later stage works with: what the scene's
/// landmarks.json records (else `given`, else Habitat's agent with the
/// default grid). A `given` body that disagrees with the recorded one is
/// an error naming both.
pub fn settled_body(
    landmarks: Option<(&Landmarks, &Path)>,
    given: Option<&Body>,
) -> Result<(Body, NavParams), SceneError> {
    let Some((marks, path)) = landmarks else {
        return Ok((given.cloned().unwrap_or_default(), NavParams::default()));
    };
    let recorded = marks
        .recorded_settings()
        .map_err(|message| SceneError::File {
            path: path.to_owned(),
            message,
        })?;
    match (recorded, given) {
        (None, given) => Ok((given.cloned().unwrap_or_default(), NavParams::default())),
        (Some(r), Some(g)) if !r.body.same_body(g) => {
            Err(SceneError::Body(Box::new(crate::body::BodyMismatch {
                recorded_in: path.to_owned(),
                what: "the landmarks were derived for the body",
                recorded: r.body,
                given: g.clone(),
                remedy: format!(
                    "give that body's URDF (mkepisodes and the annotation page read it from landmarks.json when --urdf is left out), or derive the landmarks again for this one (`mklandmarks auto {} --urdf …`)",
                    scene::output::folder_of(path).display()
                ),
            })))
        }
        (Some(r), _) => Ok((r.body, r.nav)),
    }
}

/// Millimetres are what a landmark needs, and they keep files short and
/// byte-stable.
pub fn round_mm(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}
