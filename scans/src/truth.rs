//! Ground truth beside the scans, in the scene frame (Y-up, metres) that the
//! pipeline's products use: the mesh, objects, rooms, the setups, and the
//! points of the static surfaces that at least one setup sees.

use crate::building::{Building, WALL_HEIGHT};
use crate::furniture::{mpcat40, Object};
use crate::geometry::Owner;
use crate::scanner::{cast_people, Scene, Setup, MAX_RANGE, MIN_ELEVATION_DEG};
use rayon::prelude::*;
use scene::ply::PlyPoint;
use scene::rng::{hash01, key};
use scene::{scan_to_scene, Fields, Material, Mesh, UpAxis};
use serde_json::{json, Value};
use std::path::Path;

fn srgb_to_linear(c: u8) -> f32 {
    let c = c as f32 / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The building as a Y-up mesh, one material per surface.
pub fn truth_mesh(scene: &Scene) -> Mesh {
    let g = &scene.geometry;
    Mesh {
        positions: g
            .positions
            .iter()
            .map(|p| scan_to_scene(*p).map(|v| v as f32))
            .collect(),
        triangles: g.triangles.clone(),
        triangle_material: g.surface.clone(),
        materials: g
            .surfaces
            .iter()
            .map(|s| Material {
                name: s.name.clone(),
                base_color: [
                    srgb_to_linear(s.color[0]),
                    srgb_to_linear(s.color[1]),
                    srgb_to_linear(s.color[2]),
                    1.0,
                ],
                texture: None,
            })
            .collect(),
        up: Some(UpAxis::Y),
        ..Default::default()
    }
}

/// Yaw about +Z (Z-up) is the same turn about +Y in the scene frame.
fn yaw_quaternion_xyzw(yaw: f64) -> [f64; 4] {
    [0.0, (yaw / 2.0).sin(), 0.0, (yaw / 2.0).cos()]
}

pub fn objects_json(objects: &[Object]) -> Value {
    json!({
        "frame": "scene, Y-up, metres",
        "objects": objects.iter().map(|o| json!({
            "id": o.id,
            "category": o.category,
            "mpcat40": mpcat40(o.category),
            "room": o.room,
            // Local axes: x width, y height, z depth; the box turns about +Y.
            "obb": {
                "center": scan_to_scene(o.center),
                "half_extents": [o.half[0], o.half[2], o.half[1]],
                "rotation_xyzw": yaw_quaternion_xyzw(o.yaw),
            },
        })).collect::<Vec<_>>(),
    })
}

pub fn rooms_json(b: &Building) -> Value {
    json!({
        "frame": "scene, Y-up, metres",
        "rooms": b.rooms.iter().map(|r| {
            let c = r.centre();
            json!({
                "id": r.id,
                "type": r.kind,
                "floor_polygon": r.polygon.iter().map(|p| scan_to_scene([p[0], p[1], 0.0])).collect::<Vec<_>>(),
                "centre": scan_to_scene([c[0], c[1], 0.0]),
                "area": r.area(),
                "level": 0,
            })
        }).collect::<Vec<_>>(),
        "doors": b.openings.iter().filter(|o| o.door).map(|o| {
            let c = o.center();
            json!({"rooms": o.rooms, "centre": scan_to_scene([c[0], c[1], 0.0]), "width": o.hi - o.lo})
        }).collect::<Vec<_>>(),
        "wall_height": WALL_HEIGHT,
    })
}

/// mpcat40 label of a triangle: its object's category, else wall/floor/ceiling.
fn label(scene: &Scene, objects: &[Object], t: usize) -> (i32, i32) {
    let g = &scene.geometry;
    match g.owner[t] {
        Owner::Object(id) => (
            mpcat40(objects[id as usize].category).unwrap_or(39) as i32,
            id as i32,
        ),
        Owner::Structure { .. } => {
            let [a, b, c] = g.triangles[t].map(|i| g.positions[i as usize]);
            let nz = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
            let z = (a[2] + b[2] + c[2]) / 3.0;
            let flat = (a[2] - b[2]).abs() < 1e-9 && (a[2] - c[2]).abs() < 1e-9;
            let l = if flat && nz > 0.0 && z.abs() < 1e-6 {
                2
            } else if flat && nz < 0.0 && (z - WALL_HEIGHT).abs() < 1e-6 {
                17
            } else {
                1
            };
            (l, -1)
        }
    }
}

/// Noise-free points, `density` per m², on static surfaces seen by a setup.
pub fn visible_points(
    scene: &Scene,
    objects: &[Object],
    setups: &[Setup],
    density: f64,
    seed: u64,
) -> Vec<PlyPoint> {
    let g = &scene.geometry;
    let min_el = MIN_ELEVATION_DEG.to_radians();
    let per_tri: Vec<Vec<PlyPoint>> = (0..g.triangles.len())
        .into_par_iter()
        .map(|t| {
            let area = g.area(t);
            let want = area * density;
            let k0 = key(&[seed, 0x7157, t as u64]);
            let n = want.floor() as u64 + u64::from(hash01(k0) < want.fract());
            let [a, b, c] = g.triangles[t].map(|i| g.positions[i as usize]);
            let s = &g.surfaces[g.surface[t] as usize];
            let (lab, inst) = label(scene, objects, t);
            let mut out = Vec::new();
            for i in 0..n {
                let (mut u, mut v) = (hash01(key(&[k0, i, 1])), hash01(key(&[k0, i, 2])));
                if u + v > 1.0 {
                    u = 1.0 - u;
                    v = 1.0 - v;
                }
                let p = [0, 1, 2].map(|k| a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]));
                let seen = setups.iter().any(|st| {
                    let d = [
                        p[0] - st.position[0],
                        p[1] - st.position[1],
                        p[2] - st.position[2],
                    ];
                    let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    if !(1e-6..=MAX_RANGE).contains(&dist) {
                        return false;
                    }
                    let dir = d.map(|x| x / dist);
                    if dir[2].asin() < min_el {
                        return false;
                    }
                    let blocked_by_person = cast_people(&st.people, st.position, dir)
                        .is_some_and(|h| h.0 < dist - 1e-3);
                    !blocked_by_person
                        && scene
                            .cast(st.position, dir, dist + 0.01)
                            .is_none_or(|h| h.0 >= dist - 2e-3)
                });
                if seen {
                    out.push(PlyPoint {
                        position: scan_to_scene(p).map(|x| x as f32),
                        intensity: s.reflectance,
                        color: s.color,
                        setup: 0,
                        label: lab,
                        instance: inst,
                    });
                }
            }
            out
        })
        .collect();
    per_tri.into_iter().flatten().collect()
}

pub fn write_visible(path: &Path, points: &[PlyPoint]) -> Result<(), String> {
    let fields = Fields {
        intensity: true,
        color: true,
        label: true,
        instance: true,
        ..Default::default()
    };
    let comments = [
        "virtualscan ground truth: static surfaces seen by at least one setup".to_string(),
        "frame scene y_up".to_string(),
        "intensity = surface reflectance; label = mpcat40; instance = object id or -1".to_string(),
    ];
    scene::ply::write_points(
        path,
        fields,
        false,
        &comments,
        points.len() as u64,
        points.iter().map(|p| Ok(*p)),
    )
}
