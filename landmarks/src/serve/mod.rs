//! `mklandmarks serve`: an annotation page (rooms and objects) for one
//! scene folder.
//!
//! The server holds the list of unsaved edits; what the page shows is always
//! that list applied, in order, to the `landmarks.json` and `objects.json`
//! on disk (re-read on every request, so a concurrent `mklandmarks set` or
//! `object set` shows up and a stale edit is reported as a conflict instead
//! of being written over it). Edits go through the same `Landmarks` methods
//! and `object_edit::apply` as the command line, so room edits are hand
//! edits that a rerun of `mklandmarks auto` keeps and object edits are the
//! command line's bytes. Moved and added centres snap to the nearest
//! navigable cell of their level.
//!
//! Safety: the HTTP layer ([`handle`]) is a pure function of the request, so
//! it is tested (and fuzzed) without sockets. It answers only requests whose
//! `Host` is the server's own address (DNS rebinding) and whose `Origin`, when
//! present, is too (cross-site requests); writes must be JSON POSTs, which a
//! cross-site form cannot send without a preflight we never grant. A save
//! holds the folder lock that the command line's edits take as well, and
//! writes through a temporary file and a rename.

mod object_layer;

use crate::auto::{self, AutoParams};
use crate::body::Body;
use crate::file::{self, EditError, Landmarks};
use crate::nav::NavGrid;
use crate::object_edit::{self, ObjectEdit};
use crate::propose::{self, ObjectSurfaces};
use scene::vocab;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::collections::HashMap;
use std::io::Read;
use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

const PAGE: &str = include_str!("page.html");
const SCRIPT: &str = include_str!("app.js");
const STYLE: &str = include_str!("app.css");

/// Largest request body accepted (an edit is well under 1 KiB).
pub const MAX_BODY: usize = 64 * 1024;
/// How far (m) a dropped or added centre may be from navigable floor.
pub const SNAP_REACH_M: f64 = 1.5;
/// Concurrent request handlers.
const THREADS: usize = 4;

/// One edit from the page, as posted (`{"op": "set_type", …}`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "snake_case", deny_unknown_fields)]
pub enum Edit {
    SetType {
        room: u32,
        #[serde(rename = "type")]
        room_type: String,
    },
    /// The room's centre to scene (x, z) on its own level.
    Move {
        room: u32,
        to: [f64; 2],
    },
    /// A new room at scene (x, z) on `level` (a level index).
    Add {
        #[serde(rename = "type")]
        room_type: String,
        level: usize,
        at: [f64; 2],
    },
    Remove {
        room: u32,
    },
    /// A box drawn on the map of `level` (a level index): the plan
    /// rectangle between two opposite corners (scene x, z), turned by
    /// `yaw_deg` about its centre; from the floor to the highest surface of
    /// the mesh under it unless `bottom`/`top` (scene y) say otherwise.
    ObjectAdd {
        category: String,
        level: usize,
        from: [f64; 2],
        to: [f64; 2],
        #[serde(default)]
        yaw_deg: f64,
        bottom: Option<f64>,
        top: Option<f64>,
    },
    /// Any of an object's category, plan centre (scene x, z), plan size
    /// (along its own x, z), turn and height range; what is not given stays.
    ObjectSet {
        id: u32,
        category: Option<String>,
        center: Option<[f64; 2]>,
        size: Option<[f64; 2]>,
        yaw_deg: Option<f64>,
        bottom: Option<f64>,
        top: Option<f64>,
    },
    ObjectRemove {
        id: u32,
    },
}

impl Edit {
    /// Parse one posted edit. Only the shape is checked here; whether its
    /// room exists and its point is navigable depends on the landmarks it
    /// is applied to.
    pub fn parse(body: &[u8]) -> Result<Edit, String> {
        let edit: Edit = serde_json::from_slice(body).map_err(|e| format!("not an edit: {e}"))?;
        let numbers: Vec<f64> = match &edit {
            Edit::Move { to, .. } => to.to_vec(),
            Edit::Add { at, .. } => at.to_vec(),
            Edit::ObjectAdd {
                from,
                to,
                yaw_deg,
                bottom,
                top,
                ..
            } => [from.as_slice(), to, &[*yaw_deg]]
                .concat()
                .into_iter()
                .chain(bottom.iter().chain(top).copied())
                .collect(),
            Edit::ObjectSet {
                center,
                size,
                yaw_deg,
                bottom,
                top,
                ..
            } => center
                .iter()
                .chain(size)
                .flatten()
                .chain(yaw_deg.iter().chain(bottom).chain(top))
                .copied()
                .collect(),
            _ => Vec::new(),
        };
        if !numbers.iter().all(|v| v.is_finite()) {
            return Err("a coordinate is not a finite number".into());
        }
        match &edit {
            Edit::SetType { room_type, .. } | Edit::Add { room_type, .. } => {
                file::room_type(room_type).map_err(|e| e.to_string())?;
            }
            Edit::ObjectAdd { category, .. }
            | Edit::ObjectSet {
                category: Some(category),
                ..
            } => {
                object_edit::check_category(category)?;
            }
            _ => {}
        }
        Ok(edit)
    }

    fn describe(&self) -> String {
        match self {
            Edit::SetType { room, room_type } => format!("room {room} → {room_type}"),
            Edit::Move { room, to } => {
                format!("move room {room} to ({:.2}, {:.2})", to[0], to[1])
            }
            Edit::Add {
                room_type, level, ..
            } => format!("add a {room_type} on level {level}"),
            Edit::Remove { room } => format!("delete room {room}"),
            Edit::ObjectAdd {
                category, level, ..
            } => format!("draw a {category} on level {level}"),
            Edit::ObjectSet { id, category, .. } => match category {
                Some(c) => format!("object {id} → {c}"),
                None => format!("reshape object {id}"),
            },
            Edit::ObjectRemove { id } => format!("delete object {id}"),
        }
    }

    fn is_object_edit(&self) -> bool {
        matches!(
            self,
            Edit::ObjectAdd { .. } | Edit::ObjectSet { .. } | Edit::ObjectRemove { .. }
        )
    }
}

/// An accepted edit and, for an add, the id its room or object had when
/// accepted (later edits name it by that id).
#[derive(Clone, Debug)]
struct Accepted {
    edit: Edit,
    added_id: Option<u32>,
}

/// What is on disk: landmarks.json (or the automatic rooms) and
/// objects.json (`None`: no file yet).
struct Base {
    marks: Landmarks,
    objects: Option<Value>,
}

/// The edits applied to a base: the draft, or where they stopped applying.
struct Draft {
    base: Base,
    conflict: Option<String>,
}

/// The scene folder being annotated and the unsaved edits.
pub struct Editor {
    folder: PathBuf,
    path: PathBuf,
    nav: NavGrid,
    /// Per level, the mesh's object surfaces (a drawn box's height).
    surfaces: Vec<ObjectSurfaces>,
    /// What `mklandmarks auto` would write, for a folder without a file yet.
    auto_base: Landmarks,
    maps: Vec<Vec<u8>>,
    pending: Mutex<Vec<Accepted>>,
}

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(transparent)]
    Scene(#[from] auto::SceneError),
    #[error(transparent)]
    Edit(#[from] EditError),
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
}

/// Settings `auto` recorded in `made_with` (so centres snap to the grid the
/// rooms were found on), else the defaults; a `given` body must be the
/// recorded one.
fn recorded_settings(
    marks: Option<&Landmarks>,
    path: &Path,
    given: Option<Body>,
) -> Result<(Body, AutoParams), ServeError> {
    let (agent, nav) = auto::settled_body(marks.map(|m| (m, path)), given.as_ref())?;
    let recorded = match marks {
        Some(m) => m.recorded_settings().map_err(|message| ServeError::File {
            path: path.to_owned(),
            message,
        })?,
        None => None,
    };
    let rooms = recorded.map(|r| r.rooms).unwrap_or_default();
    Ok((agent, AutoParams { nav, rooms }))
}

impl Editor {
    /// Load a scene folder: its mesh (for the navigable map), objects and
    /// landmarks. `agent`, when given, must be the body `landmarks.json`
    /// records.
    pub fn open(folder: &Path, agent: Option<Body>) -> Result<Editor, ServeError> {
        let path = folder.join(file::FILE_NAME);
        let existing = if path.exists() {
            Some(Landmarks::read(&path)?)
        } else {
            None
        };
        let (agent, params) = recorded_settings(existing.as_ref(), &path, agent)?;
        let auto::SceneInputs {
            mesh_path,
            mesh,
            objects,
        } = auto::read_inputs(folder, None)?;
        let result =
            auto::run(&mesh, &agent, &objects, None, &params).map_err(|e| ServeError::File {
                path: mesh_path.clone(),
                message: e.to_string(),
            })?;
        let mut auto_base = Landmarks::default();
        auto_base.merge_auto(
            result.rooms.clone(),
            result.levels.clone(),
            auto::made_with(
                concat!("mklandmarks serve ", env!("CARGO_PKG_VERSION")),
                &mesh_path,
                objects.len(),
                false,
                &agent,
                &params,
            ),
        );
        let maps = (0..result.nav.levels.len())
            .map(|k| map_png(&result.nav, k))
            .collect();
        let surfaces = propose::object_surfaces(&mesh, &result.nav, &Default::default());
        Ok(Editor {
            folder: folder.to_owned(),
            path,
            nav: result.nav,
            surfaces,
            auto_base,
            maps,
            pending: Mutex::new(Vec::new()),
        })
    }

    pub fn landmarks_path(&self) -> &Path {
        &self.path
    }

    fn objects_path(&self) -> PathBuf {
        self.folder.join(scene::folder::OBJECTS)
    }

    fn read_base(&self) -> Result<Base, ServeError> {
        let marks = if self.path.exists() {
            Landmarks::read(&self.path)?
        } else {
            self.auto_base.clone()
        };
        let objects_path = self.objects_path();
        let objects = if objects_path.exists() {
            Some(
                object_edit::read_file(&objects_path).map_err(|message| ServeError::File {
                    path: objects_path,
                    message,
                })?,
            )
        } else {
            None
        };
        Ok(Base { marks, objects })
    }

    /// The nearest navigable cell of `level` within [`SNAP_REACH_M`] of
    /// scene (x, z): its centre on the floor and whether it is on the
    /// level's largest island.
    pub fn snap(&self, level: usize, p: [f64; 2]) -> Result<([f64; 3], bool), String> {
        let nav = &self.nav;
        let l = nav
            .levels
            .iter()
            .find(|l| l.index == level)
            .ok_or_else(|| {
                format!(
                    "no level {level} (levels: 0–{})",
                    nav.levels.len().saturating_sub(1)
                )
            })?;
        let far = || {
            format!(
                "no navigable floor on level {level} within {SNAP_REACH_M} m of ({}, {})",
                coordinate(p[0]),
                coordinate(p[1])
            )
        };
        let q = nav.to_local(p);
        let (u, v) = (q[0] / nav.cell, q[1] / nav.cell);
        let reach = (SNAP_REACH_M / nav.cell).ceil();
        if !(u > -reach
            && v > -reach
            && u < nav.width as f64 + reach
            && v < nav.height as f64 + reach)
        {
            return Err(far());
        }
        let (cu, cv) = (u.floor() as i64, v.floor() as i64);
        let r = reach as i64;
        let mut best: Option<(f64, usize)> = None;
        for y in (cv - r).max(0)..=(cv + r).min(nav.height as i64 - 1) {
            for x in (cu - r).max(0)..=(cu + r).min(nav.width as i64 - 1) {
                let i = y as usize * nav.width + x as usize;
                if !l.navigable[i] {
                    continue;
                }
                let c = nav.centre(i);
                let d = ((c[0] - p[0]).powi(2) + (c[1] - p[1]).powi(2)).sqrt();
                if d <= SNAP_REACH_M && best.is_none_or(|b| (d, i) < b) {
                    best = Some((d, i));
                }
            }
        }
        let (_, i) = best.ok_or_else(far)?;
        let c = nav.centre(i);
        let at = [
            auto::round_mm(c[0]),
            auto::round_mm(l.floor[i] as f64),
            auto::round_mm(c[1]),
        ];
        Ok((at, l.island[i] == 0))
    }

    /// Apply one edit; for an add, the new room's or object's id. An
    /// object edit that fails leaves `base` as it was.
    fn apply(&self, base: &mut Base, edit: &Edit) -> Result<Option<u32>, String> {
        let err = |e: EditError| e.to_string();
        let marks = &mut base.marks;
        let object_edits = match edit {
            Edit::ObjectAdd {
                category,
                level,
                from,
                to,
                yaw_deg,
                bottom,
                top,
            } => {
                let k = self
                    .nav
                    .levels
                    .iter()
                    .position(|l| l.index == *level)
                    .ok_or_else(|| format!("no level {level}"))?;
                let plan = object_layer::Plan {
                    center: [(from[0] + to[0]) / 2.0, (from[1] + to[1]) / 2.0],
                    size: [(to[0] - from[0]).abs(), (to[1] - from[1]).abs()],
                    yaw_deg: *yaw_deg,
                };
                let under = object_layer::height_under(&self.nav, &self.surfaces[k], k, &plan);
                let range = [bottom.unwrap_or(under[0]), top.unwrap_or(under[1])];
                vec![object_layer::add_edit(category, &plan, range)?]
            }
            Edit::ObjectSet {
                id,
                category,
                center,
                size,
                yaw_deg,
                bottom,
                top,
            } => {
                let file = base.objects.as_ref().ok_or("no objects.json yet")?;
                object_layer::set_edits(
                    file,
                    *id,
                    category.as_deref(),
                    [*center, *size],
                    *yaw_deg,
                    [*bottom, *top],
                )?
            }
            Edit::ObjectRemove { id } => vec![ObjectEdit::Remove { id: *id }],
            _ => Vec::new(),
        };
        if !object_edits.is_empty() {
            let mut file = base.objects.clone().unwrap_or_else(object_edit::empty_file);
            let mut id = None;
            for e in &object_edits {
                id = Some(object_edit::apply(&mut file, Some(marks), e)?);
            }
            base.objects = Some(file);
            return Ok(id.filter(|_| matches!(edit, Edit::ObjectAdd { .. })));
        }
        match edit {
            Edit::SetType { room, room_type } => {
                marks.set_type(*room, room_type).map_err(err)?;
                Ok(None)
            }
            Edit::Move { room, to } => {
                let level = marks.room_mut(*room).map_err(err)?.level;
                let (at, main) = self.snap(level, *to)?;
                marks.move_room(*room, at).map_err(err)?;
                let r = marks.room_mut(*room).map_err(err)?;
                (r.navigable_center, r.navigable, r.level) = (Some(at), Some(main), level);
                Ok(None)
            }
            Edit::Add {
                room_type,
                level,
                at,
            } => {
                let (at, main) = self.snap(*level, *at)?;
                let id = marks.add(room_type, at).map_err(err)?;
                let r = marks.room_mut(id).map_err(err)?;
                (r.navigable_center, r.navigable, r.level) = (Some(at), Some(main), *level);
                Ok(Some(id))
            }
            Edit::Remove { room } => {
                marks.remove(*room).map_err(err)?;
                Ok(None)
            }
            Edit::ObjectAdd { .. } | Edit::ObjectSet { .. } | Edit::ObjectRemove { .. } => {
                unreachable!("handled above")
            }
        }
    }

    /// `edits` applied in order to `base`. An added room's id may come out
    /// different from the one it had when accepted (the file changed
    /// meanwhile); the edits are then rewritten to the new id, so what they
    /// name always matches the draft the page was last shown.
    fn draft(&self, mut base: Base, edits: &mut [Accepted]) -> Draft {
        // Rooms' and objects' ids, apart.
        let mut renamed: [HashMap<u32, u32>; 2] = Default::default();
        for (k, a) in edits.iter_mut().enumerate() {
            let names = &mut renamed[a.edit.is_object_edit() as usize];
            if let Edit::SetType { room: id, .. }
            | Edit::Move { room: id, .. }
            | Edit::Remove { room: id }
            | Edit::ObjectSet { id, .. }
            | Edit::ObjectRemove { id } = &mut a.edit
            {
                *id = names.get(id).copied().unwrap_or(*id);
            }
            match self.apply(&mut base, &a.edit) {
                Ok(new_id) => {
                    if let (Some(was), Some(now)) = (a.added_id, new_id) {
                        names.insert(was, now);
                        a.added_id = Some(now);
                    }
                }
                Err(e) => {
                    let file = if a.edit.is_object_edit() {
                        self.objects_path()
                    } else {
                        self.path.clone()
                    };
                    return Draft {
                        base,
                        conflict: Some(format!(
                            "{} changed on disk: unsaved edit {} ({}) no longer applies: {e}",
                            file.display(),
                            k + 1,
                            a.edit.describe()
                        )),
                    };
                }
            }
        }
        Draft {
            base,
            conflict: None,
        }
    }

    /// Accept an edit if it applies to the current draft.
    pub fn edit(&self, edit: Edit) -> Result<Value, Reply> {
        let mut pending = self.pending.lock().expect("edit lock");
        let draft = self.draft(self.read_base().map_err(Reply::server)?, &mut pending);
        if let Some(c) = draft.conflict {
            return Err(Reply::error(409, c));
        }
        let mut base = draft.base;
        let added_id = self
            .apply(&mut base, &edit)
            .map_err(|e| Reply::error(400, e))?;
        let object = edit.is_object_edit();
        pending.push(Accepted { edit, added_id });
        let mut state = self.state_of(&base, &pending, None);
        if let (Some(id), true) = (added_id, object) {
            state["added_object"] = json!(id);
            return Ok(state);
        }
        if let Some(id) = added_id {
            state["added"] = json!(id);
        }
        Ok(state)
    }

    pub fn undo(&self) -> Result<Value, Reply> {
        let mut pending = self.pending.lock().expect("edit lock");
        if pending.pop().is_none() {
            return Err(Reply::error(400, "nothing to undo".into()));
        }
        self.current(&mut pending)
    }

    /// Write the draft (under the folder lock, each file through a
    /// temporary file) and forget the edits: `landmarks.json` when rooms
    /// were edited or it does not exist yet, `objects.json` when objects
    /// were, and then the semantic files of a folder `scan2scene build`
    /// made, from the saved objects (what `scan2scene semantic` does).
    pub fn save(&self) -> Result<Value, Reply> {
        let mut pending = self.pending.lock().expect("edit lock");
        let _lock = scene::output::lock_folder_of(&self.path).map_err(|e| {
            Reply::error(500, format!("{}: cannot lock: {e}", self.folder.display()))
        })?;
        let draft = self.draft(self.read_base().map_err(Reply::server)?, &mut pending);
        if let Some(c) = draft.conflict {
            return Err(Reply::error(409, c));
        }
        let base = draft.base;
        base.marks
            .validate()
            .map_err(|e| Reply::error(500, format!("draft is invalid: {e}")))?;
        let rooms_edited = pending.iter().any(|a| !a.edit.is_object_edit());
        let objects_edited = pending.iter().any(|a| a.edit.is_object_edit());
        if rooms_edited || !self.path.exists() {
            base.marks.write(&self.path).map_err(|e| {
                Reply::error(500, format!("{}: cannot write: {e}", self.path.display()))
            })?;
        }
        let objects = base.objects.as_ref().filter(|_| objects_edited);
        if let Some(objects) = objects {
            let path = self.objects_path();
            scene::output::write_json(&path, objects)
                .map_err(|e| Reply::error(500, format!("{}: cannot write: {e}", path.display())))?;
        }
        // Saved: the edits are in the files now (a retry must not apply
        // them twice), whatever happens to the semantic files.
        let count = pending.len();
        pending.clear();
        let mut state = self.state_of(&base, &pending, None);
        state["saved"] = json!(count);
        state["semantic"] = Value::Null;
        if objects.is_some() && self.folder.join(scene::folder::MANIFEST).is_file() {
            match mesh::build::rewrite_semantics(&self.folder) {
                Ok(files) => state["semantic"] = json!(files),
                Err(e) => {
                    state["semantic_error"] = json!(format!(
                        "objects saved, semantic files not rewritten (run `scan2scene semantic {}`): {e}",
                        self.folder.display()
                    ))
                }
            }
        }
        Ok(state)
    }

    /// The page's view: the draft, the map's frame, the objects.
    pub fn state(&self) -> Result<Value, Reply> {
        let mut pending = self.pending.lock().expect("edit lock");
        self.current(&mut pending)
    }

    fn current(&self, pending: &mut [Accepted]) -> Result<Value, Reply> {
        let draft = self.draft(self.read_base().map_err(Reply::server)?, pending);
        Ok(self.state_of(&draft.base, pending, draft.conflict))
    }

    fn state_of(&self, base: &Base, pending: &[Accepted], conflict: Option<String>) -> Value {
        let nav = &self.nav;
        let marks = &base.marks;
        json!({
            "scene": self.folder.file_name().and_then(|n| n.to_str()).unwrap_or(""),
            "file": self.path,
            "exists": self.path.exists(),
            "grid": {"origin": nav.origin, "cell": nav.cell, "width": nav.width, "height": nav.height},
            "levels": nav.levels.iter().map(|l| json!({"index": l.index, "height": auto::round_mm(l.height)})).collect::<Vec<_>>(),
            "vocabulary": vocab::room_types().collect::<Vec<_>>(),
            "object_vocabulary": object_edit::categories().collect::<Vec<_>>(),
            "rooms": marks.rooms,
            "removed": marks.removed,
            "objects": object_layer::page_objects(base.objects.as_ref(), nav),
            "objects_file": self.objects_path(),
            "pending": pending.iter().map(|a| a.edit.describe()).collect::<Vec<_>>(),
            "conflict": conflict,
        })
    }
}

/// A coordinate for a message: centimetres, or powers of ten for nonsense.
fn coordinate(v: f64) -> String {
    if v.abs() < 1e6 {
        format!("{v:.2}")
    } else {
        format!("{v:.3e}")
    }
}

/// An HTTP answer.
#[derive(Debug)]
pub struct Reply {
    pub status: u16,
    pub content_type: &'static str,
    pub body: Vec<u8>,
}

impl Reply {
    fn json(v: &Value) -> Reply {
        Reply {
            status: 200,
            content_type: "application/json",
            body: serde_json::to_vec(v).expect("JSON"),
        }
    }
    pub fn error(status: u16, message: String) -> Reply {
        Reply {
            status,
            content_type: "application/json",
            body: serde_json::to_vec(&json!({ "error": message })).expect("JSON"),
        }
    }
    fn server(e: ServeError) -> Reply {
        Reply::error(500, e.to_string())
    }
    fn asset(content_type: &'static str, body: &[u8]) -> Reply {
        Reply {
            status: 200,
            content_type,
            body: body.to_vec(),
        }
    }
    /// The error message of an error reply.
    pub fn message(&self) -> Option<String> {
        let v: Value = serde_json::from_slice(&self.body).ok()?;
        v["error"].as_str().map(str::to_string)
    }
}

/// What [`handle`] looks at in a request.
pub struct Request<'a> {
    pub method: &'a str,
    pub url: &'a str,
    pub host: Option<&'a str>,
    pub origin: Option<&'a str>,
    pub content_type: Option<&'a str>,
    pub body: &'a [u8],
}

/// The `Host` values (`host:port`) a server at `addr` answers to: the
/// address itself, and `localhost` for a loopback address.
pub fn own_hosts(addr: SocketAddr) -> Vec<String> {
    let port = addr.port();
    let mut hosts = vec![match addr.ip() {
        IpAddr::V4(ip) => format!("{ip}:{port}"),
        IpAddr::V6(ip) => format!("[{ip}]:{port}"),
    }];
    if addr.ip().is_loopback() {
        hosts.push(format!("localhost:{port}"));
    }
    hosts
}

/// Answer one request (routing, the Host/Origin checks, JSON edits).
pub fn handle(editor: &Editor, hosts: &[String], req: &Request) -> Reply {
    let host_ok = req
        .host
        .is_some_and(|h| hosts.iter().any(|o| o.eq_ignore_ascii_case(h.trim())));
    if !host_ok {
        return Reply::error(
            421,
            format!(
                "Host `{}` is not this server ({})",
                req.host.unwrap_or(""),
                hosts.join(", ")
            ),
        );
    }
    if let Some(origin) = req.origin {
        let own = origin
            .strip_prefix("http://")
            .is_some_and(|h| hosts.iter().any(|o| o.eq_ignore_ascii_case(h)));
        if !own {
            return Reply::error(403, format!("requests from `{origin}` are not accepted"));
        }
    }
    let path = req.url.split(['?', '#']).next().unwrap_or("");
    match (req.method, path) {
        ("GET" | "HEAD", "/") => Reply::asset("text/html; charset=utf-8", PAGE.as_bytes()),
        ("GET" | "HEAD", "/app.js") => {
            Reply::asset("text/javascript; charset=utf-8", SCRIPT.as_bytes())
        }
        ("GET" | "HEAD", "/app.css") => Reply::asset("text/css; charset=utf-8", STYLE.as_bytes()),
        // Browsers ask for it; there is none.
        ("GET" | "HEAD", "/favicon.ico") => Reply {
            status: 204,
            content_type: "image/x-icon",
            body: Vec::new(),
        },
        ("GET" | "HEAD", "/api/state") => editor.state().map_or_else(|e| e, |v| Reply::json(&v)),
        ("GET" | "HEAD", p) if p.starts_with("/map/") && p.ends_with(".png") => {
            let k = &p["/map/".len()..p.len() - ".png".len()];
            let level = k.parse::<usize>().ok();
            let at = level.and_then(|k| editor.nav.levels.iter().position(|l| l.index == k));
            match at.and_then(|k| editor.maps.get(k)) {
                Some(png) => Reply::asset("image/png", png),
                None => Reply::error(404, format!("no map {p}")),
            }
        }
        ("POST", "/api/edit" | "/api/undo" | "/api/save") => {
            let json = req
                .content_type
                .and_then(|c| c.split(';').next())
                .is_some_and(|c| c.trim().eq_ignore_ascii_case("application/json"));
            if !json {
                return Reply::error(
                    415,
                    "edits are JSON (Content-Type: application/json)".into(),
                );
            }
            let done = match path {
                "/api/edit" => match Edit::parse(req.body) {
                    Ok(edit) => editor.edit(edit),
                    Err(e) => Err(Reply::error(400, e)),
                },
                "/api/undo" => editor.undo(),
                _ => editor.save(),
            };
            done.map_or_else(|e| e, |v| Reply::json(&v))
        }
        (
            _,
            "/" | "/app.js" | "/app.css" | "/api/state" | "/api/edit" | "/api/undo" | "/api/save",
        ) => Reply::error(405, format!("{} is not allowed on {path}", req.method)),
        _ => Reply::error(404, format!("nothing at {path}")),
    }
}

/// The navigable map of one level, one pixel per cell, north (−z) up:
/// walls dark, navigable floor grey, floor the agent cannot reach light.
pub fn map_png(nav: &NavGrid, level: usize) -> Vec<u8> {
    let l = &nav.levels[level];
    let img = image::RgbImage::from_fn(nav.width as u32, nav.height as u32, |x, y| {
        let i = y as usize * nav.width + x as usize;
        image::Rgb(if l.wall[i] {
            [70, 70, 70]
        } else if l.navigable[i] {
            [196, 196, 196]
        } else if l.floor[i].is_finite() {
            [232, 232, 232]
        } else {
            [255, 255, 255]
        })
    });
    scene::draw::png_bytes(&img)
}

fn header<'r>(request: &'r tiny_http::Request, name: &'static str) -> Option<&'r str> {
    request
        .headers()
        .iter()
        .find(|h| h.field.equiv(name))
        .map(|h| h.value.as_str())
}

/// Serve `editor` on `addr` until the process ends; `ready` gets the bound
/// address (port 0 picks a free one) before the first request is taken.
pub fn serve(
    editor: Arc<Editor>,
    addr: SocketAddr,
    ready: impl FnOnce(SocketAddr),
) -> Result<(), String> {
    let server =
        tiny_http::Server::http(addr).map_err(|e| format!("cannot listen on {addr}: {e}"))?;
    let bound = server
        .server_addr()
        .to_ip()
        .ok_or_else(|| "not an IP listener".to_string())?;
    let hosts = Arc::new(own_hosts(bound));
    let server = Arc::new(server);
    ready(bound);
    let workers: Vec<_> = (0..THREADS)
        .map(|_| {
            let (server, editor, hosts) = (server.clone(), editor.clone(), hosts.clone());
            std::thread::spawn(move || loop {
                let Ok(request) = server.recv() else { return };
                answer(&editor, &hosts, request);
            })
        })
        .collect();
    for w in workers {
        let _ = w.join();
    }
    Ok(())
}

fn answer(editor: &Editor, hosts: &[String], mut request: tiny_http::Request) {
    let too_long = request.body_length().is_some_and(|n| n > MAX_BODY);
    let mut body = Vec::new();
    let reply = if too_long
        || request
            .as_reader()
            .take(MAX_BODY as u64 + 1)
            .read_to_end(&mut body)
            .is_err()
        || body.len() > MAX_BODY
    {
        Reply::error(413, format!("request bodies are at most {MAX_BODY} bytes"))
    } else {
        let method = request.method().as_str().to_string();
        let url = request.url().to_string();
        let req = Request {
            method: &method,
            url: &url,
            host: header(&request, "Host"),
            origin: header(&request, "Origin"),
            content_type: header(&request, "Content-Type"),
            body: &body,
        };
        let reply = handle(editor, hosts, &req);
        if req.method == "POST" {
            let what: String = String::from_utf8_lossy(&body).chars().take(200).collect();
            match reply.message() {
                Some(m) if reply.status != 200 => eprintln!("{url} {what}: {} {m}", reply.status),
                _ => eprintln!("{url} {what}"),
            }
        }
        reply
    };
    let head = request.method().as_str() == "HEAD";
    let headers = [
        ("Content-Type", reply.content_type),
        ("Cache-Control", "no-store"),
        ("X-Content-Type-Options", "nosniff"),
        // Nothing but our own assets, never framed.
        (
            "Content-Security-Policy",
            "default-src 'self'; img-src 'self'; frame-ancestors 'none'; form-action 'none'",
        ),
        ("Referrer-Policy", "no-referrer"),
    ];
    let body = if head { Vec::new() } else { reply.body };
    let mut response = tiny_http::Response::from_data(body).with_status_code(reply.status);
    for (k, v) in headers {
        response.add_header(
            tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes()).expect("ASCII header"),
        );
    }
    let _ = request.respond(response);
}
