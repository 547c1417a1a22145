//! Neighbourhoods of every point of a cloud at once, cell by cell.
//!
//! Points are bucketed into cubic cells; each cell gathers the points of
//! its 27-cell block once, and every point of the cell measures its
//! distances to that shared candidate list. Why: per-point k-d tree
//! queries spent 70 % of the cleaning stages descending the tree again for
//! each of millions of neighbouring points; here the neighbourhood search is
//! shared by the points of a cell and the distance loop is a flat scan.
//!
//! Exactness: every point within `cell` of a point lies in its block, so a
//! radius query with radius ≤ `cell` is exact, and a k-NN query is exact
//! when its k-th distance is ≤ `cell`; [`knn_mean_distances`] retries the
//! others with a doubled cell until none is left.

use crate::grid_hash::GridMap;
use rayon::prelude::*;

pub struct CellIndex {
    /// Point ids sorted by cell.
    ids: Vec<u32>,
    /// Positions in `ids` order.
    sorted: Vec<[f32; 3]>,
    /// Occupied cells in key order: (packed key, start of its run in `ids`;
    /// the run ends where the next cell's starts).
    cells: Vec<(u64, u32)>,
    lookup: GridMap<u64, u32>,
}

const BITS: u32 = 21;
const LIMIT: i64 = 1 << BITS;

fn pack(c: [i64; 3]) -> Option<u64> {
    c.iter()
        .all(|&v| (0..LIMIT).contains(&v))
        .then(|| ((c[2] as u64) << (2 * BITS)) | ((c[1] as u64) << BITS) | c[0] as u64)
}

fn unpack(k: u64) -> [i64; 3] {
    let m = (LIMIT - 1) as u64;
    [
        (k & m) as i64,
        ((k >> BITS) & m) as i64,
        (k >> (2 * BITS)) as i64,
    ]
}

impl CellIndex {
    /// Panics if the cloud spans more than 2^21 cells along an axis (20 km
    /// at 1 cm), which no building does.
    pub fn new(points: &[[f32; 3]], cell: f32) -> Self {
        // Cell coordinates are taken relative to the cloud's lower corner,
        // so they fit the 21 bits per axis of a packed key.
        let base = points
            .iter()
            .fold([f32::INFINITY; 3], |b, p| [0, 1, 2].map(|i| b[i].min(p[i])));
        let coords = |p: &[f32; 3]| [0, 1, 2].map(|i| ((p[i] - base[i]) / cell).floor() as i64);
        let mut keyed: Vec<(u64, u32)> = points
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                (
                    pack(coords(p)).expect("the cloud fits 2^21 cells per axis"),
                    i as u32,
                )
            })
            .collect();
        keyed.par_sort_unstable();
        let ids: Vec<u32> = keyed.iter().map(|k| k.1).collect();
        let sorted: Vec<[f32; 3]> = ids.iter().map(|&i| points[i as usize]).collect();
        let mut cells: Vec<(u64, u32)> = Vec::new();
        for (n, k) in keyed.iter().enumerate() {
            if cells.last().is_none_or(|c| c.0 != k.0) {
                cells.push((k.0, n as u32));
            }
        }
        let mut lookup = GridMap::default();
        lookup.reserve(cells.len());
        for (i, c) in cells.iter().enumerate() {
            lookup.insert(c.0, i as u32);
        }
        Self {
            ids,
            sorted,
            cells,
            lookup,
        }
    }

    fn run(&self, c: usize) -> std::ops::Range<usize> {
        let start = self.cells[c].1 as usize;
        let end = self
            .cells
            .get(c + 1)
            .map_or(self.sorted.len(), |n| n.1 as usize);
        start..end
    }

    /// `f(id, point, candidates)` for every point, where `candidates` holds
    /// (squared distance, id) of every point in its 27-cell block (itself
    /// included), unordered. One result per point, in id order.
    pub fn map<T: Send>(
        &self,
        f: impl Fn(u32, &[f32; 3], &mut Vec<(f32, u32)>) -> T + Sync,
    ) -> Vec<T> {
        self.map_some(None, f).into_iter().map(|(_, r)| r).collect()
    }

    /// [`map`](Self::map) over the points with `wanted[id]` only, as
    /// (id, result) in id order.
    pub fn map_some<T: Send>(
        &self,
        wanted: Option<&[bool]>,
        f: impl Fn(u32, &[f32; 3], &mut Vec<(f32, u32)>) -> T + Sync,
    ) -> Vec<(u32, T)> {
        let want = |id: u32| wanted.is_none_or(|w| w[id as usize]);
        let per_cell: Vec<Vec<(u32, T)>> = (0..self.cells.len())
            .into_par_iter()
            .map_init(
                || (Vec::new(), Vec::new()),
                |(block, dist): &mut (Vec<([f32; 3], u32)>, Vec<(f32, u32)>), c| {
                    block.clear();
                    if !self.run(c).any(|s| want(self.ids[s])) {
                        return Vec::new();
                    }
                    let k = unpack(self.cells[c].0);
                    for dz in -1..=1 {
                        for dy in -1..=1 {
                            for dx in -1..=1 {
                                let Some(n) = pack([k[0] + dx, k[1] + dy, k[2] + dz]) else {
                                    continue;
                                };
                                if let Some(&j) = self.lookup.get(&n) {
                                    for s in self.run(j as usize) {
                                        block.push((self.sorted[s], self.ids[s]));
                                    }
                                }
                            }
                        }
                    }
                    let mut out = Vec::with_capacity(self.run(c).len());
                    for s in self.run(c) {
                        if !want(self.ids[s]) {
                            continue;
                        }
                        let p = self.sorted[s];
                        dist.clear();
                        dist.extend(block.iter().map(|(q, id)| {
                            let d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]];
                            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2], *id)
                        }));
                        out.push((self.ids[s], f(self.ids[s], &p, dist)));
                    }
                    out
                },
            )
            .collect();
        let mut all: Vec<(u32, T)> = per_cell.into_iter().flatten().collect();
        all.sort_unstable_by_key(|x| x.0);
        all
    }
}

/// Keep the `n` nearest of `d` (squared distance, id), unordered except
/// that the farthest kept is last; ties resolve by id, the same every run.
pub fn nearest_n(d: &mut Vec<(f32, u32)>, n: usize) {
    let by = |a: &(f32, u32), b: &(f32, u32)| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1));
    if d.len() > n {
        d.select_nth_unstable_by(n - 1, by);
        d.truncate(n);
    } else if let Some(far) = (0..d.len()).max_by(|&i, &j| by(&d[i], &d[j])) {
        let last = d.len() - 1;
        d.swap(far, last);
    }
}

/// Each point's mean distance to its `k` nearest points (itself included,
/// as Open3D counts it; all points when the cloud has fewer), exactly as a
/// k-d tree gives it, starting from cells of `cell_hint` (about the typical
/// k-th neighbour distance; correctness does not depend on it). `-1` when
/// `k` is 0.
pub fn knn_mean_distances(points: &[[f32; 3]], k: usize, cell_hint: f32) -> Vec<f64> {
    let mut out = vec![-1.0f64; points.len()];
    let k = k.min(points.len());
    if k == 0 {
        return out;
    }
    let mut todo: Vec<u32> = (0..points.len() as u32).collect();
    let mut cell = cell_hint.max(1e-6);
    let (lo, hi) = points.iter().fold(
        ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]),
        |(lo, hi), p| {
            (
                [0, 1, 2].map(|i| lo[i].min(p[i])),
                [0, 1, 2].map(|i| hi[i].max(p[i])),
            )
        },
    );
    let span = (0..3).map(|i| hi[i] - lo[i]).fold(0f32, f32::max);
    while !todo.is_empty() {
        // Once a cell spans the cloud, every block holds every point: exact.
        let last = cell > span;
        let index = CellIndex::new(points, cell);
        let mut wanted = vec![false; points.len()];
        for &id in &todo {
            wanted[id as usize] = true;
        }
        let c2 = cell * cell;
        let res = index.map_some(Some(&wanted), |_, _, d| {
            nearest_n(d, k);
            if d.len() < k || (!last && d[k - 1].0 > c2) {
                return None;
            }
            Some(d.iter().map(|x| (x.0 as f64).sqrt()).sum::<f64>() / k as f64)
        });
        todo.clear();
        for (id, r) in res {
            match r {
                Some(m) => out[id as usize] = m,
                None => todo.push(id),
            }
        }
        cell *= 2.0;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbours::Neighbours;

    fn cloud() -> Vec<[f32; 3]> {
        // A plane at 1 cm, a sparse cluster and a few far points.
        let mut pts = Vec::new();
        for i in 0..80 {
            for j in 0..60 {
                let jitter = ((i * 7 + j * 13) % 11) as f32 * 0.0003;
                pts.push([i as f32 * 0.01, j as f32 * 0.01, jitter]);
            }
        }
        for i in 0..30 {
            pts.push([
                2.0 + (i % 5) as f32 * 0.07,
                1.0 + (i / 5) as f32 * 0.05,
                0.3,
            ]);
        }
        pts.extend([[9.0, 9.0, 9.0], [-4.0, 0.0, 1.0], [9.0, 9.5, 9.0]]);
        pts
    }

    #[test]
    fn knn_means_equal_the_k_d_tree_s_for_every_point() {
        let pts = cloud();
        let tree = Neighbours::new(&pts);
        let mut buf = Vec::new();
        for hint in [0.005f32, 0.02, 0.3] {
            let got = knn_mean_distances(&pts, 20, hint);
            for (i, p) in pts.iter().enumerate() {
                tree.nearest(p, 20, &mut buf);
                let want = buf.iter().map(|&(_, d)| d as f64).sum::<f64>() / 20.0;
                assert!(
                    (got[i] - want).abs() < 1e-6,
                    "point {i}, hint {hint}: {} vs {want}",
                    got[i]
                );
            }
        }
    }

    #[test]
    fn radius_neighbourhoods_equal_the_k_d_tree_s() {
        let pts = cloud();
        let tree = Neighbours::new(&pts);
        let index = CellIndex::new(&pts, 0.05);
        let got = index.map(|_, _, d| {
            d.retain(|x| x.0 <= 0.05 * 0.05);
            nearest_n(d, 30);
            d.iter().map(|x| x.1).collect::<Vec<u32>>()
        });
        let mut buf = Vec::new();
        for (id, ids) in got.into_iter().enumerate() {
            tree.nearest_within(&pts[id], 30, 0.05, &mut buf);
            let want: Vec<u32> = buf.iter().map(|x| x.0).collect();
            // Ties at the 30th may pick different equals: compare distances.
            let dist = |v: &[u32]| {
                let mut d: Vec<f32> = v
                    .iter()
                    .map(|&j| {
                        let (p, q) = (pts[id], pts[j as usize]);
                        (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f32>()
                    })
                    .collect();
                d.sort_by(f32::total_cmp);
                d
            };
            assert_eq!(ids.len(), want.len(), "point {id}");
            let (a, b) = (dist(&ids), dist(&want));
            for (x, y) in a.iter().zip(&b) {
                assert!((x - y).abs() < 1e-9, "point {id}");
            }
        }
    }
}
