//! HLPO's skills behind one trait: PointNav to a landmark, Explore an area
//! (a room, or the whole map for the Planning baseline) and GoalReacher.
//! The classical implementations here share one `Shared` state — the map,
//! the mover, the plan cache and the decision log — so the map, frontiers
//! and projections exist once; the trainer's RL skills implement the same
//! trait and plug into the same controller (`hlpo_agent`).

use crate::mapping::{closer_than, face, follow, AgentMap, MapParams, MapPose, Plan, PlanField};
use crate::motion::{Follower, Terrain};
use sim::env::{Action, Env, StartFrameRoom};

/// The controller's settings; the skills read their budgets and radii.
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
    /// A goal seen only inside (or, outside every landmark, only within
    /// `BESIDE_ROOM` of) landmarks whose type holds the category in
    /// fewer than this share of the statistic's rooms
    /// (`RoomStats::presence_share`) waits until every landmark has been
    /// explored (0: never waits).
    pub implausible_share: f64,
    pub map: MapParams,
}

/// `HlpoParams::implausible_share`'s default: a bed in a kitchen waits
/// (1 of the 60 kitchens of the virtual buildings' statistic holds one,
/// 0.03 smoothed); a chair in a bedroom does not (26 of 108, 0.25).
pub const IMPLAUSIBLE_SHARE: f64 = 0.05;

/// A category held by fewer of the statistic's rooms than this is never
/// judged implausible anywhere: too few to say where it lives (the
/// BEHAVIOR-1K + AI2-THOR default has towels in 1 room, clothes in 2).
pub const MIN_ROOMS_HOLDING: f64 = 10.0;

/// A goal cell outside every room's area is judged by the rooms within
/// this distance (m) of it: a room's outline runs along the free floor,
/// and what stands or hangs at its walls (a picture, a cushion on a sofa
/// against the wall) maps just outside it.
pub const BESIDE_ROOM: f64 = 0.5;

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
            implausible_share: IMPLAUSIBLE_SHARE,
            map: MapParams::default(),
        }
    }
}

/// What a skill gets each step besides the shared state.
pub struct SkillInput<'a> {
    pub env: &'a Env,
    pub pose: MapPose,
    /// The turn action's angle (radians).
    pub turn: f64,
    /// This step's observation (the RL skills' network input).
    pub obs: &'a sim::sensors::Observation,
}

/// How a skill ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// PointNav: inside the landmark's area.
    Arrived,
    /// Explore: no frontier left in the area, or the budget spent.
    Explored,
    /// GoalReacher: every goal cell was dropped.
    GoalLost,
    /// The skill could not go on; why.
    Failed(String),
}

pub enum SkillStep {
    Act(Action),
    Done(Outcome),
}

pub trait Skill: Send {
    fn name(&self) -> &'static str;
    /// A trained policy (it sees its own collisions; the controller leaves
    /// its actions alone).
    fn trained(&self) -> bool {
        false
    }
    fn step(&mut self, shared: &mut Shared, input: &SkillInput) -> SkillStep;
}

/// Frontiers this close (m) to where the agent has stood count as seen.
pub const REACHED: f64 = 0.5;
/// A goal is in view when this frame's goal pixels fall this close (m) to
/// it (`Shared::goal_in_view`).
pub const IN_VIEW_WITHIN: f64 = 0.75;

/// The state every skill works on.
pub struct Shared {
    pub params: HlpoParams,
    pub map: AgentMap,
    pub follower: Follower,
    /// The current skill's plan and the step it was made.
    plan: Option<(Plan, usize)>,
    /// Agent steps so far.
    pub steps: usize,
    /// Where the agent has been (frontiers within `REACHED` are done).
    pub reached: Vec<[f64; 2]>,
    pub log: Vec<String>,
}

impl Shared {
    pub fn new(params: HlpoParams) -> Shared {
        Shared {
            map: AgentMap::new(params.map.clone()),
            params,
            follower: Follower::default(),
            plan: None,
            steps: 0,
            reached: Vec::new(),
            log: Vec::new(),
        }
    }

    pub fn decide(&mut self, text: String) {
        self.log.push(format!("step {}: {text}", self.steps));
    }

    /// A new skill starts from a fresh plan and an idle follower.
    pub fn forget_plan(&mut self) {
        self.plan = None;
        self.follower.reset();
    }

    /// The map changed under the plan (a collision): replan next time.
    pub fn invalidate_plan(&mut self) {
        self.plan = None;
    }

    /// Whether `planned` would return the current plan as it is.
    pub fn plan_is_fresh(&self) -> bool {
        self.plan
            .as_ref()
            .is_some_and(|(_, at)| self.steps < at + self.params.replan_every)
    }

    /// A plan towards `targets`, remade every `replan_every` steps.
    pub fn planned(
        &mut self,
        pose: MapPose,
        targets: &dyn Fn(&AgentMap) -> Vec<usize>,
    ) -> Option<Plan> {
        if self.plan_is_fresh() {
            return self.plan.as_ref().map(|(p, _)| p.clone());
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
        self.plan = Some((p.clone(), self.steps));
        self.follower.reset();
        Some(p)
    }

    /// The next move along a plan: `Follower` on the plan's own field and
    /// the map's passable cells (so the 30° headings get through
    /// doorways), else turn-and-go towards the plan's look-ahead point.
    pub fn drive(&mut self, plan: &Plan, pose: MapPose, turn: f64) -> Action {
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

    /// Whether `p` is a frontier the agent has already stood at: cells it
    /// cannot see from anywhere (behind furniture, under its own blind
    /// spot) would otherwise stay frontiers for ever.
    pub fn reached_near(&self, p: [f64; 2]) -> bool {
        self.reached.iter().any(|&q| closer_than(q, p, REACHED))
    }

    /// Records where the agent stands (`reached`), once per 0.1 m moved.
    pub fn note_position(&mut self, pose: MapPose) {
        if self
            .reached
            .last()
            .is_none_or(|q| (q[0] - pose.a).hypot(q[1] - pose.b) > 0.1)
        {
            self.reached.push(pose.at());
        }
    }

    /// Whether Explore still goes to the frontier cell at `p`: inside
    /// `room`'s area (anywhere without a room), not where the agent has
    /// stood.
    pub fn frontier_open(&self, room: Option<&StartFrameRoom>, p: [f64; 2]) -> bool {
        room.is_none_or(|r| in_area(r, p, self.params.area_radius)) && !self.reached_near(p)
    }

    /// The mapped goal cell nearest to `at`: (distance, cell).
    pub fn nearest_goal(&self, at: [f64; 2]) -> Option<(f64, usize)> {
        self.map
            .goal
            .iter()
            .map(|&c| {
                let q = self.map.centre(c);
                ((q[0] - at[0]).hypot(q[1] - at[1]), c)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// Whether the goal at `q` (a mapped goal cell's centre) is in view:
    /// this frame's goal pixels fall within `IN_VIEW_WITHIN` of it, not
    /// anywhere in the picture (a false blob mapped earlier is not in view
    /// when the agent stands at it).
    pub fn goal_in_view(&self, q: [f64; 2]) -> bool {
        self.map
            .frame_goal_points
            .iter()
            .any(|g| (g[0] - q[0]).hypot(g[1] - q[1]) < IN_VIEW_WITHIN)
    }

    /// Forgets the goal cells within `r` of `q` (a false or unreachable
    /// detection).
    pub fn drop_goal_near(&mut self, q: [f64; 2], r: f64) {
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

/// Whether `p` is inside room `r`'s area: its outline, else within
/// `radius` of its centre.
pub fn in_area(r: &StartFrameRoom, p: [f64; 2], radius: f64) -> bool {
    if r.polygon.len() >= 3 {
        landmarks::file::contains(&r.polygon, p)
    } else {
        (r.center[0] - p[0]).hypot(r.center[1] - p[1]) <= radius
    }
}

/// Whether `p` lies outside room `r`'s area but within `margin` of it
/// (of its outline, else of `radius` around its centre).
pub fn beside_area(r: &StartFrameRoom, p: [f64; 2], radius: f64, margin: f64) -> bool {
    if in_area(r, p, radius) {
        return false;
    }
    if r.polygon.len() >= 3 {
        landmarks::file::outline_distance(&r.polygon, p) <= margin
    } else {
        (r.center[0] - p[0]).hypot(r.center[1] - p[1]) <= radius + margin
    }
}

/// Whether PointNav has arrived in room `r`: within `arrive` of its centre
/// or inside its outline.
pub fn in_room(r: &StartFrameRoom, p: [f64; 2], arrive: f64) -> bool {
    (r.center[0] - p[0]).hypot(r.center[1] - p[1]) <= arrive
        || (r.polygon.len() >= 3 && landmarks::file::contains(&r.polygon, p))
}

/// PointNav to a landmark: fast marching on the agent's own map
/// (HLPO(Plan)) or down the given navigability grid's geodesic field
/// (HLPO(Map)), until inside the room.
pub struct PointNav {
    pub room: StartFrameRoom,
    pub given_map: bool,
    steps: usize,
    field: Option<Vec<f64>>,
}

impl PointNav {
    pub fn new(room: StartFrameRoom, given_map: bool) -> PointNav {
        PointNav {
            room,
            given_map,
            steps: 0,
            field: None,
        }
    }

    /// The given map's move: the agent places itself on the grid from its
    /// GPS and compass and the episode's start pose (given with the map,
    /// as habitat's episode gives it). `None` once within `arrive` or when
    /// nothing gets closer.
    fn given_map_step(&mut self, s: &mut Shared, input: &SkillInput) -> Option<Action> {
        let env = input.env;
        let nav = &env.scene.nav;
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
        if self.field.is_none() {
            let c = to_world(self.room.center);
            self.field = Some(nav.geodesic(env.goal.level, &[c]));
        }
        let field = self.field.as_ref()?;
        let terrain = GivenMap { env, field };
        let here = to_world(input.pose.at());
        let yaw = sim::env::yaw_of(e.start_rotation) + input.pose.theta;
        s.follower
            .step(&terrain, here, yaw, input.turn, s.params.arrive)
    }
}

impl Skill for PointNav {
    fn name(&self) -> &'static str {
        "pointnav"
    }
    fn step(&mut self, s: &mut Shared, input: &SkillInput) -> SkillStep {
        let pose = input.pose;
        if in_room(&self.room, pose.at(), s.params.arrive) {
            return SkillStep::Done(Outcome::Arrived);
        }
        if self.steps > s.params.pointnav_budget {
            return SkillStep::Done(Outcome::Failed("not reached in budget".into()));
        }
        self.steps += 1;
        if self.given_map {
            return match self.given_map_step(s, input) {
                Some(a) => SkillStep::Act(a),
                None if in_room(&self.room, pose.at(), s.params.arrive) => {
                    SkillStep::Done(Outcome::Arrived)
                }
                None => SkillStep::Done(Outcome::Failed("unreachable on the map".into())),
            };
        }
        let c = self.room.center;
        let r = (s.params.arrive - 0.2).max(0.2);
        match s.planned(pose, &|m: &AgentMap| m.disc(c, r)) {
            Some(p) => SkillStep::Act(s.drive(&p, pose, input.turn)),
            None => SkillStep::Done(Outcome::Failed("no path".into())),
        }
    }
}

/// Explore by frontiers: inside a room's area with a step budget, or (no
/// room) the whole map without one.
pub struct Explore {
    pub room: Option<StartFrameRoom>,
    steps: usize,
}

impl Explore {
    pub fn room(room: StartFrameRoom) -> Explore {
        Explore {
            room: Some(room),
            steps: 0,
        }
    }
    pub fn everywhere() -> Explore {
        Explore {
            room: None,
            steps: 0,
        }
    }
}

impl Skill for Explore {
    fn name(&self) -> &'static str {
        "explore"
    }
    fn step(&mut self, s: &mut Shared, input: &SkillInput) -> SkillStep {
        // The whole list only when the plan is remade; between replans
        // only whether one is left.
        let fresh = s.plan_is_fresh();
        let (any, frontier) = {
            let sh = &*s;
            let keep = |p| sh.frontier_open(self.room.as_ref(), p);
            if fresh {
                (s.map.has_frontier(&keep), Vec::new())
            } else {
                let all = s.map.frontiers(&keep);
                (!all.is_empty(), all)
            }
        };
        let over = self.room.is_some() && self.steps > s.params.explore_budget;
        if !any || over {
            return SkillStep::Done(Outcome::Explored);
        }
        self.steps += 1;
        // A fresh plan is returned as it is, without asking for targets.
        match s.planned(input.pose, &move |_| frontier.clone()) {
            Some(p) => SkillStep::Act(s.drive(&p, input.pose, input.turn)),
            None => SkillStep::Done(Outcome::Failed("no frontier reachable".into())),
        }
    }
}

/// The classical skills' answer to a forward that did not move, instead of
/// the same step into the same wall: a turn, the sides alternating with
/// the count of such bumps so that a corner is left either way.
pub fn turn_after_bump(bumps: usize) -> Action {
    if bumps % 2 == 1 {
        Action::TurnLeft
    } else {
        Action::TurnRight
    }
}

/// The classical frontier explorer (Explore over the whole map, the
/// Planning baseline's phase) as the teacher of a trained Explore, and of
/// a map-reading E2E until its map shows the goal. It is
/// stepped on every frame, as the controller steps it (collision marks,
/// where the agent stood, its plan kept for `replan_every` steps, the turn
/// after a bump), on the map it is lent, whatever action is then taken; so
/// its state follows from the frames and moves alone, and a training
/// resume's replay rebuilds it exactly. Its answer when nothing is left to
/// explore is stop.
pub struct FrontierTeacher {
    shared: Shared,
    explore: Explore,
    /// Left turns still to make before exploring (`looking_around`).
    spin: usize,
    bumps: usize,
    next: Action,
}

impl Default for FrontierTeacher {
    fn default() -> Self {
        // The map is lent at each step; its own stays a placeholder.
        let params = HlpoParams {
            map: MapParams {
                half_extent: 0.5,
                ..MapParams::default()
            },
            ..HlpoParams::default()
        };
        FrontierTeacher {
            shared: Shared::new(params),
            explore: Explore::everywhere(),
            spin: 0,
            bumps: 0,
            next: Action::Stop,
        }
    }
}

impl FrontierTeacher {
    /// The explorer after the controller's look around (a full turn of
    /// `turn`-radian left turns), as the Planning baseline begins an
    /// ObjectNav episode: without it a start facing a wall sees no
    /// frontier beyond where it stands, and the answer is stop.
    pub fn looking_around(turn: f64) -> FrontierTeacher {
        FrontierTeacher {
            spin: (std::f64::consts::TAU / turn).round() as usize,
            ..FrontierTeacher::default()
        }
    }

    /// After the frame `input.obs` went onto `map` at `input.pose`
    /// (`bumped`: the move that led there was a blocked forward, already
    /// marked): what the frontier explorer does next.
    pub fn observe(&mut self, map: &mut AgentMap, input: &SkillInput, bumped: bool) {
        std::mem::swap(map, &mut self.shared.map);
        let s = &mut self.shared;
        if bumped {
            s.invalidate_plan();
            self.bumps += 1;
        }
        s.note_position(input.pose);
        let mut a = if self.spin > 0 {
            self.spin -= 1;
            Action::TurnLeft
        } else {
            match self.explore.step(s, input) {
                SkillStep::Act(a) => a,
                SkillStep::Done(_) => Action::Stop,
            }
        };
        if bumped && a == Action::MoveForward {
            a = turn_after_bump(self.bumps);
        }
        s.steps += 1;
        s.log.clear();
        std::mem::swap(map, &mut self.shared.map);
        self.next = a;
    }

    /// Its action for the last frame observed.
    pub fn action(&self) -> Action {
        self.next
    }
}

/// GoalReacher: to the nearest cell where the goal was seen; stop within
/// `stop_radius` with this frame's goal pixels near it; a goal not in
/// view from up close twice is dropped as a false detection.
pub struct GoalReacher {
    pub category: String,
    unseen: usize,
}

impl GoalReacher {
    pub fn new(category: &str) -> GoalReacher {
        GoalReacher {
            category: category.into(),
            unseen: 0,
        }
    }
}

impl Skill for GoalReacher {
    fn name(&self) -> &'static str {
        "goal_reacher"
    }
    fn step(&mut self, s: &mut Shared, input: &SkillInput) -> SkillStep {
        let (pose, turn) = (input.pose, input.turn);
        // Each pass either acts or drops goals; a few passes at most.
        for _ in 0..4 {
            let Some((d, c)) = s.nearest_goal(pose.at()) else {
                return SkillStep::Done(Outcome::GoalLost);
            };
            let q = s.map.centre(c);
            if d <= s.params.stop_radius {
                if let Some(t) = face(pose, q, turn) {
                    return SkillStep::Act(t);
                }
                if s.goal_in_view(q) {
                    let cat = self.category.clone();
                    s.decide(format!("{cat} in view within {d:.2} m: stop"));
                    return SkillStep::Act(Action::Stop);
                }
                self.unseen += 1;
                if self.unseen >= 2 {
                    s.decide("goal not in view from up close: dropped as false".into());
                    s.drop_goal_near(q, 1.5);
                    self.unseen = 0;
                    continue;
                }
                // Another look from a slightly different heading.
                return SkillStep::Act(Action::TurnLeft);
            }
            let goals = s.map.goal.clone();
            match s.planned(pose, &move |_| goals.clone()) {
                Some(p) => return SkillStep::Act(s.drive(&p, pose, turn)),
                None => {
                    s.decide("goal unreachable on the map: dropped".into());
                    s.drop_goal_near(q, 1.5);
                }
            }
        }
        SkillStep::Act(Action::TurnLeft)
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
        sim::env::field_at(&self.env.scene.nav, self.field, p)
    }
}
