//! Geometry processing from registered scans (or mesh exports) to scene
//! products: the merged cloud (`scan2scene cloud`) and the scene build
//! (`scan2scene build`: cleaning, levelling, carving, TSDF reconstruction,
//! mesh clean-up, texture atlas, semantics, the scene folder).

pub mod build;
pub mod carve;
pub mod cell_index;
pub mod clean;
pub mod cleanup;
pub mod cloud;
pub mod inspect;
pub mod level;
pub mod neighbours;
pub mod normals;
pub mod preview;
pub mod quality;
pub mod semantics;
pub mod simplify;
pub mod texture;
pub mod tripod;
pub mod tsdf;
pub mod voxel;
