//! `landmarks.json`: the rooms of a scene (centre, type, floor polygon,
//! level) in the scene frame, with who made each, and the hand edits that
//! must survive a rerun of the automatic segmentation.
//!
//! Merge rule (`merge_auto`): rooms made or touched by hand (`manual`) and
//! imported ones stay as they are; a fresh automatic room is dropped where
//! its polygon holds a kept room's centre or a removed room's centre (the
//! hand edit wins there). Kept rooms keep their ids, and so does an
//! automatic room found again (its polygon holds the old one's centre);
//! other new rooms take the smallest id neither used nor removed.

use crate::body::Body;
use crate::nav::NavParams;
use crate::rooms::RoomParams;
use scene::vocab;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const FILE_NAME: &str = scene::folder::LANDMARKS;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    Auto,
    Manual,
    Import,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Room {
    pub id: u32,
    #[serde(rename = "type")]
    pub room_type: String,
    /// Scene frame (x, y, z): the room's centre on its floor (the area
    /// centroid, or the room's point nearest it when it falls outside).
    pub center: [f64; 3],
    /// The navigable point nearest `center` (PointNav goals, episodes).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub navigable_center: Option<[f64; 3]>,
    /// Floor outline (x, z), counter-clockwise seen from above (+Y).
    pub polygon: Vec<[f64; 2]>,
    pub level: usize,
    pub area_m2: f64,
    pub source: Source,
    /// Whether `navigable_center` is on the level's largest island (unknown
    /// for imports and hand-placed rooms).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub navigable: Option<bool>,
    /// Ids of the objects (objects.json) inside.
    #[serde(default)]
    pub objects: Vec<u32>,
    /// Posterior of `type` when the statistic chose it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub type_probability: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Removed {
    pub id: u32,
    pub center: [f64; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LevelInfo {
    pub index: usize,
    pub height: f64,
    pub navigable_m2: f64,
    pub islands_m2: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Landmarks {
    pub frame: String,
    #[serde(default)]
    pub levels: Vec<LevelInfo>,
    pub rooms: Vec<Room>,
    /// Rooms removed by hand: an automatic rerun does not bring them back.
    #[serde(default)]
    pub removed: Vec<Removed>,
    /// How the automatic part was made (agent, grid, parameters).
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    pub made_with: serde_json::Value,
}

impl Default for Landmarks {
    fn default() -> Self {
        Landmarks {
            frame: "scene, Y-up, metres".into(),
            levels: Vec::new(),
            rooms: Vec::new(),
            removed: Vec::new(),
            made_with: serde_json::Value::Null,
        }
    }
}

/// What the stage that derived the automatic rooms chose, as `made_with`
/// records it: the robot body and the grid (and room) settings. Every
/// later stage reads them from here instead of choosing again.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedSettings {
    pub body: Body,
    pub nav: NavParams,
    pub rooms: RoomParams,
}

impl EditError {
    /// The message without the file (for callers that name it).
    pub fn message(&self) -> String {
        match self {
            EditError::File { message, .. } => message.clone(),
            other => other.to_string(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EditError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("no room {id} (rooms: {known})")]
    NoRoom { id: u32, known: String },
    #[error("unknown room type `{0}`; known: {1}")]
    UnknownType(String, String),
}

/// Point in polygon (x, z), even–odd rule.
pub fn contains(poly: &[[f64; 2]], p: [f64; 2]) -> bool {
    let mut inside = false;
    for k in 0..poly.len() {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if p[0] < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Distance from `p` to the nearest edge of the closed outline `poly`
/// (infinite for an empty one).
pub fn outline_distance(poly: &[[f64; 2]], p: [f64; 2]) -> f64 {
    let mut best = f64::INFINITY;
    for k in 0..poly.len() {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        let (ex, ez) = (b[0] - a[0], b[1] - a[1]);
        let len2 = ex * ex + ez * ez;
        let t = if len2 > 0.0 {
            (((p[0] - a[0]) * ex + (p[1] - a[1]) * ez) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        best = best.min((a[0] + t * ex - p[0]).hypot(a[1] + t * ez - p[1]));
    }
    best
}

/// A room type in the vocabulary's spelling, or an error listing it.
pub fn room_type(name: &str) -> Result<&'static str, EditError> {
    vocab::normalise(name).ok_or_else(|| {
        EditError::UnknownType(
            name.to_string(),
            vocab::room_types().collect::<Vec<_>>().join(", "),
        )
    })
}

impl Landmarks {
    /// The level holding height `y` (scene frame): the highest whose floor
    /// is at most half a metre above it, as the navigability grid assigns
    /// floors; a file without level records has one level, 0.
    pub fn level_at(&self, y: f64) -> usize {
        self.levels
            .iter()
            .filter(|l| l.height - 0.5 <= y)
            .map(|l| l.index)
            .max()
            .unwrap_or(0)
    }

    /// The room on `level` whose outline holds the plan point (x, z).
    pub fn room_at(&self, level: usize, xz: [f64; 2]) -> Option<&Room> {
        self.rooms
            .iter()
            .find(|r| r.level == level && contains(&r.polygon, xz))
    }
    pub fn read(path: &Path) -> Result<Landmarks, EditError> {
        let err = |message: String| EditError::File {
            path: path.to_owned(),
            message,
        };
        let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
        Landmarks::parse(&bytes).map_err(err)
    }

    pub fn parse(bytes: &[u8]) -> Result<Landmarks, String> {
        let l: Landmarks =
            serde_json::from_slice(bytes).map_err(|e| format!("not a landmarks file: {e}"))?;
        l.validate()?;
        Ok(l)
    }

    /// The body and grid `auto` recorded (`made_with`'s `agent`,
    /// `navigation` and `rooms`); `None` for files no `auto` made
    /// (imports). Half a record, or one that does not parse or check, is
    /// an error: a stage must not guess the body.
    pub fn recorded_settings(&self) -> Result<Option<RecordedSettings>, String> {
        let m = &self.made_with;
        let (agent, nav) = (m.get("agent"), m.get("navigation"));
        let (agent, nav) = match (agent, nav) {
            (None, None) => return Ok(None),
            (Some(a), Some(n)) => (a, n),
            _ => {
                return Err(
                    "`made_with` records only one of `agent` and `navigation`; rerun `mklandmarks auto`"
                        .into(),
                )
            }
        };
        let body: Body = serde_json::from_value(agent.clone())
            .map_err(|e| format!("`made_with.agent` is not a robot body: {e}"))?;
        body.check()
            .map_err(|e| format!("`made_with.agent`: {e}"))?;
        let nav: NavParams = serde_json::from_value(nav.clone())
            .map_err(|e| format!("`made_with.navigation` is not a grid's settings: {e}"))?;
        nav.check()
            .map_err(|e| format!("`made_with.navigation`: {e}"))?;
        let rooms: RoomParams = match m.get("rooms") {
            Some(r) => serde_json::from_value(r.clone())
                .map_err(|e| format!("`made_with.rooms` is not room settings: {e}"))?,
            None => RoomParams::default(),
        };
        Ok(Some(RecordedSettings { body, nav, rooms }))
    }

    /// Values a reader relies on: finite coordinates, unique ids, known types.
    pub fn validate(&self) -> Result<(), String> {
        self.recorded_settings()?;
        let mut ids: Vec<u32> = self.rooms.iter().map(|r| r.id).collect();
        ids.sort_unstable();
        if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(format!("room id {} appears twice", w[0]));
        }
        for r in &self.rooms {
            if vocab::normalise(&r.room_type).is_none() {
                return Err(format!(
                    "room {}: unknown room type `{}`",
                    r.id, r.room_type
                ));
            }
            let finite = r
                .center
                .iter()
                .chain(r.polygon.iter().flatten())
                .all(|v| v.is_finite());
            if !finite || !r.area_m2.is_finite() {
                return Err(format!(
                    "room {}: a coordinate is not a finite number",
                    r.id
                ));
            }
        }
        Ok(())
    }

    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let v = serde_json::to_value(self).map_err(std::io::Error::other)?;
        scene::output::write_json(path, &v)
    }

    pub fn room_mut(&mut self, id: u32) -> Result<&mut Room, EditError> {
        let known = self.known_ids();
        self.rooms
            .iter_mut()
            .find(|r| r.id == id)
            .ok_or(EditError::NoRoom { id, known })
    }

    fn known_ids(&self) -> String {
        if self.rooms.is_empty() {
            return "none".into();
        }
        self.rooms
            .iter()
            .map(|r| r.id.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    }

    pub fn set_type(&mut self, id: u32, name: &str) -> Result<(), EditError> {
        let t = room_type(name)?;
        let r = self.room_mut(id)?;
        r.room_type = t.to_string();
        r.type_probability = None;
        r.source = Source::Manual;
        Ok(())
    }

    pub fn move_room(&mut self, id: u32, to: [f64; 3]) -> Result<(), EditError> {
        let level = self.level_of(to[1]);
        let r = self.room_mut(id)?;
        r.center = to;
        r.navigable_center = None;
        r.navigable = None;
        r.level = level;
        r.source = Source::Manual;
        Ok(())
    }

    pub fn remove(&mut self, id: u32) -> Result<Room, EditError> {
        let known = self.known_ids();
        let k = self
            .rooms
            .iter()
            .position(|r| r.id == id)
            .ok_or(EditError::NoRoom { id, known })?;
        let r = self.rooms.remove(k);
        self.removed.push(Removed {
            id,
            center: r.center,
        });
        Ok(r)
    }

    /// A room by hand at `at`, with an empty polygon (outlines are drawn in
    /// the annotation page). An automatic room around `at` yields to it on
    /// the next rerun.
    pub fn add(&mut self, name: &str, at: [f64; 3]) -> Result<u32, EditError> {
        let t = room_type(name)?;
        // Like a new automatic room: never a removed room's id, which other
        // files (episodes, recordings) may still name.
        let id = (0..)
            .find(|i| {
                self.rooms.iter().all(|r| r.id != *i) && self.removed.iter().all(|r| r.id != *i)
            })
            .expect("a free id");
        let level = self.level_of(at[1]);
        self.rooms.push(Room {
            id,
            room_type: t.to_string(),
            center: at,
            navigable_center: None,
            polygon: Vec::new(),
            level,
            area_m2: 0.0,
            source: Source::Manual,
            navigable: None,
            objects: Vec::new(),
            type_probability: None,
        });
        Ok(id)
    }

    fn level_of(&self, y: f64) -> usize {
        crate::nav::level_for(self.levels.iter().map(|l| l.height), y)
            .map(|k| self.levels[k].index)
            .unwrap_or(0)
    }

    /// Fresh automatic rooms merged into these (see the module doc).
    pub fn merge_auto(
        &mut self,
        fresh: Vec<Room>,
        levels: Vec<LevelInfo>,
        made_with: serde_json::Value,
    ) {
        let (kept, old_auto): (Vec<Room>, Vec<Room>) =
            self.rooms.drain(..).partition(|r| r.source != Source::Auto);
        let blocked: Vec<[f64; 2]> = kept
            .iter()
            .map(|r| [r.center[0], r.center[2]])
            .chain(self.removed.iter().map(|r| [r.center[0], r.center[2]]))
            .collect();
        let retired: Vec<u32> = self.removed.iter().map(|r| r.id).collect();
        let mut rooms = kept;
        let mut placed: Vec<Room> = Vec::new();
        for r in fresh {
            if blocked.iter().any(|&p| contains(&r.polygon, p)) {
                continue;
            }
            placed.push(r);
        }
        // The same room found again keeps its id.
        let mut ids: Vec<Option<u32>> = placed
            .iter()
            .map(|r| {
                old_auto
                    .iter()
                    .find(|o| {
                        o.level == r.level && contains(&r.polygon, [o.center[0], o.center[2]])
                    })
                    .map(|o| o.id)
            })
            .collect();
        for k in 0..ids.len() {
            let taken = |id: u32, ids: &[Option<u32>]| {
                rooms.iter().any(|x| x.id == id) || ids[..k].contains(&Some(id))
            };
            if ids[k].is_some_and(|id| taken(id, &ids)) {
                ids[k] = None;
            }
        }
        for (k, mut r) in placed.into_iter().enumerate() {
            r.id = match ids[k] {
                Some(id) => id,
                None => (0..)
                    .find(|i| {
                        !retired.contains(i)
                            && rooms.iter().all(|x| x.id != *i)
                            && !ids.contains(&Some(*i))
                    })
                    .expect("a free id"),
            };
            rooms.push(r);
        }
        rooms.sort_by_key(|r| r.id);
        self.rooms = rooms;
        self.levels = levels;
        self.made_with = made_with;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outline_distance_by_hand() {
        let poly = [[0.0, 0.0], [4.0, 0.0], [4.0, 2.0], [0.0, 2.0]];
        // Beside an edge, at a corner (3-4-5), inside, and no outline.
        assert!((outline_distance(&poly, [2.0, -0.5]) - 0.5).abs() < 1e-12);
        assert!((outline_distance(&poly, [7.0, 6.0]) - 5.0).abs() < 1e-12);
        assert!((outline_distance(&poly, [1.0, 1.5]) - 0.5).abs() < 1e-12);
        assert_eq!(outline_distance(&[], [0.0, 0.0]), f64::INFINITY);
    }

    fn square(id: u32, x: f64, source: Source) -> Room {
        Room {
            id,
            room_type: "bedroom".into(),
            center: [x + 1.0, 0.0, 1.0],
            navigable_center: None,
            polygon: vec![[x, 0.0], [x, 2.0], [x + 2.0, 2.0], [x + 2.0, 0.0]],
            level: 0,
            area_m2: 4.0,
            source,
            navigable: None,
            objects: vec![],
            type_probability: None,
        }
    }

    #[test]
    fn hand_edits_survive_a_rerun() {
        let mut l = Landmarks::default();
        l.merge_auto(
            vec![
                square(0, 0.0, Source::Auto),
                square(0, 3.0, Source::Auto),
                square(0, 6.0, Source::Auto),
            ],
            vec![],
            serde_json::Value::Null,
        );
        assert_eq!(
            l.rooms.iter().map(|r| r.id).collect::<Vec<_>>(),
            vec![0, 1, 2]
        );
        l.set_type(1, "Kitchen").unwrap();
        l.remove(2).unwrap();
        let added = l.add("closet", [10.0, 0.0, 1.0]).unwrap();
        assert_eq!(added, 3, "the smallest id neither used nor removed");
        // Rerun: the same three automatic rooms plus a new one.
        l.merge_auto(
            vec![
                square(0, 0.0, Source::Auto),
                square(0, 3.0, Source::Auto),
                square(0, 6.0, Source::Auto),
                square(0, 12.0, Source::Auto),
            ],
            vec![],
            serde_json::Value::Null,
        );
        let summary: Vec<(u32, &str, Source)> = l
            .rooms
            .iter()
            .map(|r| (r.id, r.room_type.as_str(), r.source))
            .collect();
        assert_eq!(
            summary,
            vec![
                (0, "bedroom", Source::Auto),
                (1, "kitchen", Source::Manual),
                (3, "closet", Source::Manual),
                (4, "bedroom", Source::Auto)
            ]
        );
        assert_eq!(
            l.rooms[3].center[0], 13.0,
            "the new room, not the removed one"
        );
    }

    #[test]
    fn edits_reject_unknown_ids_and_types() {
        let mut l = Landmarks::default();
        l.merge_auto(
            vec![square(0, 0.0, Source::Auto)],
            vec![],
            serde_json::Value::Null,
        );
        assert_eq!(
            l.set_type(7, "kitchen").unwrap_err().to_string(),
            "no room 7 (rooms: 0)"
        );
        assert!(l
            .set_type(0, "spaceship")
            .unwrap_err()
            .to_string()
            .contains("unknown room type `spaceship`"));
        assert!(l.move_room(3, [0.0; 3]).is_err());
        assert!(l.remove(3).is_err());
    }

    #[test]
    fn polygon_containment() {
        let p = square(0, 0.0, Source::Auto).polygon;
        assert!(contains(&p, [1.0, 1.0]));
        assert!(!contains(&p, [3.0, 1.0]));
    }
}
