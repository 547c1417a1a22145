//! The agent interface and the agents `hlpo eval` knows: the simulator's
//! own acceptance pair (`oracle`, `random`) and HLPO's classical variants
//! (`hlpo_agent`). Every agent answers one action per step from the
//! environment's observation; privileged agents (the oracle) may also read
//! the environment itself, as habitat's `ShortestPathFollower` reads the
//! simulator. `Follower` is the discrete-move driver the oracle and the
//! skills share.

use crate::sensors::{Observation, SensorSuite};
use crate::sim::{wrap, Action, Env};

pub trait Agent: Send {
    fn name(&self) -> &str;
    /// The sensors this agent reads (the simulator renders only these).
    fn sensors(&self) -> SensorSuite {
        SensorSuite::default()
    }
    fn act(&mut self, env: &Env, obs: &Observation) -> Action;
    /// Decisions taken since the last call (logged and recorded).
    fn decisions(&mut self) -> Vec<String> {
        Vec::new()
    }
}

/// What agents may be given besides their observations.
#[derive(Clone, Default)]
pub struct AgentContext {
    /// The object-to-room statistic (`room_stats.json`) for the global
    /// policy.
    pub room_stats: Option<std::sync::Arc<landmarks::room_stats::RoomStats>>,
    /// Trained policies by skill name (pointnav, explore, reacher, e2e)
    /// for the RL agents.
    pub policies:
        std::collections::BTreeMap<String, std::sync::Arc<crate::rl::policy::LoadedPolicy>>,
}

/// What the motion planner needs: the agent's own forward-step model on a
/// known map, and a distance to the target over it.
pub trait Terrain {
    /// Where a forward step from `p` facing `yaw` ends, `None` if blocked.
    fn forward_from(&self, p: [f64; 3], yaw: f64) -> Option<[f64; 3]>;
    /// Distance (m) from `p` to the target.
    fn distance(&self, p: [f64; 3]) -> f64;
}

/// The environment's own map and its goal field: the oracle's terrain.
struct GoalTerrain<'a>(&'a Env);

impl Terrain for GoalTerrain<'_> {
    fn forward_from(&self, p: [f64; 3], yaw: f64) -> Option<[f64; 3]> {
        self.0.forward_from(p, yaw)
    }
    fn distance(&self, p: [f64; 3]) -> f64 {
        self.0.goal.at(&self.0.scene, p)
    }
}

/// Moves down a terrain's distance with habitat's discrete actions: of the
/// headings reachable by turning, the one whose forward step lowers the
/// distance most (fewest turns on ties). Where no single step gets closer
/// (a doorway the 30° headings do not line up with), a small A* search
/// over the same moves finds a sequence that does, played out in full.
/// Every move lowers the distance, so it cannot cycle.
#[derive(Default)]
pub struct Follower {
    plan: std::collections::VecDeque<Action>,
}

impl Follower {
    pub fn reset(&mut self) {
        self.plan.clear();
    }

    /// The next action towards distance `arrive` from `(at, yaw)`; `None`
    /// when arrived or when nothing gets closer.
    pub fn step(
        &mut self,
        t: &dyn Terrain,
        at: [f64; 3],
        yaw: f64,
        turn: f64,
        arrive: f64,
    ) -> Option<Action> {
        let here = t.distance(at);
        if here < arrive {
            self.plan.clear();
            return None;
        }
        if let Some(a) = self.plan.pop_front() {
            return Some(a);
        }
        let score = |p: [f64; 3]| {
            let d = t.distance(p);
            if d < arrive {
                0.0
            } else {
                d
            }
        };
        let headings = (std::f64::consts::TAU / turn).round().max(1.0) as i64;
        let mut best: Option<(f64, i64)> = None;
        for k in -(headings / 2)..=(headings / 2) {
            let y = wrap(yaw + k as f64 * turn);
            let Some(to) = t.forward_from(at, y) else {
                continue;
            };
            let d = score(to);
            if best.is_none_or(|(bd, bk)| d < bd - 1e-9 || (d < bd + 1e-9 && k.abs() < bk.abs())) {
                best = Some((d, k));
            }
        }
        match best {
            Some((d, k)) if d < here - 1e-6 => Some(match k.signum() {
                0 => Action::MoveForward,
                1 => Action::TurnLeft,
                _ => Action::TurnRight,
            }),
            _ => {
                self.plan = search(t, at, yaw, turn, arrive).into();
                self.plan.pop_front()
            }
        }
    }
}

/// Follows the geodesic field to the nearest view point (`Follower` on
/// the environment's own map, as habitat's `ShortestPathFollower` reads
/// the simulator); stops within the success distance, or when nothing
/// gets closer.
#[derive(Default)]
pub struct Oracle {
    follower: Follower,
}

impl Agent for Oracle {
    fn name(&self) -> &str {
        "oracle"
    }
    fn act(&mut self, env: &Env, _obs: &Observation) -> Action {
        let turn = env.config.turn_deg.to_radians();
        self.follower
            .step(
                &GoalTerrain(env),
                env.position,
                env.yaw,
                turn,
                env.config.success_distance,
            )
            .unwrap_or(Action::Stop)
    }
}

/// States the search may expand before giving up.
const SEARCH_LIMIT: usize = 50_000;
/// How much closer (m) the searched sequence must end.
const SEARCH_GAIN: f64 = 0.5;

/// A* over (position, heading) with the agent's own moves (forward costs
/// its length, a turn a millimetre) and the distance as the heuristic, to
/// the first state `SEARCH_GAIN` closer to the target (or within
/// `arrive`). Empty when none is found.
fn search(t: &dyn Terrain, start: [f64; 3], start_yaw: f64, turn: f64, arrive: f64) -> Vec<Action> {
    use std::cmp::Reverse;
    use std::collections::{BinaryHeap, HashMap};
    #[derive(Clone, Copy)]
    struct Node {
        at: [f64; 3],
        yaw: f64,
        parent: usize,
        action: Action,
        g: f64,
    }
    let target = (t.distance(start) - SEARCH_GAIN).max(arrive);
    let key = |p: [f64; 3], yaw: f64| {
        (
            (p[0] * 100.0).round() as i64,
            (p[2] * 100.0).round() as i64,
            (wrap(yaw) / turn).round() as i64,
        )
    };
    let h = |p: [f64; 3]| (t.distance(p) - target).max(0.0);
    let mut nodes = vec![Node {
        at: start,
        yaw: start_yaw,
        parent: usize::MAX,
        action: Action::Stop,
        g: 0.0,
    }];
    let mut best_g: HashMap<(i64, i64, i64), f64> = HashMap::new();
    best_g.insert(key(start, start_yaw), 0.0);
    let mut open = BinaryHeap::new();
    // Ordered by f, then by insertion (deterministic).
    open.push(Reverse((OrdF64(h(start)), 0usize)));
    while let Some(Reverse((_, i))) = open.pop() {
        let n = nodes[i];
        if t.distance(n.at) < target + 1e-9 {
            let mut actions = Vec::new();
            let mut k = i;
            while nodes[k].parent != usize::MAX {
                actions.push(nodes[k].action);
                k = nodes[k].parent;
            }
            actions.reverse();
            return actions;
        }
        if nodes.len() > SEARCH_LIMIT {
            break;
        }
        let mut next = vec![
            (Action::TurnLeft, n.at, wrap(n.yaw + turn), 1e-3),
            (Action::TurnRight, n.at, wrap(n.yaw - turn), 1e-3),
        ];
        if let Some(to) = t.forward_from(n.at, n.yaw) {
            let len = ((to[0] - n.at[0]).powi(2) + (to[2] - n.at[2]).powi(2)).sqrt();
            next.push((Action::MoveForward, to, n.yaw, len));
        }
        for (action, at, yaw, cost) in next {
            let g = n.g + cost;
            let k = key(at, yaw);
            if best_g.get(&k).is_some_and(|&b| b <= g + 1e-12) {
                continue;
            }
            best_g.insert(k, g);
            nodes.push(Node {
                at,
                yaw,
                parent: i,
                action,
                g,
            });
            open.push(Reverse((OrdF64(g + h(at)), nodes.len() - 1)));
        }
    }
    Vec::new()
}

/// A total order on f64 for the search's heap.
#[derive(Clone, Copy)]
struct OrdF64(f64);
impl PartialEq for OrdF64 {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o).is_eq()
    }
}
impl Eq for OrdF64 {}
impl PartialOrd for OrdF64 {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for OrdF64 {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&o.0)
    }
}

/// Uniformly random actions among stop, forward, left and right, seeded
/// per episode.
pub struct Random {
    rng: scene::rng::SplitMix64,
}

impl Random {
    pub fn new(seed: u64, episode: &str) -> Random {
        let mut h = seed ^ 0x9E37_79B9_7F4A_7C15;
        for b in episode.bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01B3);
        }
        Random {
            rng: scene::rng::SplitMix64::from_state(h),
        }
    }
}

impl Agent for Random {
    fn name(&self) -> &str {
        "random"
    }
    fn act(&mut self, _env: &Env, _obs: &Observation) -> Action {
        match self.rng.next_u64() % 4 {
            0 => Action::Stop,
            1 => Action::MoveForward,
            2 => Action::TurnLeft,
            _ => Action::TurnRight,
        }
    }
}

/// One agent `hlpo eval --agent` knows: the one table every list of agents
/// (the CLI's check and help, the pipeline's runs, in this order) is read
/// from.
pub struct AgentEntry {
    pub name: &'static str,
    pub about: &'static str,
    /// The trained policies (`--policy SKILL=RUN`) it needs; none: classical.
    pub policies: &'static [&'static str],
    build: fn(seed: u64, episode: &str, ctx: &AgentContext) -> Box<dyn Agent>,
}

fn hlpo_classical(variant: crate::hlpo_agent::Variant, ctx: &AgentContext) -> Box<dyn Agent> {
    use crate::hlpo_agent::{Hlpo, HlpoParams};
    Box::new(Hlpo::new(
        variant,
        ctx.room_stats.clone(),
        HlpoParams::default(),
    ))
}

fn hlpo_trained(
    name: &str,
    variant: crate::hlpo_agent::Variant,
    seed: u64,
    episode: &str,
    ctx: &AgentContext,
) -> Box<dyn Agent> {
    use crate::hlpo_agent::{Hlpo, HlpoParams};
    let mut h = Hlpo::new(variant, ctx.room_stats.clone(), HlpoParams::default());
    h.use_policies(name, ctx.policies.clone(), seed, episode);
    Box::new(h)
}

pub const REGISTRY: &[AgentEntry] = &[
    AgentEntry {
        name: "oracle",
        about: "privileged: follows the simulator's geodesic field",
        policies: &[],
        build: |_, _, _| Box::new(Oracle::default()),
    },
    AgentEntry {
        name: "random",
        about: "uniform random actions",
        policies: &[],
        build: |seed, episode, _| Box::new(Random::new(seed, episode)),
    },
    AgentEntry {
        name: "hlpo-map",
        about: "HLPO, PointNav on the given map",
        policies: &[],
        build: |_, _, ctx| hlpo_classical(crate::hlpo_agent::Variant::Map, ctx),
    },
    AgentEntry {
        name: "hlpo-plan",
        about: "HLPO, classical skills on its own map",
        policies: &[],
        build: |_, _, ctx| hlpo_classical(crate::hlpo_agent::Variant::Plan, ctx),
    },
    AgentEntry {
        name: "planning",
        about: "the Planning baseline (no landmarks)",
        policies: &[],
        build: |_, _, ctx| hlpo_classical(crate::hlpo_agent::Variant::Planning, ctx),
    },
    AgentEntry {
        name: "hlpo",
        about: "HLPO with the trained skills",
        policies: &["pointnav", "explore", "reacher"],
        build: |seed, episode, ctx| {
            hlpo_trained("hlpo", crate::hlpo_agent::Variant::Plan, seed, episode, ctx)
        },
    },
    AgentEntry {
        name: "2rl",
        about: "the 2RL baseline: trained Explore and GoalReacher",
        policies: &["explore", "reacher"],
        build: |seed, episode, ctx| {
            hlpo_trained(
                "2rl",
                crate::hlpo_agent::Variant::Planning,
                seed,
                episode,
                ctx,
            )
        },
    },
    AgentEntry {
        name: "e2e-rl",
        about: "the end-to-end RL baseline",
        policies: &["e2e"],
        build: |seed, episode, ctx| {
            Box::new(crate::rl::policy::E2eRl::new(
                ctx.policies["e2e"].clone(),
                seed,
                episode,
            ))
        },
    },
];

/// The registry's entry for `name`.
pub fn entry(name: &str) -> Option<&'static AgentEntry> {
    REGISTRY.iter().find(|e| e.name == name)
}

/// Every agent's name, comma-separated (for messages).
pub fn names() -> String {
    REGISTRY
        .iter()
        .map(|e| e.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// `--agent`'s help: every agent with what it is.
pub fn help() -> String {
    let list: Vec<String> = REGISTRY
        .iter()
        .map(|e| {
            if e.policies.is_empty() {
                format!("{} ({})", e.name, e.about)
            } else {
                format!(
                    "{} ({}; --policy {})",
                    e.name,
                    e.about,
                    e.policies.join(", ")
                )
            }
        })
        .collect();
    format!("Agent name(s), comma-separated: {}", list.join("; "))
}

/// The trained policies (`--policy SKILL=RUN`) an agent needs.
pub fn policies_needed(name: &str) -> &'static [&'static str] {
    entry(name).map_or(&[], |e| e.policies)
}

/// A fresh agent for one episode; `None` for an unknown agent or one whose
/// policies `ctx` lacks.
pub fn make(name: &str, seed: u64, episode: &str, ctx: &AgentContext) -> Option<Box<dyn Agent>> {
    let e = entry(name)?;
    if !e.policies.iter().all(|k| ctx.policies.contains_key(*k)) {
        return None;
    }
    Some((e.build)(seed, episode, ctx))
}
