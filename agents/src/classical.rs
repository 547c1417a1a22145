//! The simulator's own acceptance pair: the privileged `oracle` (the
//! environment's geodesic field) and `random`.

use crate::agent::Agent;
use crate::motion::{Follower, Terrain};
use sim::env::{Action, Env};
use sim::sensors::Observation;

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
        follow_goal(&mut self.follower, env)
    }
}

fn follow_goal(follower: &mut Follower, env: &Env) -> Action {
    let turn = env.config.turn_deg.to_radians();
    follower
        .step(
            &GoalTerrain(env),
            env.position,
            env.yaw,
            turn,
            env.config.success_distance,
        )
        .unwrap_or(Action::Stop)
}

/// The oracle's action from the environment's state alone (no plan kept
/// from earlier steps): the label a teacher gives a student that drove
/// somewhere else than the oracle would have (DAgger's relabelling).
pub fn oracle_action(env: &Env) -> Action {
    follow_goal(&mut Follower::default(), env)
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
