//! Landmarks: the robot body, navigability, geodesics and rooms of a scene
//! folder (bin `mklandmarks`, issue 5).

pub mod auto;
pub mod body;
pub mod file;
pub mod fmm;
pub mod import;
pub mod nav;
pub mod object_edit;
pub mod propose;
pub mod quality;
pub mod render;
pub mod rooms;
pub mod serve;
