//! Object proposals from a scene's mesh (`mklandmarks object propose`,
//! issue 24): the things standing in rooms that are not walls, floor or
//! ceiling, each as an oriented box with category `unknown`, for a person
//! to label.
//!
//! On the navigability grid's cells (one level at a time): a cell holds an
//! object when the mesh has surface between `min_height` above its floor
//! and `wall_height`, and is a wall when a surface crosses `wall_height`
//! (walls and door lintels do; furniture tops stay below, ceilings above).
//! Only cells under a ceiling count (a scan sees outside through doors).
//! Object cells form segments (4-connected); segments that touch are split
//! where they are narrow: the cores left after eroding by `split_erosion`
//! seed a region growing back over the segment. Each segment's box: the
//! minimum-area rectangle around its cells in plan, from the floor to its
//! highest surface.

use crate::auto::{self, SceneError};
use crate::file::Landmarks;
use crate::nav::{self, NavGrid};
use nalgebra::{UnitQuaternion, Vector3};
use scene::Mesh;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// The category of an object nobody has named yet.
pub const UNKNOWN_CATEGORY: &str = "unknown";
/// `objects.json`'s `source` of a proposal.
pub const PROPOSED: &str = "proposed";
/// `objects.json`'s list of the proposals a person removed (`{id, obb}`):
/// a rerun does not propose them again.
pub const REJECTED: &str = "rejected_proposals";
/// The box an object had as a proposal, kept by its first edit.
pub const PROPOSED_OBB: &str = "proposed_obb";

#[derive(Clone, Debug, PartialEq)]
pub struct ProposeParams {
    /// Surface this far (m) above the floor belongs to an object, below to
    /// the floor (rugs, scan noise).
    pub min_height: f64,
    /// A surface crossing this height (m) above the floor is a wall's.
    pub wall_height: f64,
    /// Smallest footprint (m²) kept.
    pub min_footprint: f64,
    /// Erosion (cells) whose cores split touching segments.
    pub split_erosion: f64,
}

impl Default for ProposeParams {
    fn default() -> Self {
        ProposeParams {
            min_height: 0.12,
            wall_height: 2.1,
            min_footprint: 0.1,
            split_erosion: 2.5,
        }
    }
}

/// One proposed object (scene frame, Y-up).
#[derive(Clone, Debug, PartialEq)]
pub struct Proposal {
    pub level: usize,
    pub center: [f64; 3],
    /// Half sizes along the box's own x (plan), y (up), z (plan).
    pub half_extents: [f64; 3],
    /// Turn about +y (radians) taking the box's axes to the scene's.
    pub yaw: f64,
    /// Plan area of the segment's cells (m²).
    pub footprint_m2: f64,
    /// A ranking, not a calibrated probability: how much of its box the
    /// segment fills, times how far it is above the smallest size.
    pub confidence: f64,
}

impl Proposal {
    pub fn rotation(&self) -> UnitQuaternion<f64> {
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.yaw)
    }

    /// The box's outline in plan (x, z), counter-clockwise seen from above.
    pub fn plan(&self) -> Vec<[f64; 2]> {
        box_plan(self.center, self.half_extents, &self.rotation())
    }
}

/// `objects.json`'s `rotation_xyzw` of a turn of `yaw` radians about +y,
/// rounded to 1e-9 (what proposals and hand edits write).
pub fn yaw_rotation_xyzw(yaw: f64) -> [f64; 4] {
    let h = yaw / 2.0;
    // `+ 0.0`: no negative zeros in the file.
    [0.0, h.sin(), 0.0, h.cos()].map(|v| (v * 1e9).round() / 1e9 + 0.0)
}

/// Plan outline (x, z) of an oriented box: the hull of its corners.
pub fn box_plan(center: [f64; 3], half: [f64; 3], rotation: &UnitQuaternion<f64>) -> Vec<[f64; 2]> {
    let mut corners = Vec::with_capacity(8);
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                let p = rotation * Vector3::new(sx * half[0], sy * half[1], sz * half[2]);
                corners.push([center[0] + p.x, center[2] + p.z]);
            }
        }
    }
    convex_hull(corners)
}

/// Andrew's monotone chain; counter-clockwise in (x, z) as numbers (which
/// is clockwise seen from +y, but orientation only matters inside here).
pub fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Area of a simple polygon (absolute).
pub fn polygon_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|k| {
            let (a, b) = (poly[k], poly[(k + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        .abs()
        / 2.0
}

/// Intersection over union of two convex polygons (Sutherland–Hodgman).
pub fn convex_iou(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let (area_a, area_b) = (polygon_area(a), polygon_area(b));
    if a.len() < 3 || b.len() < 3 || area_a <= 0.0 || area_b <= 0.0 {
        return 0.0;
    }
    // Clip `a` by each edge of `b`, `b` made counter-clockwise.
    let signed = |p: &[[f64; 2]]| {
        (0..p.len())
            .map(|k| {
                let (u, v) = (p[k], p[(k + 1) % p.len()]);
                u[0] * v[1] - v[0] * u[1]
            })
            .sum::<f64>()
    };
    let mut clipper = b.to_vec();
    if signed(&clipper) < 0.0 {
        clipper.reverse();
    }
    let mut out = a.to_vec();
    for k in 0..clipper.len() {
        let (e0, e1) = (clipper[k], clipper[(k + 1) % clipper.len()]);
        let side =
            |p: [f64; 2]| (e1[0] - e0[0]) * (p[1] - e0[1]) - (e1[1] - e0[1]) * (p[0] - e0[0]);
        let input = std::mem::take(&mut out);
        for j in 0..input.len() {
            let (p, q) = (input[j], input[(j + 1) % input.len()]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push([p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])]);
            }
        }
        if out.is_empty() {
            return 0.0;
        }
    }
    let inter = polygon_area(&out);
    inter / (area_a + area_b - inter)
}

/// The minimum-area rectangle around `pts` (plan): (centre, half sizes
/// along its axes, angle of its first axis from +x towards +z). Ties go to
/// the smallest angle in [0, π/2), so reruns give the same box.
fn min_area_rect(pts: Vec<[f64; 2]>) -> ([f64; 2], [f64; 2], f64) {
    let hull = convex_hull(pts);
    let mut best: Option<(f64, f64, [f64; 2], [f64; 2])> = None;
    for k in 0..hull.len() {
        let (a, b) = (hull[k], hull[(k + 1) % hull.len()]);
        let mut theta = (b[1] - a[1])
            .atan2(b[0] - a[0])
            .rem_euclid(std::f64::consts::FRAC_PI_2);
        // Axis-aligned edges land on 0 exactly, not on π/2 − ε.
        if std::f64::consts::FRAC_PI_2 - theta < 1e-9 {
            theta = 0.0;
        }
        let (c, s) = (theta.cos(), theta.sin());
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in &hull {
            let u = [p[0] * c + p[1] * s, -p[0] * s + p[1] * c];
            for d in 0..2 {
                lo[d] = lo[d].min(u[d]);
                hi[d] = hi[d].max(u[d]);
            }
        }
        let area = (hi[0] - lo[0]) * (hi[1] - lo[1]);
        let better = match &best {
            None => true,
            Some((ba, bt, _, _)) => area < ba - 1e-9 || ((area - ba).abs() <= 1e-9 && theta < *bt),
        };
        if better {
            best = Some((area, theta, lo, hi));
        }
    }
    let (_, theta, lo, hi) = best.expect("a hull has an edge");
    let (c, s) = (theta.cos(), theta.sin());
    let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let centre = [mid[0] * c - mid[1] * s, mid[0] * s + mid[1] * c];
    (
        centre,
        [(hi[0] - lo[0]) / 2.0, (hi[1] - lo[1]) / 2.0],
        theta,
    )
}

/// Splits `segment` (cell indices) where it is narrow: region growing from
/// the cores left by eroding it `erosion` cells; parts without a core keep
/// their own segments.
fn split_touching(width: usize, height: usize, segment: &[usize], erosion: f64) -> Vec<Vec<usize>> {
    let mut inside = vec![false; width * height];
    for &i in segment {
        inside[i] = true;
    }
    let outside: Vec<bool> = inside.iter().map(|x| !x).collect();
    let dist = nav::distance_transform(width, height, &outside);
    let core: Vec<bool> = (0..width * height)
        .map(|i| inside[i] && dist[i] > erosion)
        .collect();
    let (mut label, sizes) = nav::components(width, height, &core, |_, _| true);
    if sizes.len() <= 1 {
        return vec![segment.to_vec()];
    }
    // Breadth-first growth from all cores at once, in cell order per ring:
    // deterministic.
    let mut frontier: Vec<usize> = segment.iter().copied().filter(|&i| core[i]).collect();
    while !frontier.is_empty() {
        let mut next = Vec::new();
        for &i in &frontier {
            for j in nav::neighbours(width, height, i) {
                if inside[j] && label[j] == u32::MAX {
                    label[j] = label[i];
                    next.push(j);
                }
            }
        }
        next.sort_unstable();
        frontier = next;
    }
    let mut parts = vec![Vec::new(); sizes.len()];
    let mut rest = Vec::new();
    for &i in segment {
        match label[i] {
            u32::MAX => rest.push(i),
            l => parts[l as usize].push(i),
        }
    }
    if !rest.is_empty() {
        let mut mask = vec![false; width * height];
        for &i in &rest {
            mask[i] = true;
        }
        let (l, s) = nav::components(width, height, &mask, |_, _| true);
        let first = parts.len();
        parts.resize(first + s.len(), Vec::new());
        for &i in &rest {
            parts[first + l[i] as usize].push(i);
        }
    }
    parts
}

/// Per grid cell of one level: the floor under an object and the highest
/// object surface (NaN: no object there).
pub struct ObjectSurfaces {
    pub floor: Vec<f64>,
    pub top: Vec<f64>,
}

/// [`ObjectSurfaces`] of every level of `nav`, in its order: what proposals
/// are cut from, and what a box drawn on the annotation page takes its
/// height from.
pub fn object_surfaces(mesh: &Mesh, nav: &NavGrid, params: &ProposeParams) -> Vec<ObjectSurfaces> {
    let (starts, pieces) = nav::surface_columns(mesh, nav);
    let cells = nav.width * nav.height;
    nav.levels
        .iter()
        .map(|level| {
            // The grid's floor is the free surface an agent could stand on,
            // which is a bed's or a table's top where the floor under it is
            // covered: higher than an object's least height above the
            // level, the level's own height is the floor.
            let floor: Vec<f64> = (0..cells)
                .map(|i| {
                    let f = level.floor[i] as f64;
                    if f.is_nan() || f > level.height + params.min_height {
                        level.height
                    } else {
                        f
                    }
                })
                .collect();
            let top = (0..cells)
                .map(|i| {
                    let f = floor[i];
                    let (lo_band, wall) = (f + params.min_height, f + params.wall_height);
                    let column = &pieces[starts[i]..starts[i + 1]];
                    // Inside the building: something over the cell (a
                    // ceiling, within a storey of any height).
                    let ceiling = column
                        .iter()
                        .any(|p| p.lo as f64 >= wall && (p.lo as f64) < f + 5.0);
                    let crosses = column
                        .iter()
                        .any(|p| (p.lo as f64) < wall && p.hi as f64 >= wall);
                    if !ceiling || crosses {
                        return f64::NAN;
                    }
                    column
                        .iter()
                        .filter(|p| (p.hi as f64) > lo_band && (p.lo as f64) < wall)
                        .map(|p| (p.hi as f64).min(wall))
                        .fold(f64::NAN, f64::max)
                })
                .collect();
            ObjectSurfaces { floor, top }
        })
        .collect()
}

/// Proposals over every level of `nav` (built from `mesh`), in level
/// order, then by position (plan x, then z) of their centres.
pub fn propose(mesh: &Mesh, nav: &NavGrid, params: &ProposeParams) -> Vec<Proposal> {
    let (w, h, cell) = (nav.width, nav.height, nav.cell);
    let mut out = Vec::new();
    for (level, surfaces) in nav.levels.iter().zip(object_surfaces(mesh, nav, params)) {
        let ObjectSurfaces { floor, top } = surfaces;
        let floor_at = |i: usize| floor[i];
        let mask: Vec<bool> = top.iter().map(|t| !t.is_nan()).collect();
        let (label, sizes) = nav::components(w, h, &mask, |_, _| true);
        let mut segments = vec![Vec::new(); sizes.len()];
        for (i, &l) in label.iter().enumerate() {
            if l != u32::MAX {
                segments[l as usize].push(i);
            }
        }
        let mut level_out = Vec::new();
        for seg in segments {
            for part in split_touching(w, h, &seg, params.split_erosion) {
                let area = part.len() as f64 * cell * cell;
                if area < params.min_footprint {
                    continue;
                }
                let mut corners = Vec::with_capacity(part.len() * 4);
                for &i in &part {
                    let [x, z] = nav.centre(i);
                    for (dx, dz) in [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
                        corners.push([x + dx * cell, z + dz * cell]);
                    }
                }
                let (centre, half, theta) = min_area_rect(corners);
                let floor = part.iter().map(|&i| floor_at(i)).sum::<f64>() / part.len() as f64;
                let top_y = part
                    .iter()
                    .map(|&i| top[i])
                    .fold(f64::NEG_INFINITY, f64::max);
                let box_area = 4.0 * half[0] * half[1];
                let fill = (area / box_area.max(1e-12)).min(1.0);
                let confidence = fill * (1.0 - (-(area / params.min_footprint - 1.0)).exp());
                // Millimetres, and `+ 0.0`: no negative zeros in the file.
                let mm = |v: f64| crate::auto::round_mm(v) + 0.0;
                level_out.push(Proposal {
                    level: level.index,
                    center: [mm(centre[0]), mm((floor + top_y) / 2.0), mm(centre[1])],
                    half_extents: [mm(half[0]), mm((top_y - floor) / 2.0), mm(half[1])],
                    // The box's x axis at angle θ from +x towards +z is a
                    // turn of −θ about +y.
                    yaw: (-theta * 1e6).round() / 1e6 + 0.0,
                    footprint_m2: mm(area),
                    confidence: mm(confidence),
                });
            }
        }
        level_out.sort_by(|a, b| {
            a.center[0]
                .total_cmp(&b.center[0])
                .then(a.center[2].total_cmp(&b.center[2]))
        });
        out.extend(level_out);
    }
    out
}

/// Pixels per grid cell in `objects.png`.
const PICTURE_SCALE: u32 = 3;
/// The picture's name beside objects.json.
pub const PICTURE: &str = "objects.png";

/// `objects.png`: each level from above (navigable floor grey, walls dark,
/// north up like `landmarks.png`) with every object's box outline and id —
/// proposals orange, labelled objects blue with their category — so a
/// person labelling from the command line knows which id is which.
pub fn render(nav: &NavGrid, objects: &[scene::objects::SceneObject]) -> image::RgbImage {
    use scene::{draw, font};
    let s = PICTURE_SCALE;
    let (w, h) = (nav.width as u32 * s, nav.height as u32 * s);
    let caption = font::HEIGHT * 2 + 10;
    let levels = nav.levels.len().max(1) as u32;
    let mut img =
        image::RgbImage::from_pixel(w, (h + caption) * levels, image::Rgb([255, 255, 255]));
    for (k, level) in nav.levels.iter().enumerate() {
        let top = k as u32 * (h + caption);
        font::draw(
            &mut img,
            4,
            top as i64 + 4,
            &format!("LEVEL {} OBJECTS", level.index),
            2,
            [0, 0, 0],
        );
        let y0 = top + caption;
        for i in 0..nav.width * nav.height {
            let c = if level.wall[i] {
                [70, 70, 70]
            } else if level.navigable[i] {
                [205, 205, 205]
            } else {
                continue;
            };
            let (cx, cz) = ((i % nav.width) as u32, (i / nav.width) as u32);
            for sy in 0..s {
                for sx in 0..s {
                    img.put_pixel(cx * s + sx, y0 + cz * s + sy, image::Rgb(c));
                }
            }
        }
        // Scene (x, z) → picture pixels.
        let px = |p: [f64; 2]| {
            (
                (p[0] - nav.origin[0]) / nav.cell * s as f64,
                y0 as f64 + (p[1] - nav.origin[1]) / nav.cell * s as f64,
            )
        };
        let on_level = |o: &scene::objects::SceneObject| {
            let up = nav
                .levels
                .get(k + 1)
                .map_or(f64::INFINITY, |l| l.height - 0.5);
            o.center[1] >= level.height - 0.5 && o.center[1] < up
        };
        for o in objects.iter().filter(|o| on_level(o)) {
            let Some(half) = o.half_extents else { continue };
            let proposal = o.category == UNKNOWN_CATEGORY;
            let colour = if proposal {
                [230, 120, 20]
            } else {
                [30, 80, 200]
            };
            let plan = box_plan(o.center, half, &o.rotation());
            for j in 0..plan.len() {
                draw::plot_line(
                    &mut img,
                    px(plan[j]),
                    px(plan[(j + 1) % plan.len()]),
                    colour,
                );
            }
            let text = if proposal {
                o.id.to_string()
            } else {
                format!("{} {}", o.id, o.category)
            };
            let (cx, cy) = px([o.center[0], o.center[2]]);
            let tw = font::text_width(&text, 1) as i64;
            font::draw(
                &mut img,
                cx as i64 - tw / 2,
                cy as i64 - 3,
                &text,
                1,
                colour,
            );
        }
    }
    img
}

/// What `propose_folder` did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FolderOutcome {
    pub objects_path: PathBuf,
    /// `objects.png`: the boxes and ids from above.
    pub picture_path: PathBuf,
    /// Proposals written: earlier ones of the same box keep their ids, new
    /// ones are numbered from `first_id`.
    pub proposed: usize,
    pub first_id: u32,
    /// Objects kept as they were: placed, labelled or imported ones.
    pub kept: usize,
    /// Earlier unlabelled proposals replaced.
    pub replaced: usize,
    /// Proposals left out because they cover a kept object (plan IoU ≥
    /// `COVERED_IOU`).
    pub covered: usize,
    /// Proposals left out because a person removed them before (same
    /// overlap rule, against `rejected_proposals`).
    pub rejected: usize,
}

/// A proposal this close to a kept object (plan IoU) is that object.
pub const COVERED_IOU: f64 = 0.3;

/// Plan outlines of `obb` entries, read with `scene::objects`' rules (an
/// entry without a size has none).
fn obb_plans<'a>(obbs: impl Iterator<Item = &'a Value>) -> Result<Vec<Vec<[f64; 2]>>, String> {
    let list: Vec<Value> = obbs
        .enumerate()
        .map(|(k, obb)| json!({"id": k, "category": UNKNOWN_CATEGORY, "obb": obb}))
        .collect();
    let objects =
        scene::objects::parse(&serde_json::to_vec(&json!({ "objects": list })).expect("JSON"))?;
    Ok(objects
        .iter()
        .filter_map(|o| Some(box_plan(o.center, o.half_extents?, &o.rotation())))
        .collect())
}

/// Whether an `objects.json` entry is an unlabelled proposal (which a
/// rerun replaces); everything else is a person's or an importer's.
fn is_open_proposal(o: &Value) -> bool {
    o["source"] == PROPOSED && o["category"] == UNKNOWN_CATEGORY
}

/// Proposes the objects of a scene folder and writes them into its
/// `objects.json` as candidates (`category: unknown`, `source: proposed`),
/// keeping every object a person placed or labelled and anything else the
/// file holds; earlier unlabelled proposals are replaced. Rooms come from
/// the folder's landmarks.json when it has one (−1 otherwise). Under the
/// folder lock, one atomic write; nothing is written on an error.
pub fn propose_folder(scene: &Path, params: &ProposeParams) -> Result<FolderOutcome, SceneError> {
    let folder = scene::folder::SceneFolder::open(scene)?;
    let mesh_path = folder.mesh_path()?.to_owned();
    let lm_path = folder.landmarks_path();
    let marks = if lm_path.exists() {
        Some(Landmarks::read(&lm_path).map_err(|e| SceneError::File {
            path: lm_path.clone(),
            message: e.to_string(),
        })?)
    } else {
        None
    };
    let (body, nav_params) =
        auto::settled_body(marks.as_ref().map(|m| (m, lm_path.as_path())), None)?;
    let (mesh, _) = ingest::read_mesh(&mesh_path).map_err(|e| SceneError::File {
        path: mesh_path.clone(),
        message: e.to_string(),
    })?;
    let grid = nav::build(&mesh, &body, &nav_params).map_err(|source| SceneError::Nav {
        path: mesh_path.clone(),
        source,
    })?;
    let proposals = propose(&mesh, &grid, params);

    let objects_path = scene.join(scene::folder::OBJECTS);
    let file_err = |message: String| SceneError::File {
        path: objects_path.clone(),
        message,
    };
    let _lock = scene::output::lock_folder_of(&objects_path)
        .map_err(|e| file_err(format!("cannot lock its folder: {e}")))?;
    let mut file: Value = if objects_path.exists() {
        let bytes =
            std::fs::read(&objects_path).map_err(|e| file_err(format!("cannot read: {e}")))?;
        // The schema's checks first: a broken file is reported, not rewritten.
        scene::objects::parse(&bytes).map_err(&file_err)?;
        serde_json::from_slice(&bytes).map_err(|e| file_err(format!("not JSON: {e}")))?
    } else {
        json!({"frame": "scene, Y-up, metres", "objects": []})
    };
    let existing = file["objects"].as_array().cloned().unwrap_or_default();
    let (open, kept): (Vec<Value>, Vec<Value>) = existing.into_iter().partition(is_open_proposal);
    let kept_objects =
        scene::objects::parse(&serde_json::to_vec(&json!({ "objects": kept })).expect("JSON"))
            .map_err(&file_err)?;
    let mut kept_plans: Vec<Vec<[f64; 2]>> = kept_objects
        .iter()
        .filter_map(|o| Some(box_plan(o.center, o.half_extents?, &o.rotation())))
        .collect();
    // Proposals a person edited still cover where they were proposed; and
    // proposals a person removed are not made again.
    kept_plans.extend(
        obb_plans(kept.iter().filter_map(|o| o.get(PROPOSED_OBB)))
            .map_err(|m| file_err(format!("`{PROPOSED_OBB}`: {m}")))?,
    );
    let rejected_plans = obb_plans(
        file[REJECTED]
            .as_array()
            .into_iter()
            .flatten()
            .map(|x| &x["obb"]),
    )
    .map_err(|m| file_err(format!("`{REJECTED}`: {m}")))?;
    // An earlier proposal of the same box keeps its id (proposals on the
    // same mesh are the same boxes), so the ids a person is labelling by do
    // not move under them when the chain reruns.
    let earlier_ids: Vec<(Value, u32)> = open
        .iter()
        .filter_map(|o| Some((o["obb"].clone(), o["id"].as_u64()? as u32)))
        .collect();
    let first_id = kept_objects
        .iter()
        .map(|o| o.id + 1)
        .chain(earlier_ids.iter().map(|(_, id)| id + 1))
        .max()
        .unwrap_or(0);
    let room_of = |p: &Proposal| -> i64 {
        marks
            .as_ref()
            .and_then(|m| m.room_at(p.level, [p.center[0], p.center[2]]))
            .map_or(-1, |r| r.id as i64)
    };
    let mut out = kept.clone();
    let (mut covered, mut rejected, mut proposed) = (0, 0, 0);
    let mut next = first_id;
    for p in &proposals {
        let plan = p.plan();
        if kept_plans
            .iter()
            .any(|k| convex_iou(&plan, k) >= COVERED_IOU)
        {
            covered += 1;
            continue;
        }
        if rejected_plans
            .iter()
            .any(|k| convex_iou(&plan, k) >= COVERED_IOU)
        {
            rejected += 1;
            continue;
        }
        let rotation_xyzw = yaw_rotation_xyzw(p.yaw);
        let obb = json!({
            "center": p.center,
            "half_extents": p.half_extents,
            "rotation_xyzw": rotation_xyzw,
        });
        let id = match earlier_ids.iter().find(|(b, _)| *b == obb) {
            Some((_, id)) => *id,
            None => {
                next += 1;
                next - 1
            }
        };
        proposed += 1;
        out.push(json!({
            "id": id,
            "category": UNKNOWN_CATEGORY,
            "source": PROPOSED,
            "room": room_of(p),
            "level": p.level,
            "confidence": p.confidence,
            "footprint_m2": p.footprint_m2,
            "obb": obb,
        }));
    }
    file["objects"] = Value::Array(out);
    let written =
        scene::objects::parse(&serde_json::to_vec(&file).expect("JSON")).map_err(&file_err)?;
    let picture_path = scene.join(PICTURE);
    let picture = scene::draw::png_bytes(&render(&grid, &written));
    scene::output::write_json(&objects_path, &file)
        .map_err(|e| file_err(format!("cannot write: {e}")))?;
    scene::output::write_atomic(&picture_path, &picture).map_err(|e| SceneError::File {
        path: picture_path.clone(),
        message: format!("cannot write: {e}"),
    })?;
    Ok(FolderOutcome {
        objects_path,
        picture_path,
        proposed,
        first_id,
        kept: kept.len(),
        replaced: open.len(),
        covered,
        rejected,
    })
}

/// Proposals against truth objects, one-to-one (greedy by IoU).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ProposalQuality {
    pub proposals: usize,
    /// Truth objects with a box whose plan footprint is at least the
    /// threshold: recall's denominator.
    pub truth_counted: usize,
    /// Of those, matched at plan IoU ≥ the threshold.
    pub recalled: usize,
    /// Proposals matched to any truth object (of any size) at that IoU.
    pub matched_proposals: usize,
    /// Recalled objects per category.
    pub by_category: std::collections::BTreeMap<String, (usize, usize)>,
}

impl ProposalQuality {
    pub fn recall(&self) -> f64 {
        self.recalled as f64 / self.truth_counted.max(1) as f64
    }
    pub fn precision(&self) -> f64 {
        self.matched_proposals as f64 / self.proposals.max(1) as f64
    }
}

/// Matches `proposals` to `truth` (objects without a box are skipped):
/// pairs at plan IoU ≥ `min_iou`, best first, each used once.
pub fn evaluate(
    proposals: &[Proposal],
    truth: &[scene::objects::SceneObject],
    min_footprint: f64,
    min_iou: f64,
) -> ProposalQuality {
    let plans: Vec<Vec<[f64; 2]>> = proposals.iter().map(Proposal::plan).collect();
    let boxed: Vec<(&scene::objects::SceneObject, Vec<[f64; 2]>)> = truth
        .iter()
        .filter_map(|o| Some((o, box_plan(o.center, o.half_extents?, &o.rotation()))))
        .collect();
    let mut pairs = Vec::new();
    for (t, (_, tp)) in boxed.iter().enumerate() {
        for (p, pp) in plans.iter().enumerate() {
            let iou = convex_iou(pp, tp);
            if iou >= min_iou {
                pairs.push((iou, t, p));
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let (mut truth_used, mut prop_used) = (vec![false; boxed.len()], vec![false; plans.len()]);
    for (_, t, p) in pairs {
        if !truth_used[t] && !prop_used[p] {
            truth_used[t] = true;
            prop_used[p] = true;
        }
    }
    let mut q = ProposalQuality {
        proposals: proposals.len(),
        matched_proposals: prop_used.iter().filter(|&&u| u).count(),
        ..Default::default()
    };
    for (t, (o, tp)) in boxed.iter().enumerate() {
        if polygon_area(tp) >= min_footprint {
            q.truth_counted += 1;
            let e = q.by_category.entry(o.category.clone()).or_default();
            e.1 += 1;
            if truth_used[t] {
                q.recalled += 1;
                e.0 += 1;
            }
        }
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iou_and_rectangles_by_hand() {
        let sq =
            |x0: f64, z0: f64, s: f64| vec![[x0, z0], [x0 + s, z0], [x0 + s, z0 + s], [x0, z0 + s]];
        // Two unit squares overlapping by half: 0.5 / 1.5.
        assert!((convex_iou(&sq(0.0, 0.0, 1.0), &sq(0.5, 0.0, 1.0)) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(convex_iou(&sq(0.0, 0.0, 1.0), &sq(2.0, 0.0, 1.0)), 0.0);
        assert!((convex_iou(&sq(0.0, 0.0, 2.0), &sq(0.5, 0.5, 1.0)) - 0.25).abs() < 1e-12);
        // A 2 × 1 rectangle turned 30°: found back with its size and angle.
        let t = 30f64.to_radians();
        let pts: Vec<[f64; 2]> = [
            [-1.0, -0.5],
            [1.0, -0.5],
            [1.0, 0.5],
            [-1.0, 0.5],
            [0.3, 0.1],
        ]
        .iter()
        .map(|p| {
            [
                3.0 + p[0] * t.cos() - p[1] * t.sin(),
                1.0 + p[0] * t.sin() + p[1] * t.cos(),
            ]
        })
        .collect();
        let (c, half, theta) = min_area_rect(pts);
        assert!(
            (c[0] - 3.0).abs() < 1e-9 && (c[1] - 1.0).abs() < 1e-9,
            "{c:?}"
        );
        let mut hs = [half[0], half[1]];
        hs.sort_by(f64::total_cmp);
        assert!(
            (hs[0] - 0.5).abs() < 1e-9 && (hs[1] - 1.0).abs() < 1e-9,
            "{half:?}"
        );
        // Angles are taken modulo a right angle.
        assert!((theta - t).abs() < 1e-9, "{theta}");
        // The box written with yaw −θ has that outline.
        let p = Proposal {
            level: 0,
            center: [c[0], 0.5, c[1]],
            half_extents: [half[0], 0.5, half[1]],
            yaw: -theta,
            footprint_m2: 2.0,
            confidence: 1.0,
        };
        let truth: Vec<[f64; 2]> = [[-1.0, -0.5], [1.0, -0.5], [1.0, 0.5], [-1.0, 0.5]]
            .iter()
            .map(|q| {
                [
                    3.0 + q[0] * t.cos() - q[1] * t.sin(),
                    1.0 + q[0] * t.sin() + q[1] * t.cos(),
                ]
            })
            .collect();
        assert!(convex_iou(&p.plan(), &truth) > 1.0 - 1e-9, "{:?}", p.plan());
    }

    #[test]
    fn touching_blocks_split_and_thin_ones_stay() {
        // Two 10 × 10 blocks joined by a 2-cell neck, and a 1-cell line.
        let (w, h) = (30, 12);
        let mut seg = Vec::new();
        for y in 1..11 {
            for x in 1..11 {
                seg.push(y * w + x);
                seg.push(y * w + x + 12);
            }
        }
        for y in 5..7 {
            seg.push(y * w + 11);
        }
        seg.sort();
        let parts = split_touching(w, h, &seg, 2.5);
        let mut sizes: Vec<usize> = parts.iter().map(Vec::len).collect();
        sizes.sort();
        // The neck goes to the nearer core (the left one, 3 rings away).
        assert_eq!(sizes, vec![100, 102]);
        let line: Vec<usize> = (1..20).map(|x| w + x).collect();
        assert_eq!(split_touching(w, h, &line, 2.5), vec![line.clone()]);
    }
}
