//! Mesh clean-up after extraction and simplification: weld coincident
//! vertices, drop degenerate and duplicate faces, resolve non-manifold edges,
//! drop small disconnected pieces, and close small horizontal holes (the
//! blind cone under each tripod, carved people's footprints).
//!
//! Only horizontal holes are closed: a loop in a vertical plane is usually a
//! window or the outer rim of a doorway, which must stay open.

use crate::tsdf::ColoredMesh;
use scene::grid_hash::GridMap;
use scene::vec3::{cross, dot, norm, sub};

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct CleanupParams {
    /// Connected pieces with a smaller area (m²) are dropped. The default,
    /// one TSDF cell face (2 cm × 2 cm), is below what the grid resolves: on
    /// the sample house 0.01 m² also dropped ~1,100 real fragments (recall
    /// at 2 cm 0.961 → 0.954); 4 cm² costs 0.002.
    pub min_piece_area: f64,
    /// Holes with a longer boundary (m) stay open; 0 disables hole filling.
    pub max_hole_perimeter: f64,
    /// A hole is closed only if its boundary lies within this distance (m)
    /// of its best-fit plane …
    pub hole_flatness: f64,
    /// … and that plane is within this angle (degrees) of horizontal.
    pub hole_max_tilt_deg: f64,
}

impl Default for CleanupParams {
    fn default() -> Self {
        Self {
            min_piece_area: 0.0004,
            max_hole_perimeter: 8.0,
            hole_flatness: 0.03,
            hole_max_tilt_deg: 20.0,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, serde::Serialize, PartialEq, Eq, serde::Deserialize)]
pub struct CleanupReport {
    pub welded_vertices: usize,
    pub degenerate_faces: usize,
    pub duplicate_faces: usize,
    pub non_manifold_faces: usize,
    pub small_pieces: usize,
    pub small_piece_faces: usize,
    pub holes_filled: usize,
    pub hole_faces: usize,
}

/// Clean `m` in place (Z is up). Unused vertices are dropped, order kept.
pub fn clean_mesh(m: &mut ColoredMesh, p: &CleanupParams) -> CleanupReport {
    let mut r = CleanupReport::default();
    weld(m, &mut r);
    drop_degenerate_and_duplicates(m, &mut r);
    resolve_non_manifold(m, &mut r);
    drop_small_pieces(m, p.min_piece_area, &mut r);
    if p.max_hole_perimeter > 0.0 {
        fill_holes(m, p, &mut r);
    }
    compact(m);
    r
}

fn area(m: &ColoredMesh, t: &[u32; 3]) -> f32 {
    let [a, b, c] = t.map(|i| m.positions[i as usize]);
    0.5 * norm(cross(sub(b, a), sub(c, a)))
}

/// Vertices at bit-identical positions become one (the first).
fn weld(m: &mut ColoredMesh, r: &mut CleanupReport) {
    let mut first: GridMap<[u32; 3], u32> = GridMap::default();
    let mut remap = Vec::with_capacity(m.positions.len());
    for (i, q) in m.positions.iter().enumerate() {
        let key = q.map(f32::to_bits);
        let j = *first.entry(key).or_insert(i as u32);
        if j != i as u32 {
            r.welded_vertices += 1;
        }
        remap.push(j);
    }
    if r.welded_vertices > 0 {
        for t in &mut m.triangles {
            *t = t.map(|i| remap[i as usize]);
        }
    }
}

fn drop_degenerate_and_duplicates(m: &mut ColoredMesh, r: &mut CleanupReport) {
    let mut seen: GridMap<[u32; 3], ()> = GridMap::default();
    let mut kept = Vec::with_capacity(m.triangles.len());
    for t in &m.triangles {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || area(m, t) <= 1e-12 {
            r.degenerate_faces += 1;
            continue;
        }
        let mut key = *t;
        key.sort_unstable();
        if seen.insert(key, ()).is_some() {
            r.duplicate_faces += 1;
            continue;
        }
        kept.push(*t);
    }
    m.triangles = kept;
}

/// Undirected edges with the faces using them, sorted by edge.
pub(crate) fn edge_faces(tris: &[[u32; 3]]) -> Vec<(u64, u32)> {
    let mut e: Vec<(u64, u32)> = Vec::with_capacity(tris.len() * 3);
    for (f, t) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let key = ((a.min(b) as u64) << 32) | a.max(b) as u64;
            e.push((key, f as u32));
        }
    }
    e.sort_unstable();
    e
}

/// Whether face `t` uses edge a→b in that direction.
fn has_directed(t: &[u32; 3], a: u32, b: u32) -> bool {
    (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b)
}

/// An edge shared by more than two faces keeps the pair running it in
/// opposite directions (so orientation stays consistent) whose normals agree
/// best (the surface continuing most smoothly), larger area breaking ties;
/// the rest go. Removing faces cannot create new non-manifold edges.
fn resolve_non_manifold(m: &mut ColoredMesh, r: &mut CleanupReport) {
    let edges = edge_faces(&m.triangles);
    let mut drop = vec![false; m.triangles.len()];
    let unit_normal = |f: u32| {
        let [a, b, c] = m.triangles[f as usize].map(|i| m.positions[i as usize]);
        let n = cross(sub(b, a), sub(c, a));
        let l = norm(n).max(1e-30);
        (n.map(|x| x / l), 0.5 * l)
    };
    for group in edges.chunk_by(|a, b| a.0 == b.0) {
        if group.len() <= 2 {
            continue;
        }
        let (a, b) = ((group[0].0 >> 32) as u32, group[0].0 as u32);
        let faces: Vec<u32> = group
            .iter()
            .map(|g| g.1)
            .filter(|&f| !drop[f as usize])
            .collect();
        if faces.len() <= 2 {
            continue;
        }
        let mut best: Option<((f32, f32), u32, u32)> = None;
        for (i, &f) in faces.iter().enumerate() {
            for &g in &faces[i + 1..] {
                let fwd = has_directed(&m.triangles[f as usize], a, b);
                if fwd == has_directed(&m.triangles[g as usize], a, b) {
                    continue;
                }
                let ((nf, af), (ng, ag)) = (unit_normal(f), unit_normal(g));
                let score = (dot(nf, ng), af + ag);
                if best.is_none_or(|(s, _, _)| score > s) {
                    best = Some((score, f, g));
                }
            }
        }
        // Without an opposite pair, keep the largest face alone.
        let keep = best.map(|(_, f, g)| (f, g)).unwrap_or_else(|| {
            let f = *faces
                .iter()
                .max_by(|&&x, &&y| unit_normal(x).1.total_cmp(&unit_normal(y).1))
                .expect("more than two faces");
            (f, f)
        });
        for &f in &faces {
            if f != keep.0 && f != keep.1 {
                drop[f as usize] = true;
                r.non_manifold_faces += 1;
            }
        }
    }
    retain_faces(m, &drop);
}

fn retain_faces(m: &mut ColoredMesh, drop: &[bool]) {
    let mut i = 0;
    m.triangles.retain(|_| {
        i += 1;
        !drop[i - 1]
    });
}

pub(crate) fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        parent[x as usize] = parent[parent[x as usize] as usize];
        x = parent[x as usize];
    }
    x
}

/// Pieces (faces connected through shared edges) with less area than
/// `min_area` are dropped.
fn drop_small_pieces(m: &mut ColoredMesh, min_area: f64, r: &mut CleanupReport) {
    let n = m.triangles.len();
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for group in edge_faces(&m.triangles).chunk_by(|a, b| a.0 == b.0) {
        for g in &group[1..] {
            let (x, y) = (find(&mut parent, group[0].1), find(&mut parent, g.1));
            if x != y {
                // The smaller index becomes the root: the result does not
                // depend on the order edges are visited in.
                parent[x.max(y) as usize] = x.min(y);
            }
        }
    }
    let mut piece_area = vec![0f64; n];
    let roots: Vec<u32> = (0..n as u32).map(|f| find(&mut parent, f)).collect();
    for (f, &root) in roots.iter().enumerate() {
        piece_area[root as usize] += area(m, &m.triangles[f]) as f64;
    }
    let drop: Vec<bool> = roots
        .iter()
        .map(|&root| piece_area[root as usize] < min_area)
        .collect();
    r.small_piece_faces = drop.iter().filter(|&&d| d).count();
    r.small_pieces = (0..n).filter(|&f| roots[f] == f as u32 && drop[f]).count();
    retain_faces(m, &drop);
}

/// A boundary loop: the vertex sequence of its half-edges as the faces run
/// them, and the summed (area-weighted) normal of the faces along it.
struct Loop {
    vertices: Vec<u32>,
    side: [f32; 3],
}

/// Simple boundary loops. At a pinched vertex (several boundary edges out,
/// where ragged TSDF rims touch themselves or another hole) the walk takes
/// the outgoing edge first met turning counter-clockwise about the arriving
/// face's normal from the edge it came in on: the other side of the same
/// empty sector. A walk that still comes back to a vertex is cut there into
/// simple loops. Why: on the sample every tripod rim was pinched somewhere,
/// and skipping pinched loops left all the tripod holes open.
fn boundary_loops(m: &ColoredMesh) -> Vec<Loop> {
    let edges = edge_faces(&m.triangles);
    // Boundary half-edges (from, to, face), sorted: a vertex's outgoing
    // edges are one run.
    let mut half: Vec<(u32, u32, u32)> = Vec::new();
    for group in edges.chunk_by(|a, b| a.0 == b.0) {
        if group.len() != 1 {
            continue;
        }
        let (lo, hi) = ((group[0].0 >> 32) as u32, group[0].0 as u32);
        let t = &m.triangles[group[0].1 as usize];
        let (a, b) = if has_directed(t, lo, hi) {
            (lo, hi)
        } else {
            (hi, lo)
        };
        half.push((a, b, group[0].1));
    }
    half.sort_unstable();
    let out_of = |v: u32| {
        let s = half.partition_point(|h| h.0 < v);
        s..s + half[s..].partition_point(|h| h.0 == v)
    };
    let face_normal = |f: u32| {
        let [a, b, c] = m.triangles[f as usize].map(|i| m.positions[i as usize]);
        cross(sub(b, a), sub(c, a))
    };
    let mut used = vec![false; half.len()];
    let mut loops = Vec::new();
    for first in 0..half.len() {
        if used[first] {
            continue;
        }
        // Walk until the first half-edge comes round again.
        let mut walk = Vec::new();
        let mut h = first;
        let closed = loop {
            used[h] = true;
            walk.push(h);
            if walk.len() > 1_000_000 {
                break false;
            }
            let (u, v, f) = half[h];
            let candidates: Vec<usize> = out_of(v).filter(|&c| !used[c] || c == first).collect();
            let next = match candidates.as_slice() {
                [] => break false,
                [only] => *only,
                _ => turn_most(m, face_normal(f), u, v, &candidates, &half),
            };
            if next == first {
                break true;
            }
            h = next;
        };
        if !closed {
            continue;
        }
        // Cut at repeated vertices: each closed stretch is a simple loop.
        let mut stack: Vec<(u32, [f32; 3])> = Vec::new();
        let mut at: GridMap<u32, usize> = GridMap::default();
        let emit = |part: &[(u32, [f32; 3])], loops: &mut Vec<Loop>| {
            let side = part.iter().fold([0f32; 3], |s, (_, n)| {
                [s[0] + n[0], s[1] + n[1], s[2] + n[2]]
            });
            loops.push(Loop {
                vertices: part.iter().map(|x| x.0).collect(),
                side,
            });
        };
        for &e in &walk {
            let (a, _, f) = half[e];
            if let Some(&p) = at.get(&a) {
                for (v, _) in &stack[p..] {
                    at.remove(v);
                }
                emit(&stack[p..], &mut loops);
                stack.truncate(p);
            }
            at.insert(a, stack.len());
            stack.push((a, face_normal(f)));
        }
        emit(&stack, &mut loops);
    }
    loops
}

/// Of the boundary edges `candidates` leaving `v`, the first met turning
/// counter-clockwise about `normal` from the direction back to `u`.
fn turn_most(
    m: &ColoredMesh,
    normal: [f32; 3],
    u: u32,
    v: u32,
    candidates: &[usize],
    half: &[(u32, u32, u32)],
) -> usize {
    let n = normal.map(|x| x as f64);
    let nn = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt().max(1e-30);
    let n = n.map(|x| x / nn);
    let pv = m.positions[v as usize].map(|x| x as f64);
    let dir = |w: u32| {
        let q = m.positions[w as usize].map(|x| x as f64);
        let d = [q[0] - pv[0], q[1] - pv[1], q[2] - pv[2]];
        let along = d[0] * n[0] + d[1] * n[1] + d[2] * n[2];
        [
            d[0] - along * n[0],
            d[1] - along * n[1],
            d[2] - along * n[2],
        ]
    };
    let e1 = dir(u);
    let e2 = [
        n[1] * e1[2] - n[2] * e1[1],
        n[2] * e1[0] - n[0] * e1[2],
        n[0] * e1[1] - n[1] * e1[0],
    ];
    let angle = |c: usize| {
        let d = dir(half[c].1);
        let a = (d[0] * e2[0] + d[1] * e2[1] + d[2] * e2[2])
            .atan2(d[0] * e1[0] + d[1] * e1[1] + d[2] * e1[2]);
        // (0, 2π]: straight back along the arriving edge comes last.
        if a <= 0.0 {
            a + std::f64::consts::TAU
        } else {
            a
        }
    };
    *candidates
        .iter()
        .min_by(|&&a, &&b| angle(a).total_cmp(&angle(b)).then(a.cmp(&b)))
        .expect("at least two candidates")
}

fn fill_holes(m: &mut ColoredMesh, p: &CleanupParams, r: &mut CleanupReport) {
    let cos_tilt = p.hole_max_tilt_deg.to_radians().cos() as f32;
    for Loop { vertices: lp, side } in boundary_loops(m) {
        if lp.len() < 3 {
            continue;
        }
        let pts: Vec<[f32; 3]> = lp.iter().map(|&i| m.positions[i as usize]).collect();
        let perimeter: f32 = (0..pts.len())
            .map(|k| norm(sub(pts[(k + 1) % pts.len()], pts[k])))
            .sum();
        if perimeter as f64 > p.max_hole_perimeter {
            continue;
        }
        // The patch runs the loop backwards; its Newell normal is the side
        // the new faces face.
        let rev: Vec<[f32; 3]> = pts.iter().rev().copied().collect();
        let mut nrm = [0f32; 3];
        for k in 0..rev.len() {
            let (a, b) = (rev[k], rev[(k + 1) % rev.len()]);
            nrm[0] += (a[1] - b[1]) * (a[2] + b[2]);
            nrm[1] += (a[2] - b[2]) * (a[0] + b[0]);
            nrm[2] += (a[0] - b[0]) * (a[1] + b[1]);
        }
        let len = norm(nrm);
        if len < 1e-9 {
            continue;
        }
        let nrm = nrm.map(|x| x / len);
        // A hole's patch faces the way its surroundings do; an outer rim's
        // (the edge of a floor, of a half-seen table) faces against them.
        if nrm[2].abs() < cos_tilt || dot(nrm, side) <= 0.0 {
            continue;
        }
        let centre = rev
            .iter()
            .fold([0f32; 3], |s, q| [s[0] + q[0], s[1] + q[1], s[2] + q[2]])
            .map(|x| x / rev.len() as f32);
        if rev
            .iter()
            .any(|q| dot(sub(*q, centre), nrm).abs() as f64 > p.hole_flatness)
        {
            continue;
        }
        // A plane basis (u, v) with u × v = nrm: the reversed loop is
        // counter-clockwise in it, and so are the ears cut from it.
        let helper = if nrm[0].abs() < 0.9 {
            [1.0, 0.0, 0.0]
        } else {
            [0.0, 1.0, 0.0]
        };
        let u = cross(helper, nrm);
        let u = u.map(|x| x / norm(u));
        let v = cross(nrm, u);
        let flat: Vec<[f64; 2]> = rev
            .iter()
            .map(|q| {
                let d = sub(*q, centre);
                [dot(d, u) as f64, dot(d, v) as f64]
            })
            .collect();
        let ids: Vec<u32> = lp.iter().rev().copied().collect();
        if let Some(tris) = ear_clip(&flat) {
            r.holes_filled += 1;
            r.hole_faces += tris.len();
            m.triangles
                .extend(tris.iter().map(|t| t.map(|k| ids[k as usize])));
        }
    }
}

fn cross2(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

/// Ear clipping of a simple counter-clockwise polygon; `None` when it is
/// not simple enough to triangulate (then the hole stays open).
pub fn ear_clip(poly: &[[f64; 2]]) -> Option<Vec<[u32; 3]>> {
    let area2: f64 = (0..poly.len())
        .map(|k| {
            let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    if area2 <= 0.0 {
        return None;
    }
    let mut idx: Vec<u32> = (0..poly.len() as u32).collect();
    let mut out = Vec::with_capacity(poly.len().saturating_sub(2));
    let mut guard = 0usize;
    let mut k = 0usize;
    while idx.len() > 3 {
        if guard > idx.len() {
            return None;
        }
        let n = idx.len();
        let (ia, ib, ic) = (idx[(k + n - 1) % n], idx[k % n], idx[(k + 1) % n]);
        let (a, b, c) = (poly[ia as usize], poly[ib as usize], poly[ic as usize]);
        let convex = cross2(a, b, c) > 1e-14;
        let empty = convex
            && idx.iter().all(|&j| {
                if j == ia || j == ib || j == ic {
                    return true;
                }
                let q = poly[j as usize];
                !(cross2(a, b, q) >= 0.0 && cross2(b, c, q) >= 0.0 && cross2(c, a, q) >= 0.0)
            });
        if empty {
            out.push([ia, ib, ic]);
            idx.remove(k % n);
            guard = 0;
            k %= idx.len();
        } else {
            guard += 1;
            k = (k + 1) % n;
        }
    }
    out.push([idx[0], idx[1], idx[2]]);
    Some(out)
}

fn compact(m: &mut ColoredMesh) {
    let flat: Vec<u32> = m.triangles.iter().flatten().copied().collect();
    let mut remap = vec![u32::MAX; m.positions.len()];
    let mut order = Vec::new();
    for &i in &flat {
        if remap[i as usize] == u32::MAX {
            remap[i as usize] = 0;
            order.push(i);
        }
    }
    // Keep the original vertex order so output does not depend on face order.
    order.sort_unstable();
    for (new, &old) in order.iter().enumerate() {
        remap[old as usize] = new as u32;
    }
    m.positions = order.iter().map(|&i| m.positions[i as usize]).collect();
    if !m.colors.is_empty() {
        m.colors = order.iter().map(|&i| m.colors[i as usize]).collect();
    }
    for t in &mut m.triangles {
        *t = t.map(|i| remap[i as usize]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat n×n grid of unit cells at height z, optionally without the
    /// cells for which `hole(i, j)`.
    fn grid(n: u32, z: f32, hole: impl Fn(u32, u32) -> bool) -> ColoredMesh {
        let mut m = ColoredMesh::default();
        for j in 0..=n {
            for i in 0..=n {
                m.positions.push([i as f32 * 0.1, j as f32 * 0.1, z]);
                m.colors.push([0; 3]);
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        for j in 0..n {
            for i in 0..n {
                if hole(i, j) {
                    continue;
                }
                m.triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                m.triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        m
    }

    fn total_area(m: &ColoredMesh) -> f32 {
        m.triangles.iter().map(|t| area(m, t)).sum()
    }

    fn assert_every_face_faces_up(m: &ColoredMesh) {
        for t in &m.triangles {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            assert!(cross(sub(b, a), sub(c, a))[2] > 0.0, "every face faces up");
        }
    }

    #[test]
    fn a_floor_hole_is_closed_facing_up_and_the_outer_rim_stays_open() {
        // 2 m × 2 m floor with a 0.6 m × 0.4 m hole (hand area: 4 − 0.24).
        let mut m = grid(20, 0.0, |i, j| (5..11).contains(&i) && (8..12).contains(&j));
        assert!((total_area(&m) - 3.76).abs() < 1e-3);
        let r = clean_mesh(&mut m, &CleanupParams::default());
        assert_eq!(r.holes_filled, 1, "{r:?}");
        // The outer rim (perimeter 8 m, within the limit) is not closed:
        // its patch would face down, against the floor around it.
        assert!((total_area(&m) - 4.0).abs() < 1e-3, "{}", total_area(&m));
        assert_every_face_faces_up(&m);
    }

    #[test]
    fn holes_touching_at_a_vertex_are_closed_each() {
        // Two 0.3 m × 0.2 m holes meeting corner to corner at (0.8, 0.8):
        // cells 5..8 × 6..8 and 8..11 × 8..10; the vertex between them has
        // two boundary edges out.
        let hole = |i: u32, j: u32| {
            ((5..8).contains(&i) && (6..8).contains(&j))
                || ((8..11).contains(&i) && (8..10).contains(&j))
        };
        let mut m = grid(20, 0.0, hole);
        assert!((total_area(&m) - (4.0 - 0.12)).abs() < 1e-3);
        let r = clean_mesh(&mut m, &CleanupParams::default());
        assert_eq!(r.holes_filled, 2, "{r:?}");
        assert!((total_area(&m) - 4.0).abs() < 1e-3, "{}", total_area(&m));
        assert_every_face_faces_up(&m);
    }

    #[test]
    fn a_hole_pinched_to_the_outer_rim_is_closed_and_the_rim_stays_open() {
        // The corner cell (0, 0) is missing, so the outer rim runs round it
        // and touches the 0.2 m × 0.2 m hole (cells 1..3 × 1..3) at (0.1, 0.1).
        let hole =
            |i: u32, j: u32| (i, j) == (0, 0) || ((1..3).contains(&i) && (1..3).contains(&j));
        let mut m = grid(20, 0.0, hole);
        let r = clean_mesh(&mut m, &CleanupParams::default());
        assert_eq!(r.holes_filled, 1, "{r:?}");
        assert!(
            (total_area(&m) - (4.0 - 0.01)).abs() < 1e-3,
            "{}",
            total_area(&m)
        );
    }

    #[test]
    fn three_holes_meeting_at_a_vertex_are_closed_each() {
        // A hexagon of radius 0.2 m around a centre vertex: an outer ring
        // of 12 faces, and of the 6 faces at the centre only every other
        // one, so three triangular holes meet at the centre (three fans
        // there: pairing the wrong edges would patch across a fan).
        let mut m = ColoredMesh::default();
        let ring = |r: f32, k: u32| {
            let a = k as f32 * std::f32::consts::FRAC_PI_3;
            [r * a.cos(), r * a.sin(), 0.5]
        };
        m.positions.push([0.0, 0.0, 0.5]);
        for k in 0..6 {
            m.positions.push(ring(0.1, k));
        }
        for k in 0..6 {
            m.positions.push(ring(0.2, k));
        }
        m.colors = vec![[0; 3]; m.positions.len()];
        let (inner, outer) = (|k: u32| 1 + k % 6, |k: u32| 7 + k % 6);
        for k in 0..6 {
            m.triangles.push([inner(k), outer(k), outer(k + 1)]);
            m.triangles.push([inner(k), outer(k + 1), inner(k + 1)]);
            if k % 2 == 0 {
                m.triangles.push([0, inner(k), inner(k + 1)]);
            }
        }
        let hexagon = |r: f32| 1.5 * 3f32.sqrt() * r * r;
        assert!((total_area(&m) - (hexagon(0.2) - hexagon(0.1) / 2.0)).abs() < 1e-6);
        let r = clean_mesh(&mut m, &CleanupParams::default());
        assert_eq!(r.holes_filled, 3, "{r:?}");
        assert_eq!(r.hole_faces, 3, "one triangle each");
        assert!(
            (total_area(&m) - hexagon(0.2)).abs() < 1e-6,
            "{}",
            total_area(&m)
        );
        let mut faces: Vec<[u32; 3]> = m.triangles.clone();
        for t in &mut faces {
            let k = (0..3).min_by_key(|&k| t[k]).unwrap();
            t.rotate_left(k);
        }
        faces.sort_unstable();
        faces.dedup();
        assert_eq!(faces.len(), m.triangles.len(), "no face twice");
    }

    #[test]
    fn two_holes_touching_twice_round_an_island_are_closed_apart() {
        // Hole A is cell (5, 5); hole B is a U of cells over it (4..7 × 7
        // and the cells (4, 6), (6, 6)). Cell (5, 6) between them is an
        // island touching the rest only at the vertices (5, 6) and (6, 6),
        // where A and B meet. Pairing the boundary edges there by geometry
        // gives A and B; a wrong pairing gives the island's own rim and one
        // loop round A, the island and B, whose patch would cover the
        // island a second time.
        let hole = |i: u32, j: u32| {
            (i, j) == (5, 5) || (j == 7 && (4..7).contains(&i)) || (j == 6 && (i == 4 || i == 6))
        };
        let mut m = grid(20, 0.0, hole);
        assert!((total_area(&m) - (4.0 - 0.06)).abs() < 1e-3);
        let r = clean_mesh(&mut m, &CleanupParams::default());
        assert_eq!(r.holes_filled, 2, "{r:?}");
        assert!((total_area(&m) - 4.0).abs() < 1e-3, "{}", total_area(&m));
    }

    #[test]
    fn a_hole_in_a_wall_stays_open() {
        let mut m = grid(20, 0.0, |i, j| (5..11).contains(&i) && (8..12).contains(&j));
        // Stand the grid up: z ← y.
        for q in &mut m.positions {
            *q = [q[0], 0.0, q[1]];
        }
        let r = clean_mesh(&mut m, &CleanupParams::default());
        assert_eq!(r.holes_filled, 0);
    }

    #[test]
    fn debris_duplicates_and_a_fin_are_removed() {
        let mut m = grid(10, 0.0, |_, _| false);
        let base = m.triangles.len();
        // A duplicate face, a degenerate one, and a fin: a third face on an
        // inner edge, standing up.
        m.triangles.push(m.triangles[3]);
        m.triangles.push([0, 0, 1]);
        let fin_top = m.positions.len() as u32;
        m.positions.push([0.15, 0.05, 0.01]);
        m.colors.push([0; 3]);
        // The first cell's diagonal, shared by its two faces.
        let [a, _, c] = m.triangles[0];
        m.triangles.push([a, c, fin_top]);
        // A floating 2 cm triangle far away (2 cm² < the 4 cm² default).
        let k = m.positions.len() as u32;
        m.positions
            .extend([[5.0, 5.0, 1.0], [5.02, 5.0, 1.0], [5.0, 5.02, 1.0]]);
        m.colors.extend([[0; 3]; 3]);
        m.triangles.push([k, k + 1, k + 2]);
        let r = clean_mesh(&mut m, &CleanupParams::default());
        assert_eq!(r.duplicate_faces, 1);
        assert_eq!(r.degenerate_faces, 1);
        assert_eq!(r.non_manifold_faces, 1, "{r:?}");
        assert_eq!((r.small_pieces, r.small_piece_faces), (1, 1));
        assert_eq!(m.triangles.len(), base);
        assert_eq!(m.positions.len(), 121);
    }

    #[test]
    fn ear_clipping_an_l_shape() {
        let l = [
            [0.0, 0.0],
            [2.0, 0.0],
            [2.0, 1.0],
            [1.0, 1.0],
            [1.0, 2.0],
            [0.0, 2.0],
        ];
        let tris = ear_clip(&l).unwrap();
        assert_eq!(tris.len(), 4);
        let a: f64 = tris
            .iter()
            .map(|t| 0.5 * cross2(l[t[0] as usize], l[t[1] as usize], l[t[2] as usize]))
            .sum();
        assert!((a - 3.0).abs() < 1e-12, "{a}");
        // Clockwise input is refused.
        let cw: Vec<[f64; 2]> = l.iter().rev().copied().collect();
        assert!(ear_clip(&cw).is_none());
    }
}
