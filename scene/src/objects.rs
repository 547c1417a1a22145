//! `objects.json`: the annotated objects of a scene folder, as `virtualscan`
//! writes its truth, the importers write theirs, and an annotator would.
//! This module owns the schema; every stage reads the file through
//! [`parse`] / [`read`], so one rule holds per field:
//!
//! ```text
//! {"frame": "scene, Y-up, metres",            (optional)
//!  "objects": [{
//!     "id": 7,                                an integer below 2^32 − 2, unique
//!     "category": "bed",                      a non-empty name
//!     "room": 2,                              optional region id (−1: none)
//!     "obb": {
//!        "center": [x, y, z],                 finite, scene frame
//!        "half_extents": [hx, hy, hz],        optional (imports may have no box); positive
//!        "rotation_xyzw": [x, y, z, w]        optional (identity); finite, not zero
//!     },
//!     …                                       other keys (mpcat40, raw_category, …) are the writer's
//!  }]}
//! ```
//!
//! Boxes label mesh faces ([`label_triangles`]): the semantic glb of
//! `scan2scene` and the simulator's instance ids use the same rule.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// One object of `objects.json`.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneObject {
    pub id: u32,
    pub category: String,
    /// The region (room) id the writer gave, −1 when none.
    pub region: i64,
    /// Box centre, scene frame.
    pub center: [f64; 3],
    /// Box half sizes; `None` where the writer knew no box.
    pub half_extents: Option<[f64; 3]>,
    /// Box orientation (x, y, z, w), unit length (normalised on reading).
    pub rotation_xyzw: [f64; 4],
}

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct ObjectsError {
    pub path: PathBuf,
    pub message: String,
}

/// Reads and checks a scene folder's `objects.json` (or any objects file).
pub fn read(path: &Path) -> Result<Vec<SceneObject>, ObjectsError> {
    let err = |message: String| ObjectsError {
        path: path.to_owned(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
    parse(&bytes).map_err(err)
}

fn finite<const N: usize>(v: &Value) -> Option<[f64; N]> {
    let a = v.as_array().filter(|a| a.len() == N)?;
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64().filter(|f| f.is_finite())?;
    }
    Some(out)
}

/// Parses and checks an objects file; errors name the object and the field.
pub fn parse(bytes: &[u8]) -> Result<Vec<SceneObject>, String> {
    let v: Value = serde_json::from_slice(bytes).map_err(|e| format!("not JSON: {e}"))?;
    let list = v["objects"].as_array().ok_or("no `objects` list")?;
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::with_capacity(list.len());
    for (k, o) in list.iter().enumerate() {
        let id = o["id"]
            .as_u64()
            .filter(|&i| i < u32::MAX as u64 - 1)
            .ok_or(format!("object {k}: no integer `id`"))? as u32;
        if !seen.insert(id) {
            return Err(format!("object {k}: id {id} appears twice"));
        }
        let category = o["category"]
            .as_str()
            .filter(|c| !c.is_empty())
            .ok_or(format!("object {id}: no `category`"))?
            .to_string();
        let obb = &o["obb"];
        let center =
            finite::<3>(&obb["center"]).ok_or(format!("object {id}: no `obb.center` [x, y, z]"))?;
        let half_extents = match &obb["half_extents"] {
            Value::Null => None,
            h => {
                let h = finite::<3>(h)
                    .filter(|h| h.iter().all(|&x| x > 0.0))
                    .ok_or(format!(
                        "object {id}: `obb.half_extents` must be 3 positive numbers"
                    ))?;
                Some(h)
            }
        };
        let rotation_xyzw = match &obb["rotation_xyzw"] {
            Value::Null => [0.0, 0.0, 0.0, 1.0],
            q => {
                let q = finite::<4>(q).ok_or(format!(
                    "object {id}: `obb.rotation_xyzw` must be 4 finite numbers"
                ))?;
                let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
                if n < 1e-9 {
                    return Err(format!("object {id}: `obb.rotation_xyzw` is zero"));
                }
                q.map(|x| x / n)
            }
        };
        out.push(SceneObject {
            id,
            category,
            region: o["room"].as_i64().unwrap_or(-1),
            center,
            half_extents,
            rotation_xyzw,
        });
    }
    Ok(out)
}

impl SceneObject {
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        let [x, y, z, w] = self.rotation_xyzw;
        UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z))
    }
}

/// An object with its box, for labelling faces.
#[derive(Clone, Debug)]
pub struct ObjectBox {
    pub id: u32,
    pub category: String,
    pub region: i64,
    pub center: Vector3<f64>,
    pub half: Vector3<f64>,
    pub rotation: UnitQuaternion<f64>,
}

impl ObjectBox {
    pub fn contains(&self, p: Vector3<f64>, margin: f64) -> bool {
        let local = self.rotation.inverse() * (p - self.center);
        (0..3).all(|k| local[k].abs() <= self.half[k] + margin)
    }
    fn volume(&self) -> f64 {
        8.0 * self.half.x * self.half.y * self.half.z
    }
}

/// The boxes of `objects`; an object without one is an error naming it
/// (faces are labelled by boxes).
pub fn boxes(objects: &[SceneObject]) -> Result<Vec<ObjectBox>, String> {
    objects
        .iter()
        .map(|o| {
            let h = o.half_extents.ok_or(format!(
                "object {}: no `obb.half_extents`: faces are labelled by object boxes",
                o.id
            ))?;
            Ok(ObjectBox {
                id: o.id,
                category: o.category.clone(),
                region: o.region,
                center: Vector3::from(o.center),
                half: Vector3::from(h),
                rotation: o.rotation(),
            })
        })
        .collect()
}

/// For each triangle, the index of the object whose box (grown by
/// `margin`) holds its centroid, the smallest box winning; `None` elsewhere.
/// The mesh's `offset` is added to its positions to reach the objects' frame.
pub fn label_triangles(m: &crate::Mesh, objects: &[ObjectBox], margin: f64) -> Vec<Option<usize>> {
    use rayon::prelude::*;
    m.triangles
        .par_iter()
        .map(|t| {
            let c = t.iter().fold(Vector3::zeros(), |acc, &i| {
                let p = m.positions[i as usize];
                acc + Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
            }) / 3.0
                + Vector3::from(m.offset);
            objects
                .iter()
                .enumerate()
                .filter(|(_, o)| o.contains(c, margin))
                .min_by(|a, b| a.1.volume().total_cmp(&b.1.volume()))
                .map(|(k, _)| k)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_rule_per_field() {
        let ok = br#"{"objects":[
            {"id":4,"category":"bed","room":2,"obb":{"center":[0,0.5,0],"half_extents":[1,0.5,2],"rotation_xyzw":[0,2,0,2]}},
            {"id":9,"category":"sofa","obb":{"center":[1,0,1]}}]}"#;
        let o = parse(ok).unwrap();
        assert_eq!(o[0].region, 2);
        // Normalised: (0, 2, 0, 2) / √8.
        let s = 0.5f64.sqrt();
        assert!(
            (o[0].rotation_xyzw[1] - s).abs() < 1e-15 && (o[0].rotation_xyzw[3] - s).abs() < 1e-15
        );
        assert_eq!(
            (o[1].half_extents, o[1].rotation_xyzw, o[1].region),
            (None, [0.0, 0.0, 0.0, 1.0], -1)
        );
        // Turned 90° about Y: the bed's 2 m half-length runs along x.
        let b = boxes(&o[..1]).unwrap();
        assert!(b[0].contains(Vector3::new(1.9, 0.5, 0.0), 0.0));
        assert!(!b[0].contains(Vector3::new(0.0, 0.5, 1.9), 0.0));
        assert!(boxes(&o)
            .unwrap_err()
            .contains("object 9: no `obb.half_extents`"));
        for (bad, why) in [
            (r#"{"nothing":1}"#, "no `objects` list"),
            (
                r#"{"objects":[{"category":"a"}]}"#,
                "object 0: no integer `id`",
            ),
            (
                r#"{"objects":[{"id":1,"obb":{"center":[0,0,0]}}]}"#,
                "object 1: no `category`",
            ),
            (
                r#"{"objects":[{"id":1,"category":"a","obb":{"center":[0,0]}}]}"#,
                "object 1: no `obb.center`",
            ),
            (
                r#"{"objects":[{"id":1,"category":"a","obb":{"center":[0,0,0],"half_extents":[1,0,1]}}]}"#,
                "positive",
            ),
            (
                r#"{"objects":[{"id":1,"category":"a","obb":{"center":[0,0,0],"rotation_xyzw":[0,0,0,0]}}]}"#,
                "is zero",
            ),
            (
                r#"{"objects":[{"id":1,"category":"a","obb":{"center":[0,0,0]}},{"id":1,"category":"b","obb":{"center":[0,0,0]}}]}"#,
                "appears twice",
            ),
        ] {
            let e = parse(bad.as_bytes()).unwrap_err();
            assert!(e.contains(why), "{bad}: {e}");
        }
    }
}
