//! Habitat ObjectNav-v1 episode datasets from scene folders (bin
//! `mkepisodes`, issue 6).
//!
//! Per scene: the navigability grid (`landmarks::nav`) for the robot body
//! and grid settings the scene's landmarks.json records (Habitat's
//! ObjectNav agent and the default grid when it records none), goals for every object of the 21 categories with view points —
//! main-island cells (10 cm apart) within 1 m of the object's box in plan
//! from whose camera (floor + camera height) a face centre of the box is in
//! sight (parry ray casting); `iou` is the share of the three faces a
//! viewer can face that are seen — and episodes: a category (round-robin
//! over those with goals, so categories balance), a start on the main
//! island whose geodesic distance to the category's nearest view point is
//! within [min, max] (the Euclidean distance is to the same view points),
//! near-straight starts (geodesic/Euclidean < 1.05)
//! rejected 19 times in 20 as habitat's generator does, a random yaw. All
//! draws come from one seeded generator per scene (SplitMix64 keyed by the
//! seed and the scene name), so datasets are byte-identical per seed.

pub mod figures;
pub mod habitat;
pub mod splits;

use landmarks::body::Body;
use landmarks::file::Landmarks;
use landmarks::nav::{self, NavGrid, NavParams};
use parry3d::math::{Isometry, Point, Vector};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::TriMesh;
use rayon::prelude::*;
use scene::folder::SceneFolder;
use scene::rng::SplitMix64;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("{path}: {message}")]
    Scene { path: PathBuf, message: String },
    #[error("{0}")]
    Params(String),
    /// Stages disagreeing on the robot body (the message names the file
    /// and both bodies).
    #[error("{0}")]
    Body(String),
}

#[derive(Clone, Debug)]
pub struct EpisodeParams {
    pub episodes_per_scene: usize,
    pub min_geodesic: f64,
    pub max_geodesic: f64,
    pub seed: u64,
}

impl Default for EpisodeParams {
    fn default() -> Self {
        EpisodeParams {
            episodes_per_scene: 100,
            min_geodesic: 5.0,
            max_geodesic: 30.0,
            seed: 0,
        }
    }
}

/// An object with its oriented box (scene frame).
#[derive(Clone, Debug)]
pub struct GoalObject {
    pub id: u32,
    pub category: String,
    pub center: [f64; 3],
    pub half: [f64; 3],
    /// Box axes (columns) in the scene frame.
    pub axes: [[f64; 3]; 3],
}

fn quat_axes(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [x, y, z, w] = q;
    // Columns: the images of the local x, y, z axes.
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y + w * z),
            2.0 * (x * z - w * y),
        ],
        [
            2.0 * (x * y - w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z + w * x),
        ],
        [
            2.0 * (x * z + w * y),
            2.0 * (y * z - w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// What `goal_objects` passed over.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Skipped {
    /// Objects of categories outside the 21.
    pub other_categories: usize,
    /// Objects without box sizes (nothing to look at).
    pub without_box: usize,
}

/// Objects of the 21 categories that have boxes (`objects.json` as
/// `scene::objects` reads it).
pub fn goal_objects(objects: &[scene::objects::SceneObject]) -> (Vec<GoalObject>, Skipped) {
    let mut skipped = Skipped::default();
    let mut out = Vec::new();
    for o in objects {
        if !scene::vocab::OBJECTNAV_CATEGORIES
            .iter()
            .any(|(c, _)| *c == o.category)
        {
            skipped.other_categories += 1;
            continue;
        }
        let Some(half) = o.half_extents else {
            // Without a box there is nothing to look at (AI2-THOR imports).
            skipped.without_box += 1;
            continue;
        };
        out.push(GoalObject {
            id: o.id,
            category: o.category.clone(),
            center: o.center,
            half,
            axes: quat_axes(o.rotation_xyzw),
        });
    }
    (out, skipped)
}

impl GoalObject {
    /// Plan distance from (x, z) to the box's footprint.
    fn plan_distance(&self, p: [f64; 2]) -> f64 {
        let d = [p[0] - self.center[0], 0.0, p[1] - self.center[2]];
        // Local coordinates along each axis, clamped to the box.
        let mut outside = 0.0;
        for k in 0..3 {
            let a = self.axes[k];
            let along = d[0] * a[0] + d[2] * a[2];
            // Only horizontal axes bound the footprint.
            let horizontal = (a[0] * a[0] + a[2] * a[2]).sqrt();
            if horizontal < 0.5 {
                continue;
            }
            let excess = (along.abs() - self.half[k] * horizontal).max(0.0);
            outside += excess * excess;
        }
        outside.sqrt()
    }

    /// The centres of the six faces, 1 cm outside, with their normals.
    fn faces(&self) -> Vec<([f64; 3], [f64; 3])> {
        let mut out = Vec::new();
        for k in 0..3 {
            for s in [-1.0, 1.0] {
                let n = self.axes[k].map(|v| v * s);
                let p = [0, 1, 2].map(|i| self.center[i] + n[i] * (self.half[k] + 0.01));
                out.push((p, n));
            }
        }
        out
    }
}

pub struct ViewPoint {
    pub position: [f64; 3],
    pub rotation: [f64; 4],
    pub iou: f64,
}

pub struct Goal {
    pub object: GoalObject,
    pub level: usize,
    pub view_points: Vec<ViewPoint>,
    pub room: Option<(u32, String)>,
}

/// Rotation [x, y, z, w] about +Y that turns Habitat's forward (−Z) to
/// look from `from` towards `to`.
pub fn facing(from: [f64; 3], to: [f64; 3]) -> [f64; 4] {
    let (dx, dz) = (to[0] - from[0], to[2] - from[2]);
    let yaw = (-dx).atan2(-dz);
    [0.0, (yaw / 2.0).sin(), 0.0, (yaw / 2.0).cos()]
}

pub fn yaw_rotation(yaw: f64) -> [f64; 4] {
    [0.0, (yaw / 2.0).sin(), 0.0, (yaw / 2.0).cos()]
}

struct Caster {
    mesh: TriMesh,
}

impl Caster {
    fn new(m: &scene::Mesh) -> Option<Caster> {
        let v: Vec<Point<f32>> = m
            .positions
            .iter()
            .map(|p| Point::new(p[0], p[1], p[2]))
            .collect();
        TriMesh::new(v, m.triangles.clone())
            .ok()
            .map(|mesh| Caster { mesh })
    }

    /// Whether the segment from `a` to `b` is free of surfaces.
    fn clear(&self, a: [f64; 3], b: [f64; 3]) -> bool {
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if len < 1e-6 {
            return true;
        }
        let ray = Ray::new(
            Point::new(a[0] as f32, a[1] as f32, a[2] as f32),
            Vector::new(
                (d[0] / len) as f32,
                (d[1] / len) as f32,
                (d[2] / len) as f32,
            ),
        );
        self.mesh
            .cast_ray(&Isometry::identity(), &ray, (len - 0.005) as f32, true)
            .is_none()
    }
}

/// Goals with view points for `objects` in `nav`.
pub fn goals(
    nav: &NavGrid,
    mesh: &scene::Mesh,
    agent: &Body,
    objects: &[GoalObject],
    marks: Option<&Landmarks>,
) -> Vec<Goal> {
    let Some(caster) = Caster::new(mesh) else {
        return Vec::new();
    };
    let reach = 1.0;
    objects
        .par_iter()
        .filter_map(|o| {
            let level = nav.level_at(o.center[1] - o.half[1])?;
            let l = level.index;
            let r = ((reach + o.half.iter().cloned().fold(0.0, f64::max)) / nav.cell).ceil()
                as isize
                + 2;
            let c = nav.cell_of([o.center[0], o.center[2]])?;
            let (cx, cz) = ((c % nav.width) as isize, (c / nav.width) as isize);
            let mut vps = Vec::new();
            // Every other cell: view points 10 cm apart.
            for dz in (-r..=r).step_by(2) {
                for dx in (-r..=r).step_by(2) {
                    let (x, z) = (cx + dx, cz + dz);
                    if x < 0 || z < 0 || x as usize >= nav.width || z as usize >= nav.height {
                        continue;
                    }
                    let i = z as usize * nav.width + x as usize;
                    if level.island[i] != 0 {
                        continue;
                    }
                    let p = nav.centre(i);
                    if o.plan_distance(p) > reach {
                        continue;
                    }
                    let floor = level.floor[i] as f64;
                    let eye = [p[0], floor + agent.camera_height, p[1]];
                    let seen = o
                        .faces()
                        .into_iter()
                        .filter(|(q, n)| {
                            let towards = (eye[0] - q[0]) * n[0]
                                + (eye[1] - q[1]) * n[1]
                                + (eye[2] - q[2]) * n[2];
                            towards > 0.0 && caster.clear(eye, *q)
                        })
                        .count();
                    if seen == 0 {
                        continue;
                    }
                    let position = [p[0], floor, p[1]];
                    vps.push(ViewPoint {
                        position,
                        rotation: facing(position, o.center),
                        iou: (seen as f64 / 3.0).min(1.0),
                    });
                }
            }
            if vps.is_empty() {
                return None;
            }
            let room = marks.and_then(|m| {
                m.rooms
                    .iter()
                    .find(|r| r.objects.contains(&o.id))
                    .or_else(|| {
                        m.rooms.iter().find(|r| {
                            landmarks::file::contains(&r.polygon, [o.center[0], o.center[2]])
                        })
                    })
                    .map(|r| (r.id, r.room_type.clone()))
            });
            Some(Goal {
                object: o.clone(),
                level: l,
                view_points: vps,
                room,
            })
        })
        .collect()
}

pub struct Episode {
    pub category: String,
    pub start: [f64; 3],
    pub rotation: [f64; 4],
    pub geodesic: f64,
    pub euclidean: f64,
    pub closest_goal: u32,
    pub start_room: Option<u32>,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SceneReport {
    pub scene: String,
    pub objects: usize,
    pub goals: usize,
    /// Objects of the 21 categories without a single view point.
    pub dropped_objects: usize,
    pub episodes: usize,
    /// Episodes asked for that no start could satisfy.
    pub unfilled: usize,
    pub skipped: Skipped,
}

/// Episodes for one scene.
pub fn episodes(
    nav: &NavGrid,
    goals: &[Goal],
    marks: Option<&Landmarks>,
    p: &EpisodeParams,
    rng: &mut SplitMix64,
) -> (Vec<Episode>, usize) {
    // One geodesic field per goal, from its view points.
    let fields: Vec<Vec<f64>> = goals
        .par_iter()
        .map(|g| {
            nav.geodesic(
                g.level,
                &g.view_points.iter().map(|v| v.position).collect::<Vec<_>>(),
            )
        })
        .collect();
    let mut cats: Vec<&str> = goals.iter().map(|g| g.object.category.as_str()).collect();
    cats.sort_unstable();
    cats.dedup();
    let mut out = Vec::new();
    let mut unfilled = 0;
    if cats.is_empty() {
        return (out, p.episodes_per_scene);
    }
    // Candidate starts per (category): main-island cells in range.
    let per_cat: Vec<Vec<(usize, f64, usize)>> = cats
        .iter()
        .map(|c| {
            let members: Vec<usize> = (0..goals.len())
                .filter(|&g| goals[g].object.category == *c)
                .collect();
            let level = goals[members[0]].level;
            let l = &nav.levels[level];
            (0..nav.width * nav.height)
                .filter(|&i| l.island[i] == 0)
                .filter_map(|i| {
                    let (g, d) = members
                        .iter()
                        .filter(|&&g| goals[g].level == level)
                        .map(|&g| (g, fields[g][i]))
                        .min_by(|a, b| a.1.total_cmp(&b.1))?;
                    (d.is_finite() && d >= p.min_geodesic && d <= p.max_geodesic)
                        .then_some((i, d, g))
                })
                .collect()
        })
        .collect();
    for k in 0..p.episodes_per_scene {
        let c = k % cats.len();
        let cands = &per_cat[c];
        let mut made = None;
        for _ in 0..200 {
            if cands.is_empty() {
                break;
            }
            let (i, geo, g) = cands[rng.below(cands.len())];
            let level = goals[g].level;
            let xz = nav.centre(i);
            let start = [xz[0], nav.levels[level].floor[i] as f64, xz[1]];
            // To the same targets as the geodesic: the view points.
            let euclid = goals
                .iter()
                .filter(|x| x.object.category == cats[c])
                .flat_map(|x| x.view_points.iter())
                .map(|v| {
                    let p = v.position;
                    ((p[0] - start[0]).powi(2)
                        + (p[1] - start[1]).powi(2)
                        + (p[2] - start[2]).powi(2))
                    .sqrt()
                })
                .fold(f64::INFINITY, f64::min);
            if geo / euclid < 1.05 && rng.f64() < 0.95 {
                continue;
            }
            let yaw = rng.f64() * std::f64::consts::TAU;
            let start_room = marks.and_then(|m| m.room_at(level, xz).map(|r| r.id));
            made = Some(Episode {
                category: cats[c].to_string(),
                start,
                rotation: yaw_rotation(yaw),
                geodesic: geo,
                euclidean: euclid,
                closest_goal: goals[g].object.id,
                start_room,
            });
            break;
        }
        match made {
            Some(e) => out.push(e),
            None => unfilled += 1,
        }
    }
    (out, unfilled)
}

/// Everything `mkepisodes` needs from a scene folder.
pub struct SceneInput {
    pub name: String,
    pub glb_name: String,
    pub mesh: scene::Mesh,
    pub objects: Vec<GoalObject>,
    pub skipped: Skipped,
    pub landmarks: Option<Landmarks>,
    /// The robot body the episodes are for, and its grid's settings.
    pub body: Body,
    pub navigation: NavParams,
}

/// Reads a scene folder for `mkepisodes`. The body is the one landmarks.json
/// records; `given` (a command line's `--urdf`) must agree with it, and is
/// the body only where nothing is recorded.
pub fn read_scene(folder: &Path, given: Option<&Body>) -> Result<SceneInput, ExportError> {
    let err = |path: &Path, message: String| ExportError::Scene {
        path: path.to_owned(),
        message,
    };
    let opened = SceneFolder::open(folder).map_err(|e| err(&e.path, e.message))?;
    let mesh_path = opened
        .mesh_path()
        .map_err(|e| err(&e.path, e.message))?
        .to_owned();
    // The body first: a disagreement costs no mesh reading.
    let lm = opened.landmarks_path();
    let landmarks = if lm.exists() {
        Some(Landmarks::read(&lm).map_err(|e| err(&lm, e.message()))?)
    } else {
        None
    };
    let (body, navigation) =
        landmarks::auto::settled_body(landmarks.as_ref().map(|m| (m, lm.as_path())), given)
            .map_err(|e| ExportError::Body(e.to_string()))?;
    let (mesh, _) = ingest::read_mesh(&mesh_path).map_err(|e| err(&mesh_path, e.to_string()))?;
    let Some(obj_path) = opened.objects_path() else {
        return Err(err(
            &folder.join(scene::folder::OBJECTS),
            "no such file: episodes need objects".into(),
        ));
    };
    let all = scene::objects::read(&obj_path).map_err(|e| err(&e.path, e.message))?;
    let (objects, skipped) = goal_objects(&all);
    let name = opened.name();
    Ok(SceneInput {
        name,
        glb_name: mesh_path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default(),
        mesh,
        objects,
        skipped,
        landmarks,
        body,
        navigation,
    })
}

/// One scene's content file (habitat's per-scene JSON) and its report.
pub fn scene_content(
    input: &SceneInput,
    p: &EpisodeParams,
) -> Result<(Value, SceneReport), ExportError> {
    let nav = nav::build(&input.mesh, &input.body, &input.navigation).map_err(|e| {
        ExportError::Scene {
            path: PathBuf::from(&input.name),
            message: e.to_string(),
        }
    })?;
    let goals = goals(
        &nav,
        &input.mesh,
        &input.body,
        &input.objects,
        input.landmarks.as_ref(),
    );
    let mut rng = SplitMix64::keyed(p.seed, &input.name);
    let (eps, unfilled) = episodes(&nav, &goals, input.landmarks.as_ref(), p, &mut rng);
    let report = SceneReport {
        scene: input.name.clone(),
        objects: input.objects.len(),
        goals: goals.len(),
        dropped_objects: input.objects.len() - goals.len(),
        episodes: eps.len(),
        unfilled,
        skipped: input.skipped.clone(),
    };
    let scene_id = format!("{}/{}", input.name, input.glb_name);
    let content = habitat::content(
        &scene_id,
        &input.glb_name,
        &goals,
        &eps,
        input.landmarks.as_ref(),
        &input.body,
        &input.navigation,
    );
    Ok((content, report))
}

pub fn round5(v: f64) -> f64 {
    (v * 1e5).round() / 1e5
}

pub fn round5_all<const N: usize>(v: [f64; N]) -> [f64; N] {
    v.map(round5)
}

/// The category maps habitat's loader checks (same keys).
pub fn category_maps() -> (Value, Value) {
    let task: serde_json::Map<String, Value> = scene::vocab::OBJECTNAV_CATEGORIES
        .iter()
        .enumerate()
        .map(|(k, (c, _))| (c.to_string(), json!(k)))
        .collect();
    let mp3d: serde_json::Map<String, Value> = scene::vocab::OBJECTNAV_CATEGORIES
        .iter()
        .map(|(c, m)| (c.to_string(), json!(m)))
        .collect();
    (Value::Object(task), Value::Object(mp3d))
}
