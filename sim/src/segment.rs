//! The paper's data-preparation module: a segmenter labels every pixel of
//! an RGB frame with an ObjectNav category or background, and the
//! environment hands agents the pixels of their goal's category as the
//! goal mask, instead of the semantic camera's; a depth estimator gives
//! every pixel a depth, handed to agents instead of the depth camera's.
//! `sim` knows only these traits; the networks that implement them live
//! in `hlpo-rl` and `onnx-segmenter`, so the simulator links no learning
//! framework.

use crate::sensors::{habitat_depth, nearest_source, CameraSpec, DepthSpec};
use std::sync::Arc;

/// Class 0 is background; class `1 + k` is `scene::vocab::OBJECTNAV_CATEGORIES[k]`.
pub const CLASSES: usize = 1 + scene::vocab::OBJECTNAV_CATEGORIES.len();

pub trait Segmenter: Send + Sync {
    /// The (width, height) of the RGB frame it reads; the environment
    /// renders one at that size with the semantic camera's pose and field
    /// of view.
    fn input_size(&self) -> [usize; 2];
    /// One class per pixel, row-major, of a `input_size` frame.
    fn classify(&self, rgb: &[[u8; 3]]) -> Vec<u8>;
}

/// The shipped segmenter's run folder inside a models folder (beside the
/// skills' `PRESET/SKILL/` folders, listed in the same `SHA256SUMS`).
pub const SHIPPED_DIR: &str = "segmenter";

/// The shipped segmenter's files that evaluation loads, as `SHA256SUMS`
/// names them (checked before they load).
pub const SHIPPED_FILES: [&str; 2] = ["segmenter/config.json", "segmenter/model.bpk"];

/// Whether `models`' `SHA256SUMS` lists a segmenter (`SHIPPED_FILES`); an
/// error names a broken manifest.
pub fn ships_segmenter(models: &std::path::Path) -> Result<bool, String> {
    let manifest = models.join(scene::checksums::MANIFEST);
    let text = match std::fs::read_to_string(&manifest) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(false),
        Err(e) => return Err(format!("{}: {e}", manifest.display())),
    };
    let sums =
        scene::checksums::parse(&text).map_err(|e| format!("{}: {e}", manifest.display()))?;
    Ok(SHIPPED_FILES.iter().all(|f| sums.contains_key(*f)))
}

/// Whether a `--segmenter` path names a user's ONNX model (else it is a
/// `hlpo train segmenter` run folder).
pub fn is_onnx_model(path: &std::path::Path) -> bool {
    path.extension().is_some_and(|e| e == "onnx")
}

/// Where the JSON of a user's ONNX segmenter `model` is (`onnx-segmenter`
/// reads it; the pipeline hashes it): beside it, same stem.
pub fn onnx_spec_path(model: &std::path::Path) -> std::path::PathBuf {
    model.with_extension("json")
}

/// Depth from RGB (`hlpo eval --depth learned`): a network that reads an
/// RGB frame and gives every pixel a planar depth in metres; the
/// environment hands agents that, clipped and normalised as the depth
/// camera's would be, instead of the depth camera's.
pub trait DepthEstimator: Send + Sync {
    /// The (width, height) of the RGB frame it reads, rendered with the
    /// depth camera's pose and field of view.
    fn input_size(&self) -> [usize; 2];
    /// The horizontal field of view it was trained at: a depth camera of
    /// another one would read the frame's geometry wrong.
    fn hfov_deg(&self) -> f64;
    /// Metres per pixel, row-major, of an `input_size` frame.
    fn estimate(&self, rgb: &[[u8; 3]]) -> Vec<f32>;
}

/// A depth estimator in a `SimConfig` (cloned with it, never serialised).
#[derive(Clone)]
pub struct DepthEstimatorHandle(pub Arc<dyn DepthEstimator>);

impl std::fmt::Debug for DepthEstimatorHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [w, h] = self.0.input_size();
        write!(f, "DepthEstimator({w} × {h})")
    }
}

/// The depth frame at `spec`'s size from estimated metres of `size`: each
/// pixel reads its nearest estimate, then the camera's clipping and
/// normalisation.
pub fn depth_from_estimate(estimate: &[f32], size: [usize; 2], spec: &DepthSpec) -> Vec<f32> {
    let [ew, eh] = size;
    let cam = &spec.camera;
    let mut out = Vec::with_capacity(cam.width * cam.height);
    for j in 0..cam.height {
        let sj = nearest_source(j, eh, cam.height);
        for i in 0..cam.width {
            let d = estimate[sj * ew + nearest_source(i, ew, cam.width)];
            out.push(habitat_depth(spec, d));
        }
    }
    out
}

/// A segmenter in a `SimConfig` (cloned with it, never serialised).
#[derive(Clone)]
pub struct SegmenterHandle(pub Arc<dyn Segmenter>);

impl std::fmt::Debug for SegmenterHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let [w, h] = self.0.input_size();
        write!(f, "Segmenter({w} × {h})")
    }
}

/// The class of a goal category (`None` outside the 21 ObjectNav ones: a
/// segmenter of those never labels it).
pub fn class_of(category: &str) -> Option<u8> {
    scene::vocab::objectnav_index(category).map(|k| 1 + k as u8)
}

/// The camera the segmenter reads: `like`'s pose and field of view at the
/// segmenter's size, every pixel.
pub fn input_camera(like: &CameraSpec, size: [usize; 2]) -> CameraSpec {
    CameraSpec {
        width: size[0],
        height: size[1],
        stride: 1,
        resampled_to: Vec::new(),
        ..like.clone()
    }
}

/// The goal mask at `spec`'s size from a class map of `size`: each mask
/// pixel reads its nearest class pixel.
pub fn goal_mask_from_classes(
    classes: &[u8],
    size: [usize; 2],
    spec: &CameraSpec,
    goal: Option<u8>,
) -> Vec<bool> {
    let [cw, ch] = size;
    let mut out = Vec::with_capacity(spec.width * spec.height);
    for j in 0..spec.height {
        let sj = nearest_source(j, ch, spec.height);
        for i in 0..spec.width {
            let c = classes[sj * cw + nearest_source(i, cw, spec.width)];
            out.push(goal == Some(c));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_class_map_is_read_by_nearest_pixel_at_the_mask_size() {
        let spec = input_camera(
            &CameraSpec {
                width: 4,
                height: 2,
                hfov_deg: 79.0,
                position: [0.0, 0.88, 0.0],
                stride: 2,
                resampled_to: Vec::new(),
            },
            [4, 2],
        );
        // A 2 × 1 class map doubled to 4 × 2 by hand: left half class 3.
        let mask = goal_mask_from_classes(&[3, 5], [2, 1], &spec, Some(3));
        assert_eq!(
            mask,
            vec![true, true, false, false, true, true, false, false]
        );
        assert!(goal_mask_from_classes(&[3, 5], [2, 1], &spec, None)
            .iter()
            .all(|&m| !m));
        assert_eq!(class_of("chair"), Some(1));
        assert_eq!(CLASSES, 22);
        assert_eq!(class_of("door"), None);
    }
}
