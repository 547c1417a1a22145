//! The map an agent builds for itself, shared by every classical skill:
//! an occupancy grid in the episode's start frame (metres, `a` to the
//! right of the start, `b` forward, as habitat's GPS reads (b, a)) filled
//! from depth with GPS and compass, the cells where the goal category was
//! seen (semantic mask projected with depth), frontiers, fast-marching
//! plans on the map, and the step towards a plan's look-ahead point.

use landmarks::fmm::{self, Field, Grid, Order};
use sim::env::{wrap, Action};
use sim::sensors::{DepthSpec, Observation};

pub const UNKNOWN: u8 = 0;
pub const FREE: u8 = 1;
pub const OBSTACLE: u8 = 2;

/// The agent's pose in the start frame: (a right, b forward), heading θ
/// (habitat's compass: positive after turning left).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapPose {
    pub a: f64,
    pub b: f64,
    pub theta: f64,
}

impl MapPose {
    pub fn from_obs(obs: &Observation) -> MapPose {
        MapPose {
            a: obs.gps[1] as f64,
            b: obs.gps[0] as f64,
            theta: obs.compass as f64,
        }
    }
    /// Unit forward and right vectors in (a, b).
    pub fn axes(&self) -> ([f64; 2], [f64; 2]) {
        let (s, c) = self.theta.sin_cos();
        ([-s, c], [c, s])
    }
    pub fn at(&self) -> [f64; 2] {
        [self.a, self.b]
    }
    /// This pose in the frame of `origin` (origin at the origin, facing
    /// +b): what GPS and compass would read had the episode started at
    /// `origin`. A skill handed control mid-episode reads these, as its
    /// training episodes started where it took over.
    pub fn relative_to(&self, origin: MapPose) -> MapPose {
        let (fwd, right) = origin.axes();
        let d = [self.a - origin.a, self.b - origin.b];
        let turn = self.theta - origin.theta;
        MapPose {
            a: d[0] * right[0] + d[1] * right[1],
            b: d[0] * fwd[0] + d[1] * fwd[1],
            theta: turn.sin().atan2(turn.cos()),
        }
    }
}

/// Where the last step was a forward that did not move (less than 5 cm
/// from `last`'s pose to `pose`): that pose, whose way ahead is blocked
/// (`AgentMap::mark_blocked`). `AgentMap::record_frame` reads collisions
/// this way for the controller, the E2E agent and the training
/// environments that keep a map.
pub fn blocked_forward(last: Option<(MapPose, Action)>, pose: MapPose) -> Option<MapPose> {
    match last {
        Some((prev, Action::MoveForward)) if (prev.a - pose.a).hypot(prev.b - pose.b) < 0.05 => {
            Some(prev)
        }
        _ => None,
    }
}

/// Whether `p` and `q` are less than `r` apart: exactly
/// `hypot(dx, dy) < r`, with the square root and libm's call only for
/// pairs within 1e-12 of the boundary (the frontier filter asks this of
/// every frontier cell and every place the agent has stood).
#[inline]
pub fn closer_than(p: [f64; 2], q: [f64; 2], r: f64) -> bool {
    let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
    let s = dx * dx + dy * dy;
    let r2 = r * r;
    if s < r2 * (1.0 - 1e-12) {
        true
    } else if s > r2 * (1.0 + 1e-12) {
        false
    } else {
        dx.hypot(dy) < r
    }
}

/// Heading θ that faces from `p` towards `q` (start frame).
pub fn heading_to(p: [f64; 2], q: [f64; 2]) -> f64 {
    (-(q[0] - p[0])).atan2(q[1] - p[1])
}

#[derive(Clone, Debug)]
pub struct MapParams {
    pub cell: f64,
    /// Half the side of the square map around the start (m).
    pub half_extent: f64,
    /// Surfaces higher than this above the floor do not block.
    pub obstacle_top: f64,
    /// Surfaces lower than this are floor.
    pub floor_band: f64,
    /// Obstacles grow by this for planning (the agent's radius + margin).
    pub inflate: f64,
    /// Depth pixels used: every `stride`-th row and column.
    pub stride: usize,
    /// Frames a goal detection must appear in (per 20 cm block).
    pub goal_frames: u8,
}

impl Default for MapParams {
    fn default() -> Self {
        MapParams {
            cell: 0.05,
            half_extent: 32.0,
            obstacle_top: 1.0,
            floor_band: 0.1,
            inflate: 0.25,
            stride: 2,
            goal_frames: 2,
        }
    }
}

/// Samples `free_ray` left out as known free (the tests check skips happen).
#[cfg(test)]
static SKIPPED_SAMPLES: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

pub struct AgentMap {
    pub params: MapParams,
    pub size: usize,
    pub state: Vec<u8>,
    /// Cells where the goal category was seen.
    pub goal: Vec<usize>,
    goal_seen: Vec<bool>,
    /// Frames in which each 20 cm block showed the goal (a detection must
    /// repeat before it counts: single-frame false positives do not).
    goal_frames: std::collections::HashMap<usize, u8>,
    /// Goal cells seen in blocks not yet confirmed.
    goal_pending: Vec<usize>,
    /// Where this frame's goal pixels fell (start frame).
    pub frame_goal_points: Vec<[f64; 2]>,
    /// Cells marked by `mark_blocked`.
    bumps: Vec<usize>,
    /// Bounding box of known cells (x0, y0, x1, y1), inclusive.
    known: Option<(usize, usize, usize, usize)>,
    /// Bumped whenever a cell becomes or stops being an obstacle: a plan's
    /// clearance depends on nothing else of the map.
    obstacle_version: u64,
    /// The last plan's window, clearance and field, reused while the next
    /// plan's inputs are the same (about a third of the classical agents'
    /// replans, every 3 steps: unknown cells plan as free, so only a new
    /// obstacle, a grown window or new targets change the field).
    plan_cache: std::sync::Mutex<Option<PlanCache>>,
}

/// What `AgentMap::plan` made last, with what it was made from.
struct PlanCache {
    /// (x0, y0, width, height) of the window in map cells.
    window: (usize, usize, usize, usize),
    obstacle_version: u64,
    obstacle: Vec<bool>,
    clearance: Vec<f64>,
    /// The field's inputs and the field made from them.
    free: Vec<bool>,
    sources: Vec<[f64; 2]>,
    field: Option<std::sync::Arc<PlanField>>,
}

/// A plan: the path (start frame), its length, and the distance field
/// and passable cells of the window it was made in (for `Follower`).
#[derive(Clone, Debug)]
pub struct Plan {
    pub path: Vec<[f64; 2]>,
    /// Path length (m) from the agent to its target.
    pub length: f64,
    pub field: Option<std::sync::Arc<PlanField>>,
}

/// A plan's window: distances to the targets and where the agent's centre
/// may go (clear of known obstacles by its radius; unknown counts free).
#[derive(Debug)]
pub struct PlanField {
    pub origin: [f64; 2],
    pub grid: Grid,
    /// Marched as far as the plan's reads need (the path, the follower's
    /// look-ahead): values are `fmm::distance_from_points`' exactly.
    dist: std::sync::Mutex<fmm::LazyDistance>,
    pub passable: Vec<bool>,
}

/// Agent radius the plan's moves keep from known obstacles (m).
pub const BODY_RADIUS: f64 = 0.18;

impl PlanField {
    fn local(&self, p: [f64; 2]) -> [f64; 2] {
        [p[0] - self.origin[0], p[1] - self.origin[1]]
    }
    /// Distance to the targets at start-frame point `p`: the best of the
    /// 3 × 3 cells around it + the straight line to that cell's centre.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        let q = self.local(p);
        let mut dist = self.dist.lock().expect("a plan's field is never poisoned");
        sim::env::best_nearby_in(self.grid, &mut *dist, q, |c| {
            let m = self.grid.centre(c);
            (m[0] - q[0]).hypot(m[1] - q[1])
        })
    }
    /// Whether the agent's centre may go straight from `a` to `b`.
    pub fn clear(&self, a: [f64; 2], b: [f64; 2]) -> bool {
        let len = (b[0] - a[0]).hypot(b[1] - a[1]);
        let n = ((len / (self.grid.cell * 0.5)).ceil() as usize).max(1);
        (0..=n).all(|k| {
            let s = k as f64 / n as f64;
            let p = self.local([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]);
            self.grid.cell_of(p).is_some_and(|c| self.passable[c])
        })
    }
}

impl AgentMap {
    pub fn new(params: MapParams) -> AgentMap {
        let size = (2.0 * params.half_extent / params.cell).ceil() as usize;
        AgentMap {
            size,
            state: vec![UNKNOWN; size * size],
            goal: Vec::new(),
            goal_seen: vec![false; size * size],
            goal_frames: Default::default(),
            goal_pending: Vec::new(),
            frame_goal_points: Vec::new(),
            bumps: Vec::new(),
            known: None,
            obstacle_version: 0,
            plan_cache: Default::default(),
            params,
        }
    }

    pub fn cell_of(&self, p: [f64; 2]) -> Option<usize> {
        let h = self.params.half_extent;
        // For v ≥ 0, `v as usize` is ⌊v⌋ (and v < 0 or NaN is off the
        // map): no call to libm's floor, this is the map's hottest line.
        let x = (p[0] + h) / self.params.cell;
        let y = (p[1] + h) / self.params.cell;
        (x >= 0.0 && y >= 0.0 && (x as usize) < self.size && (y as usize) < self.size)
            .then(|| y as usize * self.size + x as usize)
    }

    pub fn centre(&self, i: usize) -> [f64; 2] {
        let h = self.params.half_extent;
        [
            ((i % self.size) as f64 + 0.5) * self.params.cell - h,
            ((i / self.size) as f64 + 0.5) * self.params.cell - h,
        ]
    }

    fn touch(&mut self, i: usize) {
        let (x, y) = (i % self.size, i / self.size);
        self.known = Some(match self.known {
            None => (x, y, x, y),
            Some((x0, y0, x1, y1)) => (x0.min(x), y0.min(y), x1.max(x), y1.max(y)),
        });
    }

    fn set(&mut self, i: usize, s: u8) {
        // Obstacles stay: a ray passing a table's legs must not clear it.
        if self.state[i] != OBSTACLE || s == OBSTACLE {
            if self.state[i] != s && s == OBSTACLE {
                self.obstacle_version += 1;
            }
            self.state[i] = s;
        }
        self.touch(i);
    }

    /// Frees the cells of the samples from `from` towards `to` (see
    /// `free_ray_batched`), skipping the samples nearer `from` than `skip`
    /// metres: the caller knows their cells are free already.
    fn free_ray(&mut self, from: [f64; 2], to: [f64; 2], skip: f64) {
        // The batches below are written for the compiler to vectorise;
        // wider vectors where the CPU has them, chosen at run time (no
        // FMA: every path computes the same bits).
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.free_ray_avx2(from, to, skip) };
        }
        self.free_ray_batched(from, to, skip)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn free_ray_avx2(&mut self, from: [f64; 2], to: [f64; 2], skip: f64) {
        self.free_ray_batched(from, to, skip)
    }

    /// Frees the cells of samples 0.7 cells apart from `from` towards
    /// `to`, stopping at a known obstacle; samples nearer `from` than
    /// `skip` (m) are left out (their cells must be free: a free cell's
    /// sample changes nothing, so the map is the same).
    #[inline(always)]
    fn free_ray_batched(&mut self, from: [f64; 2], to: [f64; 2], skip: f64) {
        const BATCH: usize = 8;
        let d = ((to[0] - from[0]).powi(2) + (to[1] - from[1]).powi(2)).sqrt();
        let n = (d / (self.params.cell * 0.7)).ceil() as usize;
        let mut last = usize::MAX;
        let (inv_n, inv_cell) = (1.0 / n.max(1) as f64, 1.0 / self.params.cell);
        let h = self.params.half_extent;
        let (size, edge) = (self.size as u32, self.size as f64 - 1e-6);
        // Sample k lies k/n of the way, k·d/n from `from`: the samples
        // before the first walked (k0) are all nearer than `skip` (a
        // sample's spacing to spare).
        let mut k0 = if skip > 0.0 && d > 0.0 {
            ((skip / d * n as f64).floor() as usize).saturating_sub(1)
        } else {
            0
        };
        #[cfg(test)]
        SKIPPED_SAMPLES.fetch_add(k0.min(n), std::sync::atomic::Ordering::Relaxed);
        while k0 < n {
            // A batch of samples' cells by multiplying with reciprocals,
            // trusted where the sample lies more than 1e-6 of a cell inside
            // one (the divisions they stand for differ by under 1e-11 of a
            // cell on a 64 m map); the others (u32::MAX) by the divisions
            // themselves: the same cells as `cell_of` of the same points,
            // at a third of the divisions.
            let mut cells = [u32::MAX; BATCH];
            for (q, slot) in cells.iter_mut().enumerate() {
                let s = (k0 + q) as f64 * inv_n;
                let vx = (from[0] + s * (to[0] - from[0]) + h) * inv_cell;
                let vy = (from[1] + s * (to[1] - from[1]) + h) * inv_cell;
                let (ix, iy) = (vx as i32, vy as i32);
                let (fx, fy) = (vx - ix as f64, vy - iy as f64);
                let certain = (vx > 1e-6)
                    & (vx < edge)
                    & (vy > 1e-6)
                    & (vy < edge)
                    & (fx > 1e-6)
                    & (fx < 1.0 - 1e-6)
                    & (fy > 1e-6)
                    & (fy < 1.0 - 1e-6);
                if certain {
                    *slot = iy as u32 * size + ix as u32;
                }
            }
            for (q, &c) in cells.iter().enumerate().take(n - k0) {
                let cell = if c != u32::MAX {
                    Some(c as usize)
                } else {
                    let s = (k0 + q) as f64 / n.max(1) as f64;
                    self.cell_of([
                        from[0] + s * (to[0] - from[0]),
                        from[1] + s * (to[1] - from[1]),
                    ])
                };
                if let Some(i) = cell {
                    // Samples are 0.7 cells apart: the same cell again
                    // changes nothing (it was set free, or the ray stopped
                    // there).
                    if i == last {
                        continue;
                    }
                    last = i;
                    match self.state[i] {
                        OBSTACLE => return,
                        // Every known cell is inside `known` already (`set`
                        // touched it): most of a ray's cells cost no more.
                        FREE => {}
                        _ => self.set(i, FREE),
                    }
                }
            }
            k0 += BATCH;
        }
    }

    /// How far (m, from `from`, at least `start`) along the segment
    /// `from`–`to` every cell within `TUBE` cells of it is free: any point
    /// computed on that line (to rounding, ~1e-13 of a cell) nearer than
    /// that lies in a free cell. A grid walk (Amanatides–Woo) from `start`,
    /// each cell it passes checked, and where the line passes within
    /// `TUBE` of a cell's edge or corner (a straight piece inside a cell
    /// comes closest to them at its ends) the cells beyond it too.
    fn free_along(&self, from: [f64; 2], to: [f64; 2], start: f64) -> f64 {
        const TUBE: f64 = 1e-6;
        let inv_cell = 1.0 / self.params.cell;
        let h = self.params.half_extent;
        let len = ((to[0] - from[0]).powi(2) + (to[1] - from[1]).powi(2)).sqrt();
        if len <= start {
            return start;
        }
        let a = [(from[0] + h) * inv_cell, (from[1] + h) * inv_cell];
        let b = [(to[0] - from[0]) * inv_cell, (to[1] - from[1]) * inv_cell];
        let size = self.size as f64;
        let free = |x: f64, y: f64| {
            x >= 0.0
                && y >= 0.0
                && x < size
                && y < size
                && self.state[y as usize * self.size + x as usize] == FREE
        };
        // The cells within TUBE of the point v, the point's own included.
        // (Off the map or within TUBE of its low edges counts as not free;
        // above that `as usize` is ⌊v⌋, without libm's floor.)
        let free_near = |v: [f64; 2]| -> bool {
            if !(v[0] >= TUBE && v[1] >= TUBE) {
                return false;
            }
            let fx = v[0] - (v[0] as usize) as f64;
            let fy = v[1] - (v[1] as usize) as f64;
            let near_x = !(TUBE..=1.0 - TUBE).contains(&fx);
            let near_y = !(TUBE..=1.0 - TUBE).contains(&fy);
            if !near_x && !near_y {
                return free(v[0], v[1]);
            }
            let xs = if near_x {
                [v[0] - TUBE, v[0] + TUBE]
            } else {
                [v[0]; 2]
            };
            let ys = if near_y {
                [v[1] - TUBE, v[1] + TUBE]
            } else {
                [v[1]; 2]
            };
            xs.iter().all(|&x| ys.iter().all(|&y| free(x, y)))
        };
        let at = |t: f64| [a[0] + t * b[0], a[1] + t * b[1]];
        // Parameters t in [0, 1] along the segment.
        let mut t = start / len;
        let p = at(t);
        if !free_near(p) {
            return start;
        }
        // (p is on the map: free_near held.)
        let (mut cx, mut cy) = ((p[0] as usize) as f64, (p[1] as usize) as f64);
        let step = [b[0].signum(), b[1].signum()];
        loop {
            // Where the segment leaves the cell (cx, cy).
            let edge = |c: f64, d: f64| if d > 0.0 { c + 1.0 } else { c };
            let tx = if b[0] != 0.0 {
                (edge(cx, b[0]) - a[0]) / b[0]
            } else {
                f64::INFINITY
            };
            let ty = if b[1] != 0.0 {
                (edge(cy, b[1]) - a[1]) / b[1]
            } else {
                f64::INFINITY
            };
            let exit = tx.min(ty).min(1.0);
            // The exit point lies on an edge: the cells on both sides of it
            // (and around a corner it passes near) are checked there.
            if !free_near(at(exit)) {
                return t * len;
            }
            if exit >= 1.0 {
                return len;
            }
            if tx <= ty {
                cx += step[0];
            }
            if ty <= tx {
                cy += step[1];
            }
            t = exit;
        }
    }

    /// Puts the frame `obs`, seen at `pose` after `last` (pose and action),
    /// on the map as an agent keeps it: a forward that did not move marks
    /// the way ahead of its pose blocked (that pose is returned), then the
    /// depth camera `depth` (if any, at its own height) is `update`d in.
    pub fn record_frame(
        &mut self,
        obs: &Observation,
        depth: Option<&DepthSpec>,
        last: Option<(MapPose, Action)>,
        pose: MapPose,
    ) -> Option<MapPose> {
        let blocked = blocked_forward(last, pose);
        if let Some(prev) = blocked {
            self.mark_blocked(prev);
        }
        if let Some(spec) = depth {
            self.update(obs, spec, spec.camera.position[1], pose);
        }
        blocked
    }

    /// Marks what the depth camera (at `camera_height`, level) sees from
    /// `pose`: floor and the way to it free, surfaces below
    /// `obstacle_top` obstacles, and goal-mask pixels as goal cells.
    pub fn update(
        &mut self,
        obs: &Observation,
        spec: &DepthSpec,
        camera_height: f64,
        pose: MapPose,
    ) {
        self.update_with(obs, spec, camera_height, pose, true)
    }

    /// `update`; `skip_known` false walks every ray in full (the reference
    /// its column skips are tested against).
    fn update_with(
        &mut self,
        obs: &Observation,
        spec: &DepthSpec,
        camera_height: f64,
        pose: MapPose,
        skip_known: bool,
    ) {
        self.frame_goal_points.clear();
        let mut frame_blocks = std::collections::BTreeSet::new();
        let Some(depth) = &obs.depth else { return };
        let cam = &spec.camera;
        let (w, h) = (cam.width, cam.height);
        let plane = sim::sensors::ImagePlane::new(cam);
        let (fwd, right) = pose.axes();
        let at = pose.at();
        if let Some(i) = self.cell_of(at) {
            self.set(i, FREE);
        }
        let stride = self.params.stride.max(1);
        assert!(
            stride.is_multiple_of(cam.stride.max(1)),
            "the map reads every {stride}th pixel but the depth camera renders every {}th",
            cam.stride
        );
        // The rays of one pixel column all leave `at` along the same line
        // (`at + d·(fwd + x·right)`): per column, how far along it (m)
        // every cell is known free, and the line's unit direction. Only an
        // obstacle can make a free cell not free: a new one cuts the
        // columns it lies on short of it. A later ray of a column skips
        // the known part.
        let mut column_free: Vec<(f64, [f64; 2])> = (0..w)
            .step_by(stride)
            .map(|i| {
                let x = plane.x(i);
                let u = [fwd[0] + x * right[0], fwd[1] + x * right[1]];
                let n = u[0].hypot(u[1]);
                (0.0, [u[0] / n, u[1] / n])
            })
            .collect();
        let cell = self.params.cell;
        for j in (0..h).step_by(stride) {
            let y = plane.y(j);
            for i in (0..w).step_by(stride) {
                let x = plane.x(i);
                let v = depth[j * w + i] as f64;
                let d = if spec.normalize {
                    spec.min_depth + v * (spec.max_depth - spec.min_depth)
                } else {
                    v
                };
                if d <= spec.min_depth + 1e-6 {
                    continue; // nothing (or too near) seen
                }
                let far = d >= spec.max_depth - 1e-6;
                let along = [d, x * d]; // forward, right (m)
                let p = [
                    at[0] + along[0] * fwd[0] + along[1] * right[0],
                    at[1] + along[0] * fwd[1] + along[1] * right[1],
                ];
                let height = camera_height + y * d;
                let floor = far || height < self.params.floor_band;
                if floor || height < self.params.obstacle_top {
                    let known = if skip_known {
                        column_free[i / stride].0
                    } else {
                        0.0
                    };
                    self.free_ray(at, p, known);
                    column_free[i / stride].0 = self.free_along(at, p, known);
                    if !far {
                        if let Some(c) = self.cell_of(p) {
                            let new_obstacle = !floor && self.state[c] != OBSTACLE;
                            self.set(c, if floor { FREE } else { OBSTACLE });
                            if new_obstacle {
                                // A line within TUBE of the cell passes its
                                // centre closer than half its diagonal (plus
                                // TUBE), and no nearer `at` than that centre's
                                // projection less the same: cut there, a cell
                                // short (> 0.71 cell + TUBE).
                                let q = self.centre(c);
                                let r = [q[0] - at[0], q[1] - at[1]];
                                for (len, u) in column_free.iter_mut() {
                                    let along = r[0] * u[0] + r[1] * u[1];
                                    let across = (r[0] * u[1] - r[1] * u[0]).abs();
                                    if across <= 0.75 * cell && along - cell < *len {
                                        *len = (along - cell).max(0.0);
                                    }
                                }
                            }
                        }
                    }
                }
                if !far && obs.goal_mask.as_ref().is_some_and(|m| m[j * w + i]) {
                    self.frame_goal_points.push(p);
                    if let Some(c) = self.cell_of(p) {
                        frame_blocks.insert(self.block_of(c));
                        if !self.goal_seen[c] {
                            self.goal_seen[c] = true;
                            self.goal_pending.push(c);
                            self.touch(c);
                        }
                    }
                }
            }
        }
        for b in frame_blocks {
            *self.goal_frames.entry(b).or_default() += 1;
        }
        let need = self.params.goal_frames.max(1);
        let (ready, wait): (Vec<usize>, Vec<usize>) = std::mem::take(&mut self.goal_pending)
            .into_iter()
            .partition(|&c| {
                self.goal_frames
                    .get(&self.block_of(c))
                    .is_some_and(|&n| n >= need)
            });
        self.goal.extend(ready);
        self.goal_pending = wait;
    }

    fn block_of(&self, c: usize) -> usize {
        let (x, y) = (c % self.size / 4, c / self.size / 4);
        y * self.size.div_ceil(4) + x
    }

    /// After a forward step that did not move: the way ahead is blocked
    /// (something lies within the step + the agent's radius; marked at
    /// that far end, so the agent itself is not walled in).
    pub fn mark_blocked(&mut self, pose: MapPose) {
        let (fwd, right) = pose.axes();
        for ahead in [0.35, 0.4] {
            for side in [-0.1, -0.05, 0.0, 0.05, 0.1] {
                let p = [
                    pose.a + ahead * fwd[0] + side * right[0],
                    pose.b + ahead * fwd[1] + side * right[1],
                ];
                if let Some(i) = self.cell_of(p) {
                    if self.state[i] != OBSTACLE {
                        self.bumps.push(i);
                    }
                    self.set(i, OBSTACLE);
                }
            }
        }
    }

    /// Forgets the cells `mark_blocked` set (they may have sealed a
    /// doorway); whether any were set.
    pub fn clear_bumps(&mut self) -> bool {
        let had = !self.bumps.is_empty();
        for i in std::mem::take(&mut self.bumps) {
            self.state[i] = UNKNOWN;
        }
        self.obstacle_version += had as u64;
        had
    }

    /// Free cells next to unknown ones, optionally only where `keep` holds.
    pub fn frontiers(&self, keep: &dyn Fn([f64; 2]) -> bool) -> Vec<usize> {
        let mut out = Vec::new();
        self.scan_frontiers(keep, &mut |i| {
            out.push(i);
            true
        });
        out
    }

    /// Whether `frontiers(keep)` would find any (stops at the first).
    pub fn has_frontier(&self, keep: &dyn Fn([f64; 2]) -> bool) -> bool {
        let mut found = false;
        self.scan_frontiers(keep, &mut |_| {
            found = true;
            false
        });
        found
    }

    /// Frontier cells in row order to `each`, until it returns false.
    fn scan_frontiers(&self, keep: &dyn Fn([f64; 2]) -> bool, each: &mut dyn FnMut(usize) -> bool) {
        let Some((x0, y0, x1, y1)) = self.known else {
            return;
        };
        let n = self.size;
        for y in y0.max(1)..=y1.min(n - 2) {
            for x in x0.max(1)..=x1.min(n - 2) {
                let i = y * n + x;
                if self.state[i] == FREE
                    && [i - 1, i + 1, i - n, i + n]
                        .iter()
                        .any(|&k| self.state[k] == UNKNOWN)
                    && keep(self.centre(i))
                    && !each(i)
                {
                    return;
                }
            }
        }
    }

    /// Cells within `r` of `p` that are not obstacles (a target area).
    pub fn disc(&self, p: [f64; 2], r: f64) -> Vec<usize> {
        let n = (r / self.params.cell).ceil() as i64;
        let mut out = Vec::new();
        for dy in -n..=n {
            for dx in -n..=n {
                let q = [
                    p[0] + dx as f64 * self.params.cell,
                    p[1] + dy as f64 * self.params.cell,
                ];
                if (dx * dx + dy * dy) as f64 * self.params.cell.powi(2) <= r * r {
                    if let Some(i) = self.cell_of(q) {
                        if self.state[i] != OBSTACLE {
                            out.push(i);
                        }
                    }
                }
            }
        }
        out
    }

    /// Free area seen (m²).
    pub fn free_area(&self) -> f64 {
        self.state.iter().filter(|&&s| s == FREE).count() as f64 * self.params.cell.powi(2)
    }

    /// A plan from `from` to the nearest of `targets` (map cells): fast
    /// marching from the targets over the known window (unknown counts as
    /// free, obstacles inflated), then the gradient path. `None` when no
    /// target is reachable.
    pub fn plan(&self, from: [f64; 2], targets: &[usize]) -> Option<Plan> {
        let (x0, y0, x1, y1) = self.known?;
        if targets.is_empty() {
            return None;
        }
        let n = self.size;
        let margin = (1.0 / self.params.cell) as usize;
        let fc = self.cell_of(from)?;
        let (fx, fy) = (fc % n, fc / n);
        let (tx0, ty0, tx1, ty1) = targets.iter().fold((fx, fy, fx, fy), |b, &t| {
            let (x, y) = (t % n, t / n);
            (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y))
        });
        let wx0 = x0.min(tx0).saturating_sub(margin);
        let wy0 = y0.min(ty0).saturating_sub(margin);
        let wx1 = (x1.max(tx1) + margin).min(n - 1);
        let wy1 = (y1.max(ty1) + margin).min(n - 1);
        let (w, h) = (wx1 - wx0 + 1, wy1 - wy0 + 1);
        let local = |i: usize| (i / n - wy0) * w + (i % n - wx0);
        let mut cache = self
            .plan_cache
            .lock()
            .expect("the plan cache is never poisoned");
        let window = (wx0, wy0, w, h);
        let r = self.params.inflate / self.params.cell;
        let rb = BODY_RADIUS / self.params.cell;
        let cache = match cache.take() {
            Some(c) if c.window == window && c.obstacle_version == self.obstacle_version => {
                cache.insert(c)
            }
            _ => {
                let mut obstacle = vec![false; w * h];
                for y in 0..h {
                    for x in 0..w {
                        obstacle[y * w + x] = self.state[(wy0 + y) * n + wx0 + x] == OBSTACLE;
                    }
                }
                // The clearance is only compared with r, rb and 1.5 cells
                // below: exact up to the largest of them is the same plan.
                let clearance =
                    landmarks::nav::distance_transform_within(w, h, &obstacle, r.max(rb).max(1.5));
                cache.insert(PlanCache {
                    window,
                    obstacle_version: self.obstacle_version,
                    obstacle,
                    clearance,
                    free: Vec::new(),
                    sources: Vec::new(),
                    field: None,
                })
            }
        };
        let (obstacle, clearance) = (&cache.obstacle, &cache.clearance);
        let mut free: Vec<bool> = clearance.iter().map(|&d| d > r).collect();
        // Near the agent a thinner margin will do, so an agent that ended
        // up inside the inflation (a wall it bumped) can get out.
        let escape = ((self.params.inflate + 0.15) / self.params.cell).ceil() as i64;
        for k in disc_cells(w, h, (fx - wx0) as i64, (fy - wy0) as i64, escape) {
            if clearance[k] >= 1.5 {
                free[k] = true;
            }
        }
        let grid = Grid {
            width: w,
            height: h,
            cell: self.params.cell,
        };
        // Targets are often on or beside obstacles (a goal is the object's
        // surface): the cells around each within the inflation, unless
        // seen occupied, are usable so the field reaches out of them.
        let reach = (self.params.inflate / self.params.cell).ceil() as i64 + 1;
        let mut sources = Vec::with_capacity(targets.len());
        let mut near = Vec::with_capacity(targets.len());
        for &t in targets {
            let k = local(t);
            free[k] = true;
            sources.push(grid.centre(k));
            near.push(k);
        }
        free_near_targets(w, h, obstacle, &near, reach, &mut free);
        let origin = [
            wx0 as f64 * self.params.cell - self.params.half_extent,
            wy0 as f64 * self.params.cell - self.params.half_extent,
        ];
        // The same window, free cells and sources march the same field (a
        // lazy field's values do not depend on how far it was read).
        let field = match &cache.field {
            Some(f) if cache.free == free && cache.sources == sources => f.clone(),
            _ => {
                let dist = fmm::LazyDistance::from_points(grid, &free, &sources, Order::First);
                let passable = clearance.iter().map(|&d| d > rb).collect();
                let f = std::sync::Arc::new(PlanField {
                    origin,
                    grid,
                    dist: std::sync::Mutex::new(dist),
                    passable,
                });
                cache.free = free;
                cache.sources = sources;
                cache.field = Some(f.clone());
                f
            }
        };
        let from_local = [from[0] - origin[0], from[1] - origin[1]];
        let path = {
            let mut dist = field.dist.lock().expect("a plan's field is never poisoned");
            let length = dist.at(grid.cell_of(from_local)?);
            if !length.is_finite() {
                return None;
            }
            (fmm::shortest_path_in(grid, &mut *dist, from_local)?, length)
        };
        Some(Plan {
            path: path
                .0
                .into_iter()
                .map(|q| [q[0] + origin[0], q[1] + origin[1]])
                .collect(),
            length: path.1,
            field: Some(field),
        })
    }
}

/// Sets `free` on the cells of a `w` × `h` window within `r` cells (the
/// discs of `disc_cells`) of any of `targets` that are not `obstacle`: the
/// union one row span at a time, and a run of targets side by side in a
/// row (frontiers often are) at once.
fn free_near_targets(
    w: usize,
    h: usize,
    obstacle: &[bool],
    targets: &[usize],
    r: i64,
    free: &mut [bool],
) {
    // Half-widths of the disc's rows: the largest dx with dx² + dy² ≤ r².
    let half: Vec<i64> = (-r..=r)
        .map(|dy| {
            (0..=r)
                .rev()
                .find(|dx| dx * dx + dy * dy <= r * r)
                .unwrap_or(0)
        })
        .collect();
    let mut k = 0;
    while k < targets.len() {
        let first = targets[k];
        let mut last = first;
        while k + 1 < targets.len() && targets[k + 1] == last + 1 && !(last + 1).is_multiple_of(w) {
            last += 1;
            k += 1;
        }
        k += 1;
        let (y, x0, x1) = ((first / w) as i64, (first % w) as i64, (last % w) as i64);
        for (dy, &hw) in (-r..=r).zip(&half) {
            let row = y + dy;
            if row < 0 || row >= h as i64 {
                continue;
            }
            let a = (x0 - hw).max(0) as usize;
            let b = ((x1 + hw) as usize).min(w - 1);
            let at = row as usize * w;
            for (f, &o) in free[at + a..=at + b]
                .iter_mut()
                .zip(&obstacle[at + a..=at + b])
            {
                *f |= !o;
            }
        }
    }
}

/// Cells of a `w` × `h` grid within `r` cells of (cx, cy).
fn disc_cells(w: usize, h: usize, cx: i64, cy: i64, r: i64) -> impl Iterator<Item = usize> {
    (-r..=r)
        .flat_map(move |dy| (-r..=r).map(move |dx| (dx, dy)))
        .filter(move |&(dx, dy)| dx * dx + dy * dy <= r * r)
        .filter_map(move |(dx, dy)| {
            let (x, y) = (cx + dx, cy + dy);
            (x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h)
                .then(|| y as usize * w + x as usize)
        })
}

/// How far ahead on a plan the agent aims (m).
pub const LOOK_AHEAD: f64 = 0.5;

/// The action that follows `plan` from `pose`: turn towards the point
/// `LOOK_AHEAD` along the path until within half a turn, then forward.
pub fn follow(plan: &Plan, pose: MapPose, turn: f64) -> Action {
    let at = pose.at();
    let target = plan
        .path
        .iter()
        .find(|q| ((q[0] - at[0]).powi(2) + (q[1] - at[1]).powi(2)).sqrt() >= LOOK_AHEAD)
        .or(plan.path.last())
        .copied()
        .unwrap_or(at);
    face(pose, target, turn).unwrap_or(Action::MoveForward)
}

/// A turn towards `target`, or `None` when already facing it within half
/// a turn.
pub fn face(pose: MapPose, target: [f64; 2], turn: f64) -> Option<Action> {
    let at = pose.at();
    if (target[0] - at[0]).abs() + (target[1] - at[1]).abs() < 1e-9 {
        return None;
    }
    let err = wrap(heading_to(at, target) - pose.theta);
    if err.abs() <= turn / 2.0 + 1e-6 {
        None
    } else if err > 0.0 {
        Some(Action::TurnLeft)
    } else {
        Some(Action::TurnRight)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closer_than_is_hypot_below_the_radius() {
        let mut x = 0.123_f64;
        for _ in 0..20_000 {
            x = (x * 9.87 + 0.311).fract();
            let (p, q) = ([x * 6.0 - 3.0, x * 37.0 % 5.0], [1.0 - x, x * 3.0]);
            for r in [0.5, 1.5, (p[0] - q[0]).hypot(p[1] - q[1])] {
                assert_eq!(
                    closer_than(p, q, r),
                    (p[0] - q[0]).hypot(p[1] - q[1]) < r,
                    "{p:?} {q:?} {r}"
                );
            }
        }
        assert!(!closer_than([0.0, 0.0], [0.3, 0.4], 0.5)); // exactly 0.5
        assert!(closer_than([0.0, 0.0], [0.3, 0.4], 0.5 + 1e-15));
    }

    /// Two equal maps (`half_extent`) with the same random obstacles on
    /// `share` of the cells, and the generator that placed them (started
    /// at `seed` in (0, 1)) for the rest of the test.
    fn twin_maps(
        half_extent: f64,
        share: f64,
        seed: f64,
    ) -> (AgentMap, AgentMap, impl FnMut() -> f64) {
        let params = MapParams {
            half_extent,
            ..Default::default()
        };
        let (mut a, mut b) = (AgentMap::new(params.clone()), AgentMap::new(params));
        let mut x = seed;
        let mut next = move || {
            x = (x * 7.31 + 0.173).fract();
            x
        };
        for i in 0..a.state.len() {
            if next() < share {
                a.state[i] = OBSTACLE;
                b.state[i] = OBSTACLE;
            }
        }
        (a, b, next)
    }

    /// `free_ray` as it was written before its batches: samples by
    /// division, each through `cell_of`.
    fn free_ray_by_division(m: &mut AgentMap, from: [f64; 2], to: [f64; 2]) {
        let d = ((to[0] - from[0]).powi(2) + (to[1] - from[1]).powi(2)).sqrt();
        let n = (d / (m.params.cell * 0.7)).ceil() as usize;
        for k in 0..n {
            let s = k as f64 / n.max(1) as f64;
            let p = [
                from[0] + s * (to[0] - from[0]),
                from[1] + s * (to[1] - from[1]),
            ];
            if let Some(i) = m.cell_of(p) {
                if m.state[i] == OBSTACLE {
                    return;
                }
                m.set(i, FREE);
            }
        }
    }

    #[test]
    fn batched_rays_free_the_cells_the_divisions_give() {
        // Random rays (on and off the map, along cell edges) over random
        // obstacles: both maps must end up the same, cell for cell.
        let (mut a, mut b, mut next) = twin_maps(4.0, 0.02, 0.377);
        for k in 0..3000 {
            let from = [next() * 10.0 - 5.0, next() * 10.0 - 5.0];
            let mut to = [next() * 10.0 - 5.0, next() * 10.0 - 5.0];
            if k % 5 == 0 {
                to[1] = from[1]; // along a row
            }
            if k % 7 == 0 {
                // From a cell corner along a diagonal.
                let c = [
                    (from[0] / 0.05).round() * 0.05,
                    (from[1] / 0.05).round() * 0.05,
                ];
                a.free_ray(c, [c[0] + 1.0, c[1] + 1.0], 0.0);
                free_ray_by_division(&mut b, c, [c[0] + 1.0, c[1] + 1.0]);
            }
            a.free_ray(from, to, 0.0);
            free_ray_by_division(&mut b, from, to);
        }
        assert_eq!(a.state, b.state);
        assert_eq!(a.known, b.known);
        assert!(a.state.iter().filter(|&&s| s == FREE).count() > 1000);
    }

    #[test]
    fn target_spans_free_the_cells_the_discs_do() {
        // Random targets (runs of neighbours in a row among them, at the
        // window's edges too) over random obstacles: the same cells as
        // disc by disc.
        let (w, h) = (37, 23);
        let mut x = 0.271_f64;
        let mut next = || {
            x = (x * 9.11 + 0.337).fract();
            x
        };
        let obstacle: Vec<bool> = (0..w * h).map(|_| next() < 0.2).collect();
        for round in 0..200 {
            let mut targets = Vec::new();
            for _ in 0..1 + round % 9 {
                let t = (next() * (w * h) as f64) as usize;
                let run = (next() * 6.0) as usize;
                targets.extend((t..t + run + 1).filter(|&q| q < w * h));
            }
            if round % 3 == 0 {
                targets.sort_unstable();
            }
            let r = 1 + round as i64 % 7;
            let mut want = vec![false; w * h];
            for &t in &targets {
                for q in disc_cells(w, h, (t % w) as i64, (t / w) as i64, r) {
                    want[q] |= !obstacle[q];
                }
            }
            let mut got = vec![false; w * h];
            free_near_targets(w, h, &obstacle, &targets, r, &mut got);
            assert!(got == want, "round {round}");
        }
    }

    #[test]
    fn column_skips_leave_the_map_as_full_rays_do() {
        // Frames of random depths (nothing, floor, obstacles, beyond the
        // range) from random poses, some rows alike so a column's rays
        // overlap, over random obstacles: the map that skips each column's
        // known-free part must be the map that walks every ray, cell for
        // cell, frame after frame (and the skips must happen).
        let spec = sim::sensors::SensorSuite::objectnav(64, 48, 0.88)
            .depth
            .expect("objectnav has depth");
        let (mut a, mut b, mut next) = twin_maps(6.0, 0.002, 0.613);
        let plane = sim::sensors::ImagePlane::new(&spec.camera);
        for frame in 0..60 {
            let pose = MapPose {
                a: next() * 4.0 - 2.0,
                b: next() * 4.0 - 2.0,
                theta: next() * 6.3 - 3.15,
            };
            let mut depth = vec![0.0_f32; 64 * 48];
            for j in 0..48 {
                for i in 0..64 {
                    let r = next();
                    // Floor rows see the floor where it is (like a camera),
                    // the others a random depth, now and then none or far.
                    let y = plane.y(j);
                    let d = if y < -0.05 && r < 0.9 {
                        (-0.88 / y).min(5.0)
                    } else if r < 0.1 {
                        0.0
                    } else if r < 0.6 {
                        5.0
                    } else {
                        0.5 + next() * 4.5
                    };
                    depth[j * 64 + i] = ((d - 0.5) / 4.5).clamp(0.0, 1.0) as f32;
                }
            }
            let obs = Observation {
                depth: Some(depth),
                ..Default::default()
            };
            a.update_with(&obs, &spec, 0.88, pose, true);
            b.update_with(&obs, &spec, 0.88, pose, false);
            assert!(a.state == b.state, "frame {frame}: maps differ");
            assert_eq!(a.known, b.known, "frame {frame}");
            assert_eq!(a.obstacle_version, b.obstacle_version, "frame {frame}");
        }
        let skipped = SKIPPED_SAMPLES.load(std::sync::atomic::Ordering::Relaxed);
        assert!(skipped > 100_000, "{skipped} samples skipped");
        let free = a.state.iter().filter(|&&s| s == FREE).count();
        let obstacles = a.state.iter().filter(|&&s| s == OBSTACLE).count();
        assert!(
            free > 5000 && obstacles > 1000,
            "{free} free, {obstacles} obstacles"
        );
        // The skip itself: along a free row, a ray's known-free length.
        let mut m = AgentMap::new(MapParams {
            half_extent: 2.0,
            ..Default::default()
        });
        m.free_ray([0.01, 0.01], [1.51, 0.01], 0.0);
        let along = m.free_along([0.01, 0.01], [1.51, 0.01], 0.0);
        // The samples end 0.7 cell short of 1.5 m and the cells beside a
        // row's centre line are unknown: the row's own cells up to the last
        // sample's.
        assert!(along > 1.4 && along <= 1.5 + 1e-12, "{along}");
        let wall = m.cell_of([1.0, 0.01]).expect("on the map");
        m.set(wall, OBSTACLE);
        let along = m.free_along([0.01, 0.01], [1.51, 0.01], 0.0);
        assert!((0.9..=1.0).contains(&along), "{along}");
    }

    #[test]
    fn a_floor_seen_12_percent_short_is_obstacle_under_the_default_band_only() {
        // Every floor pixel of a 64 × 48 frame reads 0.88 of its true
        // depth: from 0.88 m up its point lands 0.88 · 0.12 = 0.106 m above
        // the floor, over the default band (0.1 m), under a 0.25 m one.
        let spec = sim::sensors::SensorSuite::objectnav(64, 48, 0.88)
            .depth
            .expect("objectnav has depth");
        let plane = sim::sensors::ImagePlane::new(&spec.camera);
        let mut depth = vec![0.0_f32; 64 * 48];
        for j in 0..48 {
            let y = plane.y(j);
            if y < -0.2 {
                let d = 0.88 * (-0.88 / y);
                for i in 0..64 {
                    depth[j * 64 + i] = ((d - 0.5) / 4.5) as f32;
                }
            }
        }
        let obs = Observation {
            depth: Some(depth),
            ..Default::default()
        };
        let pose = MapPose {
            a: 0.0,
            b: 0.0,
            theta: 0.0,
        };
        let count = |band: f64| {
            let mut m = AgentMap::new(MapParams {
                half_extent: 6.0,
                floor_band: band,
                ..Default::default()
            });
            m.update(&obs, &spec, 0.88, pose);
            let of = |k| m.state.iter().filter(|&&s| s == k).count();
            (of(OBSTACLE), of(FREE))
        };
        let (obstacles, _) = count(MapParams::default().floor_band);
        assert!(obstacles > 100, "{obstacles}");
        let (obstacles, free) = count(0.25);
        assert_eq!(obstacles, 0);
        assert!(free > 100, "{free}");
    }

    #[test]
    fn relative_pose_is_what_gps_and_compass_read_from_there() {
        // habitat's sensors (sim::env) for an episode started at S, read
        // at P0 and P, against the same sensors for an episode started at
        // P0: re-zeroing at a hand-over must give the latter.
        let yaw = |y: f64| [0.0, (y / 2.0).sin(), 0.0, (y / 2.0).cos()];
        let pose = |start: [f64; 3], ys: f64, p: [f64; 3], y: f64| {
            let g = sim::env::gps(start, yaw(ys), p);
            let c = sim::env::compass(yaw(ys), yaw(y));
            MapPose {
                a: g[1],
                b: g[0],
                theta: c,
            }
        };
        let s = ([1.0, 0.2, -3.0], 0.7);
        for (p0, y0, p, y) in [
            ([2.5, 0.2, -1.0], 2.9, [0.5, 0.2, 1.5], -2.8),
            ([-4.0, 0.2, 2.0], -1.2, [-4.0, 0.2, 2.0], 1.9),
            (
                [0.0, 0.2, 0.0],
                0.7,
                [3.0, 0.2, -2.0],
                0.7 + std::f64::consts::PI,
            ),
        ] {
            let handed = pose(s.0, s.1, p0, y0);
            let now = pose(s.0, s.1, p, y);
            let want = pose(p0, y0, p, y);
            let got = now.relative_to(handed);
            assert!((got.a - want.a).abs() < 1e-9, "{got:?} {want:?}");
            assert!((got.b - want.b).abs() < 1e-9, "{got:?} {want:?}");
            let dt = got.theta - want.theta;
            assert!(dt.sin().abs() < 1e-9 && dt.cos() > 0.0, "{got:?} {want:?}");
            assert!(got.theta.abs() <= std::f64::consts::PI + 1e-12);
        }
    }

    #[test]
    fn has_frontier_agrees_with_frontiers() {
        let mut m = AgentMap::new(MapParams {
            half_extent: 2.0,
            ..Default::default()
        });
        assert!(!m.has_frontier(&|_| true) && m.frontiers(&|_| true).is_empty());
        m.free_ray([0.0, 0.0], [1.0, 0.3], 0.0);
        let all = m.frontiers(&|_| true);
        assert!(!all.is_empty() && m.has_frontier(&|_| true));
        // Only the ones beyond x = 0.9: still some; beyond 5 m: none.
        assert!(m.has_frontier(&|p| p[0] > 0.9));
        assert_eq!(
            m.has_frontier(&|p| p[0] > 5.0),
            !m.frontiers(&|p| p[0] > 5.0).is_empty()
        );
        assert!(!m.has_frontier(&|p| p[0] > 5.0));
    }

    #[test]
    fn headings_and_axes_agree_with_gps_conventions() {
        // θ = 0 faces +b (forward); turning left (θ = 90°) faces −a.
        let p = MapPose {
            a: 0.0,
            b: 0.0,
            theta: 0.0,
        };
        assert_eq!(p.axes().0, [-0.0, 1.0]);
        assert!((heading_to([0.0, 0.0], [0.0, 2.0])).abs() < 1e-12);
        assert!((heading_to([0.0, 0.0], [-1.0, 0.0]) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let left = MapPose {
            theta: std::f64::consts::FRAC_PI_2,
            ..p
        };
        let (f, r) = left.axes();
        assert!((f[0] + 1.0).abs() < 1e-12 && f[1].abs() < 1e-12);
        assert!(r[0].abs() < 1e-12 && (r[1] - 1.0).abs() < 1e-12);
        assert_eq!(
            face(p, [1.0, 0.0], 30f64.to_radians()),
            Some(Action::TurnRight)
        );
        assert_eq!(face(p, [0.1, 1.0], 30f64.to_radians()), None);
    }

    #[test]
    fn plans_go_around_known_obstacles() {
        // A wall across b = 1 from a = −1 to 3, the target behind it.
        let mut m = AgentMap::new(MapParams {
            half_extent: 5.0,
            ..Default::default()
        });
        for k in 0..=80 {
            let a = -1.0 + k as f64 * 0.05;
            let i = m.cell_of([a, 1.0]).unwrap();
            m.set(i, OBSTACLE);
        }
        let start = m.cell_of([0.0, 0.0]).unwrap();
        m.set(start, FREE);
        let target = m.cell_of([0.0, 2.0]).unwrap();
        let plan = m.plan([0.0, 0.0], &[target]).unwrap();
        // Around the wall's left end (a = −1, inflated 0.25 m): at least
        // 2·√(1.25² + 1²) ≈ 3.2 m, far more than the straight 2 m.
        assert!(plan.length > 3.0 && plan.length < 3.6, "{}", plan.length);
        assert!(plan
            .path
            .iter()
            .all(|q| (q[1] - 1.0).abs() > 0.15 || q[0] < -1.15));
    }

    #[test]
    fn a_reused_field_plans_what_a_fresh_map_plans() {
        // Two maps with the same cells; `a` plans several times (its later
        // plans reuse the cached clearance and field), `fresh` is made
        // again for every plan. Every plan must agree bit for bit, and a
        // new obstacle (a bump, then its removal) must not be missed.
        let wall = |m: &mut AgentMap| {
            for k in 0..=80 {
                let i = m.cell_of([-1.0 + k as f64 * 0.05, 1.0]).unwrap();
                m.set(i, OBSTACLE);
            }
            let start = m.cell_of([0.0, 0.0]).unwrap();
            m.set(start, FREE);
        };
        let params = MapParams {
            half_extent: 5.0,
            ..Default::default()
        };
        let mut a = AgentMap::new(params.clone());
        wall(&mut a);
        let target = a.cell_of([0.0, 2.0]).unwrap();
        let bits = |p: &Plan| {
            let path: Vec<[u64; 2]> = p.path.iter().map(|q| q.map(f64::to_bits)).collect();
            (path, p.length.to_bits())
        };
        let blocked = MapPose {
            a: -0.9,
            b: 0.3,
            theta: 0.0,
        };
        for (k, from) in [
            [0.0, 0.0],
            [0.01, 0.02],
            [-0.3, 0.1],
            [-0.3, 0.1],
            [0.2, -0.4],
        ]
        .into_iter()
        .enumerate()
        {
            if k == 3 {
                a.mark_blocked(blocked); // cells ahead of (−0.9, 0.3) blocked
            }
            if k == 4 {
                assert!(a.clear_bumps());
            }
            let mut fresh = AgentMap::new(params.clone());
            wall(&mut fresh);
            if k == 3 {
                fresh.mark_blocked(blocked);
            }
            let ours = a.plan(from, &[target]).unwrap();
            let theirs = fresh.plan(from, &[target]).unwrap();
            assert_eq!(bits(&ours), bits(&theirs), "plan {k} from {from:?}");
            let f = ours.field.as_ref().unwrap();
            let g = theirs.field.as_ref().unwrap();
            assert_eq!(f.passable, g.passable, "plan {k}");
            assert_eq!(
                f.distance([1.0, 1.5]).to_bits(),
                g.distance([1.0, 1.5]).to_bits()
            );
        }
        // A different target set is a different field.
        let other = a.cell_of([2.0, 2.0]).unwrap();
        let mut fresh = AgentMap::new(params);
        wall(&mut fresh);
        assert_eq!(
            bits(&a.plan([0.0, 0.0], &[other]).unwrap()),
            bits(&fresh.plan([0.0, 0.0], &[other]).unwrap())
        );
    }
}
