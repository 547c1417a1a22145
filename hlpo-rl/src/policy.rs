//! Trained policies at evaluation time: a run folder's network loaded on
//! the CPU, stepped one observation at a time with its recurrent state,
//! as the E2E agent (`e2e-rl`) and as HLPO's RL skills (`hlpo`, `2rl`).

use crate::flat::floats;
use crate::nets::{Inputs, Policy};
use crate::presets::{Preset, Skill};
use crate::tasks::TaskParams;
use crate::train::{read_run_model, TrainConfig};
use agents::agent::{
    trained_sensors, trained_sensors_for, Agent, TrainedPolicy, TRAINED_HEIGHT, TRAINED_WIDTH,
};
use agents::mapping::{AgentMap, MapPose};
use agents::skills::{HlpoParams, Outcome, Shared, SkillInput, SkillStep};
use burn::tensor::{Device, Tensor, TensorData};
use scene::rng::SplitMix64;
use sim::env::{Action, Env, StartFrameRoom};
use sim::sensors::{nearest_source, Observation, SensorSuite};
use std::path::Path;
use std::sync::Arc;

pub struct LoadedPolicy {
    pub preset: Preset,
    /// The task it was trained on: its episode budgets are the skill's
    /// budgets inside the controller.
    pub task: TaskParams,
    model: Policy,
    device: Device,
}

impl LoadedPolicy {
    /// `run/config.json` and `run/model.bpk` as `hlpo train` wrote them.
    pub fn load(run: &Path) -> Result<LoadedPolicy, String> {
        let cfg = TrainConfig::read_run(run)?;
        let device = Device::flex();
        let model = read_run_model(run, &cfg.preset, &device)?;
        Ok(LoadedPolicy {
            preset: cfg.preset,
            task: cfg.task,
            model,
            device,
        })
    }

    /// A skill shipped in a models folder (`models/PRESET/SKILL/` with
    /// `config.json` and `model.bpk`, both listed in `models/SHA256SUMS`):
    /// the digests are checked before it loads, and a run of another
    /// preset or skill in that place is refused, naming the file. Returns
    /// the policy and its `model.bpk`'s SHA-256.
    pub fn load_shipped(
        models: &Path,
        preset: &str,
        skill: Skill,
    ) -> Result<(LoadedPolicy, String), String> {
        let rel = format!("{preset}/{}", skill.name());
        let files = [format!("{rel}/config.json"), format!("{rel}/model.bpk")];
        let names: Vec<&str> = files.iter().map(String::as_str).collect();
        let mut checked = scene::checksums::verify(models, &names)?;
        let (_, model_sha256) = checked.pop().expect("model.bpk was checked last");
        let run = models.join(&rel);
        let loaded = LoadedPolicy::load(&run)?;
        if loaded.preset.name != preset || loaded.skill() != skill {
            return Err(format!(
                "{}: a {} run of preset {}, shipped as {preset}/{}",
                run.join("config.json").display(),
                loaded.skill().name(),
                loaded.preset.name,
                skill.name()
            ));
        }
        Ok((loaded, model_sha256))
    }

    pub fn skill(&self) -> Skill {
        self.preset.skill
    }
}

/// Where the shipped skills are looked up: `$HLPO_MODELS`, else the
/// `models/` folder of the source tree this binary was built from.
pub fn default_models_dir() -> std::path::PathBuf {
    match std::env::var_os("HLPO_MODELS") {
        Some(d) => d.into(),
        None => {
            let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
            d.canonicalize().unwrap_or(d)
        }
    }
}

impl TrainedPolicy for LoadedPolicy {
    fn into_skill(
        self: Arc<Self>,
        room: Option<StartFrameRoom>,
        seed: u64,
        episode: &str,
    ) -> Box<dyn agents::skills::Skill> {
        Box::new(RlSkill::new(self, room, seed, episode))
    }
    fn into_agent(self: Arc<Self>, seed: u64, episode: &str) -> Box<dyn Agent> {
        Box::new(E2eRl::new(self, seed, episode))
    }
    fn input_size(&self) -> [usize; 2] {
        [self.preset.net.width, self.preset.net.height]
    }
}

/// One episode's run of a policy: its recurrent state and last action.
pub struct PolicyRunner {
    pub policy: Arc<LoadedPolicy>,
    state: Vec<f32>,
    prev_action: i64,
    first: bool,
    rng: SplitMix64,
}

/// Nearest-neighbour resampling of a `w × h` image to `tw × th`.
/// (The controller renders only these pixels: `CameraSpec::resampled_to`.)
fn resample<T: Copy>(src: &[T], w: usize, h: usize, tw: usize, th: usize) -> Vec<T> {
    let mut out = Vec::with_capacity(tw * th);
    for j in 0..th {
        let sj = nearest_source(j, h, th);
        for i in 0..tw {
            out.push(src[sj * w + nearest_source(i, w, tw)]);
        }
    }
    out
}

impl PolicyRunner {
    pub fn new(policy: Arc<LoadedPolicy>, seed: u64, episode: &str) -> PolicyRunner {
        let s = policy.preset.net.state_size();
        PolicyRunner {
            policy,
            state: vec![0.0; s],
            prev_action: 0,
            first: true,
            rng: SplitMix64::keyed(seed, &format!("policy-{episode}")),
        }
    }

    /// Starts over (a new skill call: the state is zeroed, as at an
    /// episode start in training).
    pub fn restart(&mut self) {
        self.state.iter_mut().for_each(|x| *x = 0.0);
        self.prev_action = 0;
        self.first = true;
    }

    /// The policy's action for `obs` (rendered at `width × height`), its
    /// vector input and the planes its image has after the camera's (the
    /// map crop of a `cpu-small-map` preset; else empty), sampled as
    /// habitat's evaluation does.
    pub fn act(
        &mut self,
        obs: &Observation,
        width: usize,
        height: usize,
        vector: &[f32],
        extra_planes: &[f32],
        category: &str,
    ) -> Action {
        let p = &self.policy.preset;
        let (tw, th) = (p.net.width, p.net.height);
        let resized = Observation {
            depth: obs
                .depth
                .as_ref()
                .map(|d| resample(d, width, height, tw, th)),
            rgb: obs.rgb.as_ref().map(|d| resample(d, width, height, tw, th)),
            semantic: None,
            goal_mask: obs
                .goal_mask
                .as_ref()
                .map(|d| resample(d, width, height, tw, th)),
            gps: obs.gps,
            compass: obs.compass,
            objectgoal: obs.objectgoal,
        };
        let mut frame = Vec::with_capacity(p.net.frame_size());
        crate::tasks::encode_image(p, &resized, &mut frame);
        frame.extend_from_slice(extra_planes);
        let d = &self.policy.device;
        let inputs = Inputs::from_host(
            &p.net,
            d,
            frame,
            vector.to_vec(),
            vec![self.prev_action],
            vec![crate::tasks::category_index(category)],
            vec![if self.first { 0.0 } else { 1.0 }],
            1,
            1,
        );
        let state = Tensor::from_data(
            TensorData::new(self.state.clone(), [1, self.state.len()]),
            d,
        );
        let out = self.policy.model.forward(inputs, state);
        let logits = floats(out.logits.into_data());
        self.state = floats(out.state.into_data());
        let (a, _) = crate::train::sample_action(&logits, &mut self.rng);
        self.first = false;
        self.prev_action = 1 + a as i64;
        a
    }
}

/// GPS and compass as the Explore, GoalReacher and E2E networks read them.
pub fn gps_compass(obs: &Observation) -> [f32; 4] {
    [obs.gps[0], obs.gps[1], obs.compass.cos(), obs.compass.sin()]
}

/// GPS and compass of `pose` re-zeroed at `origin` (a skill's hand-over),
/// in `gps_compass`'s layout: (forward, right, cos, sin).
pub fn gps_compass_from(pose: MapPose, origin: MapPose) -> [f32; 4] {
    let r = pose.relative_to(origin);
    [
        r.b as f32,
        r.a as f32,
        (r.theta as f32).cos(),
        (r.theta as f32).sin(),
    ]
}

/// The point goal `target` (start frame) as PointNav's network reads it.
pub fn point_goal(pose: MapPose, target: [f64; 2]) -> [f32; 3] {
    let (fwd, right) = pose.axes();
    let d = [target[0] - pose.a, target[1] - pose.b];
    let ahead = d[0] * fwd[0] + d[1] * fwd[1];
    let left = -(d[0] * right[0] + d[1] * right[1]);
    let phi = left.atan2(ahead);
    [ahead.hypot(left) as f32, phi.cos() as f32, phi.sin() as f32]
}

/// The E2E ObjectNav baseline: one trained policy from start to stop. A
/// map-reading one (`cpu-small-map`, agent `e2e-mapcrop`) keeps its own
/// map as the controller keeps its own (the same parameters, collision
/// marks from blocked forwards, the goal cells of its goal mask) and reads
/// its crop with the mapped goal cells on the goal plane.
pub struct E2eRl {
    runner: PolicyRunner,
    map: Option<AgentMap>,
    /// The last pose and action (a forward that did not move marks the way
    /// ahead blocked).
    last: Option<(MapPose, Action)>,
}

impl E2eRl {
    pub fn new(policy: Arc<LoadedPolicy>, seed: u64, episode: &str) -> E2eRl {
        let map = policy
            .preset
            .image
            .map
            .then(|| AgentMap::new(HlpoParams::default().map));
        E2eRl {
            runner: PolicyRunner::new(policy, seed, episode),
            map,
            last: None,
        }
    }
}

impl Agent for E2eRl {
    fn name(&self) -> &str {
        if self.map.is_some() {
            "e2e-mapcrop"
        } else {
            "e2e-rl"
        }
    }
    fn sensors(&self) -> SensorSuite {
        if self.map.is_some() {
            let size = self.runner.policy.input_size();
            trained_sensors_for(&[size], HlpoParams::default().map.stride.max(1))
        } else {
            trained_sensors()
        }
    }
    fn act(&mut self, env: &Env, obs: &Observation) -> Action {
        let v = gps_compass(obs);
        let pose = MapPose::from_obs(obs);
        let mut crop = Vec::new();
        if let Some(map) = &mut self.map {
            map.record_frame(obs, env.config.sensors.depth.as_ref(), self.last, pose);
            let net = &self.runner.policy.preset.net;
            crate::mapcrop::map_crop(
                map,
                pose,
                crate::mapcrop::CropGoal::MappedCells,
                net.width,
                net.height,
                &mut crop,
            );
        }
        let a = self.runner.act(
            obs,
            TRAINED_WIDTH,
            TRAINED_HEIGHT,
            &v,
            &crop,
            &env.episode.object_category,
        );
        self.last = Some((pose, a));
        a
    }
}

/// HLPO's skills as trained policies, behind the classical skills' trait.
/// Each call is an episode of the skill's training task begun where the
/// controller hands over: GPS and compass re-zeroed there, the recurrent
/// state zeroed, the training episode's length as the budget, and a way
/// to hand control back (PointNav: arrived, the budget spent, or its third
/// stop short of the room, each stop short restarting it; Explore:
/// the budget, its stop, or the room left; GoalReacher: the budget spent,
/// no mapped goal left, or its third stop short). GoalReacher's stop is the
/// episode's when the map has a goal cell within `REACHER_STOP_WITHIN`
/// that is in view (`reacher_stop`); otherwise it is a stop short
/// (restarted where it stopped, as PointNav's).
pub struct RlSkill {
    kind: Skill,
    runner: PolicyRunner,
    /// PointNav's landmark and Explore's room (start frame).
    room: Option<StartFrameRoom>,
    /// Where the call began (its GPS/compass origin).
    origin: Option<MapPose>,
    steps: usize,
    /// PointNav's stops short of the room so far.
    stopped_short: usize,
    /// Explore's consecutive steps outside its room.
    outside: usize,
}

/// PointNav's and GoalReacher's stops short before the call fails (each
/// one restarts the policy where it stopped).
const STOPS_SHORT: usize = 3;
/// GoalReacher's stop ends the episode only this close (m) to a mapped
/// goal cell: habitat's view points lie within about 1 m of the object
/// (the classical reacher stops within `stop_radius`, 0.6 m), and with
/// that cell in view (`Shared::goal_in_view`).
pub const REACHER_STOP_WITHIN: f64 = 1.0;
/// Explore's steps outside its room (beyond `area_radius` of an outline-less
/// centre) before the call ends: a room left is not explored.
const OUTSIDE_STEPS: usize = 5;

impl RlSkill {
    pub fn new(
        policy: Arc<LoadedPolicy>,
        room: Option<StartFrameRoom>,
        seed: u64,
        episode: &str,
    ) -> RlSkill {
        RlSkill {
            kind: policy.skill(),
            runner: PolicyRunner::new(policy, seed, episode),
            room,
            origin: None,
            steps: 0,
            stopped_short: 0,
            outside: 0,
        }
    }

    /// The crop of the controller's map a `cpu-small-map` network reads
    /// (empty for the others), with `goal` on its goal plane.
    fn map_crop(&self, s: &Shared, pose: MapPose, goal: crate::mapcrop::CropGoal) -> Vec<f32> {
        let p = &self.runner.policy.preset;
        let mut crop = Vec::new();
        if p.image.map {
            crate::mapcrop::map_crop(&s.map, pose, goal, p.net.width, p.net.height, &mut crop);
        }
        crop
    }

    /// The call's budget: its training episode's length.
    fn budget(&self) -> usize {
        let task = &self.runner.policy.task;
        match self.kind {
            Skill::Explore => task.explore_budget,
            _ => task.max_steps,
        }
    }
}

/// GoalReacher's answer to its policy's stop at `pose`, counting the stops
/// short in `stopped_short`: the episode's stop within
/// `REACHER_STOP_WITHIN` of a mapped goal cell in view; else `None` (the
/// caller restarts the policy), or at the `STOPS_SHORT`th the call handed
/// back with that goal dropped (like the budget: a goal it cannot get to,
/// or the controller would hand it straight back).
fn reacher_stop(s: &mut Shared, pose: MapPose, stopped_short: &mut usize) -> Option<SkillStep> {
    let Some((d, c)) = s.nearest_goal(pose.at()) else {
        return Some(SkillStep::Done(Outcome::GoalLost));
    };
    // In view as the classical reacher means it.
    let q = s.map.centre(c);
    if d <= REACHER_STOP_WITHIN && s.goal_in_view(q) {
        s.decide(format!("goal reacher stop, {d:.2} m from the mapped goal"));
        return Some(SkillStep::Act(Action::Stop));
    }
    *stopped_short += 1;
    if *stopped_short >= STOPS_SHORT {
        s.drop_goal_near(q, 1.5);
        return Some(SkillStep::Done(Outcome::Failed(format!(
            "stopped short {d:.2} m from the mapped goal"
        ))));
    }
    let why = if d <= REACHER_STOP_WITHIN {
        ", not in view"
    } else {
        ""
    };
    s.decide(format!(
        "goal reacher stopped {d:.2} m from the mapped goal{why}: restarted"
    ));
    None
}

impl agents::skills::Skill for RlSkill {
    fn name(&self) -> &'static str {
        match self.kind {
            Skill::PointNav => "pointnav-rl",
            Skill::Explore => "explore-rl",
            Skill::Reacher => "goal_reacher-rl",
            Skill::E2e => "e2e-rl",
        }
    }

    fn trained(&self) -> bool {
        true
    }

    fn step(&mut self, s: &mut Shared, input: &SkillInput) -> SkillStep {
        let pose = input.pose;
        let obs = input.obs;
        let category = input.env.episode.object_category.clone();
        let origin = *self.origin.get_or_insert(pose);
        // Arrival before the budget: a PointNav that arrives on its last
        // step has arrived.
        if let (Skill::PointNav, Some(room)) = (self.kind, &self.room) {
            if agents::skills::in_room(room, pose.at(), s.params.arrive) {
                return SkillStep::Done(Outcome::Arrived);
            }
        }
        if self.steps >= self.budget() {
            if self.kind == Skill::Reacher {
                // Not reached in a training episode's length: the goal is
                // taken for false or unreachable, or the controller would
                // hand it straight back.
                if let Some((_, c)) = s.nearest_goal(pose.at()) {
                    let q = s.map.centre(c);
                    s.drop_goal_near(q, 1.5);
                }
                return SkillStep::Done(Outcome::Failed("goal not reached in budget".into()));
            }
            return SkillStep::Done(match self.kind {
                Skill::Explore => Outcome::Explored,
                _ => Outcome::Failed("not reached in budget".into()),
            });
        }
        match self.kind {
            Skill::PointNav => {
                let Some(room) = &self.room else {
                    return SkillStep::Done(Outcome::Failed("no landmark".into()));
                };
                self.steps += 1;
                let v = point_goal(pose, room.center);
                let crop = self.map_crop(s, pose, crate::mapcrop::CropGoal::Point(v));
                match self
                    .runner
                    .act(obs, TRAINED_WIDTH, TRAINED_HEIGHT, &v, &crop, &category)
                {
                    // The policy's stop ends the skill, not the episode.
                    Action::Stop
                        if agents::skills::in_room(room, pose.at(), s.params.arrive + 0.5) =>
                    {
                        SkillStep::Done(Outcome::Arrived)
                    }
                    Action::Stop => {
                        self.stopped_short += 1;
                        if self.stopped_short >= STOPS_SHORT {
                            return SkillStep::Done(Outcome::Failed("stopped short".into()));
                        }
                        // A fresh try from here, after a look aside.
                        s.decide("pointnav stopped short of the room: restarted".into());
                        self.runner.restart();
                        SkillStep::Act(Action::TurnLeft)
                    }
                    a => SkillStep::Act(a),
                }
            }
            Skill::Explore => {
                if let Some(room) = &self.room {
                    if agents::skills::in_area(room, pose.at(), s.params.area_radius) {
                        self.outside = 0;
                    } else {
                        self.outside += 1;
                        if self.outside >= OUTSIDE_STEPS {
                            s.decide("explore left its room".into());
                            return SkillStep::Done(Outcome::Explored);
                        }
                    }
                }
                self.steps += 1;
                let v = gps_compass_from(pose, origin);
                let crop = self.map_crop(s, pose, crate::mapcrop::CropGoal::Nothing);
                match self
                    .runner
                    .act(obs, TRAINED_WIDTH, TRAINED_HEIGHT, &v, &crop, &category)
                {
                    Action::Stop => SkillStep::Done(Outcome::Explored),
                    a => SkillStep::Act(a),
                }
            }
            Skill::Reacher => {
                if s.map.goal.is_empty() {
                    return SkillStep::Done(Outcome::GoalLost);
                }
                self.steps += 1;
                let v = gps_compass_from(pose, origin);
                let crop = self.map_crop(s, pose, crate::mapcrop::CropGoal::MappedCells);
                let a = self
                    .runner
                    .act(obs, TRAINED_WIDTH, TRAINED_HEIGHT, &v, &crop, &category);
                if a != Action::Stop {
                    return SkillStep::Act(a);
                }
                if let Some(done) = reacher_stop(s, pose, &mut self.stopped_short) {
                    return done;
                }
                // A fresh try from here (GPS re-zeroed), after a look aside.
                self.origin = Some(pose);
                self.runner.restart();
                SkillStep::Act(Action::TurnLeft)
            }
            Skill::E2e => SkillStep::Act(self.runner.act(
                obs,
                TRAINED_WIDTH,
                TRAINED_HEIGHT,
                &gps_compass(obs),
                &[],
                &category,
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agents::skills::HlpoParams;

    const ORIGIN: MapPose = MapPose {
        a: 0.0,
        b: 0.0,
        theta: 0.0,
    };

    /// A shared state whose map has one goal cell, at `at`, and this
    /// frame's goal pixels at `seen`.
    fn goal_at(at: [f64; 2], seen: &[[f64; 2]]) -> (Shared, f64) {
        let mut s = Shared::new(HlpoParams::default());
        let c = s.map.cell_of(at).expect("on the map");
        s.map.goal = vec![c];
        s.map.frame_goal_points = seen.to_vec();
        let q = s.map.centre(c);
        (s, q[0].hypot(q[1]))
    }

    #[test]
    fn a_reacher_stop_near_a_mapped_goal_in_view_is_the_episodes() {
        // 0.85 m away, goal pixels 0.5 m from it in this frame.
        let (mut s, d) = goal_at([0.3, 0.8], &[[0.3, 1.3]]);
        assert!(d <= REACHER_STOP_WITHIN, "{d}");
        let mut short = 0;
        let step = reacher_stop(&mut s, ORIGIN, &mut short);
        assert!(matches!(step, Some(SkillStep::Act(Action::Stop))));
        assert_eq!(short, 0);
        assert_eq!(s.map.goal.len(), 1);
        assert!(
            s.log[0].contains(&format!("{d:.2} m from the mapped goal")),
            "{:?}",
            s.log
        );
    }

    #[test]
    fn a_reacher_stop_near_a_mapped_goal_out_of_view_is_a_stop_short() {
        // The same goal, but this frame's goal pixels 1 m from it.
        let (mut s, d) = goal_at([0.3, 0.8], &[[1.3, 0.8]]);
        let mut short = 0;
        assert!(reacher_stop(&mut s, ORIGIN, &mut short).is_none());
        assert_eq!(short, 1);
        let want = format!("stopped {d:.2} m from the mapped goal, not in view: restarted");
        assert!(s.log[0].ends_with(&want), "{:?}", s.log);
    }

    #[test]
    fn a_reacher_stop_far_from_mapped_goals_restarts_then_hands_back() {
        let (mut s, d) = goal_at([0.0, 3.0], &[[0.0, 3.0]]);
        assert!((d - 3.0).abs() < 0.1, "{d}");
        let mut short = 0;
        // Twice a restart (the caller's), logged with the distance.
        for k in 1..STOPS_SHORT {
            assert!(reacher_stop(&mut s, ORIGIN, &mut short).is_none());
            assert_eq!(short, k);
            assert!(s
                .log
                .last()
                .unwrap()
                .ends_with("from the mapped goal: restarted"));
        }
        // The third: the call fails and that goal is forgotten.
        match reacher_stop(&mut s, ORIGIN, &mut short) {
            Some(SkillStep::Done(Outcome::Failed(why))) => {
                assert!(why.starts_with("stopped short"), "{why}")
            }
            _ => panic!("the third stop short must hand back"),
        }
        assert!(s.map.goal.is_empty());
        // No goal left at all: lost.
        let mut short = 0;
        assert!(matches!(
            reacher_stop(&mut s, ORIGIN, &mut short),
            Some(SkillStep::Done(Outcome::GoalLost))
        ));
    }
}
