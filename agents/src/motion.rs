//! Motion with habitat's discrete actions over a terrain: the driver the
//! oracle and the classical skills share.

use sim::env::{wrap, Action};

/// What the motion planner needs: the agent's own forward-step model on a
/// known map, and a distance to the target over it.
pub trait Terrain {
    /// Where a forward step from `p` facing `yaw` ends, `None` if blocked.
    fn forward_from(&self, p: [f64; 3], yaw: f64) -> Option<[f64; 3]>;
    /// Distance (m) from `p` to the target.
    fn distance(&self, p: [f64; 3]) -> f64;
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
    use std::collections::BinaryHeap;
    #[derive(Clone, Copy)]
    struct Node {
        at: [f64; 3],
        yaw: f64,
        parent: usize,
        action: Action,
        g: f64,
        /// The terrain's distance at `at`, read once (it is the costly
        /// part of a node).
        d: f64,
    }
    let d_start = t.distance(start);
    let target = (d_start - SEARCH_GAIN).max(arrive);
    let key = |p: [f64; 3], yaw: f64| {
        (
            (p[0] * 100.0).round() as i64,
            (p[2] * 100.0).round() as i64,
            (wrap(yaw) / turn).round() as i64,
        )
    };
    let h = |d: f64| (d - target).max(0.0);
    let mut nodes = vec![Node {
        at: start,
        yaw: start_yaw,
        parent: usize::MAX,
        action: Action::Stop,
        g: 0.0,
        d: d_start,
    }];
    // A fixed hasher: SipHash was about 4 % of Planning's time.
    let mut best_g: scene::grid_hash::GridMap<(i64, i64, i64), f64> = Default::default();
    best_g.insert(key(start, start_yaw), 0.0);
    let mut open = BinaryHeap::new();
    // Ordered by f, then by insertion (deterministic).
    open.push(Reverse((OrdF64(h(d_start)), 0usize)));
    while let Some(Reverse((_, i))) = open.pop() {
        let n = nodes[i];
        if n.d < target + 1e-9 {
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
        let forward = t.forward_from(n.at, n.yaw).map(|to| {
            let len = ((to[0] - n.at[0]).powi(2) + (to[2] - n.at[2]).powi(2)).sqrt();
            (Action::MoveForward, to, n.yaw, len)
        });
        let turns = [
            (Action::TurnLeft, n.at, wrap(n.yaw + turn), 1e-3),
            (Action::TurnRight, n.at, wrap(n.yaw - turn), 1e-3),
        ];
        for (action, at, yaw, cost) in turns.into_iter().chain(forward) {
            let g = n.g + cost;
            let k = key(at, yaw);
            if best_g.get(&k).is_some_and(|&b| b <= g + 1e-12) {
                continue;
            }
            best_g.insert(k, g);
            let d = t.distance(at);
            nodes.push(Node {
                at,
                yaw,
                parent: i,
                action,
                g,
                d,
            });
            open.push(Reverse((OrdF64(g + h(d)), nodes.len() - 1)));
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
