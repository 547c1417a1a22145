//! One ObjectNav environment: habitat's discrete actions without sliding,
//! GPS and compass in the episode's frame, and habitat-lab's measures
//! (`distance_to_goal` to the nearest view point, `success`, `spl`,
//! `soft_spl`, collisions) with the same definitions.

use crate::dataset::{Episode, GoalObject};
use crate::sensors::{self, CameraSpec, Observation, SensorSuite};
use crate::world::SimScene;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::sync::Arc;

/// Habitat's action ids (`HabitatSimActions`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    Stop = 0,
    MoveForward = 1,
    TurnLeft = 2,
    TurnRight = 3,
    LookUp = 4,
    LookDown = 5,
}

impl Action {
    pub fn name(self) -> &'static str {
        match self {
            Action::Stop => "stop",
            Action::MoveForward => "move_forward",
            Action::TurnLeft => "turn_left",
            Action::TurnRight => "turn_right",
            Action::LookUp => "look_up",
            Action::LookDown => "look_down",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SuccessRule {
    /// habitat-lab: stop called with `distance_to_goal` < success distance.
    Habitat,
    /// The paper's: stop within `radius` (plan distance to the box) of an
    /// object of the category that is in sight from the camera.
    Paper { radius: f64 },
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct SimConfig {
    pub forward_step: f64,
    pub turn_deg: f64,
    pub tilt_deg: f64,
    /// Whether `look_up`/`look_down` are in the action space.
    pub tilt: bool,
    pub success_distance: f64,
    pub success_rule: SuccessRule,
    pub max_steps: usize,
    pub sensors: SensorSuite,
    /// Noise on the goal mask ("learned semantic"); `None`: ground truth.
    #[serde(default)]
    pub semantic_noise: Option<crate::noise::SemanticNoise>,
    /// Seeds the noise (per episode and step).
    #[serde(default)]
    pub seed: u64,
    /// A segmenter's goal mask ("learned semantic") instead of the
    /// semantic camera's; never with `semantic_noise`.
    #[serde(skip)]
    pub segmenter: Option<crate::segment::SegmenterHandle>,
    /// A network's depth from the RGB frame ("depth learned", for RGB-only
    /// robots) instead of the depth camera's.
    #[serde(skip)]
    pub depth_estimator: Option<crate::segment::DepthEstimatorHandle>,
}

impl Default for SimConfig {
    /// habitat-lab's ObjectNav task (`objectnav_hm3d.yaml`).
    fn default() -> Self {
        SimConfig {
            forward_step: 0.25,
            turn_deg: 30.0,
            tilt_deg: 30.0,
            tilt: false,
            success_distance: 0.1,
            success_rule: SuccessRule::Habitat,
            max_steps: 500,
            sensors: SensorSuite::default(),
            semantic_noise: None,
            seed: 0,
            segmenter: None,
            depth_estimator: None,
        }
    }
}

/// Geodesic distance to the nearest view point of a goal category, over
/// one level's navigable cells.
pub struct GoalField {
    pub level: usize,
    pub dist: Vec<f64>,
    pub view_points: Vec<[f64; 3]>,
}

impl GoalField {
    /// `None` when no view point of `goals` lies on `level`.
    pub fn new(scene: &SimScene, goals: &[GoalObject], level: usize) -> Option<GoalField> {
        let heights: Vec<f64> = scene.nav.levels.iter().map(|l| l.height).collect();
        let view_points: Vec<[f64; 3]> = goals
            .iter()
            .flat_map(|g| g.view_points.iter().copied())
            .filter(|v| landmarks::nav::level_for(heights.iter().copied(), v[1]) == Some(level))
            .filter(|v| {
                scene
                    .nav
                    .cell_of([v[0], v[2]])
                    .is_some_and(|c| scene.nav.levels[level].navigable[c])
            })
            .collect();
        if view_points.is_empty() {
            return None;
        }
        let dist = scene.nav.geodesic(level, &view_points);
        Some(GoalField {
            level,
            dist,
            view_points,
        })
    }

    /// Geodesic distance from a scene point: through the best of the 3 × 3
    /// cells around it (field value + straight line to the cell's centre).
    pub fn at(&self, scene: &SimScene, p: [f64; 3]) -> f64 {
        field_at(&scene.nav, &self.dist, p)
    }
}

/// A distance field on the navigability grid read at a scene point: the
/// best of the 3 × 3 cells around it (field value + straight line to the
/// cell's centre).
pub fn field_at(nav: &landmarks::nav::NavGrid, field: &[f64], p: [f64; 3]) -> f64 {
    best_nearby(nav.fmm_grid(), field, nav.to_local([p[0], p[2]]), |c| {
        let m = nav.centre(c);
        ((m[0] - p[0]).powi(2) + (m[1] - p[2]).powi(2)).sqrt()
    })
}

/// The best of the 3 × 3 cells around grid-local point `local`: the
/// field's value there + `to_centre(cell)`, the way from the point to
/// that cell's centre (each caller measures it in its own frame).
pub fn best_nearby(
    grid: landmarks::fmm::Grid,
    field: &[f64],
    local: [f64; 2],
    to_centre: impl Fn(usize) -> f64,
) -> f64 {
    best_nearby_in(grid, &mut { field }, local, to_centre)
}

/// `best_nearby` on any field (a lazily marched one reads 9 cells).
pub fn best_nearby_in(
    grid: landmarks::fmm::Grid,
    field: &mut dyn landmarks::fmm::Field,
    local: [f64; 2],
    to_centre: impl Fn(usize) -> f64,
) -> f64 {
    // ⌊v⌋ without libm's floor where `as` truncation is the same (v ≥ 0;
    // NaN and negatives take floor): a planner's search reads this often.
    let floor = |v: f64| if v >= 0.0 { v as i64 } else { v.floor() as i64 };
    let (ci, cj) = (floor(local[0] / grid.cell), floor(local[1] / grid.cell));
    let mut best = f64::INFINITY;
    for dj in -1..=1 {
        for di in -1..=1 {
            let (i, j) = (ci + di, cj + dj);
            if i < 0 || j < 0 || i >= grid.width as i64 || j >= grid.height as i64 {
                continue;
            }
            let c = j as usize * grid.width + i as usize;
            let v = field.at(c);
            // v ≥ best cannot win (v + a distance ≥ v): skip its distance.
            if v.is_finite() && v < best {
                best = best.min(v + to_centre(c));
            }
        }
    }
    best
}

/// Yaw (about +Y, 0 facing −Z) of a rotation (x, y, z, w): where it turns
/// the forward axis.
pub fn yaw_of(q: [f64; 4]) -> f64 {
    let r = unit(q);
    let f = r * Vector3::new(0.0, 0.0, -1.0);
    (-f.x).atan2(-f.z)
}

fn unit(q: [f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q[3], q[0], q[1], q[2]))
}

/// habitat-lab's `EpisodicGPSSensor` (2-D): the agent's position in the
/// start frame, (−z, x).
pub fn gps(start: [f64; 3], start_rotation: [f64; 4], p: [f64; 3]) -> [f64; 2] {
    let v = unit(start_rotation).inverse()
        * Vector3::new(p[0] - start[0], p[1] - start[1], p[2] - start[2]);
    [-v.z, v.x]
}

/// habitat-lab's `EpisodicCompassSensor`: the heading of
/// `agent⁻¹ · start` applied to −Z, as φ = atan2(h.x, −h.z).
pub fn compass(start_rotation: [f64; 4], agent_rotation: [f64; 4]) -> f64 {
    let q = unit(agent_rotation).inverse() * unit(start_rotation);
    let h = q * Vector3::new(0.0, 0.0, -1.0);
    h.x.atan2(-h.z)
}

/// An episode's outcome: habitat-lab's measures at its end.
#[derive(Clone, Debug, serde::Serialize)]
pub struct EpisodeResult {
    pub episode_id: String,
    pub scene: String,
    pub category: String,
    pub success: f64,
    pub spl: f64,
    pub soft_spl: f64,
    pub distance_to_goal: f64,
    /// `distance_to_goal` at reset (SPL's d0).
    pub start_distance: f64,
    pub path_length: f64,
    pub steps: usize,
    pub collisions: usize,
    pub stop_called: bool,
    /// The agent's logged decisions (HLPO's controller), in order.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub decisions: Vec<String>,
}

pub struct Env {
    pub scene: Arc<SimScene>,
    pub config: Arc<SimConfig>,
    pub episode: Episode,
    pub goal: Arc<GoalField>,
    pub category_id: u32,
    pub position: [f64; 3],
    pub yaw: f64,
    pub pitch: f64,
    pub steps: usize,
    pub collisions: usize,
    pub path_length: f64,
    pub start_distance: f64,
    pub distance: f64,
    pub stop_called: bool,
    pub done: bool,
    pub last_collided: bool,
    /// Positions after every step, the start first.
    pub trajectory: Vec<[f64; 3]>,
    /// The last frames rendered and the pose they were rendered from: a
    /// step that did not move the agent (a blocked forward) sees them again.
    last_render: std::sync::Mutex<Option<(RenderKey, Observation)>>,
}

/// What a render depends on: the scene and the sensors (their addresses)
/// and the pose (bit for bit).
#[derive(Clone, Copy, PartialEq)]
struct RenderKey {
    scene: usize,
    config: usize,
    position: [u64; 3],
    yaw: u64,
    pitch: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum ResetError {
    #[error("episode {0}: the start is not on navigable floor")]
    StartNotNavigable(String),
    #[error("episode {0}: no goal view point is reachable from the start")]
    Unreachable(String),
}

impl Env {
    pub fn new(
        scene: Arc<SimScene>,
        config: Arc<SimConfig>,
        episode: Episode,
        goal: Arc<GoalField>,
        category_id: u32,
    ) -> Result<Env, ResetError> {
        let p = episode.start_position;
        let level = goal.level;
        let navigable = scene
            .nav
            .cell_of([p[0], p[2]])
            .is_some_and(|c| scene.nav.levels[level].navigable[c]);
        if !navigable {
            return Err(ResetError::StartNotNavigable(episode.episode_id.clone()));
        }
        let mut env = Env {
            yaw: yaw_of(episode.start_rotation),
            scene,
            config,
            goal,
            category_id,
            position: p,
            pitch: 0.0,
            steps: 0,
            collisions: 0,
            path_length: 0.0,
            start_distance: 0.0,
            distance: 0.0,
            stop_called: false,
            done: false,
            last_collided: false,
            trajectory: vec![p],
            episode,
            last_render: std::sync::Mutex::new(None),
        };
        env.distance = env.goal.at(&env.scene, p);
        if !env.distance.is_finite() {
            return Err(ResetError::Unreachable(env.episode.episode_id.clone()));
        }
        env.start_distance = env.distance;
        Ok(env)
    }

    pub fn rotation(&self) -> [f64; 4] {
        export::yaw_rotation(self.yaw)
    }

    /// Whether the agent's centre can go straight from `from` to `to` over
    /// navigable cells (sampled every half cell).
    pub fn free_segment(&self, from: [f64; 3], to: [f64; 3]) -> bool {
        let nav = &self.scene.nav;
        let level = &nav.levels[self.goal.level];
        let len = ((to[0] - from[0]).powi(2) + (to[2] - from[2]).powi(2)).sqrt();
        let n = ((len / (nav.cell * 0.5)).ceil() as usize).max(1);
        (0..=n).all(|k| {
            let s = k as f64 / n as f64;
            let p = [
                from[0] + s * (to[0] - from[0]),
                from[2] + s * (to[2] - from[2]),
            ];
            nav.cell_of(p).is_some_and(|c| level.navigable[c])
        })
    }

    /// Where a forward step from `position` facing `yaw` ends, or `None`
    /// when it is blocked.
    pub fn forward_from(&self, position: [f64; 3], yaw: f64) -> Option<[f64; 3]> {
        let s = self.config.forward_step;
        let mut to = [
            position[0] - s * yaw.sin(),
            position[1],
            position[2] - s * yaw.cos(),
        ];
        if !self.free_segment(position, to) {
            return None;
        }
        // Snap to the floor like the navmesh does (steps are climbed).
        let nav = &self.scene.nav;
        if let Some(c) = nav.cell_of([to[0], to[2]]) {
            let h = nav.levels[self.goal.level].floor[c];
            if h.is_finite() {
                to[1] = h as f64;
            }
        }
        Some(to)
    }

    /// Applies one action (ignored once the episode is over).
    pub fn step(&mut self, action: Action) {
        if self.done {
            return;
        }
        self.steps += 1;
        self.last_collided = false;
        let turn = self.config.turn_deg.to_radians();
        let tilt = self.config.tilt_deg.to_radians();
        match action {
            Action::Stop => self.stop_called = true,
            Action::MoveForward => match self.forward_from(self.position, self.yaw) {
                Some(to) => {
                    let p = self.position;
                    self.path_length +=
                        ((to[0] - p[0]).powi(2) + (to[1] - p[1]).powi(2) + (to[2] - p[2]).powi(2))
                            .sqrt();
                    self.position = to;
                }
                None => {
                    self.collisions += 1;
                    self.last_collided = true;
                }
            },
            Action::TurnLeft => self.yaw = wrap(self.yaw + turn),
            Action::TurnRight => self.yaw = wrap(self.yaw - turn),
            Action::LookUp if self.config.tilt => {
                self.pitch = (self.pitch + tilt).min(std::f64::consts::FRAC_PI_2)
            }
            Action::LookDown if self.config.tilt => {
                self.pitch = (self.pitch - tilt).max(-std::f64::consts::FRAC_PI_2)
            }
            Action::LookUp | Action::LookDown => {}
        }
        self.distance = self.goal.at(&self.scene, self.position);
        self.trajectory.push(self.position);
        if self.stop_called || self.steps >= self.config.max_steps {
            self.done = true;
        }
    }

    /// Whether the episode counts as a success now (habitat: only once
    /// stop is called).
    pub fn success(&self) -> bool {
        if !self.stop_called {
            return false;
        }
        match self.config.success_rule {
            SuccessRule::Habitat => self.distance < self.config.success_distance,
            SuccessRule::Paper { radius } => self.paper_success(radius),
        }
    }

    fn paper_success(&self, radius: f64) -> bool {
        let p = self.position;
        let eye = [p[0], p[1] + self.scene.agent.camera_height, p[2]];
        self.scene
            .instances_of(&self.episode.object_category)
            .any(|inst| {
                let o = &self.scene.objects[&inst];
                let q = unit(o.rotation);
                let local = q.inverse() * Vector3::new(p[0] - o.center[0], 0.0, p[2] - o.center[2]);
                let dx = (local.x.abs() - o.half[0]).max(0.0);
                let dz = (local.z.abs() - o.half[2]).max(0.0);
                (dx * dx + dz * dz).sqrt() <= radius && self.scene.sees(eye, inst)
            })
    }

    /// habitat-lab's measures now.
    pub fn result(&self) -> EpisodeResult {
        let success = if self.success() { 1.0 } else { 0.0 };
        let d0 = self.start_distance;
        let ratio = if d0 > 0.0 {
            d0 / d0.max(self.path_length)
        } else {
            1.0
        };
        let soft = if d0 > 0.0 {
            (1.0 - self.distance / d0).max(0.0)
        } else {
            1.0
        };
        EpisodeResult {
            episode_id: self.episode.episode_id.clone(),
            scene: self.scene.name.clone(),
            category: self.episode.object_category.clone(),
            success,
            spl: success * ratio,
            soft_spl: soft * ratio,
            distance_to_goal: self.distance,
            start_distance: d0,
            path_length: self.path_length,
            steps: self.steps,
            collisions: self.collisions,
            stop_called: self.stop_called,
            decisions: Vec::new(),
        }
    }

    pub fn observe(&self) -> Observation {
        // The noise erodes and paints whole regions of the frame: with it,
        // strided cameras render every pixel.
        let every_pixel;
        let suite = if self.config.semantic_noise.is_some() && self.config.sensors.strided() {
            every_pixel = self.config.sensors.every_pixel();
            &every_pixel
        } else {
            &self.config.sensors
        };
        let key = RenderKey {
            scene: Arc::as_ptr(&self.scene) as usize,
            config: Arc::as_ptr(&self.config) as usize,
            position: self.position.map(f64::to_bits),
            yaw: self.yaw.to_bits(),
            pitch: self.pitch.to_bits(),
        };
        let mut last = self.last_render.lock().expect("not poisoned");
        let mut obs = match last.as_ref() {
            Some((k, frames)) if *k == key => frames.clone(),
            _ => {
                let mut frames = sensors::observe(
                    &self.scene,
                    suite,
                    self.position,
                    self.yaw,
                    self.pitch,
                    &self.episode.object_category,
                );
                if let (Some(seg), Some(spec)) = (&self.config.segmenter, &suite.semantic) {
                    frames.goal_mask = Some(self.segmented_goal_mask(&*seg.0, spec));
                }
                if let (Some(est), Some(spec)) = (&self.config.depth_estimator, &suite.depth) {
                    frames.depth = Some(self.estimated_depth(&*est.0, spec));
                }
                *last = Some((key, frames.clone()));
                frames
            }
        };
        drop(last);
        let g = gps(
            self.episode.start_position,
            self.episode.start_rotation,
            self.position,
        );
        obs.gps = [g[0] as f32, g[1] as f32];
        obs.compass = compass(self.episode.start_rotation, self.rotation()) as f32;
        obs.objectgoal = self.category_id;
        if let (Some(noise), Some(sem), Some(mask), Some(spec)) = (
            &self.config.semantic_noise,
            &obs.semantic,
            &obs.goal_mask,
            &self.config.sensors.semantic,
        ) {
            let mut rng = crate::noise::frame_rng(
                self.config.seed,
                &self.episode.episode_id,
                self.steps as u64,
            );
            obs.goal_mask = Some(noise.apply(
                &self.scene,
                sem,
                mask,
                spec.width,
                &self.episode.object_category,
                &self.episode.episode_id,
                self.config.seed,
                &mut rng,
            ));
        }
        obs
    }

    /// The goal mask a segmenter gives: an RGB frame rendered at its size
    /// with the semantic camera's pose, classified, read at `spec`'s size.
    fn segmented_goal_mask(
        &self,
        seg: &dyn crate::segment::Segmenter,
        spec: &CameraSpec,
    ) -> Vec<bool> {
        let size = seg.input_size();
        let camera = crate::segment::input_camera(spec, size);
        let pose = sensors::camera_pose(&camera, self.position, self.yaw, self.pitch);
        let hits = sensors::render_hits(&self.scene, &camera, &pose);
        let classes = seg.classify(&sensors::rgb_from(&self.scene, &hits));
        let goal = crate::segment::class_of(&self.episode.object_category);
        crate::segment::goal_mask_from_classes(&classes, size, spec, goal)
    }

    /// The depth a network estimates from an RGB frame rendered at its
    /// size with the depth camera's pose, read at `spec`'s size.
    fn estimated_depth(
        &self,
        est: &dyn crate::segment::DepthEstimator,
        spec: &sensors::DepthSpec,
    ) -> Vec<f32> {
        let size = est.input_size();
        let camera = crate::segment::input_camera(&spec.camera, size);
        let pose = sensors::camera_pose(&camera, self.position, self.yaw, self.pitch);
        let hits = sensors::render_hits(&self.scene, &camera, &pose);
        let metres = est.estimate(&sensors::rgb_from(&self.scene, &hits));
        crate::segment::depth_from_estimate(&metres, size, spec)
    }

    /// The episode's landmarks in its start frame (habitat's GPS axes:
    /// `a` right, `b` forward) with their types and floor outlines.
    pub fn landmarks_in_start_frame(&self) -> Vec<StartFrameRoom> {
        let e = &self.episode;
        let to = |p: [f64; 3]| {
            let g = gps(e.start_position, e.start_rotation, p);
            [g[1], g[0]]
        };
        let level = self.scene.nav.levels[self.goal.level].height;
        self.scene
            .landmarks
            .iter()
            .flat_map(|l| l.rooms.iter())
            .filter(|r| r.level == self.goal.level)
            .map(|r| StartFrameRoom {
                id: r.id,
                room_type: r.room_type.clone(),
                center: to(r.navigable_center.unwrap_or(r.center)),
                polygon: r.polygon.iter().map(|q| to([q[0], level, q[1]])).collect(),
            })
            .collect()
    }
}

/// A landmark as an agent receives it: in the episode's start frame.
#[derive(Clone, Debug)]
pub struct StartFrameRoom {
    pub id: u32,
    pub room_type: String,
    /// (a right, b forward) of the start, metres.
    pub center: [f64; 2],
    pub polygon: Vec<[f64; 2]>,
}

/// Angle in (−π, π].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r - t
    } else {
        r
    }
}

/// Environments stepped together, in parallel.
pub struct VecEnv {
    pub envs: Vec<Env>,
}

impl VecEnv {
    /// Steps every environment with its action and returns the new
    /// observations (in order).
    pub fn step(&mut self, actions: &[Action]) -> Vec<Observation> {
        use rayon::prelude::*;
        self.envs
            .par_iter_mut()
            .zip(actions.par_iter())
            .map(|(env, &a)| {
                env.step(a);
                env.observe()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gps_and_compass_follow_habitats_formulas_by_hand() {
        // Start at (1, 0, 2) facing −X (yaw +90°: turned left from −Z).
        let start = [1.0, 0.0, 2.0];
        let q0 = export::yaw_rotation(std::f64::consts::FRAC_PI_2);
        // One metre forward (−X) and half a metre to its right (−Z).
        let g = gps(start, q0, [0.0, 0.0, 1.5]);
        assert!(
            (g[0] - 1.0).abs() < 1e-12 && (g[1] - 0.5).abs() < 1e-12,
            "{g:?}"
        );
        // Turning left by 30° from the start reads +30°.
        let c = compass(
            q0,
            export::yaw_rotation(std::f64::consts::FRAC_PI_2 + 30f64.to_radians()),
        );
        assert!((c - 30f64.to_radians()).abs() < 1e-12, "{c}");
        assert!(compass(q0, q0).abs() < 1e-12);
        assert!((yaw_of(q0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn wrap_keeps_angles_in_range() {
        assert!((wrap(3.5 * std::f64::consts::PI) + 0.5 * std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap(-0.25) + 0.25).abs() < 1e-12);
    }
}
