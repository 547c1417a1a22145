//! The agent interface: one action per step from the environment's
//! observation; privileged agents (the oracle) may also read the
//! environment itself, as habitat's `ShortestPathFollower` reads the
//! simulator. What an agent may be given besides (`AgentContext`) and how
//! a trained network enters without this crate knowing its framework
//! (`TrainedPolicy`).

use crate::skills::Skill;
use sim::env::{Action, Env, StartFrameRoom};
use sim::sensors::{Observation, SensorSuite};
use std::collections::BTreeMap;
use std::sync::Arc;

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

/// A trained network (`hlpo-rl` loads them from `hlpo train`'s run
/// folders), as the controller's skill or as a whole agent.
pub trait TrainedPolicy: Send + Sync {
    /// It as one of HLPO's skills for one call (PointNav gets its room);
    /// `episode` keys its sampling (the controller adds the call's index).
    fn into_skill(
        self: Arc<Self>,
        room: Option<StartFrameRoom>,
        seed: u64,
        episode: &str,
    ) -> Box<dyn Skill>;
    /// It as the whole agent (the E2E baseline).
    fn into_agent(self: Arc<Self>, seed: u64, episode: &str) -> Box<dyn Agent>;
    /// The (width, height) its network reads, resampled (nearest
    /// neighbour) from `trained_sensors`' frames.
    fn input_size(&self) -> [usize; 2];
}

/// The sensors an agent running trained skills renders: depth, RGB and
/// semantic at the classical agents' 128 × 96 (policies resample to
/// their own size; the controller renders only the pixels its map and its
/// policies' resamples read, `CameraSpec::resampled_to`).
pub fn trained_sensors() -> SensorSuite {
    SensorSuite::objectnav(TRAINED_WIDTH, TRAINED_HEIGHT, 0.88)
}
pub const TRAINED_WIDTH: usize = 128;
pub const TRAINED_HEIGHT: usize = 96;

/// `trained_sensors` rendering only what a map-keeping agent reads: every
/// `stride`-th pixel (its map) and the resamples at `sizes` (its
/// policies'), the same pixels a full frame gives them.
pub fn trained_sensors_for(sizes: &[[usize; 2]], stride: usize) -> SensorSuite {
    let mut s = trained_sensors();
    for cam in s.cameras_mut() {
        cam.resampled_to = sizes.to_vec();
        cam.stride = stride;
    }
    s
}

/// Trained policies by skill name (pointnav, explore, reacher, e2e).
pub type Policies = BTreeMap<String, Arc<dyn TrainedPolicy>>;

/// What agents may be given besides their observations.
#[derive(Clone, Default)]
pub struct AgentContext {
    /// The object-to-room statistic (`room_stats.json`) for the global
    /// policy.
    pub room_stats: Option<Arc<scene::room_stats::RoomStats>>,
    /// Trained policies by skill name (pointnav, explore, reacher, e2e)
    /// for the RL agents.
    pub policies: Policies,
    /// The controller's settings for every HLPO and Planning agent.
    pub params: crate::skills::HlpoParams,
}
