//! The HLPO agent with classical skills (the paper's Algorithm 1) and the
//! "Planning" baseline: the controller that switches between the skills
//! of `skills` (one trait, one shared map).
//!
//! Global policy: the episode's landmarks (room centres with types) ranked
//! by P(room type | goal category) from `room_stats.json` divided by the
//! distance to the room (Euclidean in the start frame; `max(d, 0.5 m)`),
//! rooms already explored skipped. Without a statistic every type counts
//! the same and the nearest room goes first.
//!
//! Algorithm 1: look around; choose a landmark; PointNav (on the agent's
//! own map for HLPO(Plan), on the given navigability map for HLPO(Map))
//! until inside its outline or within `arrive` of its centre; Explore the
//! room (frontiers inside its outline, or within `area_radius` of the
//! centre) until none is left or the budget is spent, the semantic check
//! every step; GoalReacher as soon as the goal category has been seen in
//! two frames (per 20 cm block); the next landmark when a room is explored
//! without success. Beyond the paper: a goal seen only inside (or at the
//! walls of) landmarks whose type rarely holds the category
//! (`HlpoParams::implausible_share`) waits until every landmark is
//! explored. The Planning baseline skips the landmarks: frontier
//! exploration over the whole map, then GoalReacher. Every decision is
//! logged (`Agent::decisions`).

use crate::agent::{trained_sensors_for, Agent, Policies};
use crate::mapping::MapPose;
use crate::skills::{
    Explore, GoalReacher, HlpoParams, Outcome, PointNav, Shared, Skill, SkillInput, SkillStep,
};
use scene::room_stats::RoomStats;
use sim::env::{Action, Env, StartFrameRoom};
use sim::sensors::{Observation, SensorSuite};
use std::sync::Arc;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// HLPO(Plan): PointNav plans on the map the agent builds.
    Plan,
    /// HLPO(Map): PointNav plans on the given navigability map.
    Map,
    /// The paper's Planning baseline: no landmarks.
    Planning,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Start,
    Spin(usize),
    PointNav(usize),
    Explore(usize),
    /// Frontier exploration anywhere (Planning, or no room left).
    Global,
    Reach,
}

pub struct Hlpo {
    name: String,
    variant: Variant,
    stats: Option<Arc<RoomStats>>,
    shared: Shared,
    phase: Phase,
    /// The running skill of `phase` (none while starting or spinning).
    skill: Option<Box<dyn Skill>>,
    /// Where the goal reacher returns to when its goals prove false.
    resume: Phase,
    category: String,
    rooms: Vec<StartFrameRoom>,
    explored: Vec<bool>,
    last: Option<(MapPose, Action)>,
    collisions: usize,
    /// Trained skills (the `hlpo` and `2rl` agents), by skill name, with
    /// the seed and episode their sampling is keyed by.
    policies: Option<(Policies, u64, String)>,
    /// Trained skill calls so far: each call's sampling is keyed by its
    /// index too, so two calls of one skill draw different streams.
    trained_calls: usize,
    /// Goal cells seen only in landmarks that rarely hold the category,
    /// kept off the map until the landmarks are done.
    deferred: Vec<usize>,
    /// Set once no landmark is left (frontier exploration): goals wait no
    /// longer.
    landmarks_done: bool,
    /// Landmarks whose deferral has been logged.
    deferral_logged: Vec<bool>,
    /// Landmarks whose type holds the category in fewer than
    /// `implausible_share` of the statistic's rooms, with that share:
    /// judged once, when the landmarks are loaded.
    implausible: Vec<(usize, f64)>,
}

impl Hlpo {
    pub fn new(variant: Variant, stats: Option<Arc<RoomStats>>, params: HlpoParams) -> Hlpo {
        let name = match variant {
            Variant::Plan => "hlpo-plan",
            Variant::Map => "hlpo-map",
            Variant::Planning => "planning",
        };
        Hlpo {
            name: name.into(),
            variant,
            stats,
            shared: Shared::new(params),
            phase: Phase::Start,
            skill: None,
            resume: Phase::Global,
            category: String::new(),
            rooms: Vec::new(),
            explored: Vec::new(),
            last: None,
            collisions: 0,
            policies: None,
            trained_calls: 0,
            deferred: Vec::new(),
            landmarks_done: false,
            deferral_logged: Vec::new(),
            implausible: Vec::new(),
        }
    }

    /// Runs the trained skills in `policies` in place of the classical
    /// ones (those missing stay classical).
    pub fn use_policies(&mut self, name: &str, policies: Policies, seed: u64, episode: &str) {
        self.name = name.into();
        self.policies = Some((policies, seed, episode.into()));
    }

    fn trained(&mut self, skill: &str, room: Option<StartFrameRoom>) -> Option<Box<dyn Skill>> {
        let (p, seed, episode) = self.policies.as_ref()?;
        let policy = p.get(skill)?.clone();
        let key = format!("{episode}/call-{}", self.trained_calls);
        self.trained_calls += 1;
        Some(policy.into_skill(room, *seed, &key))
    }

    /// The cameras these agents read (also what a test sets up).
    pub fn sensors_for_test(&self) -> SensorSuite {
        Agent::sensors(self)
    }

    fn decide(&mut self, text: String) {
        self.shared.decide(text);
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.shared.forget_plan();
        if phase == Phase::Global && !self.landmarks_done {
            self.landmarks_done = true;
            if !self.deferred.is_empty() {
                self.decide(format!(
                    "landmarks done: {} deferred goal cells back on the map",
                    self.deferred.len()
                ));
                self.shared.map.goal.append(&mut self.deferred);
            }
        }
        let trained = match phase {
            Phase::PointNav(k) => self.trained("pointnav", Some(self.rooms[k].clone())),
            Phase::Explore(k) => self.trained("explore", Some(self.rooms[k].clone())),
            Phase::Global => self.trained("explore", None),
            Phase::Reach => self.trained("reacher", None),
            Phase::Start | Phase::Spin(_) => None,
        };
        if trained.is_some() {
            self.skill = trained;
            return;
        }
        self.skill = match phase {
            Phase::Start | Phase::Spin(_) => None,
            Phase::PointNav(k) => Some(Box::new(PointNav::new(
                self.rooms[k].clone(),
                self.variant == Variant::Map,
            ))),
            Phase::Explore(k) => Some(Box::new(Explore::room(self.rooms[k].clone()))),
            Phase::Global => Some(Box::new(Explore::everywhere())),
            Phase::Reach => Some(Box::new(GoalReacher::new(&self.category))),
        };
    }

    /// P(type | category) for ranking; uniform without a statistic or for
    /// a type it does not know.
    fn p_type(&self, room_type: &str, category: &str) -> f64 {
        let Some(s) = &self.stats else { return 1.0 };
        let (Some(t), Some(c)) = (
            s.room_types.iter().position(|x| x == room_type),
            s.categories.iter().position(|x| x == category),
        ) else {
            return 1.0 / s.room_types.len().max(1) as f64;
        };
        s.p_room_given_category[t][c]
    }

    /// The episode's landmarks (start frame), none explored yet, and which
    /// of them rarely hold the goal category (`category` is known by now).
    fn load_landmarks(&mut self, rooms: Vec<StartFrameRoom>) {
        self.explored = vec![false; rooms.len()];
        self.rooms = rooms;
        self.implausible.clear();
        let threshold = self.shared.params.implausible_share;
        let Some(stats) = &self.stats else {
            return;
        };
        if threshold <= 0.0
            || stats.rooms_holding(&self.category) < crate::skills::MIN_ROOMS_HOLDING
        {
            return;
        }
        for (k, r) in self.rooms.iter().enumerate() {
            if let Some(share) = stats.presence_share(&r.room_type, &self.category) {
                if share < threshold {
                    self.implausible.push((k, share));
                }
            }
        }
    }

    /// Moves the map's goal cells that lie only in landmarks of a type
    /// that rarely holds the goal category (a cell outside every landmark:
    /// only beside such landmarks, `BESIDE_ROOM`) into `deferred`, until
    /// every landmark has been explored (a category the statistic has seen in
    /// too few rooms, `MIN_ROOMS_HOLDING`, is never judged). A segmenter's confusions fall in any
    /// room; true goals mostly where the statistic puts them, and one in
    /// a mistyped room is still reached after the landmarks.
    fn defer_implausible_goals(&mut self) {
        if self.landmarks_done || self.implausible.is_empty() {
            return;
        }
        let implausible = &self.implausible;
        let radius = self.shared.params.area_radius;
        let map = &self.shared.map;
        let mut keep = Vec::with_capacity(map.goal.len());
        let mut wait = Vec::new();
        for &c in &map.goal {
            let q = map.centre(c);
            let rooms = &self.rooms;
            let mut holding: Vec<usize> = (0..rooms.len())
                .filter(|&k| crate::skills::in_area(&rooms[k], q, radius))
                .collect();
            if holding.is_empty() {
                let beside = crate::skills::BESIDE_ROOM;
                holding = (0..rooms.len())
                    .filter(|&k| crate::skills::beside_area(&rooms[k], q, radius, beside))
                    .collect();
            }
            let first = holding.first().copied();
            let only_implausible = first.is_some()
                && holding
                    .iter()
                    .all(|&k| implausible.iter().any(|&(i, _)| i == k));
            if only_implausible {
                wait.push((c, first.unwrap_or(0)));
            } else {
                keep.push(c);
            }
        }
        if wait.is_empty() {
            return;
        }
        self.shared.map.goal = keep;
        self.shared.invalidate_plan();
        self.deferral_logged.resize(self.rooms.len(), false);
        for (c, k) in wait {
            self.deferred.push(c);
            if !self.deferral_logged[k] {
                self.deferral_logged[k] = true;
                let share = self
                    .implausible
                    .iter()
                    .find(|&&(i, _)| i == k)
                    .map_or(0.0, |x| x.1);
                let r = &self.rooms[k];
                let text = format!(
                    "{} seen in landmark {} ({}, {share:.3} of such rooms hold one): deferred",
                    self.category, r.id, r.room_type
                );
                self.decide(text);
            }
        }
    }

    /// The global policy: the best unexplored room, else frontiers.
    fn choose_room(&mut self, pose: MapPose, category: &str) {
        let mut ranked: Vec<(f64, usize)> = (0..self.rooms.len())
            .filter(|&k| !self.explored[k])
            .map(|k| {
                let r = &self.rooms[k];
                let d = ((r.center[0] - pose.a).powi(2) + (r.center[1] - pose.b).powi(2)).sqrt();
                (
                    self.p_type(&r.room_type, category) / d.max(self.shared.params.min_distance),
                    k,
                )
            })
            .collect();
        ranked.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        match ranked.first() {
            Some(&(score, k)) => {
                let r = &self.rooms[k];
                let text = format!(
                    "landmark {} ({}) chosen, score {score:.3}; ranking {:?}",
                    r.id,
                    r.room_type,
                    ranked
                        .iter()
                        .map(|&(s, k)| (self.rooms[k].id, (s * 1000.0).round() / 1000.0))
                        .collect::<Vec<_>>()
                );
                self.decide(text);
                self.enter(Phase::PointNav(k));
            }
            None => {
                self.decide("no landmark left: frontier exploration".into());
                self.enter(Phase::Global);
            }
        }
    }

    /// The controller's answer to a finished skill: the next phase, or an
    /// action when the episode should end.
    fn after(&mut self, outcome: Outcome, pose: MapPose) -> Option<Action> {
        let category = self.category.clone();
        match (self.phase, outcome) {
            (Phase::PointNav(k), Outcome::Arrived) => {
                self.decide(format!("inside landmark {}: explore", self.rooms[k].id));
                self.enter(Phase::Explore(k));
            }
            (Phase::PointNav(k), Outcome::Failed(why))
            | (Phase::Explore(k), Outcome::Failed(why)) => {
                self.decide(format!("landmark {}: {why}", self.rooms[k].id));
                self.explored[k] = true;
                self.choose_room(pose, &category);
            }
            (Phase::Explore(k), _) => {
                self.decide(format!("landmark {} explored", self.rooms[k].id));
                self.explored[k] = true;
                self.choose_room(pose, &category);
            }
            (Phase::Global, Outcome::Failed(why)) => {
                self.decide(format!("{why}: stop"));
                return Some(Action::Stop);
            }
            (Phase::Global, Outcome::Explored) => {
                // A trained Explore's call ends at its training budget (or
                // its stop), not when the map is explored: a new call while
                // frontiers are left (the classical one ends with none).
                let sh = &self.shared;
                if sh.map.has_frontier(&|p| sh.frontier_open(None, p)) {
                    self.decide("explore call over, frontiers left: explore again".into());
                    self.enter(Phase::Global);
                } else {
                    self.decide("nothing left to explore: stop".into());
                    return Some(Action::Stop);
                }
            }
            (Phase::Global, _) => {
                self.decide("nothing left to explore: stop".into());
                return Some(Action::Stop);
            }
            (Phase::Reach, outcome) => {
                if let Outcome::Failed(why) = outcome {
                    self.decide(format!("goal reacher: {why}"));
                }
                self.enter(self.resume)
            }
            (_, _) => self.enter(Phase::Global),
        }
        None
    }

    fn decide_action(&mut self, env: &Env, obs: &Observation, pose: MapPose, turn: f64) -> Action {
        let category = self.category.clone();
        for _ in 0..4 {
            if self.phase != Phase::Reach && !self.shared.map.goal.is_empty() {
                self.decide(format!("{category} seen: goal reacher"));
                self.resume = if matches!(self.phase, Phase::Start | Phase::Spin(_)) {
                    Phase::Start
                } else {
                    self.phase
                };
                self.enter(Phase::Reach);
            }
            match self.phase {
                Phase::Start => {
                    // The landmarks were loaded at the first step (`act`).
                    if self.variant != Variant::Planning {
                        self.decide(format!("{} landmarks", self.rooms.len()));
                    }
                    let turns = if self.shared.params.spin {
                        (std::f64::consts::TAU / turn).round() as usize
                    } else {
                        0
                    };
                    self.enter(Phase::Spin(turns));
                }
                Phase::Spin(0) => {
                    if self.variant == Variant::Planning {
                        self.enter(Phase::Global);
                    } else {
                        self.choose_room(pose, &category);
                    }
                }
                Phase::Spin(k) => {
                    self.phase = Phase::Spin(k - 1);
                    return Action::TurnLeft;
                }
                _ => {
                    let input = SkillInput {
                        env,
                        pose,
                        turn,
                        obs,
                    };
                    let Some(skill) = self.skill.as_mut() else {
                        self.enter(Phase::Global);
                        continue;
                    };
                    match skill.step(&mut self.shared, &input) {
                        SkillStep::Act(a) => return a,
                        SkillStep::Done(o) => {
                            if let Some(a) = self.after(o, pose) {
                                return a;
                            }
                        }
                    }
                }
            }
        }
        // Phases settled nothing in a few hops: look around.
        Action::TurnLeft
    }
}

impl Agent for Hlpo {
    fn name(&self) -> &str {
        &self.name
    }

    fn sensors(&self) -> SensorSuite {
        // The map reads every `stride`-th depth and goal-mask pixel, the
        // trained skills their own resample of the frame: only those are
        // rendered (the same pixels a full frame gives them).
        let stride = self.shared.params.map.stride.max(1);
        match &self.policies {
            Some((policies, _, _)) => {
                let mut sizes: Vec<[usize; 2]> =
                    policies.values().map(|p| p.input_size()).collect();
                sizes.sort_unstable();
                sizes.dedup();
                trained_sensors_for(&sizes, stride)
            }
            None => {
                let mut s = SensorSuite::objectnav(128, 96, 0.88);
                s.rgb = None;
                for cam in s.cameras_mut() {
                    cam.stride = stride;
                }
                s
            }
        }
    }

    fn decisions(&mut self) -> Vec<String> {
        std::mem::take(&mut self.shared.log)
    }

    fn act(&mut self, env: &Env, obs: &Observation) -> Action {
        let pose = MapPose::from_obs(obs);
        if self.category.is_empty() {
            self.category = env.episode.object_category.clone();
            // Known before the first frame's goals are judged.
            if self.variant != Variant::Planning {
                self.load_landmarks(env.landmarks_in_start_frame());
            }
        }
        let turn = env.config.turn_deg.to_radians();
        let mut collided = false;
        let depth = env.config.sensors.depth.as_ref();
        if self
            .shared
            .map
            .record_frame(obs, depth, self.last, pose)
            .is_some()
        {
            self.shared.invalidate_plan();
            collided = true;
            self.collisions += 1;
        }
        self.shared.note_position(pose);
        self.defer_implausible_goals();
        let mut action = self.decide_action(env, obs, pose, turn);
        // A trained skill chose its action seeing the collision (its
        // network read the last action and the frame); only the classical
        // skills get the override.
        let trained = self
            .skill
            .as_ref()
            .is_some_and(|s| s.name().ends_with("-rl"));
        if collided && action == Action::MoveForward && !trained {
            // Not the same step into the same wall: turn first (sides
            // alternate so a corner is left either way).
            action = crate::skills::turn_after_bump(self.collisions);
        }
        self.last = Some((pose, action));
        self.shared.steps += 1;
        action
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::{Agent as AgentTrait, TrainedPolicy};
    use std::sync::Mutex;

    /// A stand-in policy that records the sampling key of each call.
    struct KeyRecorder(Mutex<Vec<String>>);

    impl TrainedPolicy for KeyRecorder {
        fn into_skill(
            self: Arc<Self>,
            _room: Option<StartFrameRoom>,
            seed: u64,
            episode: &str,
        ) -> Box<dyn Skill> {
            self.0.lock().unwrap().push(format!("{seed}:{episode}"));
            Box::new(Explore::everywhere())
        }
        fn into_agent(self: Arc<Self>, _: u64, _: &str) -> Box<dyn AgentTrait> {
            unreachable!("not an E2E policy")
        }
        fn input_size(&self) -> [usize; 2] {
            [32, 24]
        }
    }

    #[test]
    fn each_trained_skill_call_draws_its_own_sampling_stream() {
        let recorder = Arc::new(KeyRecorder(Mutex::new(Vec::new())));
        let mut policies = Policies::new();
        policies.insert("explore".into(), recorder.clone());
        policies.insert("reacher".into(), recorder.clone());
        let mut h = Hlpo::new(Variant::Planning, None, HlpoParams::default());
        h.use_policies("2rl", policies, 7, "ep3");
        h.enter(Phase::Global);
        h.enter(Phase::Reach);
        h.enter(Phase::Global);
        // The same skill called twice in one episode: two keys.
        assert_eq!(
            *recorder.0.lock().unwrap(),
            ["7:ep3/call-0", "7:ep3/call-1", "7:ep3/call-2"]
        );
    }

    fn room(id: u32, t: &str, center: [f64; 2]) -> StartFrameRoom {
        StartFrameRoom {
            id,
            room_type: t.into(),
            center,
            polygon: Vec::new(),
        }
    }

    #[test]
    fn landmarks_rank_by_probability_over_distance_by_hand() {
        // Three beds seen in bedrooms, none in kitchens; α = 1 over two
        // types: P(bedroom | bed) = 4/5, P(kitchen | bed) = 1/5.
        let stats = RoomStats::from_rooms(
            &["bedroom".into(), "kitchen".into()],
            &["bed".into()],
            [("bedroom", vec!["bed", "bed", "bed"]), ("kitchen", vec![])],
            1,
            1.0,
        );
        let mut h = Hlpo::new(Variant::Plan, Some(Arc::new(stats)), HlpoParams::default());
        let at = MapPose {
            a: 0.0,
            b: 0.0,
            theta: 0.0,
        };
        // Bedroom 8 m away: 0.8 / 8 = 0.1 < kitchen 1 m away: 0.2 / 1.
        h.rooms = vec![
            room(1, "bedroom", [0.0, 8.0]),
            room(2, "kitchen", [1.0, 0.0]),
        ];
        h.explored = vec![false; 2];
        h.choose_room(at, "bed");
        assert_eq!(h.phase, Phase::PointNav(1), "{:?}", h.shared.log);
        assert!(
            h.shared.log[0].contains("score 0.200"),
            "{:?}",
            h.shared.log
        );
        // Bedroom 2 m away: 0.4 beats the kitchen.
        h.rooms[0].center = [0.0, 2.0];
        h.choose_room(at, "bed");
        assert_eq!(h.phase, Phase::PointNav(0));
        // Explored rooms are skipped; with none left, frontiers.
        h.explored = vec![true, false];
        h.choose_room(at, "bed");
        assert_eq!(h.phase, Phase::PointNav(1));
        h.explored = vec![true, true];
        h.choose_room(at, "bed");
        assert_eq!(h.phase, Phase::Global);
        // Without a statistic the nearest room goes first; a type the
        // statistic does not know counts 1/types.
        let mut plain = Hlpo::new(Variant::Plan, None, HlpoParams::default());
        plain.rooms = vec![
            room(1, "bedroom", [0.0, 8.0]),
            room(2, "garage", [0.0, 3.0]),
        ];
        plain.explored = vec![false; 2];
        plain.choose_room(at, "bed");
        assert_eq!(plain.phase, Phase::PointNav(1));
        assert!((h.p_type("garage", "bed") - 0.5).abs() < 1e-12);
    }

    #[test]
    fn goals_in_rooms_that_rarely_hold_them_wait_for_the_landmarks() {
        // Twelve of twelve bedrooms hold a bed, none of 30 kitchens:
        // shares (12 + 1) / (12 + 2) = 0.93 and (0 + 1) / (30 + 2) = 0.031
        // < 0.05; 12 rooms hold one, enough to judge by.
        let statistic = |bedrooms: usize| {
            let mut rooms = vec![("bedroom", vec!["bed"]); bedrooms];
            rooms.extend(vec![("kitchen", vec![]); 30]);
            Arc::new(RoomStats::from_rooms(
                &["bedroom".into(), "kitchen".into()],
                &["bed".into()],
                rooms,
                1,
                1.0,
            ))
        };
        let mut h = Hlpo::new(Variant::Plan, Some(statistic(12)), HlpoParams::default());
        h.category = "bed".into();
        h.load_landmarks(vec![
            room(1, "bedroom", [0.0, 8.0]),
            room(2, "kitchen", [8.0, 0.0]),
        ]);
        assert_eq!(h.explored, vec![false; 2]);
        let cell = |h: &Hlpo, p: [f64; 2]| h.shared.map.cell_of(p).unwrap();
        let (in_bedroom, in_kitchen, in_neither) = (
            cell(&h, [0.5, 8.0]),
            cell(&h, [8.0, 1.0]),
            cell(&h, [-8.0, -8.0]),
        );
        h.shared.map.goal = vec![in_kitchen, in_bedroom, in_neither];
        h.defer_implausible_goals();
        assert_eq!(h.shared.map.goal, vec![in_bedroom, in_neither]);
        assert_eq!(h.deferred, vec![in_kitchen]);
        assert!(
            h.shared
                .log
                .iter()
                .any(|l| l.contains("landmark 2 (kitchen, 0.031")),
            "{:?}",
            h.shared.log
        );
        // Once no landmark is left the goal is back and stays.
        h.enter(Phase::Global);
        assert_eq!(h.shared.map.goal, vec![in_bedroom, in_neither, in_kitchen]);
        h.defer_implausible_goals();
        assert_eq!(h.shared.map.goal.len(), 3);
        assert!(h.deferred.is_empty());
        // A threshold of 0 never defers.
        let mut off = Hlpo::new(
            Variant::Plan,
            h.stats.clone(),
            HlpoParams {
                implausible_share: 0.0,
                ..HlpoParams::default()
            },
        );
        off.category = "bed".into();
        off.load_landmarks(h.rooms.clone());
        off.shared.map.goal = vec![in_kitchen];
        off.defer_implausible_goals();
        assert_eq!(off.shared.map.goal, vec![in_kitchen]);
        // Beds in only 3 rooms of the statistic: too few to judge by.
        let mut unsure = Hlpo::new(Variant::Plan, Some(statistic(3)), HlpoParams::default());
        unsure.category = "bed".into();
        unsure.load_landmarks(h.rooms.clone());
        unsure.shared.map.goal = vec![in_kitchen];
        unsure.defer_implausible_goals();
        assert_eq!(unsure.shared.map.goal, vec![in_kitchen]);
        // Outlines: a kitchen x 0..4 and a bedroom x 4.4..8 (z 0..4, a
        // 0.4 m wall between). A cell 0.3 m beyond the kitchen's outer wall
        // belongs to the kitchen alone and waits; one in the wall between
        // (0.2 m from each) is beside the bedroom too and stays, as does
        // one 1 m out.
        let square = |x0: f64, x1: f64| vec![[x0, 0.0], [x1, 0.0], [x1, 4.0], [x0, 4.0]];
        let mut walls = Hlpo::new(Variant::Plan, h.stats.clone(), HlpoParams::default());
        walls.category = "bed".into();
        walls.load_landmarks(vec![
            StartFrameRoom {
                polygon: square(0.0, 4.0),
                ..room(2, "kitchen", [2.0, 2.0])
            },
            StartFrameRoom {
                polygon: square(4.4, 8.0),
                ..room(1, "bedroom", [6.2, 2.0])
            },
        ]);
        let (beyond, between, far) = (
            cell(&walls, [-0.3, 2.0]),
            cell(&walls, [4.2, 2.0]),
            cell(&walls, [-1.0, 2.0]),
        );
        walls.shared.map.goal = vec![beyond, between, far];
        walls.defer_implausible_goals();
        assert_eq!(walls.deferred, vec![beyond]);
        assert_eq!(walls.shared.map.goal, vec![between, far]);
    }
}
