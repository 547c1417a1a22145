//! Ray casting for the sensors: a binned-SAH bounding volume hierarchy over
//! the scene's triangles, flattened depth-first (the first child follows its
//! parent in memory), with 32-byte nodes and triangles stored as
//! (vertex, edge, edge) in leaf order so a leaf is one contiguous read.
//!
//! Camera rays are coherent and share their origin, so they are cast in
//! 8-ray packets (`cast_packet`): the packet descends the tree together
//! and everything that depends only on the eye is computed once per node
//! and triangle. On the same depth rays of a 190 k-triangle scene this
//! ran at 2–4× Open3D's Embree per thread (AVX-512), parry3d's `TriMesh`
//! at about a fifth of Embree; on the 1 M-triangle reconstructions, whose
//! nodes and triangles do not fit the cache, below Embree on an AVX2
//! machine (BENCHMARKS.md, `bench/raycast_vs_open3d.py`).

use scene::vec3::{cross, dot};

#[derive(Clone, Copy, Debug, Default)]
#[repr(C)]
struct Node {
    min: [f32; 3],
    /// Leaf: first triangle; inner: index of the second child (the first
    /// child is the next node).
    index: u32,
    max: [f32; 3],
    /// Triangles in a leaf; 0 for an inner node. Inner nodes keep their
    /// split axis in the upper bits (`AXIS_SHIFT`).
    count: u32,
}

const AXIS_SHIFT: u32 = 30;
const INNER: u32 = 1 << 29;

#[derive(Clone, Copy, Debug)]
#[repr(C)]
struct Tri {
    v0: [f32; 3],
    e1: [f32; 3],
    e2: [f32; 3],
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray.
    pub t: f32,
    /// Index of the triangle in the mesh the hierarchy was built from.
    pub triangle: u32,
    /// Barycentric coordinates of the hit: p = (1 − u − v)·a + u·b + v·c.
    pub u: f32,
    pub v: f32,
}

pub struct Bvh {
    nodes: Vec<Node>,
    tris: Vec<Tri>,
    ids: Vec<u32>,
}

const BINS: usize = 16;
const MAX_LEAF: usize = 4;

#[derive(Clone, Copy)]
struct Aabb {
    min: [f32; 3],
    max: [f32; 3],
}

impl Aabb {
    fn empty() -> Aabb {
        Aabb {
            min: [f32::INFINITY; 3],
            max: [f32::NEG_INFINITY; 3],
        }
    }
    fn grow(&mut self, p: [f32; 3]) {
        for ((lo, hi), v) in self.min.iter_mut().zip(&mut self.max).zip(p) {
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
    }
    fn join(&mut self, b: &Aabb) {
        for k in 0..3 {
            self.min[k] = self.min[k].min(b.min[k]);
            self.max[k] = self.max[k].max(b.max[k]);
        }
    }
    fn area(&self) -> f32 {
        let d = [0, 1, 2].map(|k| (self.max[k] - self.min[k]).max(0.0));
        d[0] * d[1] + d[1] * d[2] + d[2] * d[0]
    }
}

impl Bvh {
    /// Builds over `triangles` of `positions`. Degenerate triangles are kept
    /// (they are never hit) so ids stay the mesh's own.
    pub fn build(positions: &[[f32; 3]], triangles: &[[u32; 3]]) -> Bvh {
        let n = triangles.len();
        let mut boxes = Vec::with_capacity(n);
        let mut centres = Vec::with_capacity(n);
        for t in triangles {
            let mut b = Aabb::empty();
            for &i in t {
                b.grow(positions[i as usize]);
            }
            centres.push([0, 1, 2].map(|k| 0.5 * (b.min[k] + b.max[k])));
            boxes.push(b);
        }
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut nodes: Vec<Node> = Vec::with_capacity(2 * n / MAX_LEAF + 1);
        if n > 0 {
            build_node(&mut nodes, &mut order, 0, &boxes, &centres);
        }
        let tris = order
            .iter()
            .map(|&t| {
                let [a, b, c] = triangles[t as usize].map(|i| positions[i as usize]);
                Tri {
                    v0: a,
                    e1: [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                    e2: [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
                }
            })
            .collect();
        Bvh {
            nodes,
            tris,
            ids: order,
        }
    }

    pub fn triangles(&self) -> usize {
        self.tris.len()
    }

    /// The nearest hit along `origin + t·dir` for t in (0, `t_max`); `dir`
    /// need not be unit, `t` is in its units.
    pub fn cast(&self, origin: [f32; 3], dir: [f32; 3], t_max: f32) -> Option<Hit> {
        self.traverse(origin, dir, t_max, false)
    }

    /// Whether anything lies on the segment from `origin` to `origin + t_max·dir`.
    pub fn occluded(&self, origin: [f32; 3], dir: [f32; 3], t_max: f32) -> bool {
        self.traverse(origin, dir, t_max, true).is_some()
    }

    #[inline]
    fn traverse(&self, o: [f32; 3], d: [f32; 3], t_max: f32, any: bool) -> Option<Hit> {
        if self.nodes.is_empty() {
            return None;
        }
        let inv = d.map(|x| 1.0 / x);
        let neg = [inv[0] < 0.0, inv[1] < 0.0, inv[2] < 0.0];
        let mut best_t = t_max;
        let mut best: Option<(u32, f32, f32)> = None;
        let mut stack = [0u32; 64];
        let mut sp = 0usize;
        let mut at = 0u32;
        loop {
            let node = &self.nodes[at as usize];
            if node.count & INNER == 0 {
                let first = node.index as usize;
                let count = node.count as usize;
                for k in first..first + count {
                    if let Some((t, u, v)) = intersect(&self.tris[k], o, d, best_t) {
                        best_t = t;
                        best = Some((k as u32, u, v));
                        if any {
                            return best.map(|(k, u, v)| Hit {
                                t,
                                triangle: self.ids[k as usize],
                                u,
                                v,
                            });
                        }
                    }
                }
            } else {
                let axis = (node.count >> AXIS_SHIFT) as usize;
                let (near, far) = if neg[axis] {
                    (node.index, at + 1)
                } else {
                    (at + 1, node.index)
                };
                let hn = slab(&self.nodes[near as usize], o, inv, best_t);
                let hf = slab(&self.nodes[far as usize], o, inv, best_t);
                match (hn, hf) {
                    (Some(_), Some(_)) => {
                        stack[sp] = far;
                        sp += 1;
                        at = near;
                        continue;
                    }
                    (Some(_), None) => {
                        at = near;
                        continue;
                    }
                    (None, Some(_)) => {
                        at = far;
                        continue;
                    }
                    (None, None) => {}
                }
            }
            // Pop, skipping nodes the current best has moved past.
            loop {
                if sp == 0 {
                    return best.map(|(k, u, v)| Hit {
                        t: best_t,
                        triangle: self.ids[k as usize],
                        u,
                        v,
                    });
                }
                sp -= 1;
                let n = stack[sp];
                if slab(&self.nodes[n as usize], o, inv, best_t).is_some() {
                    at = n;
                    break;
                }
            }
        }
    }
}

/// Rays per packet: a 4 × 2 pixel tile (`sensors::TILE_WIDTH` ×
/// `TILE_HEIGHT`). On the reconstructed 1 M-triangle scenes neighbouring
/// rays part ways above the leaves and a 16-ray packet pays for all its
/// lanes in every leaf any of them visits: 8 rays ran at 2.7 Mrays/s
/// against 2.2 for 16, 2.0 for 4 and 1.7 for 1 (AVX2, one thread).
pub const PACKET: usize = 8;

impl Bvh {
    /// The nearest hits of up to `PACKET` rays from one `eye` (a camera):
    /// the packet descends the hierarchy together, each node and triangle
    /// tested against all its rays in lanes the compiler vectorises, with
    /// everything that depends only on the shared origin computed once.
    pub fn cast_packet(
        &self,
        eye: [f32; 3],
        dirs: &[[f32; 3]],
        t_max: f32,
    ) -> [Option<Hit>; PACKET] {
        // The lanes are written for the compiler to vectorise: wider
        // vectors where the CPU has them, chosen at run time so binaries
        // stay portable. No FMA is enabled, so every path computes the same
        // bits (outputs stay identical across machines).
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: the CPU has AVX-512F (checked just above).
                return unsafe { self.cast_packet_avx512(eye, dirs, t_max) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked just above).
                return unsafe { self.cast_packet_avx2(eye, dirs, t_max) };
            }
        }
        self.cast_packet_lanes(eye, dirs, t_max)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn cast_packet_avx512(
        &self,
        eye: [f32; 3],
        dirs: &[[f32; 3]],
        t_max: f32,
    ) -> [Option<Hit>; PACKET] {
        self.cast_packet_lanes(eye, dirs, t_max)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn cast_packet_avx2(
        &self,
        eye: [f32; 3],
        dirs: &[[f32; 3]],
        t_max: f32,
    ) -> [Option<Hit>; PACKET] {
        self.cast_packet_lanes(eye, dirs, t_max)
    }

    #[inline(always)]
    fn cast_packet_lanes(
        &self,
        eye: [f32; 3],
        dirs: &[[f32; 3]],
        t_max: f32,
    ) -> [Option<Hit>; PACKET] {
        let mut out = [None; PACKET];
        let n = dirs.len().min(PACKET);
        if n == 0 || self.nodes.is_empty() {
            return out;
        }
        // Structure of arrays; padding lanes repeat the last ray.
        let mut d = [[0.0f32; PACKET]; 3];
        let mut inv = [[0.0f32; PACKET]; 3];
        for l in 0..PACKET {
            let r = dirs[l.min(n - 1)];
            for k in 0..3 {
                d[k][l] = r[k];
                inv[k][l] = 1.0 / r[k];
            }
        }
        let c = dirs[n / 2];
        let neg = [c[0] < 0.0, c[1] < 0.0, c[2] < 0.0];
        let mut best_t = [t_max; PACKET];
        let mut best_k = [u32::MAX; PACKET];
        let mut best_u = [0.0f32; PACKET];
        let mut best_v = [0.0f32; PACKET];
        let mut stack = [0u32; 64];
        let mut sp = 0usize;
        let mut at = 0u32;
        loop {
            let node = &self.nodes[at as usize];
            if node.count & INNER == 0 {
                let first = node.index as usize;
                for k in first..first + node.count as usize {
                    let tri = &self.tris[k];
                    let s = [eye[0] - tri.v0[0], eye[1] - tri.v0[1], eye[2] - tri.v0[2]];
                    let nn = cross(tri.e2, tri.e1);
                    let a = cross(tri.e2, s);
                    let q = cross(s, tri.e1);
                    let tq = dot(tri.e2, q);
                    let mut hit = [0u32; PACKET];
                    let mut found = [[0.0f32; PACKET]; 3];
                    for l in 0..PACKET {
                        let det = d[0][l] * nn[0] + d[1][l] * nn[1] + d[2][l] * nn[2];
                        let id = 1.0 / det;
                        let u = (d[0][l] * a[0] + d[1][l] * a[1] + d[2][l] * a[2]) * id;
                        let v = (d[0][l] * q[0] + d[1][l] * q[1] + d[2][l] * q[2]) * id;
                        let t = tq * id;
                        let h = det.abs() >= 1e-12
                            && u >= 0.0
                            && v >= 0.0
                            && u + v <= 1.0
                            && t > 1e-6
                            && t < best_t[l];
                        hit[l] = (h as u32).wrapping_neg();
                        found[0][l] = t;
                        found[1][l] = u;
                        found[2][l] = v;
                    }
                    // Bit blends with a mask the optimiser cannot see is
                    // a select: a select (or a branch) here becomes masked
                    // stores, slow on AMD's cores (about a fifth of the
                    // packet's time on the 2-core machine).
                    let hit = std::hint::black_box(hit);
                    let pick = |m: u32, new: u32, old: u32| (new & m) | (old & !m);
                    for l in 0..PACKET {
                        let m = hit[l];
                        best_t[l] =
                            f32::from_bits(pick(m, found[0][l].to_bits(), best_t[l].to_bits()));
                        best_k[l] = pick(m, k as u32, best_k[l]);
                        best_u[l] =
                            f32::from_bits(pick(m, found[1][l].to_bits(), best_u[l].to_bits()));
                        best_v[l] =
                            f32::from_bits(pick(m, found[2][l].to_bits(), best_v[l].to_bits()));
                    }
                }
            } else {
                let axis = (node.count >> AXIS_SHIFT) as usize;
                let (near, far) = if neg[axis] {
                    (node.index, at + 1)
                } else {
                    (at + 1, node.index)
                };
                let hn = slab_packet(&self.nodes[near as usize], eye, &inv, &best_t);
                let hf = slab_packet(&self.nodes[far as usize], eye, &inv, &best_t);
                match (hn, hf) {
                    (true, true) => {
                        stack[sp] = far;
                        sp += 1;
                        at = near;
                        continue;
                    }
                    (true, false) => {
                        at = near;
                        continue;
                    }
                    (false, true) => {
                        at = far;
                        continue;
                    }
                    (false, false) => {}
                }
            }
            loop {
                if sp == 0 {
                    for l in 0..n {
                        if best_k[l] != u32::MAX {
                            out[l] = Some(Hit {
                                t: best_t[l],
                                triangle: self.ids[best_k[l] as usize],
                                u: best_u[l],
                                v: best_v[l],
                            });
                        }
                    }
                    return out;
                }
                sp -= 1;
                let n = stack[sp];
                if slab_packet(&self.nodes[n as usize], eye, &inv, &best_t) {
                    at = n;
                    break;
                }
            }
        }
    }
}

/// Whether any ray of the packet meets the node before its current best.
#[inline(always)]
fn slab_packet(n: &Node, o: [f32; 3], inv: &[[f32; PACKET]; 3], best: &[f32; PACKET]) -> bool {
    let lo = [n.min[0] - o[0], n.min[1] - o[1], n.min[2] - o[2]];
    let hi = [n.max[0] - o[0], n.max[1] - o[1], n.max[2] - o[2]];
    let mut any = false;
    for l in 0..PACKET {
        let mut t0 = 0.0f32;
        let mut t1 = best[l];
        for k in 0..3 {
            let a = lo[k] * inv[k][l];
            let b = hi[k] * inv[k][l];
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
        }
        any |= t0 <= t1;
    }
    any
}

#[inline(always)]
fn slab(n: &Node, o: [f32; 3], inv: [f32; 3], t_max: f32) -> Option<f32> {
    let mut t0 = 0.0f32;
    let mut t1 = t_max;
    for k in 0..3 {
        let a = (n.min[k] - o[k]) * inv[k];
        let b = (n.max[k] - o[k]) * inv[k];
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t0 <= t1).then_some(t0)
}

/// Möller–Trumbore; both faces count (scanned scenes are not closed).
#[inline(always)]
fn intersect(tri: &Tri, o: [f32; 3], d: [f32; 3], t_max: f32) -> Option<(f32, f32, f32)> {
    let p = cross(d, tri.e2);
    let det = dot(tri.e1, p);
    if det.abs() < 1e-12 {
        return None;
    }
    let inv = 1.0 / det;
    let s = [o[0] - tri.v0[0], o[1] - tri.v0[1], o[2] - tri.v0[2]];
    let u = dot(s, p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = cross(s, tri.e1);
    let v = dot(d, q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = dot(tri.e2, q) * inv;
    (t > 1e-6 && t < t_max).then_some((t, u, v))
}

/// Builds the subtree for `order` (a slice of the whole order starting at
/// `start`) depth-first, so the first child always follows its parent.
fn build_node(
    nodes: &mut Vec<Node>,
    order: &mut [u32],
    start: usize,
    boxes: &[Aabb],
    centres: &[[f32; 3]],
) {
    // Iterative with an explicit stack: deep trees on bad meshes must not
    // overflow the thread's stack.
    struct Job {
        lo: usize,
        hi: usize,
        /// Parent node whose second-child index this job fills in.
        parent: Option<usize>,
    }
    let mut jobs = vec![Job {
        lo: start,
        hi: start + order.len(),
        parent: None,
    }];
    while let Some(job) = jobs.pop() {
        let me = nodes.len();
        if let Some(p) = job.parent {
            nodes[p].index = me as u32;
        }
        let items = &mut order[job.lo..job.hi];
        let mut bounds = Aabb::empty();
        let mut cbounds = Aabb::empty();
        for &t in items.iter() {
            bounds.join(&boxes[t as usize]);
            cbounds.grow(centres[t as usize]);
        }
        let leaf = Node {
            min: bounds.min,
            max: bounds.max,
            index: job.lo as u32,
            count: items.len() as u32,
        };
        if items.len() <= MAX_LEAF {
            nodes.push(leaf);
            continue;
        }
        let split = best_split(items, boxes, centres, &cbounds);
        let Some((axis, pos)) = split else {
            // All centroids coincide or no split beats a leaf: split the
            // list in half so a leaf stays small.
            if items.len() <= 16 {
                nodes.push(leaf);
                continue;
            }
            let mid = items.len() / 2;
            push_inner(nodes, &bounds, 0);
            jobs.push(Job {
                lo: job.lo + mid,
                hi: job.hi,
                parent: Some(me),
            });
            jobs.push(Job {
                lo: job.lo,
                hi: job.lo + mid,
                parent: None,
            });
            continue;
        };
        let mut i = 0;
        let mut j = items.len();
        while i < j {
            if centres[items[i] as usize][axis] < pos {
                i += 1;
            } else {
                j -= 1;
                items.swap(i, j);
            }
        }
        let mid = if i == 0 || i == items.len() {
            items.len() / 2
        } else {
            i
        };
        push_inner(nodes, &bounds, axis as u32);
        // The second child is built after the whole first subtree.
        jobs.push(Job {
            lo: job.lo + mid,
            hi: job.hi,
            parent: Some(me),
        });
        jobs.push(Job {
            lo: job.lo,
            hi: job.lo + mid,
            parent: None,
        });
    }
}

fn push_inner(nodes: &mut Vec<Node>, b: &Aabb, axis: u32) {
    nodes.push(Node {
        min: b.min,
        max: b.max,
        index: 0,
        count: INNER | (axis << AXIS_SHIFT),
    });
}

/// Binned surface-area heuristic: the (axis, centroid plane) with the
/// lowest cost, or `None` when no split is cheaper than a leaf.
fn best_split(
    items: &[u32],
    boxes: &[Aabb],
    centres: &[[f32; 3]],
    cb: &Aabb,
) -> Option<(usize, f32)> {
    let mut best: Option<(f32, usize, f32)> = None;
    // `axis` indexes the bounds and every centre: a range reads clearest.
    #[allow(clippy::needless_range_loop)]
    for axis in 0..3 {
        let lo = cb.min[axis];
        let extent = cb.max[axis] - lo;
        if extent <= 1e-9 {
            continue;
        }
        let scale = BINS as f32 / extent;
        let mut bins = [(Aabb::empty(), 0usize); BINS];
        for &t in items {
            let b = (((centres[t as usize][axis] - lo) * scale) as usize).min(BINS - 1);
            bins[b].0.join(&boxes[t as usize]);
            bins[b].1 += 1;
        }
        let mut right_area = [0.0f32; BINS];
        let mut right_count = [0usize; BINS];
        let mut acc = Aabb::empty();
        let mut cnt = 0;
        for b in (1..BINS).rev() {
            acc.join(&bins[b].0);
            cnt += bins[b].1;
            right_area[b] = acc.area();
            right_count[b] = cnt;
        }
        let mut acc = Aabb::empty();
        let mut cnt = 0;
        for b in 0..BINS - 1 {
            acc.join(&bins[b].0);
            cnt += bins[b].1;
            if cnt == 0 || right_count[b + 1] == 0 {
                continue;
            }
            let cost = acc.area() * cnt as f32 + right_area[b + 1] * right_count[b + 1] as f32;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, axis, lo + (b + 1) as f32 / scale));
            }
        }
    }
    let mut all = Aabb::empty();
    for &t in items {
        all.join(&boxes[t as usize]);
    }
    let leaf_cost = all.area() * items.len() as f32;
    // Traversal costs about one triangle test per node visited.
    best.filter(|&(c, _, _)| c + all.area() < leaf_cost || items.len() > 16)
        .map(|(_, a, p)| (a, p))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force over every triangle: the reference for the hierarchy.
    fn brute(p: &[[f32; 3]], t: &[[u32; 3]], o: [f32; 3], d: [f32; 3]) -> Option<(f32, u32)> {
        let mut best: Option<(f32, u32)> = None;
        for (k, tri) in t.iter().enumerate() {
            let [a, b, c] = tri.map(|i| p[i as usize]);
            let tr = Tri {
                v0: a,
                e1: [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
                e2: [c[0] - a[0], c[1] - a[1], c[2] - a[2]],
            };
            if let Some((tt, _, _)) = intersect(&tr, o, d, f32::INFINITY) {
                if best.is_none_or(|(bt, _)| tt < bt) {
                    best = Some((tt, k as u32));
                }
            }
        }
        best
    }

    fn rng(state: &mut u64) -> f32 {
        *state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*state >> 40) as f32) / (1u64 << 24) as f32
    }

    #[test]
    fn agrees_with_brute_force_on_random_triangles() {
        let mut s = 7u64;
        let mut p = Vec::new();
        let mut t = Vec::new();
        for k in 0..3000u32 {
            let c = [rng(&mut s) * 20.0, rng(&mut s) * 5.0, rng(&mut s) * 20.0];
            for _ in 0..3 {
                p.push([
                    c[0] + rng(&mut s) - 0.5,
                    c[1] + rng(&mut s) - 0.5,
                    c[2] + rng(&mut s) - 0.5,
                ]);
            }
            t.push([3 * k, 3 * k + 1, 3 * k + 2]);
        }
        let bvh = Bvh::build(&p, &t);
        let mut hits = 0;
        for _ in 0..2000 {
            let o = [rng(&mut s) * 20.0, rng(&mut s) * 5.0, rng(&mut s) * 20.0];
            let d = [rng(&mut s) - 0.5, rng(&mut s) - 0.5, rng(&mut s) - 0.5];
            let want = brute(&p, &t, o, d);
            let got = bvh.cast(o, d, f32::INFINITY);
            assert_eq!(
                want.map(|w| w.1),
                got.map(|g| g.triangle),
                "ray {o:?} {d:?}"
            );
            if let (Some(w), Some(g)) = (want, got) {
                assert!((w.0 - g.t).abs() < 1e-5);
                hits += 1;
                assert!(bvh.occluded(o, d, g.t * 1.01));
                assert!(!bvh.occluded(o, d, g.t * 0.99) || brute(&p, &t, o, d).is_some());
            } else {
                assert!(!bvh.occluded(o, d, f32::INFINITY));
            }
        }
        assert!(hits > 200, "the test must hit something: {hits}");
    }

    #[test]
    fn packets_agree_with_single_rays() {
        let mut s = 11u64;
        let mut p = Vec::new();
        let mut t = Vec::new();
        for k in 0..2000u32 {
            let c = [
                rng(&mut s) * 10.0 - 5.0,
                rng(&mut s) * 4.0 - 2.0,
                rng(&mut s) * 10.0 - 5.0,
            ];
            for _ in 0..3 {
                p.push([
                    c[0] + rng(&mut s) - 0.5,
                    c[1] + rng(&mut s) - 0.5,
                    c[2] + rng(&mut s) - 0.5,
                ]);
            }
            t.push([3 * k, 3 * k + 1, 3 * k + 2]);
        }
        let bvh = Bvh::build(&p, &t);
        let eye = [0.1, 0.2, 0.3];
        let mut hits = 0;
        for round in 0..200 {
            let n = 1 + round % PACKET;
            let dirs: Vec<[f32; 3]> = (0..n)
                .map(|_| [rng(&mut s) - 0.5, rng(&mut s) - 0.5, rng(&mut s) - 0.5])
                .collect();
            let got = bvh.cast_packet(eye, &dirs, f32::INFINITY);
            for (l, d) in dirs.iter().enumerate() {
                let want = bvh.cast(eye, *d, f32::INFINITY);
                assert_eq!(want.map(|h| h.triangle), got[l].map(|h| h.triangle));
                if let (Some(a), Some(b)) = (want, got[l]) {
                    assert!((a.t - b.t).abs() < 1e-4 * a.t.max(1.0));
                    hits += 1;
                }
            }
            assert!(got[n..].iter().all(|h| h.is_none()));
        }
        assert!(hits > 100, "{hits}");
    }

    #[test]
    fn hit_on_a_unit_quad_by_hand() {
        // Quad in the plane z = −2 spanning x, y ∈ [−1, 1].
        let p = [
            [-1.0, -1.0, -2.0],
            [1.0, -1.0, -2.0],
            [1.0, 1.0, -2.0],
            [-1.0, 1.0, -2.0],
        ];
        let t = [[0, 1, 2], [0, 2, 3]];
        let bvh = Bvh::build(&p, &t);
        let h = bvh.cast([0.5, -0.5, 0.0], [0.0, 0.0, -1.0], 10.0).unwrap();
        assert!((h.t - 2.0).abs() < 1e-6);
        assert_eq!(h.triangle, 0);
        // Barycentrics reproduce the hit point.
        let q = [0, 1, 2].map(|k| (1.0 - h.u - h.v) * p[0][k] + h.u * p[1][k] + h.v * p[2][k]);
        assert!((q[0] - 0.5).abs() < 1e-6 && (q[1] + 0.5).abs() < 1e-6);
        assert!(bvh.cast([0.5, -0.5, 0.0], [0.0, 0.0, -1.0], 1.9).is_none());
        assert!(bvh.cast([2.5, 0.0, 0.0], [0.0, 0.0, -1.0], 10.0).is_none());
    }
}
