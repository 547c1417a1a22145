//! Reconstruction quality against ground truth, Tanks-and-Temples style:
//! precision (our surface samples within `d` of the truth mesh), recall
//! (truth points within `d` of our mesh) and their harmonic mean.

use parry3d::math::{Isometry, Point};
use parry3d::query::PointQuery;
use parry3d::shape::TriMesh;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct FScore {
    pub threshold: f64,
    pub precision: f64,
    pub recall: f64,
    pub f: f64,
}

fn trimesh(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Option<TriMesh> {
    let v: Vec<Point<f32>> = positions
        .iter()
        .map(|p| Point::new(p[0], p[1], p[2]))
        .collect();
    TriMesh::new(v, triangles.to_vec()).ok()
}

/// Points on a mesh, `density` per m², deterministic (stratified per triangle).
pub fn sample_surface(
    positions: &[[f32; 3]],
    triangles: &[[u32; 3]],
    density: f64,
) -> Vec<[f32; 3]> {
    let mut out = Vec::new();
    let mut carry = 0.0;
    for (t, tri) in triangles.iter().enumerate() {
        let [a, b, c] = tri.map(|i| positions[i as usize].map(|x| x as f64));
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let x = [
            u[1] * w[2] - u[2] * w[1],
            u[2] * w[0] - u[0] * w[2],
            u[0] * w[1] - u[1] * w[0],
        ];
        carry += 0.5 * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt() * density;
        let mut k = 0u64;
        while carry >= 1.0 {
            carry -= 1.0;
            // A low-discrepancy point in the triangle.
            let (mut s, mut r) = (
                ((k as f64 + 0.5) * 0.618_033_988_75 + t as f64 * 0.37).fract(),
                ((k as f64 + 0.5) * 0.754_877_666_2 + t as f64 * 0.59).fract(),
            );
            if s + r > 1.0 {
                s = 1.0 - s;
                r = 1.0 - r;
            }
            out.push([0, 1, 2].map(|i| (a[i] + s * u[i] + r * w[i]) as f32));
            k += 1;
        }
    }
    out
}

fn share_within(points: &[[f32; 3]], mesh: &TriMesh, d: f64) -> f64 {
    if points.is_empty() {
        return 0.0;
    }
    let n = points
        .par_iter()
        .filter(|p| {
            let q = Point::new(p[0], p[1], p[2]);
            let proj = mesh.project_point(&Isometry::identity(), &q, false);
            ((proj.point - q).norm() as f64) <= d
        })
        .count();
    n as f64 / points.len() as f64
}

/// F-scores at each threshold: `ours` (positions, triangles) against the
/// truth mesh and the truth's visible points, all in one frame.
pub fn fscore(
    ours: (&[[f32; 3]], &[[u32; 3]]),
    truth: (&[[f32; 3]], &[[u32; 3]]),
    truth_points: &[[f32; 3]],
    thresholds: &[f64],
) -> Vec<FScore> {
    let (Some(our_mesh), Some(truth_mesh)) = (trimesh(ours.0, ours.1), trimesh(truth.0, truth.1))
    else {
        return thresholds
            .iter()
            .map(|&t| FScore {
                threshold: t,
                precision: 0.0,
                recall: 0.0,
                f: 0.0,
            })
            .collect();
    };
    // One sample per 4 cm² of our surface.
    let samples = sample_surface(ours.0, ours.1, 2500.0);
    thresholds
        .iter()
        .map(|&t| {
            let precision = share_within(&samples, &truth_mesh, t);
            let recall = share_within(truth_points, &our_mesh, t);
            let f = if precision + recall > 0.0 {
                2.0 * precision * recall / (precision + recall)
            } else {
                0.0
            };
            FScore {
                threshold: t,
                precision,
                recall,
                f,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mesh_against_itself_and_against_a_shifted_copy() {
        let pos = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let tris = vec![[0, 1, 2], [0, 2, 3]];
        let pts = sample_surface(&pos, &tris, 10_000.0);
        assert!((pts.len() as f64 - 10_000.0).abs() <= 1.0, "{}", pts.len());
        let same = fscore((&pos, &tris), (&pos, &tris), &pts, &[0.01]);
        assert!((same[0].f - 1.0).abs() < 1e-12);
        // Raised by 1.5 cm: nothing within 1 cm, everything within 2 cm.
        let up: Vec<[f32; 3]> = pos.iter().map(|p| [p[0], p[1], 0.015]).collect();
        let s = fscore((&up, &tris), (&pos, &tris), &pts, &[0.01, 0.02]);
        assert_eq!((s[0].precision, s[0].recall), (0.0, 0.0));
        assert_eq!((s[1].precision, s[1].recall, s[1].f), (1.0, 1.0, 1.0));
    }
}
