//! `sim`: the embedded ObjectNav simulator. Scene loading (`world`), ray
//! casting, sensors, the environment with habitat-lab's measures (`env`),
//! ObjectNav-v1 episodes (`dataset`) made ready to run (`prepare`), the
//! semantic noise model, the learned goal mask's segmenter interface, MCAP recordings and trajectory pictures. It knows
//! no agent and links no learning framework.

pub mod dataset;
pub mod env;
pub mod noise;
pub mod picture;
pub mod prepare;
pub mod raycast;
pub mod record;
pub mod segment;
pub mod sensors;
pub mod world;
