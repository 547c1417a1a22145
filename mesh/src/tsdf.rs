//! Truncated signed distance fusion along each setup's scanner rays into a
//! sparse grid, and surface extraction by marching tetrahedra.
//!
//! Grid points sit on multiples of the voxel size. A return at range `r`
//! along a ray from its scanner updates the grid points nearest the ray
//! within `±truncation` of the surface with the projective distance
//! `r − |g − o|` (positive in front of the surface), weight 1 per ray.
//! Extraction splits each cube of eight observed grid points into six
//! tetrahedra (along the cube's main diagonal, so neighbouring cubes agree)
//! and places vertices on sign changes, welded by grid edge; triangles face
//! the free side. Updates are gathered in parallel and applied in point
//! order (per shard of grid points, the shards in parallel), so the result
//! does not depend on the thread schedule.

use rayon::prelude::*;
use scene::grid_hash::GridMap;
use scene::vec3::{cross, sub};
use std::sync::atomic::{AtomicU32, Ordering};

#[derive(Clone, Copy, Debug)]
pub struct TsdfParams {
    pub voxel: f64,
    pub truncation: f64,
    /// Grid points observed by fewer rays are not trusted at extraction.
    pub min_weight: f32,
}

impl Default for TsdfParams {
    fn default() -> Self {
        Self {
            voxel: 0.02,
            truncation: 0.06,
            min_weight: 2.0,
        }
    }
}

/// One ray's vote at a grid point: (grid point, normalised SDF, colour).
type Update = ([i32; 3], f32, [u8; 3]);

#[derive(Clone, Copy, Debug, Default)]
struct Cell {
    sdf: f32,
    weight: f32,
    color: [f32; 3],
}

pub struct Tsdf {
    p: TsdfParams,
    /// Grid points in `SHARDS` maps by `shard_of`, so that updates are
    /// applied to the shards in parallel (each in point order).
    cells: Vec<GridMap<[i32; 3], Cell>>,
}

/// A power of two: `shard_of` takes the top bits of a hash.
const SHARDS: usize = 16;
/// Rays per parallel task of the integration.
const RAYS_PER_TASK: usize = 4096;

/// A grid point's shard: a hash independent of the maps' own (keys of one
/// shard sharing low hash bits would crowd a few of its buckets).
fn shard_of(g: &[i32; 3]) -> usize {
    let h = (g[0] as u32).wrapping_mul(0x9e37_79b1)
        ^ (g[1] as u32).wrapping_mul(0x85eb_ca77)
        ^ (g[2] as u32).wrapping_mul(0xc2b2_ae3d);
    (h >> (32 - SHARDS.ilog2())) as usize
}

/// A triangle mesh with per-vertex colours, in the frame of the input points.
#[derive(Clone, Debug, Default)]
pub struct ColoredMesh {
    pub positions: Vec<[f32; 3]>,
    pub colors: Vec<[u8; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

impl Tsdf {
    pub fn new(p: TsdfParams) -> Self {
        Self {
            p,
            cells: vec![GridMap::default(); SHARDS],
        }
    }

    pub fn len(&self) -> usize {
        self.cells.iter().map(|m| m.len()).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.iter().all(|m| m.is_empty())
    }

    fn cells(&self) -> impl Iterator<Item = (&[i32; 3], &Cell)> {
        self.cells.iter().flat_map(|m| m.iter())
    }

    /// Fuse one setup's returns seen from `origin`.
    pub fn integrate(&mut self, origin: [f64; 3], points: &[[f32; 3]], colors: &[[u8; 3]]) {
        let (v, t) = (self.p.voxel, self.p.truncation);
        for (block, cols) in points
            .chunks(1 << 18)
            .zip(colors.chunks(1 << 18).chain(std::iter::repeat(&[][..])))
        {
            // Per task of rays, their updates by shard in point order; then
            // the shards in parallel, each applying its updates in order.
            let updates: Vec<Vec<Vec<Update>>> = block
                .par_chunks(RAYS_PER_TASK)
                .enumerate()
                .map(|(task, rays)| {
                    let mut by_shard = vec![Vec::new(); SHARDS];
                    for (j, p) in rays.iter().enumerate() {
                        // Points without a colour (fewer colours given) vote black.
                        let c = cols
                            .get(task * RAYS_PER_TASK + j)
                            .copied()
                            .unwrap_or([0; 3]);
                        ray_updates(origin, p, c, v, t, |u| by_shard[shard_of(&u.0)].push(u));
                    }
                    by_shard
                })
                .collect();
            self.cells
                .par_iter_mut()
                .enumerate()
                .for_each(|(shard, cells)| {
                    for u in updates.iter().flat_map(|chunk| &chunk[shard]) {
                        let cell = cells.entry(u.0).or_default();
                        let w = cell.weight;
                        cell.sdf = (cell.sdf * w + u.1) / (w + 1.0);
                        for k in 0..3 {
                            cell.color[k] = (cell.color[k] * w + u.2[k] as f32) / (w + 1.0);
                        }
                        cell.weight = w + 1.0;
                    }
                });
        }
    }

    /// The zero level set of the trusted grid points. Errors only when even
    /// ranked coordinates (`AxisCode`) need more than one 64-bit key: about
    /// a million distinct, scattered coordinates on every axis.
    pub fn extract(&self) -> Result<ColoredMesh, String> {
        let grid = SortedGrid::new(self, self.p.min_weight, self.p.voxel)?;
        Ok(grid.extract())
    }
}

/// One ray's votes: the grid points nearest the ray within ±truncation of
/// its return `p`, each with its normalised projective SDF.
fn ray_updates(
    origin: [f64; 3],
    p: &[f32; 3],
    c: [u8; 3],
    v: f64,
    t: f64,
    mut emit: impl FnMut(Update),
) {
    let d = [
        p[0] as f64 - origin[0],
        p[1] as f64 - origin[1],
        p[2] as f64 - origin[2],
    ];
    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if r < 1e-6 {
        return;
    }
    let dir = d.map(|x| x / r);
    let mut last = None;
    let mut s = (r - t).max(0.0);
    while s <= r + t {
        let g = [0, 1, 2].map(|k| ((origin[k] + dir[k] * s) / v).round() as i32);
        if last != Some(g) {
            last = Some(g);
            let gp = g.map(|x| x as f64 * v);
            let dist = ((gp[0] - origin[0]).powi(2)
                + (gp[1] - origin[1]).powi(2)
                + (gp[2] - origin[2]).powi(2))
            .sqrt();
            let sdf = ((r - dist) / t).clamp(-1.0, 1.0);
            emit((g, sdf as f32, c));
        }
        s += v * 0.5;
    }
}

/// Offset code of each cube corner: bit 2 = +x, bit 1 = +y, bit 0 = +z.
/// Corners are numbered 0–7 as (0,0,0) (1,0,0) (1,1,0) (0,1,0) (0,0,1)
/// (1,0,1) (1,1,1) (0,1,1).
const CORNER_CODE: [usize; 8] = [0, 4, 6, 2, 1, 5, 7, 3];
/// Six tetrahedra (corner numbers) sharing the cube's diagonal 0–6. Every
/// edge of them runs from a corner to one whose coordinates are all ≥, so an
/// edge is (its low corner, the offset code of its high corner relative to
/// it, 1–7): that is how vertices are identified.
const TETS: [[usize; 4]; 6] = [
    [0, 6, 1, 2],
    [0, 6, 2, 3],
    [0, 6, 3, 7],
    [0, 6, 7, 4],
    [0, 6, 4, 5],
    [0, 6, 5, 1],
];
/// Grid points per parallel work unit; fixed, so output is schedule-free.
const CHUNK: usize = 8192;
const NONE: u32 = u32::MAX;

/// The trusted grid points sorted by a packed key whose numeric order is the
/// (x, y, z) lexicographic order of their coordinates. Why: a cube's eight
/// corners are then found by four cursors that only move forward (the keys
/// +y, +x and +x+y of an increasing key increase too; +z is the next
/// entry), where a hash map took eight random look-ups per cube.
struct SortedGrid {
    keys: Vec<u64>,
    sdf: Vec<f32>,
    color: Vec<[f32; 3]>,
    /// How each axis's coordinate becomes its key field.
    axes: [AxisCode; 3],
    /// Bit position of the x and y fields (z is in the lowest bits).
    shift_x: u32,
    shift_y: u32,
    voxel: f64,
}

/// How one axis's grid coordinates become a key field, keeping their order
/// and keeping neighbours (c, c + 1) one apart.
enum AxisCode {
    /// The coordinate minus the lowest one.
    Offset(i32),
    /// For grids too wide for offsets (stray returns km away): runs of
    /// consecutive coordinates keep consecutive fields, a gap between runs
    /// becomes one empty field.
    Ranks {
        /// The distinct coordinates, sorted, and the field of each.
        values: Vec<i32>,
        fields: Vec<u64>,
    },
}

impl AxisCode {
    fn ranks(values: Vec<i32>) -> AxisCode {
        let mut fields = Vec::with_capacity(values.len());
        let mut field = 0u64;
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                field += if *v as i64 == values[i - 1] as i64 + 1 {
                    1
                } else {
                    2
                };
            }
            fields.push(field);
        }
        AxisCode::Ranks { values, fields }
    }

    /// The largest field.
    fn top(&self) -> u64 {
        match self {
            AxisCode::Offset(_) => unreachable!("offsets' top comes from the extent"),
            AxisCode::Ranks { fields, .. } => fields.last().copied().unwrap_or(0),
        }
    }

    fn encode(&self, c: i32) -> u64 {
        match self {
            AxisCode::Offset(low) => (c as i64 - *low as i64) as u64,
            AxisCode::Ranks { values, fields } => {
                fields[values.binary_search(&c).expect("a coordinate of the grid")]
            }
        }
    }

    /// The coordinate of a field that holds grid points.
    fn decode(&self, f: u64) -> i32 {
        match self {
            AxisCode::Offset(low) => (*low as i64 + f as i64) as i32,
            AxisCode::Ranks { values, fields } => values[fields.partition_point(|&x| x < f)],
        }
    }
}

/// Bits per key field for fields up to `tops`: one more value than the top
/// must fit, so that +1 never carries into the next field.
fn field_bits(tops: &[u64; 3]) -> [u32; 3] {
    tops.map(|t| 64 - (t + 1).leading_zeros())
}

/// A sign change on a grid edge: the vertex it becomes, if a triangle uses it.
#[derive(Clone, Copy, Default)]
struct Crossing {
    position: [f32; 3],
    color: [u8; 3],
    /// Close enough to a grid point that a crossing on another edge from it
    /// may round to the same position (those share one vertex).
    near_grid_point: bool,
}

/// A triangle as three crossings, and the SDF gradient it must face along.
struct Tri {
    crossings: [u32; 3],
    gradient: [f32; 3],
}

/// Per chunk of triangles: first uses of crossings that are near a grid
/// point (crossing, new vertices before it in the chunk not near a grid
/// point), and how many first uses are not near one.
type FirstUses = (Vec<(u32, u32)>, u32);

impl SortedGrid {
    fn new(tsdf: &Tsdf, min_weight: f32, voxel: f64) -> Result<Self, String> {
        let trusted = || tsdf.cells().filter(|(_, c)| c.weight >= min_weight);
        let (mut low, mut high) = ([i32::MAX; 3], [i32::MIN; 3]);
        for (g, _) in trusted() {
            for k in 0..3 {
                low[k] = low[k].min(g[k]);
                high[k] = high[k].max(g[k]);
            }
        }
        let mut axes = [0, 1, 2].map(|k| AxisCode::Offset(low[k]));
        let mut tops = [0, 1, 2].map(|k| (high[k] as i64 - low[k] as i64).max(0) as u64);
        if field_bits(&tops).iter().sum::<u32>() > 64 {
            // Stray returns kilometres away: close the empty spans.
            for k in 0..3 {
                let mut values: Vec<i32> = trusted().map(|(g, _)| g[k]).collect();
                values.par_sort_unstable();
                values.dedup();
                let ranks = AxisCode::ranks(values);
                tops[k] = ranks.top();
                axes[k] = ranks;
            }
        }
        let bits = field_bits(&tops);
        if bits.iter().sum::<u32>() > 64 {
            return Err(format!(
                "the surface grid's points of {voxel} m span {} × {} × {} cells with gaps, more than one 64-bit key can address; crop the scans",
                tops[0] + 1,
                tops[1] + 1,
                tops[2] + 1,
            ));
        }
        let (shift_y, shift_x) = (bits[2], bits[2] + bits[1]);
        let mut entries: Vec<(u64, f32, [f32; 3])> = trusted()
            .map(|(g, c)| {
                let f = [0, 1, 2].map(|k| axes[k].encode(g[k]));
                ((f[0] << shift_x) | (f[1] << shift_y) | f[2], c.sdf, c.color)
            })
            .collect();
        // Keys are unique: the parallel sort gives the one order there is.
        entries.par_sort_unstable_by_key(|e| e.0);
        Ok(Self {
            keys: entries.par_iter().map(|e| e.0).collect(),
            sdf: entries.par_iter().map(|e| e.1).collect(),
            color: entries.par_iter().map(|e| e.2).collect(),
            axes,
            shift_x,
            shift_y,
            voxel,
        })
    }

    fn coords(&self, key: u64) -> [i32; 3] {
        let y_mask = (1u64 << (self.shift_x - self.shift_y)) - 1;
        let f = [
            key >> self.shift_x,
            (key >> self.shift_y) & y_mask,
            key & ((1u64 << self.shift_y) - 1),
        ];
        [0, 1, 2].map(|k| self.axes[k].decode(f[k]))
    }

    fn step(&self, code: usize) -> u64 {
        (((code >> 2) & 1) as u64) << self.shift_x
            | (((code >> 1) & 1) as u64) << self.shift_y
            | (code & 1) as u64
    }

    /// Index of the first key ≥ `target` at or after `from`, galloping (a
    /// cursor usually moves a few keys, sometimes past a slab).
    fn seek(&self, from: usize, target: u64) -> usize {
        let keys = &self.keys;
        if from >= keys.len() || keys[from] >= target {
            return from;
        }
        let (mut c, mut stride) = (from, 1);
        while c + stride < keys.len() && keys[c + stride] < target {
            c += stride;
            stride *= 2;
        }
        let end = (c + stride).min(keys.len());
        c + 1 + keys[c + 1..end].partition_point(|&k| k < target)
    }

    /// A chunk's cursors for the +y, +x and +x+y columns of its first point.
    fn cursors(&self, first: usize) -> [usize; 3] {
        let k = self.keys.get(first).copied().unwrap_or(0);
        [2, 4, 6].map(|code| self.seek(0, k + self.step(code)))
    }

    /// Indices of grid point `i`'s cube corners by offset code (NONE where
    /// there is no trusted point); cursors advance for the next `i`.
    fn corners(&self, i: usize, cursors: &mut [usize; 3]) -> [u32; 8] {
        let keys = &self.keys;
        let k = keys[i];
        let mut nb = [NONE; 8];
        nb[0] = i as u32;
        if keys.get(i + 1) == Some(&(k + 1)) {
            nb[1] = (i + 1) as u32;
        }
        for (cursor, code) in cursors.iter_mut().zip([2, 4, 6]) {
            let target = k + self.step(code);
            let c = self.seek(*cursor, target);
            *cursor = c;
            match keys.get(c) {
                Some(&x) if x == target => {
                    nb[code] = c as u32;
                    if keys.get(c + 1) == Some(&(target + 1)) {
                        nb[code + 1] = (c + 1) as u32;
                    }
                }
                Some(&x) if x == target + 1 => nb[code + 1] = c as u32,
                _ => {}
            }
        }
        nb
    }

    /// Bit `code` set where the edge from `i` to corner `code` changes sign.
    fn crossing_mask(&self, nb: &[u32; 8]) -> u8 {
        let inside = self.sdf[nb[0] as usize] < 0.0;
        (1..8)
            .filter(|&c| nb[c] != NONE && (self.sdf[nb[c] as usize] < 0.0) != inside)
            .fold(0u8, |m, c| m | 1 << c)
    }

    fn crossing(&self, a: usize, b: usize, code: usize) -> Crossing {
        let v = self.voxel;
        let d = [(code >> 2) & 1, (code >> 1) & 1, code & 1].map(|x| x as i32);
        let e0 = self.coords(self.keys[a]);
        let (sa, sb) = (self.sdf[a], self.sdf[b]);
        let t = (sa / (sa - sb)).clamp(0.0, 1.0) as f64;
        let position = [0, 1, 2].map(|k| ((e0[k] as f64 + t * d[k] as f64) * v) as f32);
        let (ca, cb) = (self.color[a], self.color[b]);
        let color = [0, 1, 2].map(|k| {
            (ca[k] + t as f32 * (cb[k] - ca[k]))
                .round()
                .clamp(0.0, 255.0) as u8
        });
        // Two crossings on different edges whose positions round to the same
        // 10 µm key lie within 3e-5 m + f32 rounding of the grid point their
        // edges share (edges meet at ≥ 35°; edges that share no point are
        // ≥ 0.57 voxel apart), so only those need the position merge. Below
        // 1 mm voxels every crossing takes it.
        let length = v * ((d[0] + d[1] + d[2]) as f64).sqrt();
        let magnitude = position.iter().fold(0f64, |m, x| m.max(x.abs() as f64));
        let near_grid_point =
            v < 1e-3 || t.min(1.0 - t) * length < 1e-4 + 8.0 * magnitude * f32::EPSILON as f64;
        Crossing {
            position,
            color,
            near_grid_point,
        }
    }

    fn extract(&self) -> ColoredMesh {
        let n = self.keys.len();
        if n == 0 {
            return ColoredMesh::default();
        }
        let chunks: Vec<usize> = (0..n).step_by(CHUNK).collect();
        // 1. Which edges from each point change sign.
        let mut mask = vec![0u8; n];
        mask.par_chunks_mut(CHUNK)
            .zip(&chunks)
            .for_each(|(out, &first)| {
                let mut cursors = self.cursors(first);
                for (j, m) in out.iter_mut().enumerate() {
                    *m = self.crossing_mask(&self.corners(first + j, &mut cursors));
                }
            });
        // Crossings are numbered by point, then offset code.
        let mut offset = Vec::with_capacity(n + 1);
        let mut total = 0u64;
        for m in &mask {
            offset.push(total as u32);
            total += m.count_ones() as u64;
        }
        assert!(total < NONE as u64, "more than 2^32 grid edge crossings");
        offset.push(total as u32);
        let crossing_index = |i: u32, code: usize| -> u32 {
            offset[i as usize] + (mask[i as usize] & ((1u8 << code) - 1)).count_ones()
        };
        // 2. The crossings, and each complete cube's triangles.
        let mut crossings = vec![Crossing::default(); total as usize];
        let per_chunk = chunks.iter().map(|&first| {
            let last = (first + CHUNK).min(n);
            (offset[last] - offset[first]) as usize
        });
        let tris: Vec<Vec<Tri>> = split_by_lengths(&mut crossings, per_chunk)
            .into_par_iter()
            .zip(&chunks)
            .map(|(out, &first)| {
                let mut cursors = self.cursors(first);
                let mut tris = Vec::new();
                let mut written = 0;
                let end = (first + CHUNK).min(n);
                for (i, &m) in mask.iter().enumerate().take(end).skip(first) {
                    let nb = self.corners(i, &mut cursors);
                    for (code, &corner) in nb.iter().enumerate().skip(1) {
                        if m & (1 << code) != 0 {
                            out[written] = self.crossing(i, corner as usize, code);
                            written += 1;
                        }
                    }
                    if nb.contains(&NONE) {
                        continue;
                    }
                    self.cube_triangles(&nb, &crossing_index, &mut tris);
                }
                tris
            })
            .collect();
        let mut tri_base = Vec::with_capacity(tris.len());
        let mut n_tris = 0u64;
        for t in &tris {
            tri_base.push(n_tris);
            n_tris += t.len() as u64;
        }
        assert!(3 * n_tris < NONE as u64, "more than 2^32 / 3 triangles");
        // 3. Vertices are numbered in order of first use (triangle by
        // triangle, corner by corner), as a serial weld would number them.
        let first_use: Vec<AtomicU32> = (0..total)
            .into_par_iter()
            .map(|_| AtomicU32::new(NONE))
            .collect();
        tris.par_iter().zip(&tri_base).for_each(|(ts, &base)| {
            for (j, t) in ts.iter().enumerate() {
                for (k, &x) in t.crossings.iter().enumerate() {
                    let slot = (3 * (base + j as u64) + k as u64) as u32;
                    first_use[x as usize].fetch_min(slot, Ordering::Relaxed);
                }
            }
        });
        let is_first =
            |x: u32, slot: u64| first_use[x as usize].load(Ordering::Relaxed) == slot as u32;
        let first_uses: Vec<FirstUses> = tris
            .par_iter()
            .zip(&tri_base)
            .map(|(ts, &base)| {
                let (mut near, mut others) = (Vec::new(), 0u32);
                for (j, t) in ts.iter().enumerate() {
                    for (k, &x) in t.crossings.iter().enumerate() {
                        if is_first(x, 3 * (base + j as u64) + k as u64) {
                            if crossings[x as usize].near_grid_point {
                                near.push((x, others));
                            } else {
                                others += 1;
                            }
                        }
                    }
                }
                (near, others)
            })
            .collect();
        // Crossings near a grid point that round to one position share the
        // first one's vertex: serial, but they are few.
        let vertex_of: Vec<AtomicU32> = (0..total)
            .into_par_iter()
            .map(|_| AtomicU32::new(NONE))
            .collect();
        let mut at_position: GridMap<[i64; 3], u32> = GridMap::default();
        let mut vertex_base = Vec::with_capacity(first_uses.len());
        let mut new_vertices = Vec::with_capacity(first_uses.len());
        let mut n_vertices = 0u32;
        for (near, others) in &first_uses {
            vertex_base.push(n_vertices);
            let mut new_near = 0;
            for &(x, others_before) in near {
                let key = crossings[x as usize]
                    .position
                    .map(|c| (c as f64 * 1e5).round() as i64);
                let v = *at_position.entry(key).or_insert_with(|| {
                    new_near += 1;
                    n_vertices + others_before + new_near - 1
                });
                vertex_of[x as usize].store(v, Ordering::Relaxed);
            }
            new_vertices.push((others + new_near) as usize);
            n_vertices += others + new_near;
        }
        let mut positions = vec![[0f32; 3]; n_vertices as usize];
        let mut colors = vec![[0u8; 3]; n_vertices as usize];
        split_by_lengths(&mut positions, new_vertices.iter().copied())
            .into_par_iter()
            .zip(split_by_lengths(&mut colors, new_vertices.iter().copied()))
            .zip(tris.par_iter().zip(&tri_base).zip(&vertex_base))
            .for_each(|((pos, col), ((ts, &base), &vbase))| {
                let mut next = 0u32;
                for (j, t) in ts.iter().enumerate() {
                    for (k, &x) in t.crossings.iter().enumerate() {
                        if !is_first(x, 3 * (base + j as u64) + k as u64) {
                            continue;
                        }
                        let cr = &crossings[x as usize];
                        if cr.near_grid_point {
                            // Assigned above; new unless merged into an earlier one.
                            if vertex_of[x as usize].load(Ordering::Relaxed) != vbase + next {
                                continue;
                            }
                        } else {
                            vertex_of[x as usize].store(vbase + next, Ordering::Relaxed);
                        }
                        pos[next as usize] = cr.position;
                        col[next as usize] = cr.color;
                        next += 1;
                    }
                }
            });
        // 4. Triangles over vertices, facing the free side.
        let triangles: Vec<Vec<[u32; 3]>> = tris
            .par_iter()
            .map(|ts| {
                let mut out = Vec::with_capacity(ts.len());
                for t in ts {
                    let mut v = t
                        .crossings
                        .map(|x| vertex_of[x as usize].load(Ordering::Relaxed));
                    if v[0] == v[1] || v[1] == v[2] || v[0] == v[2] {
                        continue;
                    }
                    let [a, b, c] = v.map(|i| positions[i as usize]);
                    let n = cross(sub(b, a), sub(c, a));
                    let g = t.gradient;
                    if n[0] * g[0] + n[1] * g[1] + n[2] * g[2] < 0.0 {
                        v.swap(1, 2);
                    }
                    out.push(v);
                }
                out
            })
            .collect();
        ColoredMesh {
            positions,
            colors,
            triangles: triangles.concat(),
        }
    }

    /// The marching-tetrahedra triangles of one cube whose corners are all
    /// trusted (`nb` by offset code), in tetrahedron order.
    fn cube_triangles(
        &self,
        nb: &[u32; 8],
        crossing_index: &impl Fn(u32, usize) -> u32,
        tris: &mut Vec<Tri>,
    ) {
        for tet in TETS {
            let code = tet.map(|c| CORNER_CODE[c]);
            let sdf = code.map(|c| self.sdf[nb[c] as usize]);
            let (mut inside, mut outside) = ([0usize; 4], [0usize; 4]);
            let (mut n_in, mut n_out) = (0, 0);
            for (i, &s) in sdf.iter().enumerate() {
                if s < 0.0 {
                    inside[n_in] = i;
                    n_in += 1;
                } else {
                    outside[n_out] = i;
                    n_out += 1;
                }
            }
            // The edge's crossing and its (low end, high end) SDF and offset.
            let edge = |a: usize, b: usize| {
                let (lo, hi) = if nb[code[a]] < nb[code[b]] {
                    (a, b)
                } else {
                    (b, a)
                };
                let dir = code[hi] ^ code[lo];
                (crossing_index(nb[code[lo]], dir), (sdf[lo], sdf[hi]), dir)
            };
            let mut push = |e: [(u32, (f32, f32), usize); 3]| {
                tris.push(Tri {
                    crossings: e.map(|x| x.0),
                    gradient: gradient(&e.map(|x| (x.2, x.1))),
                })
            };
            match n_in {
                1 | 3 => {
                    let (lone, rest) = if n_in == 1 {
                        (inside[0], outside)
                    } else {
                        (outside[0], inside)
                    };
                    push([
                        edge(lone, rest[0]),
                        edge(lone, rest[1]),
                        edge(lone, rest[2]),
                    ]);
                }
                2 => {
                    let (a, b, c, d) = (inside[0], inside[1], outside[0], outside[1]);
                    push([edge(a, c), edge(a, d), edge(b, d)]);
                    push([edge(a, c), edge(b, d), edge(b, c)]);
                }
                _ => {}
            }
        }
    }
}

/// `buf` cut into consecutive pieces of the given lengths (one per parallel
/// task, each writing its own).
fn split_by_lengths<T>(mut buf: &mut [T], lengths: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut pieces = Vec::new();
    for len in lengths {
        let (head, tail) = buf.split_at_mut(len);
        pieces.push(head);
        buf = tail;
    }
    pieces
}

/// Direction of increasing SDF across the grid edges of one triangle, from
/// each edge's offset code and its ends' SDF values.
fn gradient(edges: &[(usize, (f32, f32)); 3]) -> [f32; 3] {
    let mut g = [0f32; 3];
    for &(code, (sa, sb)) in edges {
        let d = [(code >> 2) & 1, (code >> 1) & 1, code & 1];
        for k in 0..3 {
            g[k] += (sb - sa) * d[k] as i32 as f32;
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    impl Tsdf {
        fn cell(&self, g: &[i32; 3]) -> Option<&Cell> {
            self.cells[shard_of(g)].get(g)
        }

        fn insert(&mut self, g: [i32; 3], c: Cell) {
            self.cells[shard_of(&g)].insert(g, c);
        }
    }

    /// A grid edge, its end points ordered.
    type Edge = ([i32; 3], [i32; 3]);
    /// An extracted triangle's grid edges and their ends' SDF values.
    type TriEdges = ([Edge; 3], [(f32, f32); 3]);

    impl Tsdf {
        /// The extraction as it was before the sorted grid: hash-map look-ups
        /// and a serial weld. The sorted grid must give the same mesh, byte
        /// for byte.
        fn extract_reference(&self) -> ColoredMesh {
            const CUBE: [[i32; 3]; 8] = [
                [0, 0, 0],
                [1, 0, 0],
                [1, 1, 0],
                [0, 1, 0],
                [0, 0, 1],
                [1, 0, 1],
                [1, 1, 1],
                [0, 1, 1],
            ];
            let v = self.p.voxel;
            let trusted = |g: &[i32; 3]| self.cell(g).filter(|c| c.weight >= self.p.min_weight);
            let mut keys: Vec<&[i32; 3]> = self.cells().map(|(g, _)| g).collect();
            // Keys are unique: the parallel sort gives the one order there is.
            keys.par_sort_unstable();
            // Triangles per cube, in parallel; vertices identified by grid edge.
            let per_cube: Vec<Vec<TriEdges>> = keys
                .par_iter()
                .map(|g| {
                    let mut tris = Vec::new();
                    // Fixed arrays, not vectors: this runs for every cell.
                    let mut corners = [(0f32, [0i32; 3]); 8];
                    for (c, o) in corners.iter_mut().zip(&CUBE) {
                        let k = [g[0] + o[0], g[1] + o[1], g[2] + o[2]];
                        match trusted(&k) {
                            Some(cell) => *c = (cell.sdf, k),
                            None => return tris,
                        }
                    }
                    for tet in TETS {
                        let q = tet.map(|i| corners[i]);
                        let (mut inside, mut outside) = ([0usize; 4], [0usize; 4]);
                        let (mut n_in, mut n_out) = (0, 0);
                        for (i, c) in q.iter().enumerate() {
                            if c.0 < 0.0 {
                                inside[n_in] = i;
                                n_in += 1;
                            } else {
                                outside[n_out] = i;
                                n_out += 1;
                            }
                        }
                        // The grid edge (low end first) and its ends' SDF values.
                        let edge = |a: usize, b: usize| {
                            if q[a].1 < q[b].1 {
                                ((q[a].1, q[b].1), (q[a].0, q[b].0))
                            } else {
                                ((q[b].1, q[a].1), (q[b].0, q[a].0))
                            }
                        };
                        let tri = |x: [(Edge, (f32, f32)); 3]| (x.map(|e| e.0), x.map(|e| e.1));
                        match n_in {
                            1 | 3 => {
                                let (lone, rest) = if n_in == 1 {
                                    (inside[0], outside)
                                } else {
                                    (outside[0], inside)
                                };
                                tris.push(tri([
                                    edge(lone, rest[0]),
                                    edge(lone, rest[1]),
                                    edge(lone, rest[2]),
                                ]));
                            }
                            2 => {
                                let (a, b, c, d) = (inside[0], inside[1], outside[0], outside[1]);
                                tris.push(tri([edge(a, c), edge(a, d), edge(b, d)]));
                                tris.push(tri([edge(a, c), edge(b, d), edge(b, c)]));
                            }
                            _ => {}
                        }
                    }
                    tris
                })
                .collect();
            let mut mesh = ColoredMesh::default();
            let mut index: GridMap<Edge, u32> = GridMap::default();
            // Edges whose crossing falls on the same grid point share a vertex too.
            let mut at_position: GridMap<[i64; 3], u32> = GridMap::default();
            let mut vertex = |e: Edge, mesh: &mut ColoredMesh| -> u32 {
                *index.entry(e).or_insert_with(|| {
                    let (a, b) = (self.cell(&e.0).unwrap(), self.cell(&e.1).unwrap());
                    let t = (a.sdf / (a.sdf - b.sdf)).clamp(0.0, 1.0) as f64;
                    let p = [0, 1, 2]
                        .map(|k| ((e.0[k] as f64 + t * (e.1[k] - e.0[k]) as f64) * v) as f32);
                    let key = p.map(|x| (x as f64 * 1e5).round() as i64);
                    *at_position.entry(key).or_insert_with(|| {
                        let c = [0, 1, 2].map(|k| {
                            (a.color[k] + t as f32 * (b.color[k] - a.color[k]))
                                .round()
                                .clamp(0.0, 255.0) as u8
                        });
                        mesh.positions.push(p);
                        mesh.colors.push(c);
                        (mesh.positions.len() - 1) as u32
                    })
                })
            };
            for (tri_edges, sdf) in per_cube.into_iter().flatten() {
                let mut t = [
                    vertex(tri_edges[0], &mut mesh),
                    vertex(tri_edges[1], &mut mesh),
                    vertex(tri_edges[2], &mut mesh),
                ];
                if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                    continue;
                }
                // Face the free side: the normal follows the SDF gradient.
                let [a, b, c] = t.map(|i| mesh.positions[i as usize]);
                let n = cross(sub(b, a), sub(c, a));
                let grad = reference_gradient(&tri_edges, &sdf);
                if n[0] * grad[0] + n[1] * grad[1] + n[2] * grad[2] < 0.0 {
                    t.swap(1, 2);
                }
                mesh.triangles.push(t);
            }
            mesh
        }
    }

    fn reference_gradient(edges: &[Edge; 3], sdf: &[(f32, f32); 3]) -> [f32; 3] {
        let mut g = [0f32; 3];
        for ((a, b), (sa, sb)) in edges.iter().zip(sdf) {
            for k in 0..3 {
                g[k] += (sb - sa) * (b[k] - a[k]) as f32;
            }
        }
        g
    }

    #[test]
    fn a_scanned_plane_becomes_a_flat_mesh_facing_the_scanner() {
        // Scanner at height 1 looking down at the plane z = 0 (rays fanned out).
        let o = [0.0, 0.0, 1.0];
        let mut pts = Vec::new();
        for i in -60..=60 {
            for j in -60..=60 {
                pts.push([i as f32 * 0.005, j as f32 * 0.005, 0.0]);
            }
        }
        let mut t = Tsdf::new(TsdfParams {
            voxel: 0.02,
            truncation: 0.06,
            min_weight: 1.0,
        });
        t.integrate(o, &pts, &vec![[200, 100, 50]; pts.len()]);
        let m = t.extract().unwrap();
        assert!(m.triangles.len() > 500, "{}", m.triangles.len());
        for p in &m.positions {
            assert!(p[2].abs() < 0.004, "vertex off the plane: {p:?}");
        }
        for tri in &m.triangles {
            let [a, b, c] = tri.map(|i| m.positions[i as usize]);
            let n = cross(sub(b, a), sub(c, a));
            assert!(n[2] > 0.0, "triangles face the scanner");
        }
        assert!(m.colors.iter().all(|c| (c[0] as i32 - 200).abs() <= 1));
    }

    /// splitmix64: a seeded stream for test fields, no dependency.
    fn random(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = *state;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A field with holes (untrusted points), sign changes everywhere and
    /// SDF values on a coarse lattice, so many are exactly 0 and crossings
    /// land on grid points, where the weld must merge them by position.
    fn random_field(seed: u64, voxel: f64) -> Tsdf {
        let mut s = seed;
        let mut t = Tsdf::new(TsdfParams {
            voxel,
            truncation: 3.0 * voxel,
            min_weight: 2.0,
        });
        for x in -13..11 {
            for y in -4..16 {
                for z in -9..7 {
                    let wave = ((x as f64 * 0.7).sin() + (y as f64 * 0.5).cos() + z as f64 * 0.15)
                        * 0.6
                        + (random(&mut s) - 0.5) * 0.8;
                    let sdf = ((wave * 4.0).round() / 4.0).clamp(-1.0, 1.0) as f32;
                    let weight = if random(&mut s) < 0.06 {
                        1.0
                    } else {
                        2.0 + (random(&mut s) * 3.0).floor() as f32
                    };
                    let color = [0, 1, 2].map(|_| (random(&mut s) * 255.0) as f32);
                    t.insert([x, y, z], Cell { sdf, weight, color });
                }
            }
        }
        t
    }

    fn assert_same_mesh(a: &ColoredMesh, b: &ColoredMesh, what: &str) {
        assert_eq!(a.positions.len(), b.positions.len(), "{what}: vertex count");
        assert_eq!(
            a.triangles.len(),
            b.triangles.len(),
            "{what}: triangle count"
        );
        let bits = |m: &ColoredMesh| {
            m.positions
                .iter()
                .map(|p| p.map(f32::to_bits))
                .collect::<Vec<_>>()
        };
        assert!(bits(a) == bits(b), "{what}: positions differ");
        assert!(a.colors == b.colors, "{what}: colours differ");
        assert!(a.triangles == b.triangles, "{what}: triangles differ");
    }

    #[test]
    fn the_sorted_grid_gives_the_serial_welds_mesh_byte_for_byte() {
        for (seed, voxel) in [(1, 0.02), (2, 0.02), (3, 0.05), (4, 0.0005), (5, 0.013)] {
            let t = random_field(seed, voxel);
            let (fast, reference) = (t.extract().unwrap(), t.extract_reference());
            assert!(
                reference.triangles.len() > 2000,
                "seed {seed}: {}",
                reference.triangles.len()
            );
            // The field must exercise the position merge: crossings on grid
            // points, reached along several edges.
            let on_grid = reference
                .positions
                .iter()
                .filter(|p| {
                    p.iter()
                        .all(|&c| ((c as f64 / voxel).round() * voxel - c as f64).abs() < 1e-7)
                })
                .count();
            assert!(
                on_grid > 50,
                "seed {seed}: {on_grid} vertices on grid points"
            );
            assert_same_mesh(&fast, &reference, &format!("seed {seed}, voxel {voxel}"));
        }
    }

    #[test]
    fn a_scanned_room_extracts_as_the_serial_weld_does() {
        // A 3 × 2.5 × 2.4 m box seen from inside, fused like a real setup.
        let o = [0.3, -0.2, 1.5];
        let mut pts = Vec::new();
        let (lo, hi) = ([-1.5f64, -1.25, 0.0], [1.5f64, 1.25, 2.4]);
        let mut s = 9u64;
        for _ in 0..200_000 {
            let d = [0, 1, 2].map(|_| random(&mut s) * 2.0 - 1.0);
            // The first wall the ray from o along d meets.
            let hit = (0..3)
                .filter(|&k| d[k] != 0.0)
                .map(|k| ((if d[k] > 0.0 { hi[k] } else { lo[k] }) - o[k]) / d[k])
                .fold(f64::INFINITY, f64::min);
            pts.push([0, 1, 2].map(|k| (o[k] + d[k] * hit) as f32));
        }
        let mut t = Tsdf::new(TsdfParams::default());
        t.integrate(o, &pts, &vec![[90, 160, 30]; pts.len()]);
        let (fast, reference) = (t.extract().unwrap(), t.extract_reference());
        assert!(
            reference.triangles.len() > 20_000,
            "{}",
            reference.triangles.len()
        );
        assert_same_mesh(&fast, &reference, "room");
    }

    #[test]
    fn grids_too_wide_for_offsets_extract_as_the_serial_weld_does() {
        // A field and a copy of it near the ends of the coordinate range:
        // offsets would need 32 + 32 + 31 bits, the ranked axes need few.
        let mut t = random_field(7, 0.02);
        let copy: Vec<_> = t.cells().map(|(g, c)| (*g, *c)).collect();
        for (g, c) in copy {
            t.insert(
                [
                    g[0] + 2_000_000_000,
                    g[1] - 2_000_000_000,
                    g[2] + 1_000_000_000,
                ],
                c,
            );
        }
        t.insert(
            [i32::MIN, 0, 0],
            Cell {
                sdf: 0.5,
                weight: 9.0,
                color: [0.0; 3],
            },
        );
        let (fast, reference) = (t.extract().unwrap(), t.extract_reference());
        assert!(
            reference.triangles.len() > 4000,
            "{}",
            reference.triangles.len()
        );
        assert_same_mesh(&fast, &reference, "wide grid");
        // Both copies made surface.
        assert!(
            fast.positions.iter().any(|p| p[0] > 3.9e7)
                && fast.positions.iter().any(|p| p[0] < 1.0)
        );
    }
}
