//! Navigability of a scene mesh: a height-field grid per floor level.
//!
//! Every triangle is clipped exactly to the vertical columns of the grid
//! cells it covers (scene frame: Y up, the grid spans x and z). A column
//! then knows the height range of every piece of surface in it, and the
//! heights of the walkable ones (facing up, slope ≤ the agent's). A walkable
//! height `h` is free when no surface lies between `h + max_climb` and
//! `h + height`; free heights within `max_climb` of each other in one column
//! are one floor (the highest). Levels are heights with enough free floor
//! under a ceiling, a storey apart (furniture tops and roofs are none);
//! each level gets a height field, with unseen floor under a ceiling filled
//! in small patches (`fill_floor_holes`), cells joined where their heights
//! differ by at most `max_climb`, eroded by the agent's radius, and split
//! into islands (4-connected components). Each level also keeps its room
//! space (floor with no wall in the wall band) for room segmentation.
//!
//! Exact clipping gives the column intervals directly, so no ray casting is
//! needed here; it also sees walls of zero plan area (a ray grid would slip
//! between them).

use crate::body::Body;
use rayon::prelude::*;
use scene::Mesh;

use scene::vec3;

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NavParams {
    pub cell: f64,
    /// Floor area (m²) a height needs to be a level of its own.
    pub min_level_area: f64,
    /// Floors closer than this (m) above a level belong to it.
    pub min_storey: f64,
    /// A level's floor has a ceiling at most this far (m) above.
    pub max_ceiling: f64,
    /// Unseen floor patches up to this area (m²) inside seen floor are
    /// filled: a scanner never sees the disc under its tripod.
    pub max_floor_hole: f64,
    /// Walls for room segmentation: surface in this band above the level.
    pub wall_band: [f64; 2],
}

impl Default for NavParams {
    fn default() -> Self {
        NavParams {
            cell: 0.05,
            min_level_area: 4.0,
            min_storey: 1.8,
            max_ceiling: 5.0,
            max_floor_hole: 4.0,
            wall_band: [1.2, 1.8],
        }
    }
}

/// The grid cell `mklandmarks auto --cell` accepts (m).
pub const CELL_RANGE: std::ops::RangeInclusive<f64> = 0.005..=0.5;

impl NavParams {
    /// What `build` relies on: a cell in [`CELL_RANGE`], finite positive
    /// areas and heights, an ordered wall band.
    pub fn check(&self) -> Result<(), String> {
        if !(self.cell.is_finite() && CELL_RANGE.contains(&self.cell)) {
            return Err(format!(
                "cell {} m is not between {} and {} m",
                self.cell,
                CELL_RANGE.start(),
                CELL_RANGE.end()
            ));
        }
        let others = [
            self.min_level_area,
            self.min_storey,
            self.max_ceiling,
            self.max_floor_hole,
        ];
        let ordered_band = self.wall_band[0].is_finite()
            && self.wall_band[1].is_finite()
            && self.wall_band[0] < self.wall_band[1];
        if !(ordered_band && others.iter().all(|v| v.is_finite() && *v >= 0.0)) {
            return Err("a level, ceiling, hole or wall-band setting is not a finite, ordered, non-negative number".into());
        }
        Ok(())
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Island {
    pub id: u32,
    pub cells: usize,
    pub area_m2: f64,
}

#[derive(Clone, Debug)]
pub struct Level {
    pub index: usize,
    /// Floor height (scene y) of this level.
    pub height: f64,
    /// Floor height per cell (NaN: no free floor of this level there).
    pub floor: Vec<f32>,
    /// Floor area (m²) filled in where no surface was seen.
    pub filled_m2: f64,
    /// Floor reachable by the agent's centre (eroded by its radius).
    pub navigable: Vec<bool>,
    /// Island id per cell (`u32::MAX` where not navigable); islands sorted
    /// by area, largest first.
    pub island: Vec<u32>,
    pub islands: Vec<Island>,
    /// Room space: floor (free or under furniture) with no wall, for room
    /// segmentation.
    pub room_space: Vec<bool>,
    /// Surface in the wall band above this level (walls, tall furniture).
    pub wall: Vec<bool>,
}

#[derive(Clone, Debug)]
pub struct NavGrid {
    /// Scene (x, z) of the grid's corner (cell 0's outer corner).
    pub origin: [f64; 2],
    pub cell: f64,
    pub width: usize,
    pub height: usize,
    pub levels: Vec<Level>,
}

#[derive(Debug, thiserror::Error)]
pub enum NavError {
    #[error("the scene has no triangles")]
    Empty,
    #[error("the scene has a vertex that is not a finite number")]
    NonFinite,
    #[error("the scene has no floor: no upward surface with {0:.1} m² of free space above it")]
    NoFloor(f64),
    #[error("grid of {0} × {1} cells at {2} m is too large (scene bounds wrong?)")]
    TooLarge(usize, usize, f64),
}

impl NavGrid {
    pub fn fmm_grid(&self) -> crate::fmm::Grid {
        crate::fmm::Grid {
            width: self.width,
            height: self.height,
            cell: self.cell,
        }
    }
    /// Scene (x, z) → grid-local metric coordinates (what `fmm` uses).
    pub fn to_local(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0] - self.origin[0], p[1] - self.origin[1]]
    }
    pub fn to_scene(&self, q: [f64; 2]) -> [f64; 2] {
        [q[0] + self.origin[0], q[1] + self.origin[1]]
    }
    pub fn cell_of(&self, p: [f64; 2]) -> Option<usize> {
        self.fmm_grid().cell_of(self.to_local(p))
    }
    /// Scene (x, z) of a cell's centre.
    pub fn centre(&self, i: usize) -> [f64; 2] {
        self.to_scene(self.fmm_grid().centre(i))
    }
    /// Geodesic distance (metres) over `level`'s navigable cells from scene
    /// points (x, y, z); second-order fast marching.
    pub fn geodesic(&self, level: usize, sources: &[[f64; 3]]) -> Vec<f64> {
        let local: Vec<[f64; 2]> = sources
            .iter()
            .map(|p| self.to_local([p[0], p[2]]))
            .collect();
        crate::fmm::distance_from_points(
            self.fmm_grid(),
            &self.levels[level].navigable,
            &local,
            crate::fmm::Order::Second,
        )
    }

    /// The shortest path (scene x, z) from `from` down a `geodesic` field.
    pub fn path(&self, dist: &[f64], from: [f64; 3]) -> Option<Vec<[f64; 2]>> {
        let path =
            crate::fmm::shortest_path(self.fmm_grid(), dist, self.to_local([from[0], from[2]]))?;
        Some(path.into_iter().map(|q| self.to_scene(q)).collect())
    }

    /// The level whose floor is closest below `y` (+ a step).
    pub fn level_at(&self, y: f64) -> Option<&Level> {
        level_for(self.levels.iter().map(|l| l.height), y).map(|k| &self.levels[k])
    }
}

/// Of levels at `heights` (ascending), the one holding height `y`: the
/// highest whose floor is at most half a metre above `y`, else the lowest.
pub fn level_for(
    heights: impl DoubleEndedIterator<Item = f64> + ExactSizeIterator,
    y: f64,
) -> Option<usize> {
    let n = heights.len();
    if n == 0 {
        return None;
    }
    Some(
        heights
            .rev()
            .position(|h| h <= y + 0.5)
            .map(|k| n - 1 - k)
            .unwrap_or(0),
    )
}

/// Column record: a piece of one triangle inside one cell's column.
#[derive(Clone, Copy)]
pub(crate) struct Piece {
    pub(crate) cell: u32,
    pub(crate) lo: f32,
    pub(crate) hi: f32,
    /// Walkable surface height at the cell (NaN: not walkable).
    walk: f32,
}

/// The mesh's surface per cell of `grid`: every triangle's piece over each
/// cell it covers (height span), sorted by cell; `starts[i]..starts[i + 1]`
/// index cell `i`'s pieces. What `build` computes, for later readers of the
/// same grid (object proposals).
pub(crate) fn surface_columns(mesh: &Mesh, grid: &NavGrid) -> (Vec<usize>, Vec<Piece>) {
    // Nothing is walkable (cos > 1): only the spans are read.
    column_pieces(mesh, grid.origin, grid.cell, grid.width, grid.height, 2.0)
}

/// Every triangle clipped to the grid's columns, sorted by cell, with each
/// cell's start index (`starts[i]..starts[i + 1]`).
fn column_pieces(
    mesh: &Mesh,
    origin: [f64; 2],
    cell: f64,
    width: usize,
    height: usize,
    min_up: f64,
) -> (Vec<usize>, Vec<Piece>) {
    let mut pieces: Vec<Piece> = mesh
        .triangles
        .par_chunks(4096)
        .flat_map_iter(|chunk| {
            let mut out = Vec::new();
            for t in chunk {
                let tri = t.map(|i| mesh.positions[i as usize].map(f64::from));
                triangle_pieces(tri, origin, cell, width, height, min_up, &mut out);
            }
            out
        })
        .collect();
    pieces.par_sort_unstable_by_key(|p| p.cell);
    let mut starts = vec![0usize; width * height + 1];
    for p in &pieces {
        starts[p.cell as usize + 1] += 1;
    }
    for i in 0..width * height {
        starts[i + 1] += starts[i];
    }
    (starts, pieces)
}

/// Clip a polygon (x, z, y) to the half plane `coord[axis] * sign <= bound * sign`.
fn clip(poly: &[[f64; 3]], axis: usize, bound: f64, keep_below: bool, out: &mut Vec<[f64; 3]>) {
    out.clear();
    let inside = |p: &[f64; 3]| {
        if keep_below {
            p[axis] <= bound
        } else {
            p[axis] >= bound
        }
    };
    for k in 0..poly.len() {
        let a = poly[k];
        let b = poly[(k + 1) % poly.len()];
        let (ia, ib) = (inside(&a), inside(&b));
        if ia {
            out.push(a);
        }
        if ia != ib {
            let t = (bound - a[axis]) / (b[axis] - a[axis]);
            out.push([
                a[0] + t * (b[0] - a[0]),
                a[1] + t * (b[1] - a[1]),
                a[2] + t * (b[2] - a[2]),
            ]);
        }
    }
}

/// Plan (x, z) area of a polygon.
fn polygon_area(poly: &[[f64; 3]]) -> f64 {
    let mut a = 0.0;
    for k in 0..poly.len() {
        let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
        a += p[0] * q[1] - q[0] * p[1];
    }
    a.abs() / 2.0
}

fn triangle_pieces(
    tri: [[f64; 3]; 3],
    origin: [f64; 2],
    cell: f64,
    width: usize,
    height: usize,
    min_up: f64,
    out: &mut Vec<Piece>,
) {
    // (x, z, y) in grid-local metres.
    let p = tri.map(|v| [v[0] - origin[0], v[2] - origin[1], v[1]]);
    let e1 = [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]];
    let e2 = [p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]];
    let (u, v) = (vec3::sub(tri[1], tri[0]), vec3::sub(tri[2], tri[0]));
    let n = vec3::cross(u, v);
    let len = vec3::norm(n);
    if len == 0.0 || !len.is_finite() {
        return;
    }
    let ny = n[1];
    // Pieces of zero plan area only count for (near-)vertical triangles:
    // a floor ending on a cell border must not claim the next cell.
    let plan_area = (e1[0] * e2[1] - e1[1] * e2[0]).abs() / 2.0;
    let vertical = plan_area < 1e-9 * len;
    let walkable = ny / len >= min_up;
    let lo_x = p.iter().map(|v| v[0]).fold(f64::INFINITY, f64::min);
    let hi_x = p.iter().map(|v| v[0]).fold(f64::NEG_INFINITY, f64::max);
    let lo_z = p.iter().map(|v| v[1]).fold(f64::INFINITY, f64::min);
    let hi_z = p.iter().map(|v| v[1]).fold(f64::NEG_INFINITY, f64::max);
    let cx0 = ((lo_x / cell).floor().max(0.0) as usize).min(width - 1);
    let cx1 = ((hi_x / cell).floor().max(0.0) as usize).min(width - 1);
    let cz0 = ((lo_z / cell).floor().max(0.0) as usize).min(height - 1);
    let cz1 = ((hi_z / cell).floor().max(0.0) as usize).min(height - 1);
    let mut a = Vec::with_capacity(8);
    let mut b = Vec::with_capacity(8);
    for cz in cz0..=cz1 {
        for cx in cx0..=cx1 {
            let (x0, z0) = (cx as f64 * cell, cz as f64 * cell);
            let (x1, z1) = (x0 + cell, z0 + cell);
            a.clear();
            a.extend_from_slice(&p);
            clip(&a, 0, x0, false, &mut b);
            clip(&b, 0, x1, true, &mut a);
            clip(&a, 1, z0, false, &mut b);
            clip(&b, 1, z1, true, &mut a);
            if a.is_empty() || (!vertical && polygon_area(&a) < 1e-10) {
                continue;
            }
            let lo = a.iter().map(|v| v[2]).fold(f64::INFINITY, f64::min);
            let hi = a.iter().map(|v| v[2]).fold(f64::NEG_INFINITY, f64::max);
            let walk = if walkable {
                // The plane's height at the cell centre, kept within the
                // piece (a sliver at the cell's edge must not extrapolate).
                let (cxm, czm) = (x0 + cell / 2.0, z0 + cell / 2.0);
                let det = e1[0] * e2[1] - e1[1] * e2[0];
                let h = if det.abs() > 1e-12 {
                    let (dx, dz) = (cxm - p[0][0], czm - p[0][1]);
                    let s = (dx * e2[1] - dz * e2[0]) / det;
                    let t = (e1[0] * dz - e1[1] * dx) / det;
                    p[0][2] + s * e1[2] + t * e2[2]
                } else {
                    (lo + hi) / 2.0
                };
                h.clamp(lo, hi) as f32
            } else {
                f32::NAN
            };
            out.push(Piece {
                cell: (cz * width + cx) as u32,
                lo: lo as f32,
                hi: hi as f32,
                walk,
            });
        }
    }
}

/// Free floors of one column (highest first merged within `max_climb`),
/// whether each has a ceiling within `max_ceiling` above, and all walkable
/// heights.
fn column_floors(
    pieces: &[Piece],
    agent: &Body,
    max_ceiling: f32,
) -> (Vec<f32>, Vec<bool>, Vec<f32>) {
    let climb = agent.max_climb as f32;
    let height = agent.height as f32;
    let mut walk: Vec<f32> = pieces
        .iter()
        .map(|p| p.walk)
        .filter(|w| !w.is_nan())
        .collect();
    walk.sort_by(f32::total_cmp);
    walk.dedup_by(|a, b| (*a - *b).abs() < 0.01);
    let free: Vec<f32> = walk
        .iter()
        .copied()
        .filter(|&h| !pieces.iter().any(|p| p.hi > h + climb && p.lo < h + height))
        .collect();
    // A column straddling a low step holds both heights: keep the top.
    let mut floors: Vec<f32> = Vec::new();
    for h in free {
        match floors.last_mut() {
            Some(last) if h - *last <= climb => *last = h,
            _ => floors.push(h),
        }
    }
    let covered = floors
        .iter()
        .map(|&h| {
            pieces
                .iter()
                .any(|p| p.lo >= h + height && p.lo <= h + max_ceiling)
        })
        .collect();
    (floors, covered, walk)
}

/// Unseen floor: cells whose columns hold no surface near the level but a
/// ceiling above it (indoors; a scanner sees ceilings well, floors far away
/// or in shadows poorly). 4-connected patches of them no larger than
/// `max_floor_hole`, with at least half their ring floor at the level's
/// height (within a step), are filled at the ring's median height (tripod
/// discs, small shadows); the rest is returned as unseen room space (never
/// navigable, but inside the rooms).
#[allow(clippy::too_many_arguments)]
fn fill_floor_holes(
    floor: &[f32],
    pieces: &[Piece],
    starts: &[usize],
    width: usize,
    height: usize,
    level: f64,
    agent: &Body,
    params: &NavParams,
) -> (Vec<f32>, Vec<bool>, Vec<bool>) {
    let n = width * height;
    let (lo, hi) = ((level - 0.5) as f32, (level + agent.height + 0.5) as f32);
    let (ceiling_lo, ceiling_hi) = (
        (level + params.wall_band[1]) as f32,
        (level + params.max_ceiling) as f32,
    );
    let unseen: Vec<bool> = (0..n)
        .map(|i| {
            let col = &pieces[starts[i]..starts[i + 1]];
            floor[i].is_nan()
                && !col.iter().any(|p| p.hi >= lo && p.lo <= hi)
                && col.iter().any(|p| p.lo >= ceiling_lo && p.hi <= ceiling_hi)
        })
        .collect();
    let (label, sizes) = components(width, height, &unseen, |_, _| true);
    let max_cells = (params.max_floor_hole / (params.cell * params.cell)) as usize;
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); sizes.len()];
    for i in 0..n {
        if label[i] != u32::MAX && sizes[label[i] as usize] <= max_cells {
            members[label[i] as usize].push(i);
        }
    }
    let mut out = floor.to_vec();
    let mut filled = vec![false; n];
    for (id, cells) in members.iter().enumerate() {
        if cells.is_empty() {
            continue;
        }
        let mut ring_floor = Vec::new();
        let mut ring_other = 0usize;
        for &i in cells {
            for j in neighbours(width, height, i) {
                if label[j] == id as u32 {
                    continue;
                }
                if floor[j].is_nan() {
                    ring_other += 1;
                } else {
                    ring_floor.push(floor[j]);
                }
            }
        }
        // Half the ring floor at the level's height (beds and tables that
        // border the patch are a step up; walls and furniture count against).
        let total = ring_floor.len() + ring_other;
        ring_floor.retain(|&r| (r as f64 - level).abs() <= agent.max_climb);
        if ring_floor.is_empty() || ring_floor.len() * 2 < total {
            continue;
        }
        ring_floor.sort_by(f32::total_cmp);
        let h = ring_floor[ring_floor.len() / 2];
        for &i in cells {
            out[i] = h;
            filled[i] = true;
        }
    }
    let unseen_inside = (0..n).map(|i| unseen[i] && !filled[i]).collect();
    (out, filled, unseen_inside)
}

/// The 4-neighbours of cell `i` inside a `width` × `height` grid.
pub(crate) fn neighbours(width: usize, height: usize, i: usize) -> impl Iterator<Item = usize> {
    let (x, y) = (i % width, i / width);
    [
        (x > 0).then(|| i - 1),
        (x + 1 < width).then(|| i + 1),
        (y > 0).then(|| i - width),
        (y + 1 < height).then(|| i + width),
    ]
    .into_iter()
    .flatten()
}

/// Exact Euclidean distance transform (Felzenszwalb–Huttenlocher, on
/// squared distances) in cells: distance from each cell to the nearest
/// `source` cell.
pub fn distance_transform(width: usize, height: usize, source: &[bool]) -> Vec<f64> {
    const INF: f64 = 1e20;
    let mut f: Vec<f64> = source.iter().map(|&s| if s { 0.0 } else { INF }).collect();
    let mut buf_f = vec![0.0; width.max(height)];
    let mut d = vec![0.0; width.max(height)];
    let mut v = vec![0usize; width.max(height)];
    let mut z = vec![0.0; width.max(height) + 1];
    let mut pass = |get: &mut dyn FnMut(usize) -> f64, n: usize, d: &mut [f64]| {
        for (q, slot) in buf_f.iter_mut().enumerate().take(n) {
            *slot = get(q);
        }
        let fv = &buf_f;
        let mut k = 0;
        v[0] = 0;
        z[0] = f64::NEG_INFINITY;
        z[1] = f64::INFINITY;
        for q in 1..n {
            loop {
                let p = v[k];
                let s = ((fv[q] + (q * q) as f64) - (fv[p] + (p * p) as f64))
                    / (2.0 * (q as f64 - p as f64));
                if s <= z[k] && k > 0 {
                    k -= 1;
                    continue;
                }
                if s <= z[k] {
                    // k == 0 and the new parabola dominates from −∞.
                    v[0] = q;
                    z[0] = f64::NEG_INFINITY;
                    z[1] = f64::INFINITY;
                } else {
                    k += 1;
                    v[k] = q;
                    z[k] = s;
                    z[k + 1] = f64::INFINITY;
                }
                break;
            }
        }
        k = 0;
        for (q, out) in d.iter_mut().enumerate().take(n) {
            while z[k + 1] < q as f64 {
                k += 1;
            }
            let p = v[k];
            *out = (q as f64 - p as f64).powi(2) + fv[p];
        }
    };
    for y in 0..height {
        let row = y * width;
        pass(&mut |x| f[row + x], width, &mut d);
        f[row..row + width].copy_from_slice(&d[..width]);
    }
    for x in 0..width {
        pass(&mut |y| f[y * width + x], height, &mut d);
        for y in 0..height {
            f[y * width + x] = d[y];
        }
    }
    f.iter()
        .map(|&s| {
            if s >= INF / 2.0 {
                f64::INFINITY
            } else {
                s.sqrt()
            }
        })
        .collect()
}

/// `distance_transform` where it is at most `cap` (bit for bit: both are
/// the square root of the same integer), `f64::INFINITY` beyond: for
/// callers that only compare the distance with thresholds up to `cap`
/// (the planner's obstacle inflation). Each source stamps its disc of
/// radius `cap`, so the cost follows the sources, not the grid: the
/// planner's windows are mostly free space.
pub fn distance_transform_within(
    width: usize,
    height: usize,
    source: &[bool],
    cap: f64,
) -> Vec<f64> {
    let r = cap.max(0.0).floor() as i64;
    let offsets: Vec<(i64, i64, u64)> = (-r..=r)
        .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy, (dx * dx + dy * dy) as u64)))
        .filter(|&(_, _, d2)| (d2 as f64) <= cap * cap)
        .collect();
    let mut sq = vec![u64::MAX; width * height];
    for (i, _) in source.iter().enumerate().filter(|(_, &s)| s) {
        let (x, y) = ((i % width) as i64, (i / width) as i64);
        for &(dx, dy, d2) in &offsets {
            let (nx, ny) = (x + dx, y + dy);
            if nx >= 0 && ny >= 0 && (nx as usize) < width && (ny as usize) < height {
                let k = ny as usize * width + nx as usize;
                sq[k] = sq[k].min(d2);
            }
        }
    }
    sq.into_iter()
        .map(|d2| {
            if d2 == u64::MAX {
                f64::INFINITY
            } else {
                (d2 as f64).sqrt()
            }
        })
        .collect()
}

/// 4-connected components of `mask` joined where `joined(a, b)`; labels
/// numbered by size (largest 0), `u32::MAX` outside the mask.
pub fn components(
    width: usize,
    height: usize,
    mask: &[bool],
    joined: impl Fn(usize, usize) -> bool,
) -> (Vec<u32>, Vec<usize>) {
    let mut label = vec![u32::MAX; mask.len()];
    let mut sizes = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || label[start] != u32::MAX {
            continue;
        }
        let id = sizes.len() as u32;
        label[start] = id;
        stack.push(start);
        let mut n = 0;
        while let Some(i) = stack.pop() {
            n += 1;
            for j in neighbours(width, height, i) {
                if mask[j] && label[j] == u32::MAX && joined(i, j) {
                    label[j] = id;
                    stack.push(j);
                }
            }
        }
        sizes.push(n);
    }
    // Renumber by size, ties by first cell (deterministic).
    let mut order: Vec<u32> = (0..sizes.len() as u32).collect();
    order.sort_by_key(|&k| std::cmp::Reverse(sizes[k as usize]));
    let mut rank = vec![0u32; sizes.len()];
    for (r, &k) in order.iter().enumerate() {
        rank[k as usize] = r as u32;
    }
    for l in label.iter_mut().filter(|l| **l != u32::MAX) {
        *l = rank[*l as usize];
    }
    let sorted = order.iter().map(|&k| sizes[k as usize]).collect();
    (label, sorted)
}

/// Navigability of `mesh` (scene frame) for `agent`.
pub fn build(mesh: &Mesh, agent: &Body, params: &NavParams) -> Result<NavGrid, NavError> {
    if mesh.triangles.is_empty() {
        return Err(NavError::Empty);
    }
    let cell = params.cell;
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in &mesh.positions {
        lo[0] = lo[0].min(p[0] as f64);
        lo[1] = lo[1].min(p[2] as f64);
        hi[0] = hi[0].max(p[0] as f64);
        hi[1] = hi[1].max(p[2] as f64);
    }
    if mesh.positions.iter().flatten().any(|v| !v.is_finite()) {
        return Err(NavError::NonFinite);
    }
    // One spare cell around, on a grid of multiples of the cell size so
    // that reruns on edited meshes keep their cells.
    let origin = [
        (lo[0] / cell).floor() * cell - cell,
        (lo[1] / cell).floor() * cell - cell,
    ];
    let width = ((hi[0] - origin[0]) / cell).ceil() as usize + 1;
    let height = ((hi[1] - origin[1]) / cell).ceil() as usize + 1;
    if !(width > 0 && height > 0) || width.saturating_mul(height) > 200_000_000 {
        return Err(NavError::TooLarge(width, height, cell));
    }
    let min_up = agent.max_slope_deg.to_radians().cos();
    // Per column: free floors and all walkable heights.
    let (starts, pieces) = column_pieces(mesh, origin, cell, width, height, min_up);
    let columns: Vec<(Vec<f32>, Vec<bool>, Vec<f32>)> = (0..width * height)
        .into_par_iter()
        .map(|i| {
            column_floors(
                &pieces[starts[i]..starts[i + 1]],
                agent,
                params.max_ceiling as f32,
            )
        })
        .collect();

    // Levels: heights (10 cm bins) with enough free floor under a ceiling
    // (a roof is no floor); a bin less than a storey above the current
    // level (furniture tops, steps) belongs to it, and the level sits at
    // its fullest bin.
    let bin = 0.1;
    let mut bins: std::collections::BTreeMap<i64, f64> = Default::default();
    for (floors, covered, _) in &columns {
        for (&h, _) in floors.iter().zip(covered).filter(|(_, &c)| c) {
            *bins.entry((h as f64 / bin).round() as i64).or_default() += cell * cell;
        }
    }
    let mut level_heights: Vec<(f64, f64)> = Vec::new(); // (height, area of its fullest bin)
    for (&b, &area) in &bins {
        if area < params.min_level_area {
            continue;
        }
        let h = b as f64 * bin;
        match level_heights.last_mut() {
            Some((lh, la)) if h - *lh < params.min_storey => {
                if area > *la {
                    *lh = h;
                    *la = area;
                }
            }
            _ => level_heights.push((h, area)),
        }
    }
    if level_heights.is_empty() {
        return Err(NavError::NoFloor(params.min_level_area));
    }
    // Each level at the mean height of the covered floor in its bin.
    for (lh, _) in &mut level_heights {
        let (mut sum, mut n) = (0.0, 0usize);
        for (floors, covered, _) in &columns {
            for (&h, _) in floors.iter().zip(covered).filter(|(_, &c)| c) {
                if ((h as f64) - *lh).abs() <= bin / 2.0 {
                    sum += h as f64;
                    n += 1;
                }
            }
        }
        if n > 0 {
            *lh = sum / n as f64;
        }
    }
    // A level's floors: from half a metre below it to half a metre below
    // the next (the top level: up to a storey above it).
    let level_of = |h: f64| -> Option<usize> {
        let k = level_heights.iter().rposition(|(lh, _)| *lh - 0.5 <= h)?;
        let top = level_heights
            .get(k + 1)
            .map(|l| l.0 - 0.5)
            .unwrap_or(level_heights[k].0 + params.min_storey);
        (h < top).then_some(k)
    };

    let mut levels = Vec::new();
    for (index, &(lh, _)) in level_heights.iter().enumerate() {
        let upper = level_heights
            .get(index + 1)
            .map(|l| l.0 - 0.5)
            .unwrap_or(f64::INFINITY);
        let floor: Vec<f32> = columns
            .iter()
            .map(|(floors, _, _)| {
                floors
                    .iter()
                    .copied()
                    .filter(|&h| level_of(h as f64) == Some(index))
                    .min_by(|a, b| (a - lh as f32).abs().total_cmp(&(b - lh as f32).abs()))
                    .unwrap_or(f32::NAN)
            })
            .collect();
        let (floor, filled, unseen_inside) =
            fill_floor_holes(&floor, &pieces, &starts, width, height, lh, agent, params);
        let [band_lo, band_hi] = params.wall_band.map(|b| (lh + b) as f32);
        let wall: Vec<bool> = (0..width * height)
            .into_par_iter()
            .map(|i| {
                pieces[starts[i]..starts[i + 1]]
                    .iter()
                    .any(|p| p.hi >= band_lo && p.lo <= band_hi)
            })
            .collect();
        let room_space: Vec<bool> = (0..width * height)
            .into_par_iter()
            .map(|i| {
                let has_floor = columns[i].2.iter().any(|&h| {
                    (h as f64) >= lh - 0.5 && (h as f64) < (lh + params.wall_band[0]).min(upper)
                });
                (has_floor || filled[i] || unseen_inside[i]) && !wall[i]
            })
            .collect();
        let climb = agent.max_climb as f32;
        // Erosion sources: no floor here, or a drop of more than a step to
        // a neighbour (the lower side: the agent's body meets the rise).
        let blocked: Vec<bool> = (0..width * height)
            .map(|i| {
                floor[i].is_nan()
                    || neighbours(width, height, i)
                        .any(|j| !floor[j].is_nan() && floor[j] - floor[i] > climb)
            })
            .collect();
        let dist = distance_transform(width, height, &blocked);
        let r_cells = agent.radius / cell;
        let navigable: Vec<bool> = (0..width * height)
            .map(|i| !blocked[i] && dist[i] >= r_cells)
            .collect();
        let (island, sizes) = components(width, height, &navigable, |a, b| {
            (floor[a] - floor[b]).abs() <= climb
        });
        let islands = sizes
            .iter()
            .enumerate()
            .map(|(id, &n)| Island {
                id: id as u32,
                cells: n,
                area_m2: n as f64 * cell * cell,
            })
            .collect();
        levels.push(Level {
            index,
            height: lh,
            floor,
            navigable,
            island,
            islands,
            room_space,
            wall,
            filled_m2: filled.iter().filter(|&&f| f).count() as f64 * cell * cell,
        });
    }
    Ok(NavGrid {
        origin,
        cell,
        width,
        height,
        levels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_transform_matches_brute_force() {
        let (w, h) = (23, 17);
        let src: Vec<bool> = (0..w * h).map(|i| (i * 7919) % 37 == 0).collect();
        let d = distance_transform(w, h, &src);
        for (i, &got) in d.iter().enumerate() {
            let best = (0..w * h)
                .filter(|&j| src[j])
                .map(|j| {
                    let dx = (i % w) as f64 - (j % w) as f64;
                    let dy = (i / w) as f64 - (j / w) as f64;
                    dx.hypot(dy)
                })
                .fold(f64::INFINITY, f64::min);
            assert!((got - best).abs() < 1e-9, "cell {i}: {got} vs {best}");
        }
    }

    #[test]
    fn the_capped_transform_is_the_full_one_up_to_its_cap() {
        let (w, h) = (41, 29);
        let src: Vec<bool> = (0..w * h).map(|i| (i * 7919) % 211 == 0).collect();
        let full = distance_transform(w, h, &src);
        for cap in [1.5, 3.6, 5.0, 7.3] {
            let capped = distance_transform_within(w, h, &src, cap);
            let mut beyond = 0;
            for (i, (&a, &b)) in full.iter().zip(&capped).enumerate() {
                if a <= cap {
                    assert_eq!(a.to_bits(), b.to_bits(), "cell {i}, cap {cap}");
                } else {
                    assert_eq!(b, f64::INFINITY, "cell {i}, cap {cap}: {a} vs {b}");
                    beyond += 1;
                }
            }
            assert!(beyond > 0, "cap {cap} must leave cells beyond it");
        }
    }

    /// A 4 × 3 m box room (floor at 0, walls 2.5 m) with a 1 × 1 × 0.5 m
    /// block on the floor: free floor, erosion and islands by hand.
    #[test]
    fn box_room_by_hand() {
        let mut m = Mesh::default();
        let mut quad = |a: [f32; 3], b: [f32; 3], c: [f32; 3], d: [f32; 3]| {
            let k = m.positions.len() as u32;
            m.positions.extend([a, b, c, d]);
            m.triangles.push([k, k + 1, k + 2]);
            m.triangles.push([k, k + 2, k + 3]);
        };
        // Upward faces: (0,0,0) → (0,0,1) → (1,0,1) turns about +y.
        quad([0., 0., 0.], [0., 0., 3.], [4., 0., 3.], [4., 0., 0.]);
        for (a, b) in [
            ([0., 0.], [4., 0.]),
            ([4., 0.], [4., 3.]),
            ([4., 3.], [0., 3.]),
            ([0., 3.], [0., 0.]),
        ] {
            quad(
                [a[0], 0., a[1]],
                [b[0], 0., b[1]],
                [b[0], 2.5, b[1]],
                [a[0], 2.5, a[1]],
            );
        }
        quad([1., 0.5, 1.], [1., 0.5, 2.], [2., 0.5, 2.], [2., 0.5, 1.]);
        // A ceiling (facing down): floors need one to make a level.
        quad([0., 2.5, 0.], [4., 2.5, 0.], [4., 2.5, 3.], [0., 2.5, 3.]);
        let agent = Body::default();
        let params = NavParams {
            min_level_area: 2.0,
            ..Default::default()
        };
        let nav = build(&m, &agent, &params).unwrap();
        assert_eq!(nav.levels.len(), 1);
        let l = &nav.levels[0];
        assert!(l.height.abs() < 1e-6);
        // Walls sit on cell borders and block the cells on both sides, whose
        // centres are 2.5 cm off the wall; centres ≥ 0.18 m from those are
        // navigable, so the floor shrinks by 0.2 m per side. The block's
        // floor ring (lower side of its 0.5 m rise) is blocked likewise:
        // it grows by 0.2 m, corners rounded; its top keeps 1 − 2·0.15 m.
        let area = |id: u32| l.island.iter().filter(|&&k| k == id).count() as f64 * 0.0025;
        let room = 3.6 * 2.6;
        let grown = 1.4f64.powi(2) - (4.0 - std::f64::consts::PI) * 0.2 * 0.2;
        assert_eq!(l.islands.len(), 2, "floor and the block's top");
        assert!(
            (area(0) - (room - grown)).abs() < 0.08,
            "floor {} vs {}",
            area(0),
            room - grown
        );
        assert!((area(1) - 0.49).abs() < 0.05, "top {}", area(1));
        let probe = |x: f64, z: f64| l.navigable[nav.cell_of([x, z]).unwrap()];
        assert!(probe(3.0, 2.5));
        assert!(!probe(0.9, 1.5), "beside the block");
        assert!(!probe(0.1, 1.5), "within the radius of the wall");
        assert!(l.floor[nav.cell_of([1.5, 1.5]).unwrap()] == 0.5);

        // Geodesics: straight across open floor, and around the grown block
        // by hand (tangents to its r = 0.2 corner arcs, arcs, the 1 m side):
        // 2 · (√(0.6403² − 0.2²) + 0.2 · 1.2137) + 1 = 2.702 m.
        let d = nav.geodesic(0, &[[0.5, 0.0, 2.7]]);
        let at = |x: f64, z: f64| d[nav.cell_of([x, z]).unwrap()];
        assert!((at(3.5, 2.7) - 3.0).abs() < 0.03, "{}", at(3.5, 2.7));
        let d = nav.geodesic(0, &[[1.5, 0.0, 0.6]]);
        let around = d[nav.cell_of([1.5, 2.4]).unwrap()];
        assert!((around - 2.702).abs() < 0.08, "around the block {around}");
        let path = nav.path(&d, [1.5, 0.0, 2.4]).unwrap();
        let end = path.last().unwrap();
        assert!(
            (end[0] - 1.5).abs() < 0.1 && (end[1] - 0.6).abs() < 0.1,
            "{end:?}"
        );
        assert!((crate::fmm::path_length(&path) - around).abs() < 0.1);
    }
}
