//! Reinforcement learning for HLPO's skills and the RL baselines: the
//! networks, PPO, the skill tasks and their rewards, and the DD-PPO
//! trainer (`hlpo train`).

pub mod comm;
pub mod curves;
pub mod depth_net;
pub mod flat;
pub mod mapcrop;
pub mod nets;
pub mod plain_unet;
pub mod policy;
pub mod ppo;
pub mod presets;
pub mod segmenter;
pub mod tasks;
pub mod train;
