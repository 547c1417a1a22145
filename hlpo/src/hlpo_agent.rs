//! The HLPO agent with classical skills (the paper's Algorithm 1) and the
//! "Planning" baseline, on one shared map (`mapping`).
//!
//! Global policy: the episode's landmarks (room centres with types) ranked
//! by P(room type | goal category) from `room_stats.json` divided by the
//! distance to the room (Euclidean in the start frame; `max(d, 0.5 m)`),
//! rooms already explored skipped. Without a statistic every type counts
//! the same and the nearest room goes first.
//!
//! Skills: PointNav to the chosen room (FMM on the agent's own map for
//! HLPO(Plan), on the given navigability map for HLPO(Map)) until inside
//! its outline or within `arrive` of its centre; Explore the room
//! (frontiers inside its outline, or within `area_radius` of the centre)
//! until none is left or the budget is spent; GoalReacher as soon as the
//! goal category has been seen in two frames (per 20 cm block): plan to
//! the nearest goal cell, stop within `stop_radius` of it with this
//! frame's goal pixels near it (a goal not in view from there twice is
//! dropped as a false detection). All moves go through `Follower` on the
//! plan's field. The Planning baseline skips the landmarks: frontier
//! exploration over the whole map, then GoalReacher. Every decision is
//! logged (`Agent::decisions`).

use crate::agents::{Agent, Follower, Terrain};
use crate::mapping::{face, follow, AgentMap, MapParams, MapPose, Plan, PlanField};
use crate::sensors::{Observation, SensorSuite};
use crate::sim::{Action, Env, StartFrameRoom};
use landmarks::room_stats::RoomStats;
use std::sync::Arc;

/// Frontiers this close (m) to where the agent has stood count as seen.
const REACHED: f64 = 0.5;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// HLPO(Plan): PointNav plans on the map the agent builds.
    Plan,
    /// HLPO(Map): PointNav plans on the given navigability map.
    Map,
    /// The paper's Planning baseline: no landmarks.
    Planning,
}

#[derive(Clone, Debug)]
pub struct HlpoParams {
    /// Look around (a full turn) at the start.
    pub spin: bool,
    /// PointNav is done within this of the room's centre (m).
    pub arrive: f64,
    /// Explore's area around a room centre when it has no outline (m).
    pub area_radius: f64,
    pub pointnav_budget: usize,
    pub explore_budget: usize,
    /// GoalReacher stops within this of a goal cell (m).
    pub stop_radius: f64,
    /// Replan at least every this many steps.
    pub replan_every: usize,
    /// Nearest distance the ranking divides by (m).
    pub min_distance: f64,
    pub map: MapParams,
}

impl Default for HlpoParams {
    fn default() -> Self {
        HlpoParams {
            spin: true,
            arrive: 1.0,
            area_radius: 3.0,
            pointnav_budget: 150,
            explore_budget: 120,
            stop_radius: 0.6,
            replan_every: 3,
            min_distance: 0.5,
            map: MapParams::default(),
        }
    }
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
    params: HlpoParams,
    map: AgentMap,
    phase: Phase,
    /// Where the goal reacher returns to when a goal proves false.
    resume: Phase,
    rooms: Vec<StartFrameRoom>,
    explored: Vec<bool>,
    phase_steps: usize,
    steps: usize,
    last: Option<(MapPose, Action)>,
    plan: Option<(Plan, Phase, usize)>,
    unseen_at_goal: usize,
    collisions: usize,
    /// Where the agent has been (frontiers within `REACHED` are done).
    reached: Vec<[f64; 2]>,
    /// HLPO(Map): geodesic field to each room centre on the given grid.
    fields: Vec<Option<Vec<f64>>>,
    follower: Follower,
    log: Vec<String>,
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
            map: AgentMap::new(params.map.clone()),
            params,
            phase: Phase::Start,
            resume: Phase::Global,
            rooms: Vec::new(),
            explored: Vec::new(),
            phase_steps: 0,
            steps: 0,
            last: None,
            plan: None,
            unseen_at_goal: 0,
            collisions: 0,
            reached: Vec::new(),
            fields: Vec::new(),
            follower: Follower::default(),
            log: Vec::new(),
        }
    }

    /// The cameras these agents read (also what a test sets up).
    pub fn sensors_for_test(&self) -> SensorSuite {
        Agent::sensors(self)
    }

    fn decide(&mut self, text: String) {
        self.log.push(format!("step {}: {text}", self.steps));
    }

    fn enter(&mut self, phase: Phase) {
        self.phase = phase;
        self.phase_steps = 0;
        self.plan = None;
        self.follower.reset();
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

    /// The global policy: the best unexplored room, or `None`.
    fn choose_room(&mut self, pose: MapPose, category: &str) {
        let mut ranked: Vec<(f64, usize)> = (0..self.rooms.len())
            .filter(|&k| !self.explored[k])
            .map(|k| {
                let r = &self.rooms[k];
                let d = ((r.center[0] - pose.a).powi(2) + (r.center[1] - pose.b).powi(2)).sqrt();
                (
                    self.p_type(&r.room_type, category) / d.max(self.params.min_distance),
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

    fn in_room(&self, k: usize, p: [f64; 2]) -> bool {
        let r = &self.rooms[k];
        let near = ((r.center[0] - p[0]).powi(2) + (r.center[1] - p[1]).powi(2)).sqrt()
            <= self.params.arrive;
        near || (r.polygon.len() >= 3 && landmarks::file::contains(&r.polygon, p))
    }

    fn in_area(&self, k: usize, p: [f64; 2]) -> bool {
        let r = &self.rooms[k];
        if r.polygon.len() >= 3 {
            landmarks::file::contains(&r.polygon, p)
        } else {
            ((r.center[0] - p[0]).powi(2) + (r.center[1] - p[1]).powi(2)).sqrt()
                <= self.params.area_radius
        }
    }

    /// A (cached) plan for the current phase towards `targets`.
    fn planned(
        &mut self,
        pose: MapPose,
        targets: &dyn Fn(&AgentMap) -> Vec<usize>,
    ) -> Option<Plan> {
        if let Some((p, phase, at)) = &self.plan {
            if *phase == self.phase && self.steps < at + self.params.replan_every {
                return Some(p.clone());
            }
        }
        let t = targets(&self.map);
        let p = match self.map.plan(pose.at(), &t) {
            Some(p) => p,
            // Collision marks may have sealed a doorway: forget them once.
            None if self.map.clear_bumps() => {
                self.decide("no plan: collision marks cleared".into());
                let t = targets(&self.map);
                self.map.plan(pose.at(), &t)?
            }
            None => return None,
        };
        self.plan = Some((p.clone(), self.phase, self.steps));
        self.follower.reset();
        Some(p)
    }

    /// The next move along a plan: `Follower` on the plan's own field and
    /// the map's passable cells (so the 30° headings get through
    /// doorways), else turn-and-go towards the plan's look-ahead point.
    fn drive(&mut self, plan: &Plan, pose: MapPose, turn: f64) -> Action {
        if let Some(f) = &plan.field {
            let terrain = OwnMap {
                field: f,
                step: 0.25,
            };
            // The start frame as the follower's (x, z): x = a, z = −b.
            if let Some(a) =
                self.follower
                    .step(&terrain, [pose.a, 0.0, -pose.b], pose.theta, turn, 0.05)
            {
                return a;
            }
        }
        follow(plan, pose, turn)
    }

    /// HLPO(Map)'s PointNav: down the given grid's geodesic field to room
    /// `k`'s centre with the given map's own moves (`Follower`). The agent
    /// places itself on the map from its GPS and compass and the episode's
    /// start pose (given with the map, as habitat's episode gives it).
    /// `None` once within `arrive` or when nothing gets closer.
    fn given_map_step(&mut self, env: &Env, k: usize, pose: MapPose, turn: f64) -> Option<Action> {
        let nav = &env.scene.nav;
        if self.fields.len() != self.rooms.len() {
            self.fields = vec![None; self.rooms.len()];
        }
        let e = &env.episode;
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            e.start_rotation[3],
            e.start_rotation[0],
            e.start_rotation[1],
            e.start_rotation[2],
        ));
        // start + b·forward + a·right of the start rotation.
        let to_world = |p: [f64; 2]| -> [f64; 3] {
            let w = q * nalgebra::Vector3::new(p[0], 0.0, -p[1]);
            [
                e.start_position[0] + w.x,
                e.start_position[1],
                e.start_position[2] + w.z,
            ]
        };
        if self.fields[k].is_none() {
            let c = to_world(self.rooms[k].center);
            self.fields[k] = Some(nav.geodesic(env.goal.level, &[c]));
        }
        let field = self.fields[k].as_ref()?;
        let terrain = GivenMap { env, field };
        let here = to_world(pose.at());
        let yaw = crate::sim::yaw_of(e.start_rotation) + pose.theta;
        self.follower
            .step(&terrain, here, yaw, turn, self.params.arrive)
    }
}

/// The agent's own map as the follower's terrain.
struct OwnMap<'a> {
    field: &'a PlanField,
    step: f64,
}

impl Terrain for OwnMap<'_> {
    fn forward_from(&self, p: [f64; 3], yaw: f64) -> Option<[f64; 3]> {
        let to = [
            p[0] - self.step * yaw.sin(),
            0.0,
            p[2] - self.step * yaw.cos(),
        ];
        self.field
            .clear([p[0], -p[2]], [to[0], -to[2]])
            .then_some(to)
    }
    fn distance(&self, p: [f64; 3]) -> f64 {
        self.field.distance([p[0], -p[2]])
    }
}

/// HLPO(Map)'s map: the scene's navigability grid (the agent's moves on
/// it) and a geodesic field to a room centre.
struct GivenMap<'a> {
    env: &'a Env,
    field: &'a [f64],
}

impl Terrain for GivenMap<'_> {
    fn forward_from(&self, p: [f64; 3], yaw: f64) -> Option<[f64; 3]> {
        self.env.forward_from(p, yaw)
    }
    fn distance(&self, p: [f64; 3]) -> f64 {
        crate::sim::field_at(&self.env.scene.nav, self.field, p)
    }
}

impl Agent for Hlpo {
    fn name(&self) -> &str {
        &self.name
    }

    fn sensors(&self) -> SensorSuite {
        let mut s = SensorSuite::objectnav(128, 96, 0.88);
        s.rgb = None;
        s
    }

    fn decisions(&mut self) -> Vec<String> {
        std::mem::take(&mut self.log)
    }

    fn act(&mut self, env: &Env, obs: &Observation) -> Action {
        let pose = MapPose::from_obs(obs);
        let category = env.episode.object_category.clone();
        let turn = env.config.turn_deg.to_radians();
        let mut collided = false;
        if let Some((prev, Action::MoveForward)) = self.last {
            if (prev.a - pose.a).hypot(prev.b - pose.b) < 0.05 {
                self.map.mark_blocked(prev);
                self.plan = None;
                collided = true;
                self.collisions += 1;
            }
        }
        if let Some(spec) = &env.config.sensors.depth {
            self.map.update(obs, spec, spec.camera.position[1], pose);
        }
        if self
            .reached
            .last()
            .is_none_or(|q| (q[0] - pose.a).hypot(q[1] - pose.b) > 0.1)
        {
            self.reached.push(pose.at());
        }
        let mut action = self.decide_action(env, pose, &category, turn);
        if collided && action == Action::MoveForward {
            // Not the same step into the same wall: turn first (sides
            // alternate so a corner is left either way).
            action = if self.collisions % 2 == 1 {
                Action::TurnLeft
            } else {
                Action::TurnRight
            };
        }
        self.last = Some((pose, action));
        self.steps += 1;
        self.phase_steps += 1;
        action
    }
}

impl Hlpo {
    fn decide_action(&mut self, env: &Env, pose: MapPose, category: &str, turn: f64) -> Action {
        for _ in 0..4 {
            if self.phase != Phase::Reach && !self.map.goal.is_empty() {
                self.decide(format!("{category} seen: goal reacher"));
                self.resume = if matches!(self.phase, Phase::Start | Phase::Spin(_)) {
                    Phase::Start
                } else {
                    self.phase
                };
                self.unseen_at_goal = 0;
                self.enter(Phase::Reach);
            }
            match self.phase {
                Phase::Start => {
                    if self.variant != Variant::Planning {
                        self.rooms = env.landmarks_in_start_frame();
                        self.explored = vec![false; self.rooms.len()];
                        self.decide(format!("{} landmarks", self.rooms.len()));
                    }
                    let turns = if self.params.spin {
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
                        self.choose_room(pose, category);
                    }
                }
                Phase::Spin(k) => {
                    self.phase = Phase::Spin(k - 1);
                    return Action::TurnLeft;
                }
                Phase::PointNav(k) => {
                    if self.in_room(k, pose.at()) {
                        self.decide(format!("inside landmark {}: explore", self.rooms[k].id));
                        self.enter(Phase::Explore(k));
                        continue;
                    }
                    if self.phase_steps > self.params.pointnav_budget {
                        self.decide(format!(
                            "landmark {} not reached in budget",
                            self.rooms[k].id
                        ));
                        self.explored[k] = true;
                        self.choose_room(pose, category);
                        continue;
                    }
                    if self.variant == Variant::Map {
                        match self.given_map_step(env, k, pose, turn) {
                            Some(a) => return a,
                            None => {
                                // Arrived (the next pass explores) or stuck.
                                let stuck = !self.in_room(k, pose.at());
                                if stuck {
                                    self.decide(format!(
                                        "landmark {} unreachable on the map",
                                        self.rooms[k].id
                                    ));
                                    self.explored[k] = true;
                                    self.choose_room(pose, category);
                                } else {
                                    self.enter(Phase::Explore(k));
                                }
                                continue;
                            }
                        }
                    }
                    let c = self.rooms[k].center;
                    let r = (self.params.arrive - 0.2).max(0.2);
                    let plan = self.planned(pose, &|m: &AgentMap| m.disc(c, r));
                    match plan {
                        Some(p) => return self.drive(&p, pose, turn),
                        None => {
                            self.decide(format!("no path to landmark {}", self.rooms[k].id));
                            self.explored[k] = true;
                            self.choose_room(pose, category);
                        }
                    }
                }
                Phase::Explore(k) => {
                    let frontier: Vec<usize> = {
                        let this = &*self;
                        self.map
                            .frontiers(&|p| this.in_area(k, p) && !this.reached_near(p))
                    };
                    if frontier.is_empty() || self.phase_steps > self.params.explore_budget {
                        self.decide(format!("landmark {} explored", self.rooms[k].id));
                        self.explored[k] = true;
                        self.choose_room(pose, category);
                        continue;
                    }
                    let f = frontier.clone();
                    match self.planned(pose, &move |_| f.clone()) {
                        Some(p) => return self.drive(&p, pose, turn),
                        None => {
                            self.explored[k] = true;
                            self.choose_room(pose, category);
                        }
                    }
                }
                Phase::Global => {
                    let frontier = {
                        let this = &*self;
                        self.map.frontiers(&|p| !this.reached_near(p))
                    };
                    if frontier.is_empty() {
                        self.decide("nothing left to explore: stop".into());
                        return Action::Stop;
                    }
                    match self.planned(pose, &move |_| frontier.clone()) {
                        Some(p) => return self.drive(&p, pose, turn),
                        None => {
                            self.decide("no frontier reachable: stop".into());
                            return Action::Stop;
                        }
                    }
                }
                Phase::Reach => {
                    let at = pose.at();
                    let nearest = self
                        .map
                        .goal
                        .iter()
                        .map(|&c| {
                            let q = self.map.centre(c);
                            ((q[0] - at[0]).hypot(q[1] - at[1]), c)
                        })
                        .min_by(|a, b| a.0.total_cmp(&b.0));
                    let Some((d, c)) = nearest else {
                        self.enter(self.resume);
                        continue;
                    };
                    if d <= self.params.stop_radius {
                        let q = self.map.centre(c);
                        if let Some(t) = face(pose, q, turn) {
                            return t;
                        }
                        // In view means: this frame's goal pixels fall
                        // near that goal, not anywhere in the picture.
                        let seen_here = self
                            .map
                            .frame_goal_points
                            .iter()
                            .any(|g| (g[0] - q[0]).hypot(g[1] - q[1]) < 0.75);
                        if seen_here {
                            self.decide(format!("{category} in view within {d:.2} m: stop"));
                            return Action::Stop;
                        }
                        self.unseen_at_goal += 1;
                        if self.unseen_at_goal >= 2 {
                            self.decide("goal not in view from up close: dropped as false".into());
                            self.drop_goal_near(q, 1.5);
                            self.unseen_at_goal = 0;
                            if self.map.goal.is_empty() {
                                self.enter(self.resume);
                            }
                            continue;
                        }
                        // Another look from a slightly different heading.
                        return Action::TurnLeft;
                    }
                    let goals = self.map.goal.clone();
                    match self.planned(pose, &move |_| goals.clone()) {
                        Some(p) => return self.drive(&p, pose, turn),
                        None => {
                            self.decide("goal unreachable on the map: dropped".into());
                            let q = self.map.centre(c);
                            self.drop_goal_near(q, 1.5);
                            if self.map.goal.is_empty() {
                                self.enter(self.resume);
                            }
                        }
                    }
                }
            }
        }
        // Phases settled nothing in a few hops: look around.
        Action::TurnLeft
    }

    /// Whether `p` is a frontier the agent has already stood at: cells it
    /// cannot see from anywhere (behind furniture, under its own blind
    /// spot) would otherwise stay frontiers for ever.
    fn reached_near(&self, p: [f64; 2]) -> bool {
        self.reached
            .iter()
            .any(|q| (q[0] - p[0]).hypot(q[1] - p[1]) < REACHED)
    }

    fn drop_goal_near(&mut self, q: [f64; 2], r: f64) {
        let map = &self.map;
        let keep: Vec<usize> = map
            .goal
            .iter()
            .copied()
            .filter(|&c| {
                let p = map.centre(c);
                (p[0] - q[0]).hypot(p[1] - q[1]) > r
            })
            .collect();
        self.map.goal = keep;
        self.plan = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(h.phase, Phase::PointNav(1), "{:?}", h.log);
        assert!(h.log[0].contains("score 0.200"), "{:?}", h.log);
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
}
