//! Geometry processing from registered scans to scene products. For now: the
//! merged, registered, optionally voxel-down-sampled cloud (`scan2scene cloud`),
//! and the first cleaning stages of `scan2scene build` (outlier removal and
//! normals, with Open3D's definitions).

pub mod build;
pub mod carve;
pub mod cell_index;
pub mod clean;
pub mod cleanup;
pub mod cloud;
pub mod grid_hash;
pub mod level;
pub mod neighbours;
pub mod normals;
pub mod preview;
pub mod quality;
pub mod semantics;
pub mod simplify;
pub mod texture;
pub mod tsdf;
pub mod voxel;
