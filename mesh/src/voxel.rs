//! Streaming voxel down-sampling: the centroid of position, intensity and
//! colour per occupied voxel (Open3D's `voxel_down_sample` definition), with
//! the setup that contributed most points to the voxel.
//!
//! Determinism: each setup accumulates on its own in stream order; setups are
//! merged in setup order and voxels emitted sorted by voxel index, so the
//! output does not depend on thread scheduling.

use crate::grid_hash::GridMap;

/// 40 bytes: positions are summed relative to the voxel's centre in f32
/// (exact enough: offsets are within ±size/2), which halves the memory
/// traffic of the hash map against f64 world sums.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cell {
    pub sum: [f32; 3],
    pub intensity: f32,
    pub color: [u32; 3],
    pub count: u32,
    /// (setup, points it put here): the majority setup after merging.
    pub setup: (u32, u32),
}

/// Voxels of one setup (or of a merge).
pub struct VoxelGrid {
    pub size: f64,
    /// Grid origin (voxel (0,0,0) spans `[origin, origin + size)`).
    pub origin: [f64; 3],
    pub cells: GridMap<[i64; 3], Cell>,
}

impl VoxelGrid {
    pub fn new(size: f64, origin: [f64; 3]) -> Self {
        Self {
            size,
            origin,
            cells: GridMap::default(),
        }
    }

    /// Voxel centres on multiples of `size`. Why not corners: surfaces built
    /// on round coordinates (virtual buildings, CAD) would straddle voxel
    /// faces and double the count (3.37 M vs 2.42 M voxels measured on a
    /// virtual scan); Open3D avoids this by anchoring at min − size/2, which
    /// a stream cannot know up front.
    pub fn centred(size: f64) -> Self {
        Self::new(size, [-size / 2.0; 3])
    }

    #[inline]
    pub fn key(&self, p: [f64; 3]) -> [i64; 3] {
        [0, 1, 2].map(|k| ((p[k] - self.origin[k]) / self.size).floor() as i64)
    }

    /// The centre of voxel `k`.
    #[inline]
    pub fn centre(&self, k: [i64; 3]) -> [f64; 3] {
        [0, 1, 2].map(|i| self.origin[i] + (k[i] as f64 + 0.5) * self.size)
    }

    #[inline]
    pub fn add(&mut self, p: [f64; 3], intensity: f32, color: [u8; 3], setup: u32) {
        let key = self.key(p);
        let centre = self.centre(key);
        let c = self.cells.entry(key).or_default();
        for k in 0..3 {
            c.sum[k] += (p[k] - centre[k]) as f32;
            c.color[k] += color[k] as u32;
        }
        c.intensity += intensity;
        c.count += 1;
        c.setup = (setup, c.setup.1 + 1);
    }

    /// Fold `other` (a later setup) into `self`.
    pub fn merge(&mut self, other: VoxelGrid) {
        let mut keys: Vec<_> = other.cells.into_iter().collect();
        keys.sort_unstable_by_key(|(k, _)| *k);
        for (k, o) in keys {
            let c = self.cells.entry(k).or_default();
            for i in 0..3 {
                c.sum[i] += o.sum[i];
                c.color[i] += o.color[i];
            }
            c.intensity += o.intensity;
            c.count += o.count;
            // Strictly more wins, so ties keep the earlier setup.
            if o.setup.1 > c.setup.1 {
                c.setup = o.setup;
            }
        }
    }

    /// Centroids sorted by voxel index.
    pub fn centroids(&self) -> Vec<([f64; 3], f32, [u8; 3], u32)> {
        let mut keys: Vec<_> = self.cells.iter().collect();
        keys.sort_unstable_by_key(|(k, _)| **k);
        keys.into_iter()
            .map(|(k, c)| {
                let n = c.count as f64;
                let centre = self.centre(*k);
                (
                    [0, 1, 2].map(|i| centre[i] + c.sum[i] as f64 / n),
                    (c.intensity as f64 / n) as f32,
                    c.color.map(|s| (s as f64 / n).round() as u8),
                    c.setup.0,
                )
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centroid_and_majority_setup_by_hand() {
        let mut a = VoxelGrid::new(1.0, [0.0; 3]);
        a.add([0.1, 0.1, 0.1], 0.2, [10, 20, 30], 0);
        a.add([0.3, 0.5, 0.9], 0.4, [30, 40, 50], 0);
        a.add([1.5, 0.5, 0.5], 1.0, [0, 0, 0], 0);
        let mut b = VoxelGrid::new(1.0, [0.0; 3]);
        for _ in 0..3 {
            b.add([0.5, 0.5, 0.5], 0.0, [0, 0, 0], 1);
        }
        a.merge(b);
        let c = a.centroids();
        assert_eq!(c.len(), 2);
        // Voxel (0,0,0): five points, mean of the hand-listed coordinates
        // (to f32 precision of the offsets from the voxel centre).
        let (p, i, col, setup) = c[0];
        assert!((p[0] - (0.1 + 0.3 + 1.5) / 5.0).abs() < 1e-7);
        assert!((p[2] - (0.1 + 0.9 + 1.5) / 5.0).abs() < 1e-7);
        assert!((i - 0.12).abs() < 1e-6);
        assert_eq!(col, [8, 12, 16]);
        assert_eq!(setup, 1, "setup 1 put 3 of 5 points here");
        assert!((0..3).all(|k| (c[1].0[k] - [1.5, 0.5, 0.5][k]).abs() < 1e-7));
        assert_eq!(c[1].3, 0);
    }

    #[test]
    fn negative_coordinates_floor_into_their_own_voxel() {
        let g = VoxelGrid::new(0.5, [0.0; 3]);
        assert_eq!(g.key([-0.1, 0.1, -0.6]), [-1, 0, -2]);
    }
}
