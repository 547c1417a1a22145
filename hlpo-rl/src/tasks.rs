//! The skill tasks and their rewards, on the produced scenes and datasets:
//!
//! - PointNav: reach a point goal (a landmark's navigable centre or a
//!   random navigable point, geodesic within range); reward −Δgeodesic,
//!   +2.5 on success (stop within `success_distance`), −0.01 per step.
//! - Explore: start inside a room; reward the navigable floor area (m²)
//!   newly seen by the depth camera, −0.01 slack per step; the episode
//!   ends after its budget (or a stop).
//! - GoalReacher: start 0.5–5 m from a view point of the episode's
//!   category, the object anywhere in the frame (HLPO's hand-over: the
//!   goal mapped from up to the depth range, GPS/compass re-zeroed
//!   there); reward −Δdistance to
//!   the nearest view point, +2.5 on success, −0.01 per step.
//! - E2E ObjectNav: the dataset's episodes as they are, with the
//!   GoalReacher reward; a map-reading E2E also earns `coverage_reward`
//!   per m² of floor newly seen until its map holds a goal cell.
//!
//! Every environment owns its generator, keyed by seed, worker and index,
//! and its whole state can be saved and restored (`TaskState`), so a
//! resumed run continues exactly.

use crate::presets::{Preset, Skill};
use agents::mapping::{AgentMap, MapParams, MapPose};
use scene::rng::SplitMix64;
use sim::dataset::Episode;
use sim::env::{Action, Env, GoalField, SimConfig, SuccessRule};
use sim::prepare::Task;
use sim::sensors::{Observation, SensorSuite};
use sim::world::SimScene;
use std::sync::Arc;

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TaskParams {
    pub min_geodesic: f64,
    pub max_geodesic: f64,
    pub success_distance: f64,
    pub max_steps: usize,
    pub explore_budget: usize,
    pub success_reward: f64,
    pub slack: f64,
    /// PointNav's curriculum: the largest start-to-goal geodesic grows
    /// from `curriculum_start` to `max_geodesic` over the first
    /// `curriculum_steps` environment steps (0: none). Without it the
    /// first policies, whose random walks lose more to slack and
    /// collisions than far goals repay, learn to stop at once.
    pub curriculum_start: f64,
    pub curriculum_steps: u64,
    /// The environment keeps the agent's own map (for a network that reads
    /// a crop of it: `ImageInputs::map`). Left out of the JSON when off.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub agent_map: bool,
    /// Reward per m² of navigable floor newly seen while the agent's map
    /// holds no goal cell (a map-reading E2E; 0: none). Without it the
    /// ObjectNav reward pays nothing for exploring (−Δgeodesic is negative
    /// as often as not on the way to an unseen goal) and an early stop
    /// costs nothing, so the policy learns to stop. Left out of the JSON
    /// when 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub coverage_reward: f64,
    /// The goal mask the policy sees (and its map holds) carries the noise
    /// model's misses, false blobs and confusions (`hlpo eval --semantic
    /// noisy`'s), so it learns from false goals too; the reward and the
    /// teacher still read the true goal. Left out of the JSON when off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub semantic_noise: Option<sim::noise::SemanticNoise>,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

impl TaskParams {
    /// The geodesic range PointNav draws from after `steps` steps.
    pub fn geodesic_range(&self, steps: u64) -> (f64, f64) {
        if self.curriculum_steps == 0 {
            return (self.min_geodesic, self.max_geodesic);
        }
        let s = (steps as f64 / self.curriculum_steps as f64).min(1.0);
        let start = self.curriculum_start.min(self.max_geodesic);
        (self.min_geodesic, start + s * (self.max_geodesic - start))
    }
}

impl TaskParams {
    /// `preset`'s task: its skill's, keeping the agent's map for a network
    /// that reads a crop of it. A map-reading Explore learns to cover a
    /// whole building (the 2RL baseline's phase: it explores until the goal
    /// is seen), so its episode is an ObjectNav episode's length
    /// (`max_steps`), not a room's `explore_budget`.
    pub fn for_preset(preset: &Preset) -> TaskParams {
        let base = TaskParams::for_skill(preset.skill);
        let map = preset.image.map;
        TaskParams {
            agent_map: map,
            // Explore's own reward is 1 per m²; a tenth keeps a building's
            // ~40 m² worth about the goal's progress and success (~10).
            coverage_reward: if map && preset.skill == Skill::E2e {
                0.1
            } else {
                0.0
            },
            explore_budget: if map && preset.skill == Skill::Explore {
                base.max_steps
            } else {
                base.explore_budget
            },
            ..base
        }
    }

    pub fn for_skill(skill: Skill) -> TaskParams {
        let base = TaskParams {
            min_geodesic: 1.0,
            max_geodesic: 10.0,
            // habitat's PointNav challenge: 0.36 m (twice the agent radius).
            success_distance: 0.36,
            max_steps: 500,
            explore_budget: 120,
            success_reward: 2.5,
            slack: 0.01,
            curriculum_start: 2.5,
            curriculum_steps: 200_000,
            agent_map: false,
            coverage_reward: 0.0,
            semantic_noise: None,
        };
        match skill {
            Skill::PointNav | Skill::Explore => base,
            // ObjectNav's success distance to a view point.
            Skill::Reacher => TaskParams {
                success_distance: 0.1,
                max_steps: 150,
                ..base
            },
            Skill::E2e => TaskParams {
                success_distance: 0.1,
                ..base
            },
        }
    }
}

/// The scenes (and, for GoalReacher and E2E, the ObjectNav episodes)
/// training draws from, with PointNav's goals.
pub struct TaskData {
    pub scenes: Vec<Arc<SimScene>>,
    pub tasks: Vec<Task>,
    /// Per scene: point goals with their geodesic fields, computed once
    /// (an FMM per episode would cost more than the episode).
    pub goals: Vec<Vec<PointGoal>>,
    /// Per scene and level: the main island's cells, where episodes start.
    pub main_cells: Vec<Vec<Vec<usize>>>,
}

pub struct PointGoal {
    pub level: usize,
    pub point: [f64; 3],
    /// A landmark's navigable centre (else a random navigable point).
    pub landmark: bool,
    pub field: Arc<GoalField>,
}

impl TaskData {
    /// Goals: every landmark's navigable centre and `random_goals`
    /// points of each level's main island per scene (drawn with a
    /// generator keyed by the scene's name).
    pub fn new(scenes: Vec<Arc<SimScene>>, tasks: Vec<Task>, random_goals: usize) -> TaskData {
        use rayon::prelude::*;
        let main_cells: Vec<Vec<Vec<usize>>> = scenes
            .iter()
            .map(|scene| {
                (0..scene.nav.levels.len())
                    .map(|level| main_island_cells(scene, level))
                    .collect()
            })
            .collect();
        let goals = scenes
            .iter()
            .zip(&main_cells)
            .map(|(scene, scene_cells)| {
                let mut wanted: Vec<(usize, [f64; 3], bool)> = Vec::new();
                for r in scene.landmarks.iter().flat_map(|l| l.rooms.iter()) {
                    if let Some(c) = r.navigable_center {
                        if r.level < scene.nav.levels.len() {
                            wanted.push((r.level, c, true));
                        }
                    }
                }
                let mut rng = SplitMix64::keyed(0, &format!("pointnav-goals-{}", scene.name));
                for (level, cells) in scene_cells.iter().enumerate() {
                    if cells.is_empty() {
                        continue;
                    }
                    for _ in 0..random_goals {
                        let c = cells[rng.below(cells.len())];
                        wanted.push((level, scene_point(scene, level, c), false));
                    }
                }
                wanted
                    .into_par_iter()
                    .map(|(level, point, landmark)| PointGoal {
                        level,
                        point,
                        landmark,
                        field: Arc::new(point_field(scene, level, point)),
                    })
                    .collect()
            })
            .collect();
        TaskData {
            scenes,
            tasks,
            goals,
            main_cells,
        }
    }
}

/// One finished episode's measures.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeStats {
    pub reward: f64,
    pub success: f64,
    pub spl: f64,
    pub soft_spl: f64,
    pub distance_to_goal: f64,
    pub area_m2: f64,
    pub steps: usize,
    pub collisions: usize,
}

/// What is needed to rebuild an environment mid-episode.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TaskState {
    pub rng: u64,
    pub scene: usize,
    /// Index into `TaskData::tasks` (reacher, e2e).
    pub task: Option<usize>,
    pub start: [f64; 3],
    pub start_rotation: [f64; 4],
    pub goal: [f64; 3],
    pub position: [f64; 3],
    pub yaw: f64,
    pub steps: usize,
    pub collisions: usize,
    pub path_length: f64,
    pub start_distance: f64,
    pub reward: f64,
    pub seen: Vec<u64>,
    pub seen_cells: usize,
    pub prev_action: i64,
    /// The episode's actions so far, where the environment keeps a map
    /// (restoring replays them to rebuild it). Left out when empty.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub actions: Vec<u8>,
}

pub struct TaskEnv {
    pub skill: Skill,
    pub params: TaskParams,
    pub config: Arc<SimConfig>,
    pub data: Arc<TaskData>,
    pub rng: SplitMix64,
    pub env: Env,
    scene: usize,
    task: Option<usize>,
    goal: [f64; 3],
    reward: f64,
    /// Navigable cells (of the episode's level) the depth camera has seen.
    seen: Vec<u64>,
    seen_cells: usize,
    /// 0 at an episode's first step, else 1 + the last action's id.
    pub prev_action: i64,
    /// Environment steps the run has taken (the curriculum's clock, set
    /// by the trainer before each rollout).
    pub run_steps: u64,
    /// The agent's own map of this episode (`TaskParams::agent_map`) and
    /// the episode's actions.
    map: Option<AgentMap>,
    /// A map-keeping Explore's or E2E's frontier explorer on the episode's
    /// map, kept up to date frame by frame.
    frontier: Option<agents::skills::FrontierTeacher>,
    /// The pose of the frame last put on the map.
    mapped_pose: Option<MapPose>,
    actions: Vec<u8>,
    /// Seconds spent in `step` and, of those, rendering (`Env::observe`),
    /// since the trainer last zeroed them (its throughput report).
    pub step_s: f64,
    pub render_s: f64,
}

/// The map a training environment keeps: the controller's cells and
/// heights, every depth pixel of the (small) training camera, and room
/// for PointNav's 10 m goals around the start.
pub fn training_map_params() -> MapParams {
    MapParams {
        half_extent: 16.0,
        stride: 1,
        ..MapParams::default()
    }
}

/// The sensors a preset's network reads (the semantic camera only for
/// the goal mask).
pub fn sensors(preset: &Preset, camera_height: f64) -> SensorSuite {
    let mut s = SensorSuite::objectnav(preset.net.width, preset.net.height, camera_height);
    if !preset.image.rgb {
        s.rgb = None;
    }
    if !preset.image.goal_mask {
        s.semantic = None;
    }
    s
}

pub fn sim_config(preset: &Preset, params: &TaskParams, camera_height: f64) -> SimConfig {
    SimConfig {
        success_distance: params.success_distance,
        success_rule: SuccessRule::Habitat,
        max_steps: if preset.skill == Skill::Explore {
            params.explore_budget
        } else {
            params.max_steps
        },
        sensors: sensors(preset, camera_height),
        semantic_noise: params.semantic_noise.clone(),
        ..SimConfig::default()
    }
}

fn main_island_cells(scene: &SimScene, level: usize) -> Vec<usize> {
    let l = &scene.nav.levels[level];
    (0..l.navigable.len())
        .filter(|&c| l.navigable[c] && l.island[c] == 0)
        .collect()
}

fn scene_point(scene: &SimScene, level: usize, c: usize) -> [f64; 3] {
    let p = scene.nav.centre(c);
    let l = &scene.nav.levels[level];
    let y = if l.floor[c].is_finite() {
        l.floor[c] as f64
    } else {
        l.height
    };
    [p[0], y, p[1]]
}

fn point_field(scene: &SimScene, level: usize, goal: [f64; 3]) -> GoalField {
    GoalField {
        level,
        dist: scene.nav.geodesic(level, &[goal]),
        view_points: vec![goal],
    }
}

fn episode_at(id: String, scene: &SimScene, start: [f64; 3], yaw: f64, category: &str) -> Episode {
    Episode {
        episode_id: id,
        scene_id: scene.name.clone(),
        start_position: start,
        start_rotation: export::yaw_rotation(yaw),
        object_category: category.to_string(),
        geodesic_distance: None,
        goals: None,
    }
}

/// The episode's goal object nearest to `from` in plan (its position).
pub fn nearest_goal_object(episode: &Episode, from: [f64; 3]) -> Option<[f64; 3]> {
    episode
        .goals
        .iter()
        .flat_map(|g| g.iter())
        .map(|g| g.position)
        .min_by(|a, b| {
            let da = (a[0] - from[0]).hypot(a[2] - from[2]);
            let db = (b[0] - from[0]).hypot(b[2] - from[2]);
            da.total_cmp(&db)
        })
}

/// Whether the skill's task has a teacher: the oracle down its goal field,
/// or for an Explore that keeps the agent's map (`agent_map`) the
/// classical frontier explorer on that map (a plain Explore has neither;
/// a map-keeping E2E has that explorer, then the oracle).
pub fn has_teacher(skill: Skill, agent_map: bool) -> bool {
    match skill {
        Skill::Explore => agent_map,
        Skill::PointNav | Skill::Reacher | Skill::E2e => true,
    }
}

/// Yaw that faces `to` from `from` (0 looks down −Z, positive left).
fn yaw_towards(from: [f64; 3], to: [f64; 3]) -> f64 {
    (-(to[0] - from[0])).atan2(-(to[2] - from[2]))
}

impl TaskEnv {
    pub fn new(
        skill: Skill,
        params: TaskParams,
        config: Arc<SimConfig>,
        data: Arc<TaskData>,
        mut rng: SplitMix64,
    ) -> Result<TaskEnv, String> {
        let (env, scene, task, goal) = sample(skill, &params, &config, &data, &mut rng, 0)?;
        let mut t = TaskEnv {
            skill,
            params,
            config,
            data,
            rng,
            env,
            scene,
            task,
            goal,
            reward: 0.0,
            seen: Vec::new(),
            seen_cells: 0,
            prev_action: 0,
            run_steps: 0,
            map: None,
            frontier: None,
            mapped_pose: None,
            actions: Vec::new(),
            step_s: 0.0,
            render_s: 0.0,
        };
        if skill == Skill::Explore || t.params.agent_map {
            let first = t.env.observe();
            t.start_seen(&first);
            t.start_map(&first);
        }
        Ok(t)
    }

    /// Whether the task keeps the seen floor area (Explore's reward, a
    /// map-reading E2E's coverage term).
    fn tracks_seen(skill: Skill, params: &TaskParams) -> bool {
        skill == Skill::Explore || params.coverage_reward > 0.0
    }

    /// The seen-area bitset for a new episode (empty where the task keeps
    /// none), with the first frame's floor marked.
    fn start_seen(&mut self, first: &Observation) {
        self.seen.clear();
        self.seen_cells = 0;
        if TaskEnv::tracks_seen(self.skill, &self.params) {
            let nav = &self.data.scenes[self.scene].nav;
            self.seen = vec![0; (nav.width * nav.height).div_ceil(64)];
            self.mark_seen(first);
        }
    }

    pub fn observe(&self) -> Observation {
        self.env.observe()
    }

    /// A fresh map for a new episode (where the task keeps one), with the
    /// first frame on it.
    fn start_map(&mut self, first: &Observation) {
        self.actions.clear();
        self.mapped_pose = None;
        self.map = self
            .params
            .agent_map
            .then(|| AgentMap::new(training_map_params()));
        let turn = self.config.turn_deg.to_radians();
        self.frontier = match (&self.map, self.skill) {
            (Some(_), Skill::Explore) => Some(agents::skills::FrontierTeacher::default()),
            (Some(_), Skill::E2e) => Some(agents::skills::FrontierTeacher::looking_around(turn)),
            _ => None,
        };
        self.map_frame(first, None);
    }

    /// After `action` of this episode: it is recorded and `obs` put on the
    /// map (where the task keeps one).
    fn map_step(&mut self, action: Action, obs: &Observation) {
        if self.map.is_some() {
            self.actions.push(action as u8);
            self.map_frame(obs, Some(action));
        }
    }

    /// Puts `obs` (after `action`, none at an episode's start) on the map,
    /// as the controller does: a forward that did not move marks the way
    /// ahead blocked.
    fn map_frame(&mut self, obs: &Observation, action: Option<Action>) {
        let (Some(map), Some(spec)) = (&mut self.map, &self.config.sensors.depth) else {
            return;
        };
        let pose = MapPose::from_obs(obs);
        let blocked = map.record_frame(obs, Some(spec), self.mapped_pose.zip(action), pose);
        if let Some(t) = &mut self.frontier {
            let input = agents::skills::SkillInput {
                env: &self.env,
                pose,
                turn: self.config.turn_deg.to_radians(),
                obs,
            };
            t.observe(map, &input, blocked.is_some());
        }
        self.mapped_pose = Some(pose);
    }

    /// The agent's own map of this episode, where the task keeps one.
    pub fn agent_map(&self) -> Option<&AgentMap> {
        self.map.as_ref()
    }

    /// The teacher's action from the current state: the privileged oracle
    /// down the task's own goal field (point goal, or the nearest view
    /// point for GoalReacher and E2E); for a map-keeping Explore the
    /// frontier explorer on the agent's own map; for a map-keeping E2E that
    /// explorer (after a look around) until its map holds a goal cell, then
    /// the oracle: the Planning baseline with a perfect reacher, never
    /// heading for a goal the network's map has not shown. A plain Explore
    /// has none.
    pub fn teacher_action(&self) -> Option<Action> {
        let goal_mapped = self.map.as_ref().is_some_and(|m| !m.goal.is_empty());
        match (&self.frontier, self.skill) {
            (Some(explorer), Skill::Explore) => Some(explorer.action()),
            (Some(explorer), Skill::E2e) if !goal_mapped => Some(explorer.action()),
            (None, Skill::Explore) => None,
            _ => Some(agents::classical::oracle_action(&self.env)),
        }
    }

    /// Applies `action`; returns the reward, and the finished episode's
    /// measures when it ended (the environment has then already started
    /// the next episode). `obs` is the observation after the step (the
    /// next episode's first when it ended).
    pub fn step(&mut self, action: Action) -> (f64, Option<EpisodeStats>, Observation) {
        let started = std::time::Instant::now();
        let out = self.step_untimed(action);
        self.step_s += started.elapsed().as_secs_f64();
        out
    }

    /// `env.observe()`, its time added to `render_s`.
    fn observe_timed(&mut self) -> Observation {
        let started = std::time::Instant::now();
        let obs = self.env.observe();
        self.render_s += started.elapsed().as_secs_f64();
        obs
    }

    fn step_untimed(&mut self, action: Action) -> (f64, Option<EpisodeStats>, Observation) {
        let before = self.env.distance;
        let goal_mapped = self.map.as_ref().is_some_and(|m| !m.goal.is_empty());
        self.env.step(action);
        self.prev_action = 1 + action as i64;
        let mut obs = self.observe_timed();
        // An ended episode's last frame is never read: the next starts a map.
        if !self.env.done {
            self.map_step(action, &obs);
        }
        let mut reward = -self.params.slack;
        match self.skill {
            Skill::Explore => {
                let cell = self.data.scenes[self.scene].nav.cell;
                let new = self.mark_seen(&obs);
                reward += new as f64 * cell * cell;
            }
            _ => {
                if self.params.coverage_reward > 0.0 {
                    let cell = self.data.scenes[self.scene].nav.cell;
                    let new = self.mark_seen(&obs);
                    if !goal_mapped {
                        reward += self.params.coverage_reward * new as f64 * cell * cell;
                    }
                }
                if before.is_finite() && self.env.distance.is_finite() {
                    reward += before - self.env.distance;
                }
                if self.env.done && self.env.success() {
                    reward += self.params.success_reward;
                }
            }
        }
        self.reward += reward;
        if !self.env.done {
            return (reward, None, obs);
        }
        let r = self.env.result();
        let cell = self.data.scenes[self.scene].nav.cell;
        let stats = EpisodeStats {
            reward: self.reward,
            success: r.success,
            spl: r.spl,
            soft_spl: r.soft_spl,
            distance_to_goal: r.distance_to_goal,
            area_m2: self.seen_cells as f64 * cell * cell,
            steps: r.steps,
            collisions: r.collisions,
        };
        obs = self.reset();
        (reward, Some(stats), obs)
    }

    /// Starts the next episode; returns its first observation.
    pub fn reset(&mut self) -> Observation {
        // A scene without a usable episode was refused at construction;
        // resampling from the same data cannot fail.
        let (env, scene, task, goal) = sample(
            self.skill,
            &self.params,
            &self.config,
            &self.data,
            &mut self.rng,
            self.run_steps,
        )
        .expect("the task data had episodes at start");
        self.env = env;
        self.scene = scene;
        self.task = task;
        self.goal = goal;
        self.reward = 0.0;
        self.prev_action = 0;
        let first = self.observe_timed();
        self.start_seen(&first);
        self.start_map(&first);
        first
    }

    /// Marks the navigable cells under the depth rays (from the agent to
    /// each ray's hit, or to the depth range) as seen; returns how many
    /// were new.
    fn mark_seen(&mut self, obs: &Observation) -> usize {
        let (Some(depth), Some(spec)) = (&obs.depth, &self.config.sensors.depth) else {
            return 0;
        };
        let scene = &self.data.scenes[self.scene];
        let nav = &scene.nav;
        let level = &nav.levels[self.env.goal.level];
        let cam = &spec.camera;
        let t = (cam.hfov_deg.to_radians() / 2.0).tan();
        let yaw = self.env.yaw;
        let fwd = [-yaw.sin(), -yaw.cos()];
        let right = [yaw.cos(), -yaw.sin()];
        let at = [self.env.position[0], self.env.position[2]];
        let mut new = 0;
        // Every other column: the floor under neighbouring rays overlaps.
        let j_mid = cam.height / 2;
        for j in (j_mid..cam.height).step_by(2) {
            for i in (0..cam.width).step_by(2) {
                let v = depth[j * cam.width + i] as f64;
                let d = if spec.normalize {
                    spec.min_depth + v * (spec.max_depth - spec.min_depth)
                } else {
                    v
                };
                let d = if v <= 0.0 { spec.max_depth } else { d };
                let x = (2.0 * (i as f64 + 0.5) / cam.width as f64 - 1.0) * t * d;
                let end = [
                    at[0] + d * fwd[0] + x * right[0],
                    at[1] + d * fwd[1] + x * right[1],
                ];
                let len = (d * d + x * x).sqrt();
                let n = (len / nav.cell).ceil() as usize;
                for k in 0..=n {
                    let s = k as f64 / n.max(1) as f64;
                    let p = [at[0] + s * (end[0] - at[0]), at[1] + s * (end[1] - at[1])];
                    let Some(c) = nav.cell_of(p) else { break };
                    if !level.navigable[c] {
                        continue;
                    }
                    let (w, b) = (c / 64, 1u64 << (c % 64));
                    if self.seen[w] & b == 0 {
                        self.seen[w] |= b;
                        new += 1;
                    }
                }
            }
        }
        self.seen_cells += new;
        new
    }

    pub fn state(&self) -> TaskState {
        TaskState {
            rng: self.rng.state(),
            scene: self.scene,
            task: self.task,
            start: self.env.episode.start_position,
            start_rotation: self.env.episode.start_rotation,
            goal: self.goal,
            position: self.env.position,
            yaw: self.env.yaw,
            steps: self.env.steps,
            collisions: self.env.collisions,
            path_length: self.env.path_length,
            start_distance: self.env.start_distance,
            reward: self.reward,
            seen: self.seen.clone(),
            seen_cells: self.seen_cells,
            prev_action: self.prev_action,
            actions: self.actions.clone(),
        }
    }

    /// Rebuilds an environment saved with `state`.
    pub fn restore(
        skill: Skill,
        params: TaskParams,
        config: Arc<SimConfig>,
        data: Arc<TaskData>,
        s: &TaskState,
    ) -> Result<TaskEnv, String> {
        let scene_arc = data
            .scenes
            .get(s.scene)
            .ok_or_else(|| {
                format!(
                    "checkpoint names scene {} of {}",
                    s.scene,
                    data.scenes.len()
                )
            })?
            .clone();
        let (episode, goal, category_id) = match s.task {
            Some(i) => {
                let task = data.tasks.get(i).ok_or_else(|| {
                    format!("checkpoint names episode {i} of {}", data.tasks.len())
                })?;
                let mut e = task.episode.clone();
                e.start_position = s.start;
                e.start_rotation = s.start_rotation;
                (e, task.goal.clone(), task.category_id)
            }
            None => {
                let heights = scene_arc.nav.levels.iter().map(|l| l.height);
                let level = landmarks::nav::level_for(heights, s.start[1])
                    .ok_or("checkpoint start is off every level")?;
                let mut e = episode_at("restored".into(), &scene_arc, s.start, 0.0, "");
                e.start_rotation = s.start_rotation;
                let field = match data.goals[s.scene]
                    .iter()
                    .find(|g| g.point == s.goal && g.level == level)
                {
                    Some(g) => g.field.clone(),
                    None => Arc::new(point_field(&scene_arc, level, s.goal)),
                };
                (e, field, 0)
            }
        };
        let cells = scene_arc.nav.width * scene_arc.nav.height;
        if TaskEnv::tracks_seen(skill, &params) && s.seen.len() != cells.div_ceil(64) {
            return Err(format!(
                "seen-area bitset of {} words, the scene needs {}",
                s.seen.len(),
                cells.div_ceil(64)
            ));
        }
        // The episode as it began, to replay the map on.
        let replay = if params.agent_map {
            let e = Env::new(
                scene_arc.clone(),
                config.clone(),
                episode.clone(),
                goal.clone(),
                category_id,
            );
            Some(e.map_err(|e| e.to_string())?)
        } else {
            None
        };
        let mut env = Env::new(scene_arc, config.clone(), episode, goal, category_id)
            .map_err(|e| e.to_string())?;
        env.position = s.position;
        env.yaw = s.yaw;
        env.steps = s.steps;
        env.collisions = s.collisions;
        env.path_length = s.path_length;
        env.start_distance = s.start_distance;
        env.distance = env.goal.at(&env.scene, env.position);
        let mut t = TaskEnv {
            skill,
            params,
            config,
            data,
            rng: SplitMix64::from_state(s.rng),
            env,
            scene: s.scene,
            task: s.task,
            goal: s.goal,
            reward: s.reward,
            seen: s.seen.clone(),
            seen_cells: s.seen_cells,
            prev_action: s.prev_action,
            run_steps: 0,
            map: None,
            frontier: None,
            mapped_pose: None,
            actions: Vec::new(),
            step_s: 0.0,
            render_s: 0.0,
        };
        if let Some(fresh) = replay {
            t.replay_map(s, fresh)?;
        }
        Ok(t)
    }

    /// Rebuilds the episode's map by replaying its actions from its start
    /// in `fresh` (the environment as it was at the episode's first step);
    /// they must lead to the saved pose.
    fn replay_map(&mut self, s: &TaskState, mut fresh: Env) -> Result<(), String> {
        let first = fresh.observe();
        self.start_map(&first);
        for &a in &s.actions {
            let action = *ACTIONS
                .get(a as usize)
                .ok_or_else(|| format!("checkpoint holds action {a}, not one of 0–3"))?;
            fresh.step(action);
            let obs = fresh.observe();
            self.map_step(action, &obs);
        }
        // Within float noise: a hand-made state's yaw may be written out
        // (−π/2) rather than read back from its start rotation.
        let off = (0..3)
            .map(|i| (fresh.position[i] - s.position[i]).abs())
            .fold(0.0, f64::max);
        let turn = fresh.yaw - s.yaw;
        if off > 1e-6 || turn.sin().atan2(turn.cos()).abs() > 1e-9 || fresh.steps != s.steps {
            return Err(format!(
                "checkpoint's {} actions do not lead from the episode's start to its saved pose",
                s.actions.len()
            ));
        }
        Ok(())
    }
}

/// The skills' actions, by the id the networks' logits and a checkpoint's
/// episode actions use (habitat's).
pub const ACTIONS: [Action; 4] = [
    Action::Stop,
    Action::MoveForward,
    Action::TurnLeft,
    Action::TurnRight,
];

type Sampled = (Env, usize, Option<usize>, [f64; 3]);

/// GoalReacher's farthest start (m, geodesic to a view point): the agent
/// map's depth range, from where HLPO can first map the goal.
pub const REACHER_MAX_START: f64 = 5.0;

/// Draws the next episode (up to 200 tries: a draw can fall outside the
/// geodesic range or see nothing of its goal).
fn sample(
    skill: Skill,
    p: &TaskParams,
    config: &Arc<SimConfig>,
    data: &TaskData,
    rng: &mut SplitMix64,
    run_steps: u64,
) -> Result<Sampled, String> {
    let (min_geodesic, max_geodesic) = p.geodesic_range(run_steps);
    for attempt in 0..200 {
        let id = format!("{}-{attempt}", rng.state());
        match skill {
            Skill::PointNav | Skill::Explore => {
                if data.scenes.is_empty() {
                    return Err("no scenes to train on".into());
                }
                let si = rng.below(data.scenes.len());
                let scene = &data.scenes[si];
                let pool = &data.goals[si];
                if pool.is_empty() {
                    continue;
                }
                // Half the goals are landmark centres where the scene has
                // landmarks (HLPO's PointNav drives to them).
                let landmarks: Vec<&PointGoal> = pool.iter().filter(|g| g.landmark).collect();
                let g = if !landmarks.is_empty() && rng.f64() < 0.5 {
                    landmarks[rng.below(landmarks.len())]
                } else {
                    &pool[rng.below(pool.len())]
                };
                let level = g.level;
                let cells = &data.main_cells[si][level];
                let yaw = (rng.f64() * 2.0 - 1.0) * std::f64::consts::PI;
                let start = if skill == Skill::Explore {
                    // A start inside a room when the scene has landmarks.
                    let rooms: Vec<&landmarks::file::Room> = scene
                        .landmarks
                        .iter()
                        .flat_map(|l| l.rooms.iter())
                        .filter(|r| r.level == level && !r.polygon.is_empty())
                        .collect();
                    let inside: Vec<usize> = if rooms.is_empty() {
                        cells.clone()
                    } else {
                        let r = rooms[rng.below(rooms.len())];
                        cells
                            .iter()
                            .copied()
                            .filter(|&c| landmarks::file::contains(&r.polygon, scene.nav.centre(c)))
                            .collect()
                    };
                    if inside.is_empty() {
                        continue;
                    }
                    scene_point(scene, level, inside[rng.below(inside.len())])
                } else {
                    scene_point(scene, level, cells[rng.below(cells.len())])
                };
                let episode = episode_at(id, scene, start, yaw, "");
                let Ok(env) = Env::new(scene.clone(), config.clone(), episode, g.field.clone(), 0)
                else {
                    continue;
                };
                if skill == Skill::PointNav
                    && !(min_geodesic..=max_geodesic).contains(&env.start_distance)
                {
                    continue;
                }
                return Ok((env, si, None, g.point));
            }
            Skill::Reacher | Skill::E2e => {
                if data.tasks.is_empty() {
                    return Err("the dataset split has no usable episodes".into());
                }
                let ti = rng.below(data.tasks.len());
                let task = &data.tasks[ti];
                let si = data
                    .scenes
                    .iter()
                    .position(|s| Arc::ptr_eq(s, &task.scene))
                    .expect("task scenes are in the scene list");
                if skill == Skill::E2e {
                    let Ok(env) = Env::new(
                        task.scene.clone(),
                        config.clone(),
                        task.episode.clone(),
                        task.goal.clone(),
                        task.category_id,
                    ) else {
                        continue;
                    };
                    return Ok((env, si, Some(ti), task.episode.start_position));
                }
                // GoalReacher starts where HLPO hands over to it: the goal
                // mapped from up to the depth range away (0.5–5 m geodesic
                // from its view points), anywhere in the frame (a heading
                // within the camera's field of view of the nearest goal
                // object), seen in two or more pixels.
                let scene = &task.scene;
                let level = task.goal.level;
                let cells: Vec<usize> = data.main_cells[si][level]
                    .iter()
                    .copied()
                    .filter(|&c| (0.5..=REACHER_MAX_START).contains(&task.goal.dist[c]))
                    .collect();
                if cells.is_empty() {
                    continue;
                }
                let start = scene_point(scene, level, cells[rng.below(cells.len())]);
                let Some(target) = nearest_goal_object(&task.episode, start) else {
                    continue;
                };
                let half_fov = config
                    .sensors
                    .depth
                    .as_ref()
                    .map_or(0.0, |d| d.camera.hfov_deg.to_radians() / 2.0);
                let yaw = yaw_towards(start, target) + (rng.f64() * 2.0 - 1.0) * half_fov;
                let mut episode = task.episode.clone();
                episode.episode_id = id;
                episode.start_position = start;
                episode.start_rotation = export::yaw_rotation(yaw);
                let Ok(env) = Env::new(
                    task.scene.clone(),
                    config.clone(),
                    episode,
                    task.goal.clone(),
                    task.category_id,
                ) else {
                    continue;
                };
                let sees = env
                    .observe()
                    .goal_mask
                    .is_some_and(|m| m.iter().filter(|&&b| b).count() >= 2);
                if !sees {
                    continue;
                }
                return Ok((env, si, Some(ti), start));
            }
        }
    }
    Err(format!(
        "no {} episode could be drawn in 200 tries (geodesic range {}–{} m)",
        skill.name(),
        min_geodesic,
        max_geodesic
    ))
}

/// The goal category's index for the E2E network's embedding (0 for
/// none or an unknown one).
pub fn category_index(name: &str) -> i64 {
    scene::vocab::OBJECTNAV_CATEGORIES
        .iter()
        .position(|(c, _)| *c == name)
        .unwrap_or(0) as i64
}

/// The network's inputs from one observation: the image, channel-major
/// (depth, then RGB, then the goal mask, each in [0, 1]), and the vector.
pub fn encode(
    preset: &Preset,
    env: &Env,
    goal: [f64; 3],
    obs: &Observation,
    frame: &mut Vec<f32>,
    vector: &mut Vec<f32>,
) {
    encode_image(preset, obs, frame);
    encode_vector(preset, env, goal, obs, vector);
}

/// The image part of `encode`.
pub fn encode_image(preset: &Preset, obs: &Observation, frame: &mut Vec<f32>) {
    let n = preset.net.width * preset.net.height;
    if preset.image.depth {
        match &obs.depth {
            Some(d) => frame.extend(d.iter().map(|v| v.clamp(0.0, 1.0))),
            None => frame.extend(std::iter::repeat_n(0.0, n)),
        }
    }
    if preset.image.rgb {
        for ch in 0..3 {
            match &obs.rgb {
                Some(rgb) => frame.extend(rgb.iter().map(|p| p[ch] as f32 / 255.0)),
                None => frame.extend(std::iter::repeat_n(0.0, n)),
            }
        }
    }
    if preset.image.goal_mask {
        match &obs.goal_mask {
            Some(m) => frame.extend(m.iter().map(|&b| b as u8 as f32)),
            None => frame.extend(std::iter::repeat_n(0.0, n)),
        }
    }
}

/// The vector part of `encode`.
fn encode_vector(
    preset: &Preset,
    env: &Env,
    goal: [f64; 3],
    obs: &Observation,
    vector: &mut Vec<f32>,
) {
    match preset.skill {
        Skill::PointNav => {
            // habitat's PointGoalWithGPSCompass: (ρ, φ) in the agent's frame
            // (φ positive to the left), fed as (ρ, cos φ, sin φ).
            let yaw = env.yaw;
            let d = [goal[0] - env.position[0], goal[2] - env.position[2]];
            let ahead = -d[0] * yaw.sin() - d[1] * yaw.cos();
            let left = -d[0] * yaw.cos() + d[1] * yaw.sin();
            let rho = ahead.hypot(left);
            let phi = left.atan2(ahead);
            vector.extend([rho as f32, phi.cos() as f32, phi.sin() as f32]);
        }
        _ => vector.extend([obs.gps[0], obs.gps[1], obs.compass.cos(), obs.compass.sin()]),
    }
}

impl TaskEnv {
    pub fn encode(
        &self,
        preset: &Preset,
        obs: &Observation,
        frame: &mut Vec<f32>,
        vector: &mut Vec<f32>,
    ) {
        let v0 = vector.len();
        encode(preset, &self.env, self.goal, obs, frame, vector);
        if preset.image.map {
            let map = self
                .map
                .as_ref()
                .expect("a preset with a map input trains on a task that keeps one");
            let pose = self.mapped_pose.expect("the map has this frame on it");
            let goal = match preset.skill {
                Skill::PointNav => {
                    crate::mapcrop::CropGoal::Point([vector[v0], vector[v0 + 1], vector[v0 + 2]])
                }
                Skill::Explore => crate::mapcrop::CropGoal::Nothing,
                _ => crate::mapcrop::CropGoal::MappedCells,
            };
            crate::mapcrop::map_crop(map, pose, goal, preset.net.width, preset.net.height, frame);
        }
    }
}
