//! Landmarks: the agent model, navigability, geodesics and rooms of a scene
//! folder (bin `mklandmarks`, issue 5). For now: geodesic distance fields by
//! the fast marching method.

pub mod fmm;
