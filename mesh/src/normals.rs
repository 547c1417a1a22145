//! Normals by principal component analysis of each point's neighbourhood
//! (Open3D's hybrid search: at most `max_nn` neighbours within `radius`),
//! oriented towards the point's own scanner position.

use crate::cell_index::{nearest_n, CellIndex};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Unit normals; `[0, 0, 0]` where fewer than three neighbours were found.
/// `viewpoint(i)` gives point `i`'s scanner origin.
pub fn estimate(
    points: &[[f32; 3]],
    radius: f32,
    max_nn: usize,
    viewpoint: &(dyn Fn(usize) -> [f32; 3] + Sync),
) -> Vec<[f32; 3]> {
    let r2 = radius * radius;
    CellIndex::new(points, radius).map_within(radius, |i, p, d| {
        d.retain(|x| x.0 <= r2);
        nearest_n(d, max_nn);
        if d.len() < 3 {
            return [0.0; 3];
        }
        // Covariance about the neighbourhood mean, in f64 for stability.
        let mut mean = Vector3::zeros();
        for &(_, j) in d.iter() {
            let q = points[j as usize];
            mean += Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64);
        }
        mean /= d.len() as f64;
        let mut c = Matrix3::zeros();
        for &(_, j) in d.iter() {
            let q = points[j as usize];
            let v = Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64) - mean;
            c += v * v.transpose();
        }
        let mut n = smallest_eigenvector(&c).unwrap_or_else(|| {
            let eig = SymmetricEigen::new(c);
            eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned()
        });
        let v = viewpoint(i as usize);
        let to_view = Vector3::new(
            (v[0] - p[0]) as f64,
            (v[1] - p[1]) as f64,
            (v[2] - p[2]) as f64,
        );
        if n.dot(&to_view) < 0.0 {
            n = -n;
        }
        [n.x as f32, n.y as f32, n.z as f32]
    })
}

/// The unit eigenvector of a symmetric 3 × 3 matrix's smallest eigenvalue
/// in closed form (eigenvalues by the trigonometric method, the vector as
/// the widest cross product of two rows of `A − λI`, as Open3D's
/// `FastEigen3x3` does); `None` when the smallest eigenvalue is (nearly)
/// repeated and the vector is not determined that way. Why: the iterative
/// solver was a third of the normals stage.
pub fn smallest_eigenvector(a: &Matrix3<f64>) -> Option<Vector3<f64>> {
    let scale = a.amax();
    if scale == 0.0 || !scale.is_finite() {
        return None;
    }
    let a = a / scale;
    let off = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let q = a.trace() / 3.0;
    let lambda = if off == 0.0 {
        a[(0, 0)].min(a[(1, 1)]).min(a[(2, 2)])
    } else {
        let p2 =
            (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2) + 2.0 * off;
        let p = (p2 / 6.0).sqrt();
        let b = (a - Matrix3::identity() * q) / p;
        let phi = (b.determinant() / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
        q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos()
    };
    let m = a - Matrix3::identity() * lambda;
    let (r0, r1, r2) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let best = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)]
        .into_iter()
        .max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))?;
    // Rows of a rank-2 matrix of unit scale: a tiny cross product means
    // rank 1, a repeated smallest eigenvalue.
    let n2 = best.norm_squared();
    (n2 > 1e-18).then(|| best / n2.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closed_form_eigenvector_equals_nalgebra_s_solver() {
        // Covariances of random flattened point sets: thin discs at random
        // orientations, the kind a surface neighbourhood has.
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut checked = 0;
        for case in 0..2000 {
            let flat = [1.0, 0.3, 0.05, 0.01, 0.001][case % 5];
            let axes = nalgebra::Rotation3::new(Vector3::new(next(), next(), next()) * 6.0);
            let mut c = Matrix3::zeros();
            for _ in 0..30 {
                let v = axes * Vector3::new(next(), next() * 0.8, next() * flat);
                c += v * v.transpose();
            }
            let eig = SymmetricEigen::new(c);
            let want = eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned();
            let mut ev: Vec<f64> = eig.eigenvalues.iter().copied().collect();
            ev.sort_by(f64::total_cmp);
            let got = smallest_eigenvector(&c).expect("a well-separated smallest eigenvalue");
            // The closer the two smallest eigenvalues, the less either
            // solver's vector means; the bound scales with the gap.
            let gap = (ev[1] - ev[0]) / ev[2];
            assert!(
                1.0 - got.dot(&want).abs() < 1e-12 / gap.powi(2),
                "case {case}: {got:?} vs {want:?}, gap {gap}"
            );
            checked += 1;
        }
        assert_eq!(checked, 2000);
        // Degenerate: a repeated smallest eigenvalue has no unique vector.
        assert!(
            smallest_eigenvector(&Matrix3::from_diagonal(&Vector3::new(1.0, 1e-30, 1e-30)))
                .is_none()
        );
        assert!(smallest_eigenvector(&Matrix3::zeros()).is_none());
        // Diagonal matrices: the axis of the smallest entry.
        let d =
            smallest_eigenvector(&Matrix3::from_diagonal(&Vector3::new(3.0, 0.5, 2.0))).unwrap();
        assert!((d.y.abs() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_tilted_plane_has_its_normal_towards_the_scanner() {
        // Plane z = 0.5 x, normal ∝ (-0.5, 0, 1); scanners above and below.
        let pts: Vec<[f32; 3]> = (0..900)
            .map(|i| {
                let (x, y) = ((i % 30) as f32 * 0.01, (i / 30) as f32 * 0.01);
                [x, y, 0.5 * x]
            })
            .collect();
        let want = Vector3::new(-0.5f64, 0.0, 1.0).normalize();
        for (eye, sign) in [([0.1, 0.1, 2.0], 1.0), ([0.1, 0.1, -2.0], -1.0)] {
            let n = estimate(&pts, 0.05, 30, &|_| eye);
            for m in &n {
                let m = Vector3::new(m[0] as f64, m[1] as f64, m[2] as f64);
                assert!((m.dot(&want) - sign).abs() < 1e-4, "{m:?}");
            }
        }
        // Isolated points get no normal.
        let lone = vec![[0.0, 0.0, 0.0], [5.0, 5.0, 5.0], [9.0, 0.0, 0.0]];
        assert!(estimate(&lone, 0.05, 30, &|_| [0.0, 0.0, 1.0])
            .iter()
            .all(|n| *n == [0.0; 3]));
    }
}
