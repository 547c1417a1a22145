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

use rayon::prelude::*;
use scene::grid_hash::GridMap;

pub struct CellIndex {
    /// Point ids sorted by cell.
    ids: Vec<u32>,
    /// Positions in `ids` order.
    sorted: Vec<[f32; 3]>,
    /// Occupied cells in key order: (packed key, start of its run in `ids`;
    /// the run ends where the next cell's starts).
    cells: Vec<(u64, u32)>,
    lookup: GridMap<u64, u32>,
    /// Cells along the widest axis (coordinates start at 0): a ring this
    /// wide holds every point.
    extent: i64,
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
        let top = points.par_iter().map(coords).reduce(
            || [0; 3],
            |a, b| [a[0].max(b[0]), a[1].max(b[1]), a[2].max(b[2])],
        );
        assert!(
            top.iter().all(|&t| t < LIMIT),
            "the cloud fits 2^21 cells per axis"
        );
        // Sorted by a dense key (z, y, x) — the packed key's order in as few
        // bits as the cloud needs, so a radix sort takes two or three passes.
        let (nx, ny) = (top[0] as u64 + 1, top[1] as u64 + 1);
        let dense_bits = 64 - ((top[2] as u64 + 1) * ny * nx - 1).leading_zeros();
        let mut keyed: Vec<(u64, u32)> = points
            .par_iter()
            .enumerate()
            .map(|(i, p)| {
                let c = coords(p);
                (
                    ((c[2] as u64 * ny) + c[1] as u64) * nx + c[0] as u64,
                    i as u32,
                )
            })
            .collect();
        radix_sort(&mut keyed, dense_bits);
        let ids: Vec<u32> = keyed.par_iter().map(|k| k.1).collect();
        let sorted: Vec<[f32; 3]> = ids.par_iter().map(|&i| points[i as usize]).collect();
        let mut cells: Vec<(u64, u32)> = Vec::new();
        for (n, k) in keyed.iter().enumerate() {
            if cells.last().is_none_or(|c| c.0 != k.0) {
                cells.push((k.0, n as u32));
            }
        }
        // Cells are looked up by packed key.
        for c in &mut cells {
            let (x, rest) = (c.0 % nx, c.0 / nx);
            let packed = pack([x as i64, (rest % ny) as i64, (rest / ny) as i64]);
            c.0 = packed.expect("coordinates checked above");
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
            extent: top.into_iter().max().unwrap_or(0),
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

    /// The points of the cells within `r` cells of cell `c` along every
    /// axis (`r` = 1: its 27-cell block) into `b`, as separate coordinate
    /// arrays (the distance loops over them vectorise). Every point within
    /// `r` cell sizes of a point of cell `c` is among them.
    fn gather(&self, c: usize, r: i64, b: &mut Block) {
        b.clear();
        let k = unpack(self.cells[c].0);
        let mut take = |j: usize| {
            for s in self.run(j) {
                let q = self.sorted[s];
                b.x.push(q[0]);
                b.y.push(q[1]);
                b.z.push(q[2]);
                b.id.push(self.ids[s]);
            }
        };
        let side = (2 * r + 1) as u128;
        if side * side * side > self.cells.len() as u128 {
            // Wider than the occupied cells: scan them, in key order.
            for (j, cell) in self.cells.iter().enumerate() {
                let q = unpack(cell.0);
                if (0..3).all(|i| (q[i] - k[i]).abs() <= r) {
                    take(j);
                }
            }
            return;
        }
        for dz in -r..=r {
            for dy in -r..=r {
                for dx in -r..=r {
                    let Some(n) = pack([k[0] + dx, k[1] + dy, k[2] + dz]) else {
                        continue;
                    };
                    if let Some(&j) = self.lookup.get(&n) {
                        take(j as usize);
                    }
                }
            }
        }
    }

    /// `f(state, cell, points, ids, results)` for every cell holding a
    /// wanted point, in parallel: `points` are the cell's positions with
    /// their ids, `results` their slots. Results in id order
    /// (`T::default()` for cells without a wanted point).
    fn per_cell<T, S>(
        &self,
        wanted: Option<&[bool]>,
        init: impl Fn() -> S + Sync + Send,
        f: impl Fn(&mut S, usize, &[[f32; 3]], &[u32], &mut [T]) + Sync + Send,
    ) -> Vec<T>
    where
        T: Send + Default,
    {
        let want = |id: u32| wanted.is_none_or(|w| w[id as usize]);
        let mut by_sorted: Vec<T> = (0..self.sorted.len()).map(|_| T::default()).collect();
        let mut slices = Vec::with_capacity(self.cells.len());
        let mut rest = &mut by_sorted[..];
        for c in 0..self.cells.len() {
            let (head, tail) = rest.split_at_mut(self.run(c).len());
            slices.push((c, head));
            rest = tail;
        }
        slices
            .into_par_iter()
            .for_each_init(init, |state, (c, out)| {
                let r = self.run(c);
                if r.clone().any(|s| want(self.ids[s])) {
                    f(state, c, &self.sorted[r.clone()], &self.ids[r], out);
                }
            });
        let mut by_id: Vec<T> = (0..self.sorted.len()).map(|_| T::default()).collect();
        for (s, &id) in self.ids.iter().enumerate() {
            by_id[id as usize] = std::mem::take(&mut by_sorted[s]);
        }
        by_id
    }

    /// `f(id, point, candidates)` for every point, where `candidates` holds
    /// (squared distance, id) of every point in its 27-cell block (itself
    /// included), unordered. One result per point, in id order.
    pub fn map<T: Send + Default>(
        &self,
        f: impl Fn(u32, &[f32; 3], &mut Vec<(f32, u32)>) -> T + Sync + Send,
    ) -> Vec<T> {
        self.map_within(f32::INFINITY, f)
    }

    /// [`map`](Self::map) with the candidates limited to those within
    /// `radius` (≤ the cell size for an exact answer).
    pub fn map_within<T: Send + Default>(
        &self,
        radius: f32,
        f: impl Fn(u32, &[f32; 3], &mut Vec<(f32, u32)>) -> T + Sync + Send,
    ) -> Vec<T> {
        let r2 = radius * radius;
        self.per_cell(
            None,
            || (Block::default(), Vec::new(), Vec::new()),
            |(b, d2, cand): &mut (Block, Vec<f32>, Vec<(f32, u32)>), c, pts, ids, out| {
                self.gather(c, 1, b);
                for ((p, &id), o) in pts.iter().zip(ids).zip(out) {
                    b.distances(p, d2);
                    cand.clear();
                    cand.extend(
                        d2.iter()
                            .zip(&b.id)
                            .filter(|(d, _)| **d <= r2)
                            .map(|(d, j)| (*d, *j)),
                    );
                    *o = f(id, p, cand);
                }
            },
        )
    }
}

/// A cell's 27-cell block of candidate points.
#[derive(Default)]
struct Block {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    id: Vec<u32>,
}

impl Block {
    fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.id.clear();
    }

    /// Squared distances from `p` to every candidate, into `d2`.
    #[inline]
    fn distances(&self, p: &[f32; 3], d2: &mut Vec<f32>) {
        let n = self.x.len();
        d2.resize(n, 0.0);
        let (x, y, z, d2) = (&self.x[..n], &self.y[..n], &self.z[..n], &mut d2[..n]);
        for i in 0..n {
            let (a, b, c) = (x[i] - p[0], y[i] - p[1], z[i] - p[2]);
            d2[i] = a * a + b * b + c * c;
        }
    }
}

/// Stable LSD radix sort of (key, id) pairs by the key's low `bits` bits
/// (the rest are zero), 11 bits a pass.
fn radix_sort(v: &mut Vec<(u64, u32)>, bits: u32) {
    const DIGIT: u32 = 11;
    let mut tmp = vec![(0u64, 0u32); v.len()];
    let mut shift = 0;
    while shift < bits {
        let mut count = [0usize; 1 << DIGIT];
        let digit = |k: u64| ((k >> shift) & ((1 << DIGIT) - 1)) as usize;
        for e in v.iter() {
            count[digit(e.0)] += 1;
        }
        let mut at = 0;
        for c in count.iter_mut() {
            (*c, at) = (at, at + *c);
        }
        for e in v.iter() {
            let d = digit(e.0);
            tmp[count[d]] = *e;
            count[d] += 1;
        }
        std::mem::swap(v, &mut tmp);
        shift += DIGIT;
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
/// k-d tree gives it, with cells of `cell_hint` (about the typical k-th
/// neighbour distance; correctness does not depend on it). `-1` when `k` is
/// 0.
///
/// Per point, the candidates are first cut to those within `r + |p − q|`,
/// where `q` is the previous point of the cell and `r` its k-th distance:
/// `q`'s k nearest all lie that close to `p`, so at least k pass and the k
/// smallest among them are the k smallest of all (the same computed
/// distances are compared either way). Why: selecting among ~40 instead of
/// ~250 candidates was most of the stage's time. Points whose k-th
/// neighbour lies beyond the 27-cell block (edges, strays) are retried per
/// cell on rings 2, 4, 8, … cells wide, on the same index.
pub fn knn_mean_distances(points: &[[f32; 3]], k: usize, cell_hint: f32) -> Vec<f64> {
    let k = k.min(points.len());
    if k == 0 {
        return vec![-1.0; points.len()];
    }
    let cell = cell_hint.max(1e-6);
    let index = CellIndex::new(points, cell);
    let extent = index.extent;
    let first = index.per_cell(
        None,
        || (Block::default(), Vec::new(), Vec::new()),
        |(b, d2, near), c, pts, _, res: &mut [Option<f64>]| {
            index.gather(c, 1, b);
            knn_in_block(b, pts, res, k, cell, 1 >= extent, d2, near);
        },
    );
    let failed: Vec<bool> = first.iter().map(Option::is_none).collect();
    let retried = index.per_cell(
        Some(&failed),
        || (Block::default(), Vec::new(), Vec::new()),
        |(b, d2, near), c, pts, ids, res: &mut [Option<f64>]| {
            // Only the cell's failed points; the others keep `None` here.
            let mut todo: Vec<usize> = (0..pts.len())
                .filter(|&i| failed[ids[i] as usize])
                .collect();
            let mut r = 2;
            while !todo.is_empty() {
                index.gather(c, r, b);
                let sub: Vec<[f32; 3]> = todo.iter().map(|&i| pts[i]).collect();
                let mut got = vec![None; sub.len()];
                let whole = r >= extent;
                knn_in_block(b, &sub, &mut got, k, cell * r as f32, whole, d2, near);
                let mut next = Vec::new();
                for (&i, g) in todo.iter().zip(got) {
                    match g {
                        Some(m) => res[i] = Some(m),
                        None => next.push(i),
                    }
                }
                todo = next;
                r *= 2;
            }
        },
    );
    first
        .into_iter()
        .zip(retried)
        .map(|(a, b)| a.or(b).expect("every point gets its mean"))
        .collect()
}

/// The k-NN means of `pts` against the candidates `b`, which hold every
/// point within `reach` of each of them (all points when `whole`); `None`
/// where the k-th neighbour lies beyond `reach` (not certain then).
#[allow(clippy::too_many_arguments)]
fn knn_in_block(
    b: &Block,
    pts: &[[f32; 3]],
    res: &mut [Option<f64>],
    k: usize,
    reach: f32,
    whole: bool,
    d2: &mut Vec<f32>,
    near: &mut Vec<f32>,
) {
    let reach2 = reach * reach;
    let mut prev: Option<([f32; 3], f32)> = None;
    for (p, r) in pts.iter().zip(res) {
        b.distances(p, d2);
        if d2.len() < k {
            continue;
        }
        let mut n = 0;
        if let Some((q, rq)) = prev {
            let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
            let t = rq + (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            // Slack for rounding: any cut that keeps k values is exact.
            let t2 = t * t * 1.0001;
            near.resize(d2.len(), 0.0);
            // Branch-free compaction of the values within the bound.
            for &v in d2.iter() {
                near[n] = v;
                n += (v <= t2) as usize;
            }
        }
        let near: &mut [f32] = if n >= k { &mut near[..n] } else { &mut d2[..] };
        let kth = *near.select_nth_unstable_by(k - 1, f32::total_cmp).1;
        if !whole && kth > reach2 {
            prev = None;
            continue;
        }
        *r = Some(near[..k].iter().map(|&v| (v as f64).sqrt()).sum::<f64>() / k as f64);
        prev = Some((*p, kth.sqrt()));
    }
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
