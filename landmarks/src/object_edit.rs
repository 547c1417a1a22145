//! Hand edits of a scene folder's `objects.json` (`mklandmarks object add |
//! set | move | remove`): each edit reads the file under the folder lock
//! (which the annotation server and the room edits take too), changes one
//! object, checks the whole file with `scene::objects`' rules and writes it
//! in one atomic rename; on any error nothing is written. Other keys of the
//! file and of every object are kept as they were.

use crate::file::Landmarks;
use scene::vocab;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// `source` of an object a person placed or labelled.
pub const ANNOTATED: &str = "annotated";

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct EditError {
    pub path: PathBuf,
    pub message: String,
}

/// One edit.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectEdit {
    /// A new box (centre and full sizes in the scene frame, Y-up; a turn
    /// about +y in degrees).
    Add {
        category: String,
        center: [f64; 3],
        size: [f64; 3],
        yaw_deg: f64,
    },
    /// Label and/or resize or turn an object.
    Set {
        id: u32,
        category: Option<String>,
        size: Option<[f64; 3]>,
        yaw_deg: Option<f64>,
    },
    Move {
        id: u32,
        to: [f64; 3],
    },
    Remove {
        id: u32,
    },
}

/// The category names an object may take: the 21 ObjectNav categories, then
/// the other mpcat40 object classes.
pub fn categories() -> impl Iterator<Item = &'static str> {
    vocab::OBJECTNAV_CATEGORIES
        .iter()
        .map(|(c, _)| *c)
        .chain(vocab::mpcat40_objects().filter(|c| vocab::objectnav_index(c).is_none()))
}

pub(crate) fn check_category(name: &str) -> Result<(String, Option<u32>), String> {
    let n = name.trim().to_lowercase().replace([' ', '-'], "_");
    if categories().any(|c| c == n) {
        return Ok((n.clone(), vocab::mpcat40_index(&n)));
    }
    Err(format!(
        "unknown category `{name}`; known: {}",
        categories().collect::<Vec<_>>().join(", ")
    ))
}

fn check_size(size: [f64; 3]) -> Result<[f64; 3], String> {
    if size
        .iter()
        .all(|s| s.is_finite() && *s > 0.0 && *s <= 100.0)
    {
        Ok(size.map(|s| s / 2.0))
    } else {
        Err(format!(
            "box size {size:?} m: every side must be a finite number above 0 and at most 100 m"
        ))
    }
}

fn rotation_of(yaw_deg: f64) -> Result<[f64; 4], String> {
    if !yaw_deg.is_finite() {
        return Err(format!("yaw {yaw_deg}°: not a finite number"));
    }
    Ok(crate::propose::yaw_rotation_xyzw(yaw_deg.to_radians()))
}

/// The landmark room holding `p` (its level by height), −1 if none.
fn room_at(marks: Option<&Landmarks>, p: [f64; 3]) -> i64 {
    marks
        .and_then(|m| m.room_at(m.level_at(p[1]), [p[0], p[2]]))
        .map_or(-1, |r| r.id as i64)
}

/// A proposal's first edit keeps its proposed box (`proposed_obb`): the
/// object a person made of it still covers that spot when `propose` runs
/// again, wherever they moved or resized it.
fn remember_proposal(o: &mut Value) {
    if o["source"] == crate::propose::PROPOSED && o.get(crate::propose::PROPOSED_OBB).is_none() {
        o[crate::propose::PROPOSED_OBB] = o["obb"].clone();
    }
}

/// A folder's objects.json as JSON, checked by `scene::objects`' rules.
pub fn read_file(path: &Path) -> Result<Value, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    scene::objects::parse(&bytes)?;
    serde_json::from_slice(&bytes).map_err(|e| format!("not JSON: {e}"))
}

/// An objects.json with no objects yet (what the first `Add` starts from).
pub fn empty_file() -> Value {
    json!({"frame": "scene, Y-up, metres", "objects": []})
}

/// The position in `file`'s objects of the one with `id`.
pub fn position_of(file: &Value, id: u32) -> Result<usize, String> {
    let list = file["objects"].as_array().map(Vec::as_slice).unwrap_or(&[]);
    list.iter().position(|o| o["id"] == id).ok_or_else(|| {
        let mut ids: Vec<u64> = list.iter().filter_map(|o| o["id"].as_u64()).collect();
        ids.sort_unstable();
        format!(
            "no object with id {id} (the file holds {} object{}{})",
            ids.len(),
            if ids.len() == 1 { "" } else { "s" },
            match (ids.first(), ids.last()) {
                (Some(a), Some(b)) => format!(", ids {a}–{b}"),
                _ => String::new(),
            }
        )
    })
}

/// Applies `edit` to an objects.json value (`marks`: the landmarks whose
/// rooms objects are put in) and returns the edited object's id. On an
/// error `file` may be half edited: callers edit a copy (the folder edit
/// and the annotation page's draft do).
pub fn apply(
    file: &mut Value,
    marks: Option<&Landmarks>,
    edit: &ObjectEdit,
) -> Result<u32, String> {
    if !file["objects"].is_array() {
        return Err("no `objects` list".into());
    }
    let id = match edit {
        ObjectEdit::Add {
            category,
            center,
            size,
            yaw_deg,
        } => {
            let (category, mpcat40) = check_category(category)?;
            let half = check_size(*size)?;
            if !center.iter().all(|c| c.is_finite()) {
                return Err(format!("centre {center:?}: not finite"));
            }
            let rotation = rotation_of(*yaw_deg)?;
            let list = file["objects"].as_array_mut().expect("checked above");
            let id = list
                .iter()
                .filter_map(|o| o["id"].as_u64())
                .map(|i| i + 1)
                .max()
                .unwrap_or(0) as u32;
            let mut o = json!({
                "id": id,
                "category": category,
                "source": ANNOTATED,
                "room": room_at(marks, *center),
                "obb": {"center": center, "half_extents": half, "rotation_xyzw": rotation},
            });
            if let Some(m) = mpcat40 {
                o["mpcat40"] = m.into();
            }
            list.push(o);
            id
        }
        ObjectEdit::Set {
            id,
            category,
            size,
            yaw_deg,
        } => {
            let k = position_of(file, *id)?;
            if category.is_none() && size.is_none() && yaw_deg.is_none() {
                return Err(format!(
                    "object {id}: nothing to set (give --category, --size or --yaw)"
                ));
            }
            let o = &mut file["objects"][k];
            remember_proposal(o);
            if let Some(c) = category {
                let (c, mpcat40) = check_category(c)?;
                o["category"] = c.into();
                match mpcat40 {
                    Some(m) => o["mpcat40"] = m.into(),
                    None => {
                        if let Some(map) = o.as_object_mut() {
                            map.remove("mpcat40");
                        }
                    }
                }
            }
            if let Some(s) = size {
                o["obb"]["half_extents"] = json!(check_size(*s)?);
            }
            if let Some(y) = yaw_deg {
                o["obb"]["rotation_xyzw"] = json!(rotation_of(*y)?);
            }
            // A person has looked at it: a rerun of `propose` keeps it.
            o["source"] = ANNOTATED.into();
            *id
        }
        ObjectEdit::Move { id, to } => {
            let k = position_of(file, *id)?;
            if !to.iter().all(|c| c.is_finite()) {
                return Err(format!("centre {to:?}: not finite"));
            }
            let o = &mut file["objects"][k];
            remember_proposal(o);
            o["obb"]["center"] = json!(to);
            o["room"] = room_at(marks, *to).into();
            o["source"] = ANNOTATED.into();
            *id
        }
        ObjectEdit::Remove { id } => {
            let k = position_of(file, *id)?;
            let gone = file["objects"]
                .as_array_mut()
                .expect("checked above")
                .remove(k);
            // A proposal removed (edited or not) is a person's "not an
            // object": its proposed box is remembered, so a rerun of
            // `propose` does not bring it back.
            let proposed_box = gone.get(crate::propose::PROPOSED_OBB).cloned().or_else(|| {
                (gone["source"] == crate::propose::PROPOSED).then(|| gone["obb"].clone())
            });
            if let Some(obb) = proposed_box {
                let rejected = &mut file[crate::propose::REJECTED];
                if !rejected.is_array() {
                    *rejected = json!([]);
                }
                rejected
                    .as_array_mut()
                    .expect("made an array")
                    .push(json!({"id": gone["id"], "obb": obb}));
            }
            *id
        }
    };
    let text = serde_json::to_vec(&*file).expect("JSON");
    scene::objects::parse(&text).map_err(|m| format!("the edit would break the file: {m}"))?;
    Ok(id)
}

/// Applies `edit` to the folder's objects.json (created by an `Add` when
/// missing) and returns the edited object's id.
pub fn edit_folder(scene: &Path, edit: &ObjectEdit) -> Result<u32, EditError> {
    let path = scene.join(scene::folder::OBJECTS);
    let err = |message: String| EditError {
        path: path.clone(),
        message,
    };
    if !scene.is_dir() {
        return Err(EditError {
            path: scene.to_owned(),
            message: "not a scene folder (no such directory)".into(),
        });
    }
    let _lock = scene::output::lock_folder_of(&path)
        .map_err(|e| err(format!("cannot lock its folder: {e}")))?;
    let mut file: Value = if path.exists() {
        read_file(&path).map_err(&err)?
    } else if matches!(edit, ObjectEdit::Add { .. }) {
        empty_file()
    } else {
        return Err(err(
            "no objects yet; `mklandmarks object propose` or `object add` makes the file".into(),
        ));
    };
    let lm_path = scene.join(crate::file::FILE_NAME);
    let marks = if lm_path.exists() {
        Some(Landmarks::read(&lm_path).map_err(|e| EditError {
            path: lm_path.clone(),
            message: e.to_string(),
        })?)
    } else {
        None
    };
    let id = apply(&mut file, marks.as_ref(), edit).map_err(&err)?;
    scene::output::write_json(&path, &file).map_err(|e| err(format!("cannot write: {e}")))?;
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vocabulary_objectnav_first_then_mpcat40() {
        let c: Vec<&str> = categories().collect();
        assert_eq!(&c[..3], &["chair", "table", "picture"]);
        assert_eq!(c[20], "clothes");
        assert!(c.contains(&"mirror") && c.contains(&"appliances"));
        assert!(!c.contains(&"wall") && !c.contains(&"floor") && !c.contains(&"void"));
        assert_eq!(c.len(), 37, "21 ObjectNav, then 16 more mpcat40 classes");
        assert_eq!(
            check_category("TV monitor").unwrap(),
            ("tv_monitor".into(), Some(22))
        );
        assert_eq!(
            check_category("mirror").unwrap(),
            ("mirror".into(), Some(21))
        );
        assert!(check_category("spaceship")
            .unwrap_err()
            .contains("known: chair, table"));
        assert!(check_size([1.0, 0.0, 1.0]).is_err());
        assert!(check_size([1.0, f64::NAN, 1.0]).is_err());
        // A quarter turn about +y.
        let q = rotation_of(90.0).unwrap();
        assert!((q[1] - 0.5f64.sqrt()).abs() < 1e-9 && (q[3] - 0.5f64.sqrt()).abs() < 1e-9);
    }
}
