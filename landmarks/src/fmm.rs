//! Geodesic distance fields on a 2-D navigability grid by the fast marching
//! method, and shortest paths down them.
//!
//! The update is the standard upwind one (Sethian): per axis the smaller
//! frozen neighbour, second order where the next cell along that side is
//! frozen and no larger (one-sided difference (3u − 4v₁ + v₂)/2h, as
//! scikit-fmm's default `order=2`), first order otherwise; the quadratic's
//! larger root; if it has none, the best one-axis update. First order
//! overestimates diagonal distances by up to ~8 % near sources and less
//! far away; second order agrees with scikit-fmm within 1 % (checked by
//! `landmarks/tests/skfmm_check.py`).
//!
//! Cells are row-major (`y * width + x`), `cell` metres wide; cell (x, y)
//! has its centre at ((x + ½)·cell, (y + ½)·cell). Blocked and unreachable
//! cells are `f64::INFINITY`. Ties in the queue resolve by cell index, so
//! fields are identical run to run.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Order {
    First,
    Second,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub width: usize,
    pub height: usize,
    /// Cell size, metres.
    pub cell: f64,
}

impl Grid {
    pub fn len(&self) -> usize {
        self.width * self.height
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn centre(&self, i: usize) -> [f64; 2] {
        [
            ((i % self.width) as f64 + 0.5) * self.cell,
            ((i / self.width) as f64 + 0.5) * self.cell,
        ]
    }

    /// The cell holding metric point `p`, if inside the grid.
    pub fn cell_of(&self, p: [f64; 2]) -> Option<usize> {
        // For v ≥ 0, `v as usize` is ⌊v⌋ (and v < 0 or NaN is outside):
        // no libm floor, planners' searches call this at every move.
        let x = p[0] / self.cell;
        let y = p[1] / self.cell;
        (x >= 0.0 && y >= 0.0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| y as usize * self.width + x as usize)
    }

    /// The neighbour `step` cells along `axis` (0: x, 1: y), if inside.
    #[inline]
    fn step(&self, i: usize, axis: usize, step: isize) -> Option<usize> {
        let (x, y) = ((i % self.width) as isize, (i / self.width) as isize);
        let (nx, ny) = if axis == 0 {
            (x + step, y)
        } else {
            (x, y + step)
        };
        (nx >= 0 && ny >= 0 && (nx as usize) < self.width && (ny as usize) < self.height)
            .then(|| ny as usize * self.width + nx as usize)
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum State {
    Far,
    Trial,
    Frozen,
    Blocked,
}

/// Rings of blocked cells around the grid, so that neighbours one and two
/// cells away are plain offsets (no bounds checks, no divisions).
const PAD: usize = 2;

struct Marcher {
    grid: Grid,
    order: Order,
    /// Padded width.
    stride: usize,
    /// Tentative or final distance per padded cell (f32: half the memory
    /// traffic; metres to 1e-7 relative, far below the march's error).
    dist: Vec<f32>,
    /// The distance where frozen, +∞ elsewhere: the update reads only this.
    frozen: Vec<f32>,
    state: Vec<State>,
    heap: Queue,
}

/// The trial front: a binary min-heap of (f32 bits of the distance, cell)
/// packed in one u64, so one integer comparison orders it (f32 bits of
/// non-negative numbers sort as the numbers). f32 only orders the queue
/// (near-ties within 1e-7 relative pop by cell index, harmless to the
/// march); distances stay f64. Entries are not removed when a cell
/// improves: the latest is the one whose key matches the cell's distance
/// (about half the pops are stale). Measured slower here, on the 800 × 800
/// benchmark: a radix heap (+30 %), a ring of bucket heaps (+30 %), an
/// indexed heap with decrease-key (+10–40 %), a 4-ary heap (+70 %).
struct Queue {
    h: BinaryHeap<Reverse<u64>>,
}

impl Queue {
    fn new() -> Self {
        Queue {
            h: BinaryHeap::new(),
        }
    }

    #[inline]
    fn key(d: f64) -> u32 {
        (d.max(0.0) as f32).to_bits()
    }

    #[inline]
    fn push(&mut self, d: f64, cell: u32) {
        self.h
            .push(Reverse((Queue::key(d) as u64) << 32 | cell as u64));
    }
    #[inline]
    fn pop(&mut self) -> Option<(u32, u32)> {
        self.h.pop().map(|Reverse(e)| ((e >> 32) as u32, e as u32))
    }
}

impl Marcher {
    fn new(grid: Grid, free: &[bool], order: Order) -> Self {
        assert_eq!(free.len(), grid.len(), "the mask covers the grid");
        let stride = grid.width + 2 * PAD;
        let padded = stride * (grid.height + 2 * PAD);
        assert!(padded <= u32::MAX as usize, "at most 2^32 cells");
        let mut state = vec![State::Blocked; padded];
        for y in 0..grid.height {
            for x in 0..grid.width {
                if free[y * grid.width + x] {
                    state[(y + PAD) * stride + x + PAD] = State::Far;
                }
            }
        }
        Self {
            grid,
            order,
            stride,
            dist: vec![f32::INFINITY; padded],
            frozen: vec![f32::INFINITY; padded],
            state,
            heap: Queue::new(),
        }
    }

    /// Grid cell → padded cell.
    fn padded(&self, i: usize) -> usize {
        (i / self.grid.width + PAD) * self.stride + i % self.grid.width + PAD
    }

    fn freeze(&mut self, p: usize, d: f64) {
        self.dist[p] = d as f32;
        self.frozen[p] = d as f32;
        self.state[p] = State::Frozen;
    }

    /// The upwind update of padded cell `i` from its frozen neighbours.
    #[inline]
    fn update(&self, i: usize) -> f64 {
        let h = self.grid.cell;
        let h2 = 1.0 / (h * h);
        let f = &self.frozen;
        let (mut a, mut b, mut c) = (0.0, 0.0, -1.0);
        let mut best_1d = f64::INFINITY;
        for step in [1, self.stride] {
            // The smaller frozen neighbour along this axis (the first on a
            // tie), and the one behind it.
            let (lo, hi) = (f[i - step], f[i + step]);
            let (v1, v2) = if hi.abs() < lo.abs() {
                (hi, f[i + 2 * step])
            } else {
                (lo, f[i - 2 * step])
            };
            let (v1, v2) = (v1 as f64, v2 as f64);
            if v1.is_infinite() {
                continue;
            }
            best_1d = best_1d.min(v1 + h);
            if self.order == Order::Second && v2 <= v1 {
                // (3u − 4v₁ + v₂)/(2h) = (3/2)(u − t)/h with t = (4v₁ − v₂)/3.
                let t = (4.0 * v1 - v2) / 3.0;
                let w = 2.25 * h2;
                a += w;
                b -= 2.0 * w * t;
                c += w * t * t;
            } else {
                a += h2;
                b -= 2.0 * h2 * v1;
                c += h2 * v1 * v1;
            }
        }
        let det = b * b - 4.0 * a * c;
        if a > 0.0 && det >= 0.0 {
            let u = (-b + det.sqrt()) / (2.0 * a);
            // The root must not undercut the neighbours it came from.
            if u.is_finite() {
                return u.min(best_1d);
            }
        }
        best_1d
    }

    #[inline]
    fn push_neighbours(&mut self, i: usize) {
        for n in [i - 1, i + 1, i - self.stride, i + self.stride] {
            if matches!(self.state[n], State::Frozen | State::Blocked) {
                continue;
            }
            let u = self.update(n);
            let u = u as f32;
            if u < self.dist[n] {
                self.dist[n] = u;
                self.state[n] = State::Trial;
                self.heap.push(u as f64, n as u32);
            }
        }
    }

    /// Freezes the next cell of the front; false when the front is empty
    /// (every reachable cell frozen).
    #[inline]
    fn freeze_next(&mut self) -> bool {
        while let Some((key, cell)) = self.heap.pop() {
            let i = cell as usize;
            // A cell's latest entry carries its current distance.
            if self.state[i] != State::Trial || Queue::key(self.dist[i] as f64) != key {
                continue; // frozen already, or a stale entry
            }
            self.state[i] = State::Frozen;
            self.frozen[i] = self.dist[i];
            self.push_neighbours(i);
            return true;
        }
        false
    }

    /// March from the frozen `seeds` (padded cells); the field, unpadded.
    fn march(mut self, seeds: &[usize]) -> Vec<f64> {
        for &i in seeds {
            self.push_neighbours(i);
        }
        while self.freeze_next() {}
        let mut out = Vec::with_capacity(self.grid.len());
        for y in 0..self.grid.height {
            let row = (y + PAD) * self.stride + PAD;
            out.extend(
                self.dist[row..row + self.grid.width]
                    .iter()
                    .map(|&d| d as f64),
            );
        }
        out
    }
}

/// Geodesic distance (metres) from metric points: the free cells within two
/// cells of each point's cell start at their exact Euclidean distance to it
/// (the point source is where the march is least accurate), and the march
/// goes on from there.
pub fn distance_from_points(
    grid: Grid,
    free: &[bool],
    points: &[[f64; 2]],
    order: Order,
) -> Vec<f64> {
    let (m, seeds) = point_sources(grid, free, points, order);
    m.march(&seeds)
}

/// A distance field read cell by cell.
pub trait Field {
    fn at(&mut self, i: usize) -> f64;
}

impl Field for &[f64] {
    #[inline]
    fn at(&mut self, i: usize) -> f64 {
        self[i]
    }
}

/// `distance_from_points`' field marched only as far as its reads need:
/// reading a cell that is not frozen yet goes on with the march until it
/// is (or the front is empty). Frozen values are final and a resumed march
/// pops the same cells in the same order as an uninterrupted one, so every
/// value read is bit for bit `distance_from_points`' — the cells beyond the
/// farthest read are never marched. A plan towards the nearest target
/// reads about as far as its start's distance.
pub struct LazyDistance {
    m: Marcher,
}

impl LazyDistance {
    pub fn from_points(grid: Grid, free: &[bool], points: &[[f64; 2]], order: Order) -> Self {
        let (mut m, seeds) = point_sources(grid, free, points, order);
        for &i in &seeds {
            m.push_neighbours(i);
        }
        LazyDistance { m }
    }

    pub fn grid(&self) -> Grid {
        self.m.grid
    }
}

impl Field for LazyDistance {
    fn at(&mut self, i: usize) -> f64 {
        let p = self.m.padded(i);
        while !matches!(self.m.state[p], State::Frozen | State::Blocked) && self.m.freeze_next() {}
        self.m.dist[p] as f64
    }
}

impl std::fmt::Debug for LazyDistance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LazyDistance")
            .field("grid", &self.m.grid)
            .finish_non_exhaustive()
    }
}

/// The marcher with the cells around each point frozen at their exact
/// distance to it, and those seeds (padded, sorted).
fn point_sources(
    grid: Grid,
    free: &[bool],
    points: &[[f64; 2]],
    order: Order,
) -> (Marcher, Vec<usize>) {
    let mut m = Marcher::new(grid, free, order);
    let mut seeds = Vec::new();
    for p in points {
        let Some(c) = grid.cell_of(*p) else { continue };
        let (cx, cy) = ((c % grid.width) as isize, (c / grid.width) as isize);
        for dy in -2..=2 {
            for dx in -2..=2 {
                let (x, y) = (cx + dx, cy + dy);
                if x < 0 || y < 0 || x as usize >= grid.width || y as usize >= grid.height {
                    continue;
                }
                let n = y as usize * grid.width + x as usize;
                if !free[n] {
                    continue;
                }
                let q = grid.centre(n);
                let d = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt();
                let pn = m.padded(n);
                if (d as f32) < m.dist[pn] {
                    m.freeze(pn, d);
                    seeds.push(pn);
                }
            }
        }
    }
    seeds.sort_unstable();
    seeds.dedup();
    (m, seeds)
}

/// scikit-fmm's `distance(phi, dx, order)` on the positive side of the zero
/// contour of `phi` (the same initialisation: cells on either side of a sign
/// change start at the interpolated distance to it, signed; zeros at 0).
/// Cells with `phi < 0` come back as their initial (negative) value or
/// `-inf`: only the positive side is marched.
pub fn distance_from_level_set(grid: Grid, free: &[bool], phi: &[f64], order: Order) -> Vec<f64> {
    assert_eq!(phi.len(), grid.len(), "phi covers the grid");
    let mut m = Marcher::new(grid, free, order);
    let mut seeds = Vec::new();
    let (w, h) = (grid.width, grid.height);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let p = (y + PAD) * m.stride + x + PAD;
            if !free[i] {
                continue;
            }
            if phi[i] == 0.0 {
                m.freeze(p, 0.0);
                seeds.push((i, p));
                continue;
            }
            // Distance to the zero crossing towards each neighbour whose
            // phi has the other sign, per axis the nearer one.
            let pi = phi[i];
            let cross = |n: usize| {
                if free[n] && pi * phi[n] < 0.0 {
                    grid.cell * pi / (pi - phi[n])
                } else {
                    f64::INFINITY
                }
            };
            let inf = f64::INFINITY;
            let dx = (if x > 0 { cross(i - 1) } else { inf }).min(if x + 1 < w {
                cross(i + 1)
            } else {
                inf
            });
            let dy = (if y > 0 { cross(i - w) } else { inf }).min(if y + 1 < h {
                cross(i + w)
            } else {
                inf
            });
            let borders = dx.is_finite() || dy.is_finite();
            let mut inv2 = 0.0;
            for d_axis in [dx, dy] {
                if d_axis.is_finite() && d_axis > 0.0 {
                    inv2 += 1.0 / (d_axis * d_axis);
                }
            }
            if borders {
                let d = (1.0 / inv2).sqrt();
                m.freeze(p, if phi[i] < 0.0 { -d } else { d });
                seeds.push((i, p));
            } else if phi[i] < 0.0 {
                // The negative side is not marched.
                m.state[p] = State::Blocked;
                m.dist[p] = f32::NEG_INFINITY;
            }
        }
    }
    let seeds: Vec<usize> = seeds
        .into_iter()
        .filter(|&(i, _)| phi[i] >= 0.0)
        .map(|(_, p)| p)
        .collect();
    m.march(&seeds)
}

/// The path from metric point `from` down the distance field to its source:
/// steps of half a cell against the field's gradient (central differences,
/// one-sided next to blocked cells), or to the lowest 8-neighbour where the
/// gradient says nothing; ends within a cell of distance 0, or at a local
/// minimum. `None` if `from` is blocked or unreachable.
pub fn shortest_path(grid: Grid, dist: &[f64], from: [f64; 2]) -> Option<Vec<[f64; 2]>> {
    shortest_path_in(grid, &mut { dist }, from)
}

/// `shortest_path` on any `Field` (it reads the cells along the path and
/// their neighbours, nothing else).
pub fn shortest_path_in(grid: Grid, dist: &mut dyn Field, from: [f64; 2]) -> Option<Vec<[f64; 2]>> {
    let start = grid.cell_of(from)?;
    let d_start = dist.at(start);
    if !d_start.is_finite() {
        return None;
    }
    let mut path = vec![from];
    let mut p = from;
    let limit = 8 * (d_start / grid.cell) as usize + 64;
    for _ in 0..limit {
        let i = grid.cell_of(p)?;
        let d_i = dist.at(i);
        if d_i <= grid.cell {
            break;
        }
        let mut g = [0.0; 2];
        for (axis, gk) in g.iter_mut().enumerate() {
            let lo = grid
                .step(i, axis, -1)
                .map(|n| dist.at(n))
                .filter(|v| v.is_finite());
            let hi = grid
                .step(i, axis, 1)
                .map(|n| dist.at(n))
                .filter(|v| v.is_finite());
            *gk = match (lo, hi) {
                (Some(a), Some(b)) => (b - a) / (2.0 * grid.cell),
                (Some(a), None) => (d_i - a) / grid.cell,
                (None, Some(b)) => (b - d_i) / grid.cell,
                (None, None) => 0.0,
            };
        }
        let norm = (g[0] * g[0] + g[1] * g[1]).sqrt();
        let next = if norm > 1e-9 {
            let q = [
                p[0] - 0.5 * grid.cell * g[0] / norm,
                p[1] - 0.5 * grid.cell * g[1] / norm,
            ];
            grid.cell_of(q)
                .filter(|&n| {
                    let d_n = dist.at(n);
                    d_n.is_finite() && d_n <= d_i + 1e-9
                })
                .map(|_| q)
        } else {
            None
        };
        p = match next {
            Some(q) => q,
            None => match lowest_neighbour(grid, dist, i) {
                Some(n) => grid.centre(n),
                None => break,
            },
        };
        path.push(p);
    }
    Some(path)
}

/// The 8-neighbour of `i` with the smallest distance below `i`'s, not
/// cutting a blocked corner.
fn lowest_neighbour(grid: Grid, dist: &mut dyn Field, i: usize) -> Option<usize> {
    let (x, y) = ((i % grid.width) as isize, (i / grid.width) as isize);
    let mut best = (dist.at(i), None);
    for dy in -1..=1isize {
        for dx in -1..=1isize {
            let (nx, ny) = (x + dx, y + dy);
            if (dx, dy) == (0, 0)
                || nx < 0
                || ny < 0
                || nx as usize >= grid.width
                || ny as usize >= grid.height
            {
                continue;
            }
            let n = ny as usize * grid.width + nx as usize;
            if dx != 0 && dy != 0 {
                let a = y as usize * grid.width + nx as usize;
                let b = ny as usize * grid.width + x as usize;
                if !dist.at(a).is_finite() || !dist.at(b).is_finite() {
                    continue;
                }
            }
            let d_n = dist.at(n);
            if d_n < best.0 {
                best = (d_n, Some(n));
            }
        }
    }
    best.1
}

/// Length of a polyline, metres.
pub fn path_length(path: &[[f64; 2]]) -> f64 {
    path.windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_of_is_the_floor_of_the_scaled_point() {
        // The truncating `cell_of` against ⌊p / cell⌋ by libm, on the cases
        // where truncation and floor part ways (negatives, −0, NaN, ∞),
        // cell borders and a spread of ordinary points.
        let grid = Grid {
            width: 40,
            height: 30,
            cell: 0.05,
        };
        let by_floor = |p: [f64; 2]| {
            let x = (p[0] / grid.cell).floor();
            let y = (p[1] / grid.cell).floor();
            (x >= 0.0 && y >= 0.0 && (x as usize) < grid.width && (y as usize) < grid.height)
                .then(|| y as usize * grid.width + x as usize)
        };
        let mut values = vec![
            0.0,
            -0.0,
            -1e-300,
            -0.01,
            -0.05,
            0.05,
            1.999_999,
            2.0,
            1.5,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
        ];
        values.extend((0..400).map(|k| k as f64 * 0.0051 - 0.1));
        for &a in &values {
            for &b in &values {
                assert_eq!(grid.cell_of([a, b]), by_floor([a, b]), "({a}, {b})");
            }
        }
    }

    #[test]
    fn an_open_grid_gives_euclidean_distances() {
        // 201 × 201 cells of 5 cm, source at the centre cell's centre.
        let grid = Grid {
            width: 201,
            height: 201,
            cell: 0.05,
        };
        let free = vec![true; grid.len()];
        let src = grid.centre(100 * 201 + 100);
        for (order, tol) in [(Order::Second, 0.01), (Order::First, 0.09)] {
            let d = distance_from_points(grid, &free, &[src], order);
            let mut worst = 0f64;
            for (i, &v) in d.iter().enumerate() {
                let c = grid.centre(i);
                let e = ((c[0] - src[0]).powi(2) + (c[1] - src[1]).powi(2)).sqrt();
                if e > 1.0 {
                    worst = worst.max((v - e).abs() / e);
                }
            }
            assert!(worst < tol, "{order:?}: worst relative error {worst}");
        }
    }

    /// 10 m × 6 m at 5 cm with a two-cell wall at x = 5 m from y = 0 to
    /// 5 m (a door above it).
    fn walled_grid() -> (Grid, Vec<bool>) {
        let grid = Grid {
            width: 200,
            height: 120,
            cell: 0.05,
        };
        let mut free = vec![true; grid.len()];
        for y in 0..100 {
            for x in 99..101 {
                free[y * 200 + x] = false;
            }
        }
        (grid, free)
    }

    #[test]
    fn a_lazy_field_reads_the_full_fields_bits_in_any_order() {
        // The walled grid, two sources, an enclosed pocket; cells read
        // near-first (as a plan does), then in a scattered order, then all:
        // every value is the full march's.
        let (grid, mut free) = walled_grid();
        for k in 0..20 {
            free[10 * 200 + 150 + k] = false;
            free[30 * 200 + 150 + k] = false;
            free[(10 + k) * 200 + 150] = false;
            free[(10 + k) * 200 + 170] = false;
        }
        let sources = [[2.0, 1.0], [8.5, 5.5]];
        for order in [Order::First, Order::Second] {
            let full = distance_from_points(grid, &free, &sources, order);
            let mut lazy = LazyDistance::from_points(grid, &free, &sources, order);
            let near = grid.cell_of([2.5, 1.2]).unwrap();
            assert_eq!(lazy.at(near).to_bits(), full[near].to_bits());
            let mut i = 12345usize;
            for _ in 0..2000 {
                i = (i * 7919 + 17) % grid.len();
                assert_eq!(lazy.at(i).to_bits(), full[i].to_bits(), "cell {i}");
            }
            for (i, v) in full.iter().enumerate() {
                assert_eq!(lazy.at(i).to_bits(), v.to_bits(), "cell {i}");
            }
            assert!(
                full[25 * 200 + 160].is_infinite(),
                "the pocket is unreachable"
            );
            // The path down a lazy field is the full field's.
            let mut lazy = LazyDistance::from_points(grid, &free, &sources, order);
            assert_eq!(
                shortest_path_in(grid, &mut lazy, [8.0, 1.0]),
                shortest_path(grid, &full, [8.0, 1.0])
            );
        }
    }

    #[test]
    fn a_wall_with_a_door_makes_the_detour_by_hand() {
        // From (2, 1) to (8, 1) on the walled grid: around the wall's end
        // at (5, 5): |(2,1)→(5,5)| + |(5,5)→(8,1)| = 5 + 5 = 10 m.
        let (grid, free) = walled_grid();
        let d = distance_from_points(grid, &free, &[[2.0, 1.0]], Order::Second);
        let target = grid.cell_of([8.0, 1.0]).unwrap();
        let got = d[target];
        // The wall is two cells thick and the path hugs its corner: ~10.0 m.
        assert!((got - 10.0).abs() < 0.15, "{got}");
        assert!(d[99 * 200 + 99].is_infinite(), "a wall cell is blocked");
        let path = shortest_path(grid, &d, [8.0, 1.0]).unwrap();
        let len = path_length(&path);
        assert!((len - got).abs() / got < 0.05, "path {len} vs field {got}");
        let end = *path.last().unwrap();
        assert!(
            (end[0] - 2.0).abs() < 0.1 && (end[1] - 1.0).abs() < 0.1,
            "{end:?}"
        );
        for p in &path {
            assert!(free[grid.cell_of(*p).unwrap()], "the path crosses the wall");
        }
    }

    #[test]
    fn an_enclosed_room_is_unreachable_and_fields_repeat_exactly() {
        let grid = Grid {
            width: 50,
            height: 50,
            cell: 0.1,
        };
        let mut free = vec![true; grid.len()];
        for k in 10..20 {
            for (x, y) in [(k, 10), (k, 19), (10, k), (19, k)] {
                free[y * 50 + x] = false;
            }
        }
        let d = distance_from_points(grid, &free, &[[0.5, 0.5]], Order::Second);
        assert!(d[15 * 50 + 15].is_infinite());
        assert!(d[30 * 50 + 30].is_finite());
        assert_eq!(
            d,
            distance_from_points(grid, &free, &[[0.5, 0.5]], Order::Second)
        );
    }
}
