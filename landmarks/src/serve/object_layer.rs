//! The annotation page's objects layer: what a box drawn or edited on the
//! map becomes as `mklandmarks object` edits, and how the draft's objects
//! are shown. The edits themselves are `object_edit`'s, so the page and the
//! command line write the same file the same way.

use crate::auto::round_mm;
use crate::nav::NavGrid;
use crate::object_edit::{self, ObjectEdit};
use crate::propose::{self, ObjectSurfaces};
use nalgebra::{UnitQuaternion, Vector3};
use serde_json::{json, Value};

/// Height (m) of a box drawn over floor where the mesh shows no object.
pub const DRAWN_HEIGHT_M: f64 = 0.8;
/// The smallest side (m) of a drawn or resized box.
pub const MIN_SIDE_M: f64 = 0.05;

/// A box's plan: centre (x, z), full sizes along its own x and z, turn
/// about +y in degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plan {
    pub center: [f64; 2],
    pub size: [f64; 2],
    pub yaw_deg: f64,
}

/// The height range (scene y) of a box with `plan` drawn on level `level`
/// (an index into `nav.levels`): from the mean floor under it to the
/// highest object surface under it, or [`DRAWN_HEIGHT_M`] above the floor
/// where the mesh has none.
pub fn height_under(
    nav: &NavGrid,
    surfaces: &ObjectSurfaces,
    level: usize,
    plan: &Plan,
) -> [f64; 2] {
    let (cos, sin) = (
        plan.yaw_deg.to_radians().cos(),
        plan.yaw_deg.to_radians().sin(),
    );
    let (mut floor_sum, mut n, mut top) = (0.0, 0usize, f64::NAN);
    // Only the cells around the box (the same cells in the same order as a
    // pass over the whole grid would take, so the same sums).
    let reach = plan.size[0].hypot(plan.size[1]) / 2.0 + nav.cell;
    let q = nav.to_local(plan.center);
    let span = |c: f64, len: usize| {
        let lo = ((c - reach) / nav.cell).floor().max(0.0) as usize;
        let hi = (((c + reach) / nav.cell).ceil().max(0.0) as usize).min(len);
        lo..hi
    };
    let (xs, zs) = (span(q[0], nav.width), span(q[1], nav.height));
    for i in zs.flat_map(|z| xs.clone().map(move |x| z * nav.width + x)) {
        let c = nav.centre(i);
        let (dx, dz) = (c[0] - plan.center[0], c[1] - plan.center[1]);
        // Into the box's frame: a turn of −yaw about +y.
        let (u, w) = (cos * dx - sin * dz, sin * dx + cos * dz);
        if u.abs() <= plan.size[0] / 2.0 && w.abs() <= plan.size[1] / 2.0 {
            floor_sum += surfaces.floor[i];
            n += 1;
            top = top.max(surfaces.top[i]);
        }
    }
    let floor = if n == 0 {
        nav.levels[level].height
    } else {
        floor_sum / n as f64
    };
    let top = if top.is_finite() && top > floor + MIN_SIDE_M {
        top
    } else {
        floor + DRAWN_HEIGHT_M
    };
    [round_mm(floor) + 0.0, round_mm(top) + 0.0]
}

/// The box a page edit asks for, as one `object add`.
pub fn add_edit(category: &str, plan: &Plan, range: [f64; 2]) -> Result<ObjectEdit, String> {
    check_plan(plan, range)?;
    let mm = |v: f64| round_mm(v) + 0.0;
    Ok(ObjectEdit::Add {
        category: category.to_string(),
        center: [
            mm(plan.center[0]),
            mm((range[0] + range[1]) / 2.0),
            mm(plan.center[1]),
        ],
        size: [mm(plan.size[0]), mm(range[1] - range[0]), mm(plan.size[1])],
        yaw_deg: plan.yaw_deg,
    })
}

fn check_plan(plan: &Plan, range: [f64; 2]) -> Result<(), String> {
    if plan.size.iter().any(|s| s.is_nan() || *s < MIN_SIDE_M) {
        return Err(format!(
            "a box of {:.3} × {:.3} m: each side must be at least {MIN_SIDE_M} m",
            plan.size[0], plan.size[1]
        ));
    }
    let height = range[1] - range[0];
    if height.is_nan() || height < MIN_SIDE_M {
        return Err(format!(
            "height range {:.3}–{:.3} m: the top must be at least {MIN_SIDE_M} m above the bottom",
            range[0], range[1]
        ));
    }
    Ok(())
}

/// The turn about +y (degrees) taking +x to the box's own x axis, as the
/// page shows it.
pub fn yaw_deg_of(rotation_xyzw: [f64; 4]) -> f64 {
    let [x, y, z, w] = rotation_xyzw;
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
    let a = q * Vector3::x();
    // A turn of θ about +y takes +x to (cos θ, 0, −sin θ).
    (-a.z).atan2(a.x).to_degrees()
}

/// What an object of `file` is now, as a plan and a height range.
pub fn current(file: &Value, id: u32) -> Result<(Plan, [f64; 2]), String> {
    let k = object_edit::position_of(file, id)?;
    let obb = &file["objects"][k]["obb"];
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let c: Vec<f64> = obb["center"]
        .as_array()
        .into_iter()
        .flatten()
        .map(num)
        .collect();
    let h: Vec<f64> = obb["half_extents"]
        .as_array()
        .into_iter()
        .flatten()
        .map(num)
        .collect();
    let r: Vec<f64> = obb["rotation_xyzw"]
        .as_array()
        .into_iter()
        .flatten()
        .map(num)
        .collect();
    if c.len() != 3 || h.len() != 3 {
        return Err(format!(
            "object {id} has no box (obb.center and obb.half_extents) to edit"
        ));
    }
    let rotation = if r.len() == 4 {
        [r[0], r[1], r[2], r[3]]
    } else {
        [0.0, 0.0, 0.0, 1.0]
    };
    Ok((
        Plan {
            center: [c[0], c[2]],
            size: [2.0 * h[0], 2.0 * h[2]],
            yaw_deg: yaw_deg_of(rotation),
        },
        [c[1] - h[1], c[1] + h[1]],
    ))
}

/// The `object set` / `object move` edits taking object `id` of `file` to
/// `plan` and `range` (each `None` keeps what it is) and `category`.
pub fn set_edits(
    file: &Value,
    id: u32,
    category: Option<&str>,
    plan: [Option<[f64; 2]>; 2],
    yaw_deg: Option<f64>,
    range: [Option<f64>; 2],
) -> Result<Vec<ObjectEdit>, String> {
    let (was, was_range) = current(file, id)?;
    let [center, size] = plan;
    let new_plan = Plan {
        center: center.unwrap_or(was.center),
        size: size.unwrap_or(was.size),
        yaw_deg: yaw_deg.unwrap_or(was.yaw_deg),
    };
    let new_range = [
        range[0].unwrap_or(was_range[0]),
        range[1].unwrap_or(was_range[1]),
    ];
    check_plan(&new_plan, new_range)?;
    let mm = |v: f64| round_mm(v) + 0.0;
    let resized = size.is_some() || range.iter().any(Option::is_some);
    let moved = center.is_some() || range.iter().any(Option::is_some);
    let mut edits = Vec::new();
    if category.is_some() || resized || yaw_deg.is_some() {
        edits.push(ObjectEdit::Set {
            id,
            category: category.map(str::to_string),
            size: resized.then(|| {
                [
                    mm(new_plan.size[0]),
                    mm(new_range[1] - new_range[0]),
                    mm(new_plan.size[1]),
                ]
            }),
            yaw_deg,
        });
    }
    if moved {
        edits.push(ObjectEdit::Move {
            id,
            to: [
                mm(new_plan.center[0]),
                mm((new_range[0] + new_range[1]) / 2.0),
                mm(new_plan.center[1]),
            ],
        });
    }
    if edits.is_empty() {
        return Err(format!("object {id}: nothing to change"));
    }
    Ok(edits)
}

/// The draft's objects as the page draws them: id, category, source, room,
/// level, box (centre, half sizes, yaw) and plan outline in scene (x, z).
pub fn page_objects(file: Option<&Value>, nav: &NavGrid) -> Vec<Value> {
    let Some(file) = file else {
        return Vec::new();
    };
    let list = file["objects"].as_array().map(Vec::as_slice).unwrap_or(&[]);
    let parsed = serde_json::to_vec(file)
        .ok()
        .and_then(|b| scene::objects::parse(&b).ok())
        .unwrap_or_default();
    parsed
        .iter()
        .zip(list)
        .filter_map(|(o, raw)| {
            let half = o.half_extents;
            // An object's level is the one its bottom stands on.
            let bottom = o.center[1] - half.map_or(0.0, |h| h[1]);
            let level = nav.level_at(bottom)?.index;
            let [x, y, z, w] = o.rotation_xyzw;
            let plan = half.map(|h| {
                let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
                propose::box_plan(o.center, h, &q)
            });
            Some(json!({
                "id": o.id,
                "category": o.category,
                "source": raw["source"],
                "room": raw["room"],
                "level": level,
                "center": o.center,
                "half_extents": half,
                "yaw_deg": (yaw_deg_of(o.rotation_xyzw) * 1e3).round() / 1e3 + 0.0,
                "plan": plan,
            }))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_round_trips_through_the_file_rotation() {
        for deg in [0.0, 30.0, -45.0, 90.0, 179.0] {
            let q = propose::yaw_rotation_xyzw(f64::to_radians(deg));
            assert!(
                (yaw_deg_of(q) - deg).abs() < 1e-6,
                "{deg} → {}",
                yaw_deg_of(q)
            );
        }
    }

    #[test]
    fn set_edits_keep_what_is_not_given() {
        let file = json!({"objects": [{"id": 4, "category": "unknown", "source": "proposed",
            "obb": {"center": [1.0, 0.4, 2.0], "half_extents": [0.5, 0.4, 0.25],
                    "rotation_xyzw": propose::yaw_rotation_xyzw(30f64.to_radians())}}]});
        // Only the category: one set, no move.
        let e = set_edits(&file, 4, Some("bed"), [None, None], None, [None, None]).unwrap();
        assert_eq!(
            e,
            vec![ObjectEdit::Set {
                id: 4,
                category: Some("bed".into()),
                size: None,
                yaw_deg: None
            }]
        );
        // A new top: the size's height and the centre's y follow, the plan
        // stays (bottom 0.0, top 1.2 → centre y 0.6, height 1.2).
        let e = set_edits(&file, 4, None, [None, None], None, [None, Some(1.2)]).unwrap();
        assert_eq!(
            e,
            vec![
                ObjectEdit::Set {
                    id: 4,
                    category: None,
                    size: Some([1.0, 1.2, 0.5]),
                    yaw_deg: None
                },
                ObjectEdit::Move {
                    id: 4,
                    to: [1.0, 0.6, 2.0]
                }
            ]
        );
        assert!(set_edits(
            &file,
            4,
            None,
            [None, Some([0.01, 1.0])],
            None,
            [None, None]
        )
        .unwrap_err()
        .contains("at least 0.05 m"));
        assert!(set_edits(&file, 4, None, [None, None], None, [Some(0.5), Some(0.3)]).is_err());
        assert!(
            set_edits(&file, 9, Some("bed"), [None, None], None, [None, None])
                .unwrap_err()
                .contains("no object with id 9")
        );
        let (plan, range) = current(&file, 4).unwrap();
        assert!((plan.yaw_deg - 30.0).abs() < 1e-6 && range == [0.0, 0.8]);
    }
}
