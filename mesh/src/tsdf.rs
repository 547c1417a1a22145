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
//! order, so the result does not depend on the thread schedule.

use crate::grid_hash::GridMap;
use crate::vec3::{cross, sub};
use rayon::prelude::*;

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
/// A grid edge, its end points ordered: vertices are identified by it.
type Edge = ([i32; 3], [i32; 3]);

/// An extracted triangle's grid edges and their ends' SDF values.
type TriEdges = ([Edge; 3], [(f32, f32); 3]);

#[derive(Clone, Copy, Debug, Default)]
struct Cell {
    sdf: f32,
    weight: f32,
    color: [f32; 3],
}

pub struct Tsdf {
    p: TsdfParams,
    cells: GridMap<[i32; 3], Cell>,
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
            cells: GridMap::default(),
        }
    }

    pub fn len(&self) -> usize {
        self.cells.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Fuse one setup's returns seen from `origin`.
    pub fn integrate(&mut self, origin: [f64; 3], points: &[[f32; 3]], colors: &[[u8; 3]]) {
        let (v, t) = (self.p.voxel, self.p.truncation);
        for (block, cols) in points
            .chunks(1 << 18)
            .zip(colors.chunks(1 << 18).chain(std::iter::repeat(&[][..])))
        {
            let updates: Vec<Vec<Update>> = block
                .par_iter()
                .enumerate()
                .map(|(i, p)| {
                    let d = [
                        p[0] as f64 - origin[0],
                        p[1] as f64 - origin[1],
                        p[2] as f64 - origin[2],
                    ];
                    let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                    let mut out = Vec::new();
                    if r < 1e-6 {
                        return out;
                    }
                    let dir = d.map(|x| x / r);
                    let c = cols.get(i).copied().unwrap_or([0; 3]);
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
                            out.push((g, sdf as f32, c));
                        }
                        s += v * 0.5;
                    }
                    out
                })
                .collect();
            for u in updates.into_iter().flatten() {
                let cell = self.cells.entry(u.0).or_default();
                let w = cell.weight;
                cell.sdf = (cell.sdf * w + u.1) / (w + 1.0);
                for k in 0..3 {
                    cell.color[k] = (cell.color[k] * w + u.2[k] as f32) / (w + 1.0);
                }
                cell.weight = w + 1.0;
            }
        }
    }

    /// The zero level set of the trusted grid points.
    pub fn extract(&self) -> ColoredMesh {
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
        // Six tetrahedra sharing the diagonal 0–6.
        const TETS: [[usize; 4]; 6] = [
            [0, 6, 1, 2],
            [0, 6, 2, 3],
            [0, 6, 3, 7],
            [0, 6, 7, 4],
            [0, 6, 4, 5],
            [0, 6, 5, 1],
        ];
        let v = self.p.voxel;
        let trusted = |g: &[i32; 3]| self.cells.get(g).filter(|c| c.weight >= self.p.min_weight);
        let mut keys: Vec<&[i32; 3]> = self.cells.keys().collect();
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
                let (a, b) = (&self.cells[&e.0], &self.cells[&e.1]);
                let t = (a.sdf / (a.sdf - b.sdf)).clamp(0.0, 1.0) as f64;
                let p =
                    [0, 1, 2].map(|k| ((e.0[k] as f64 + t * (e.1[k] - e.0[k]) as f64) * v) as f32);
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
            let grad = gradient(&tri_edges, &sdf);
            if n[0] * grad[0] + n[1] * grad[1] + n[2] * grad[2] < 0.0 {
                t.swap(1, 2);
            }
            mesh.triangles.push(t);
        }
        mesh
    }
}

/// Direction of increasing SDF across the grid edges of one triangle, from
/// the ends' values (carried from the parallel pass: looking 6 cells up in
/// the grid's map per triangle was half the serial weld).
fn gradient(edges: &[Edge; 3], sdf: &[(f32, f32); 3]) -> [f32; 3] {
    let mut g = [0f32; 3];
    for ((a, b), (sa, sb)) in edges.iter().zip(sdf) {
        for k in 0..3 {
            g[k] += (sb - sa) * (b[k] - a[k]) as f32;
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let m = t.extract();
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
}
