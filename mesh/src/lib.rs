//! Geometry processing from registered scans to scene products. For now: the
//! merged, registered, optionally voxel-down-sampled cloud (`scan2scene cloud`).

pub mod cloud;
pub mod voxel;
