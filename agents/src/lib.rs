//! `agents`: what acts in the simulator. The `Agent` trait and the one
//! registry of agents, motion with habitat's discrete actions, the agent's
//! own map, HLPO's skills and controller (the paper's Algorithm 1), the
//! classical baselines, and the evaluator over a factory of agents.
//! Trained networks enter through `agent::TrainedPolicy` (`hlpo-rl`), so
//! nothing here links a learning framework.

pub mod agent;
pub mod classical;
pub mod controller;
pub mod eval;
pub mod mapping;
pub mod motion;
pub mod registry;
pub mod skills;
