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
    CellIndex::new(points, radius).map(|i, p, d| {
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
        let eig = SymmetricEigen::new(c);
        let k = eig.eigenvalues.imin();
        let mut n = eig.eigenvectors.column(k).into_owned();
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

#[cfg(test)]
mod tests {
    use super::*;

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
