//! Setup poses: scan frame → registered file frame.

use nalgebra::{Matrix3, Matrix4, Rotation3, UnitQuaternion, Vector3};

/// A setup's pose as a column-vector 4×4 affine (`p_file = M · [p_scan, 1]`).
///
/// Kept as a full matrix because PTX headers may carry a non-rigid 4×4, which
/// is applied as written; `rotation_xyzw` then reports the nearest rotation.
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    pub matrix: Matrix4<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self {
            matrix: Matrix4::identity(),
        }
    }
}

impl Pose {
    /// From a quaternion given as w, x, y, z (E57 order) and a translation.
    pub fn from_wxyz_translation(q: [f64; 4], t: [f64; 3]) -> Self {
        let uq = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
        let mut m = uq.to_homogeneous();
        m[(0, 3)] = t[0];
        m[(1, 3)] = t[1];
        m[(2, 3)] = t[2];
        Self { matrix: m }
    }

    /// From a 4×4 written in row-vector form (`p' = [p, 1] · M`), as PTX does.
    pub fn from_row_vector_rows(rows: [[f64; 4]; 4]) -> Self {
        let mut m = Matrix4::zeros();
        for (i, row) in rows.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                m[(j, i)] = *v;
            }
        }
        Self { matrix: m }
    }

    #[inline]
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let m = &self.matrix;
        [
            m[(0, 0)] * p[0] + m[(0, 1)] * p[1] + m[(0, 2)] * p[2] + m[(0, 3)],
            m[(1, 0)] * p[0] + m[(1, 1)] * p[1] + m[(1, 2)] * p[2] + m[(1, 3)],
            m[(2, 0)] * p[0] + m[(2, 1)] * p[1] + m[(2, 2)] * p[2] + m[(2, 3)],
        ]
    }

    pub fn translation(&self) -> [f64; 3] {
        [
            self.matrix[(0, 3)],
            self.matrix[(1, 3)],
            self.matrix[(2, 3)],
        ]
    }

    pub fn linear(&self) -> Matrix3<f64> {
        self.matrix.fixed_view::<3, 3>(0, 0).into_owned()
    }

    /// Whether the linear part is a proper rotation (orthonormal, det +1) and
    /// the bottom row is `0 0 0 1`, within `tol`.
    pub fn is_rigid(&self, tol: f64) -> bool {
        let r = self.linear();
        let ortho = (r.transpose() * r - Matrix3::identity()).abs().max();
        let bottom = self.matrix.row(3);
        ortho <= tol
            && (r.determinant() - 1.0).abs() <= tol
            && bottom[0].abs() <= tol
            && bottom[1].abs() <= tol
            && bottom[2].abs() <= tol
            && (bottom[3] - 1.0).abs() <= tol
    }

    /// The rotation as `[x, y, z, w]`; for a non-rigid matrix the nearest rotation.
    pub fn rotation_xyzw(&self) -> [f64; 4] {
        let r = self.linear();
        let rot = if self.is_rigid(1e-9) {
            Rotation3::from_matrix_unchecked(r)
        } else {
            Rotation3::from_matrix_eps(&r, 1e-12, 100, Rotation3::identity())
        };
        let q = UnitQuaternion::from_rotation_matrix(&rot);
        // One sign for the same rotation, so outputs are stable.
        let q = if q.w < 0.0 {
            UnitQuaternion::new_unchecked(-q.into_inner())
        } else {
            q
        };
        [q.i, q.j, q.k, q.w]
    }

    /// Position of the scanner (the scan frame origin) in the file frame.
    pub fn origin(&self) -> Vector3<f64> {
        Vector3::from(self.translation())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_pose_rotates_like_a_hand_computation() {
        // 90° about Z: w = cos 45°, z = sin 45°. (1,0,0) → (0,1,0), then translated.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let pose = Pose::from_wxyz_translation([h, 0.0, 0.0, h], [10.0, 20.0, 30.0]);
        let p = pose.apply([1.0, 0.0, 0.0]);
        assert!(
            (p[0] - 10.0).abs() < 1e-12
                && (p[1] - 21.0).abs() < 1e-12
                && (p[2] - 30.0).abs() < 1e-12
        );
        let q = pose.rotation_xyzw();
        assert!((q[2] - h).abs() < 1e-12 && (q[3] - h).abs() < 1e-12);
        assert!(pose.is_rigid(1e-9));
    }

    #[test]
    fn row_vector_matrix_puts_translation_on_the_fourth_row() {
        let pose = Pose::from_row_vector_rows([
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 2.0, 0.0],
            [5.0, 6.0, 7.0, 1.0],
        ]);
        assert_eq!(pose.apply([1.0, 1.0, 1.0]), [6.0, 7.0, 9.0]);
        assert!(!pose.is_rigid(1e-6));
        assert_eq!(pose.translation(), [5.0, 6.0, 7.0]);
    }
}
