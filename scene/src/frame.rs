//! The one place where scanner axes become scene axes.
//!
//! Scanner exports (E57, PTX, PTS, LAS) are Z-up. The scene frame is glTF's and
//! Habitat's: Y-up, right-handed, −Z forward. The conversion is a rotation of
//! −90° about X: `(x, y, z)_scan → (x, z, −y)_scene`. It is applied once, when
//! points leave `ingest` for a scene-frame product (`scan2scene cloud`, the
//! mesh stage); everything `ingest` reports (bounds, poses) stays in the
//! file's own registered frame, as written.

use nalgebra::Matrix3;

/// Rotation matrix taking Z-up scanner coordinates to the Y-up scene frame.
pub const SCAN_TO_SCENE: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]];

/// Z-up scanner point → Y-up scene point.
#[inline]
pub fn scan_to_scene(p: [f64; 3]) -> [f64; 3] {
    // `0.0 - y` rather than `-y`: no negative zeros in outputs.
    [p[0], p[2], 0.0 - p[1]]
}

/// Y-up scene point → Z-up scanner point (inverse of [`scan_to_scene`]).
#[inline]
pub fn scene_to_scan(p: [f64; 3]) -> [f64; 3] {
    [p[0], 0.0 - p[2], p[1]]
}

/// [`SCAN_TO_SCENE`] as a nalgebra matrix.
pub fn scan_to_scene_matrix() -> Matrix3<f64> {
    let m = SCAN_TO_SCENE;
    Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn up_maps_to_up_and_handedness_is_kept() {
        assert_eq!(scan_to_scene([0.0, 0.0, 1.0]), [0.0, 1.0, 0.0]);
        // Scanner +Y (forward in a Z-up world) becomes scene −Z (glTF forward).
        assert_eq!(scan_to_scene([0.0, 1.0, 0.0]), [0.0, 0.0, -1.0]);
        let m = scan_to_scene_matrix();
        assert!((m.determinant() - 1.0).abs() < 1e-12);
        let p = [1.5, -2.0, 3.25];
        assert_eq!(scene_to_scan(scan_to_scene(p)), p);
        let v = m * Vector3::new(p[0], p[1], p[2]);
        assert_eq!([v.x, v.y, v.z], scan_to_scene(p));
    }
}
