//! `hlpo`: the embedded ObjectNav simulator (scenes, agent, sensors,
//! habitat-lab's measures, recordings), its agents and the evaluator.

pub mod agents;
pub mod dataset;
pub mod eval;
pub mod hlpo_agent;
pub mod mapping;
pub mod noise;
pub mod picture;
pub mod pipeline;
pub mod raycast;
pub mod record;
pub mod rl;
pub mod scene;
pub mod sensors;
pub mod sim;
pub mod skills;
