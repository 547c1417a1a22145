//! Outlier removal with Open3D's definitions, so parameters carry over:
//!
//! - statistical: each point's mean distance to its `k` nearest neighbours
//!   (the point itself included, as Open3D's k-NN search returns it); keep
//!   points whose mean is below `mean + std_ratio · std` over the cloud
//!   (standard deviation with Bessel's correction);
//! - radius: keep points whose neighbour count within `radius`, the point
//!   itself included as Open3D counts it, exceeds `nb_points`.
//!
//! Both return a keep-mask; parallel over points, deterministic.

//! Neighbourhoods come from [`crate::cell_index`], exact like a k-d tree.

use crate::cell_index::{knn_mean_distances, CellIndex};

/// Keep-mask of Open3D's `remove_statistical_outlier(nb_neighbors = k,
/// std_ratio)`; `spacing` is about the cloud's point spacing (the voxel
/// size after down-sampling), a speed hint only.
pub fn statistical_outliers(
    points: &[[f32; 3]],
    k: usize,
    std_ratio: f64,
    spacing: f32,
) -> Vec<bool> {
    // On a surface the k-th neighbour lies about √k/2 spacings away.
    let avg = knn_mean_distances(points, k, spacing * (k as f32).sqrt() * 1.2);
    let valid: Vec<f64> = avg.iter().copied().filter(|&d| d > 0.0).collect();
    if valid.len() < 2 {
        return avg.iter().map(|&d| d > 0.0).collect();
    }
    let mean = valid.iter().sum::<f64>() / valid.len() as f64;
    let var = valid.iter().map(|d| (d - mean) * (d - mean)).sum::<f64>() / (valid.len() - 1) as f64;
    let threshold = mean + std_ratio * var.sqrt();
    avg.iter().map(|&d| d > 0.0 && d < threshold).collect()
}

/// Keep-mask of Open3D's `remove_radius_outlier(nb_points, radius)`.
pub fn radius_outliers(points: &[[f32; 3]], nb_points: usize, radius: f32) -> Vec<bool> {
    let r2 = radius * radius;
    CellIndex::new(points, radius).map_within(radius, |_, _, d| {
        d.iter().filter(|x| x.0 <= r2).count() > nb_points
    })
}

/// The points a mask keeps.
pub fn apply<T: Copy>(items: &[T], keep: &[bool]) -> Vec<T> {
    items
        .iter()
        .zip(keep)
        .filter(|(_, &k)| k)
        .map(|(x, _)| *x)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute-force Open3D definitions, for a cloud small enough to check all pairs.
    fn brute(points: &[[f32; 3]], k: usize, std_ratio: f64) -> Vec<bool> {
        let d = |a: &[f32; 3], b: &[f32; 3]| {
            (((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)) as f64).sqrt()
        };
        let avg: Vec<f64> = points
            .iter()
            .map(|p| {
                let mut ds: Vec<f64> = points.iter().map(|q| d(p, q)).collect();
                ds.sort_by(f64::total_cmp);
                ds[..k].iter().sum::<f64>() / k as f64
            })
            .collect();
        let mean = avg.iter().sum::<f64>() / avg.len() as f64;
        let sd =
            (avg.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / (avg.len() - 1) as f64).sqrt();
        avg.iter()
            .map(|&a| a > 0.0 && a < mean + std_ratio * sd)
            .collect()
    }

    fn cloud() -> Vec<[f32; 3]> {
        // A 20 × 20 grid on a plane plus a few far-off points.
        let mut pts: Vec<[f32; 3]> = (0..400)
            .map(|i| {
                [
                    (i % 20) as f32 * 0.01,
                    (i / 20) as f32 * 0.01,
                    ((i * 7919) % 13) as f32 * 1e-4,
                ]
            })
            .collect();
        pts.extend([[0.5, 0.5, 0.5], [-0.3, 0.1, 0.2], [0.1, 0.1, 0.06]]);
        pts
    }

    #[test]
    fn statistical_matches_the_brute_force_definition() {
        let pts = cloud();
        for (k, r) in [(8, 2.0), (20, 1.0), (5, 0.5)] {
            for spacing in [0.001, 0.01, 0.1] {
                let ours = statistical_outliers(&pts, k, r, spacing);
                assert_eq!(ours, brute(&pts, k, r), "k {k} ratio {r} spacing {spacing}");
            }
        }
        let keep = statistical_outliers(&pts, 8, 2.0, 0.01);
        assert!(!keep[400] && !keep[401], "the far points are outliers");
        assert!(keep[..400].iter().filter(|&&k| k).count() > 380);
    }

    #[test]
    fn radius_counts_the_point_itself() {
        // Three points 1 cm apart on a line, one alone.
        let pts = vec![
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.0],
            [0.02, 0.0, 0.0],
            [1.0, 0.0, 0.0],
        ];
        // Within 1.5 cm: ends see 2 (self + 1), the middle 3, the loner 1.
        assert_eq!(
            radius_outliers(&pts, 1, 0.015),
            vec![true, true, true, false]
        );
        assert_eq!(
            radius_outliers(&pts, 2, 0.015),
            vec![false, true, false, false]
        );
        assert_eq!(
            apply(&[1, 2, 3, 4], &[true, false, true, false]),
            vec![1, 3]
        );
    }
}
