//! The shared vocabulary of the pipeline: scan setups, point chunks, images,
//! meshes, the axis convention and atomic output. Every stage speaks these
//! types; none of them does I/O on scanner formats (that is `ingest`).

pub mod bad_inputs;
pub mod checksums;
pub mod draw;
pub mod folder;
pub mod font;
pub mod frame;
pub mod glb;
pub mod grid_hash;
pub mod hash;
pub mod mesh;
pub mod objects;
pub mod output;
pub mod ply;
pub mod points;
pub mod pose;
pub mod rng;
pub mod room_stats;
pub mod vec3;
pub mod vocab;

pub use frame::{scan_to_scene, SCAN_TO_SCENE};
pub use mesh::{Material, Mesh, Texture, UpAxis};
pub use points::{
    Bounds, DropCounts, Fields, ImageInfo, ImageProjection, PointChunk, SetupInfo, SetupMatch,
};
pub use pose::Pose;
