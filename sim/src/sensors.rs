//! Pinhole cameras rendered by ray casting: depth (planar, habitat's
//! clipping and normalisation), RGB (texture at the hit), semantic (HM3D
//! instance ids) and the goal mask. Cameras share hits when their
//! resolution, field of view, stride (and resamples) and pose agree.

use crate::raycast::{Hit, PACKET};
use crate::world::SimScene;
use rayon::prelude::*;

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CameraSpec {
    pub width: usize,
    pub height: usize,
    pub hfov_deg: f64,
    /// In the agent frame as habitat gives sensor positions: x right,
    /// y up, z backwards; habitat's ObjectNav sensors sit at [0, 0.88, 0].
    pub position: [f64; 3],
    /// Pixels rendered: every `stride`-th column of every `stride`-th row
    /// (from the top-left); the others are left empty (no hit). The image
    /// keeps its `width` × `height` geometry, so an agent that reads only
    /// those pixels (the classical map reads every second) sees exactly
    /// what a full render gives it, at 1/stride² of the rays.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub stride: usize,
    /// With a stride, also the pixels a nearest-neighbour resample of the
    /// image to each of these (width, height) reads (`nearest_source`):
    /// a trained policy's input, rendered without the rest of the frame.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub resampled_to: Vec<[usize; 2]>,
}

/// The source pixel (column or row) that a nearest-neighbour resample of
/// `from` pixels to `to` reads for output pixel `k`.
#[inline]
pub fn nearest_source(k: usize, from: usize, to: usize) -> usize {
    (((k as f64 + 0.5) * from as f64 / to as f64) as usize).min(from - 1)
}

fn one() -> usize {
    1
}

fn is_one(s: &usize) -> bool {
    *s == 1
}

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DepthSpec {
    pub camera: CameraSpec,
    pub min_depth: f64,
    pub max_depth: f64,
    /// Habitat's `normalize_depth`: (d − min) / (max − min) in [0, 1].
    pub normalize: bool,
}

#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SensorSuite {
    pub depth: Option<DepthSpec>,
    pub rgb: Option<CameraSpec>,
    pub semantic: Option<CameraSpec>,
}

impl SensorSuite {
    /// Habitat's ObjectNav sensors (hfov 79°, 0.88 m, depth 0.5–5 m
    /// normalised) at `width` × `height`.
    pub fn objectnav(width: usize, height: usize, camera_height: f64) -> SensorSuite {
        let camera = CameraSpec {
            width,
            height,
            hfov_deg: 79.0,
            position: [0.0, camera_height, 0.0],
            stride: 1,
            resampled_to: Vec::new(),
        };
        SensorSuite {
            depth: Some(DepthSpec {
                camera: camera.clone(),
                min_depth: 0.5,
                max_depth: 5.0,
                normalize: true,
            }),
            rgb: Some(camera.clone()),
            semantic: Some(camera),
        }
    }

    /// Every camera of the suite (depth's, RGB, semantic).
    pub fn cameras(&self) -> impl Iterator<Item = &CameraSpec> {
        [
            self.depth.as_ref().map(|d| &d.camera),
            self.rgb.as_ref(),
            self.semantic.as_ref(),
        ]
        .into_iter()
        .flatten()
    }

    /// Every camera of the suite, to change.
    pub fn cameras_mut(&mut self) -> impl Iterator<Item = &mut CameraSpec> {
        [
            self.depth.as_mut().map(|d| &mut d.camera),
            self.rgb.as_mut(),
            self.semantic.as_mut(),
        ]
        .into_iter()
        .flatten()
    }

    /// The same cameras rendering every pixel (for whatever reads whole
    /// frames: the semantic noise, recordings).
    pub fn every_pixel(&self) -> SensorSuite {
        let mut s = self.clone();
        for cam in s.cameras_mut() {
            cam.stride = 1;
        }
        s
    }

    /// Whether any camera skips pixels.
    pub fn strided(&self) -> bool {
        self.cameras().any(|c| c.stride > 1)
    }
}

/// A camera pose in the scene: eye and the yaw (about +Y, 0 looking down
/// −Z, positive turning left) and pitch (positive looking up).
#[derive(Clone, Copy, Debug)]
pub struct Pose {
    pub eye: [f64; 3],
    pub yaw: f64,
    pub pitch: f64,
}

impl Pose {
    /// Forward, right and up unit vectors.
    pub fn basis(&self) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        let f = [-sy * cp, sp, -cy * cp];
        let r = [cy, 0.0, -sy];
        let u = [
            r[1] * f[2] - r[2] * f[1],
            r[2] * f[0] - r[0] * f[2],
            r[0] * f[1] - r[1] * f[0],
        ];
        (f, r, u)
    }
}

/// The camera of `spec` on an agent at `position` (on the floor) with `yaw`
/// and head `pitch`.
pub fn camera_pose(spec: &CameraSpec, position: [f64; 3], yaw: f64, pitch: f64) -> Pose {
    let (sy, cy) = yaw.sin_cos();
    let [x, y, z] = spec.position;
    // Agent frame → scene: x right, z back, rotated by yaw about +Y.
    let eye = [
        position[0] + x * cy + z * sy,
        position[1] + y,
        position[2] - x * sy + z * cy,
    ];
    Pose { eye, yaw, pitch }
}

/// A camera's image plane at forward distance 1: where a pixel's centre
/// lies, right and up of the optical axis. The sensors' rays and the
/// agent map's projection of depth both start here.
#[derive(Clone, Copy, Debug)]
pub struct ImagePlane {
    tan_half: f64,
    width: f64,
    height: f64,
}

impl ImagePlane {
    pub fn new(spec: &CameraSpec) -> ImagePlane {
        ImagePlane {
            tan_half: (spec.hfov_deg.to_radians() / 2.0).tan(),
            width: spec.width as f64,
            height: spec.height as f64,
        }
    }

    /// Right of the axis for column `i`.
    #[inline(always)]
    pub fn x(&self, i: usize) -> f64 {
        (2.0 * (i as f64 + 0.5) / self.width - 1.0) * self.tan_half
    }

    /// Up from the axis for row `j` (from the top); pixels are square.
    #[inline(always)]
    pub fn y(&self, j: usize) -> f64 {
        (1.0 - 2.0 * (j as f64 + 0.5) / self.height) * self.tan_half * self.height / self.width
    }
}

/// One camera's ray directions, scaled so that the forward component is
/// 1 (the hit distance along them is the planar depth habitat reports);
/// the pose's basis and the field of view are worked out once per image.
pub struct CameraRays {
    basis: ([f64; 3], [f64; 3], [f64; 3]),
    plane: ImagePlane,
}

impl CameraRays {
    pub fn new(spec: &CameraSpec, pose: &Pose) -> CameraRays {
        CameraRays {
            basis: pose.basis(),
            plane: ImagePlane::new(spec),
        }
    }

    /// The ray through the centre of pixel (`i`, `j`), `j` from the top.
    #[inline(always)]
    pub fn ray(&self, i: usize, j: usize) -> [f32; 3] {
        let (f, r, u) = self.basis;
        let (x, y) = (self.plane.x(i), self.plane.y(j));
        [0, 1, 2].map(|k| (f[k] + x * r[k] + y * u[k]) as f32)
    }
}

/// A packet's tile of pixels (`TILE_WIDTH` × `TILE_HEIGHT` = `PACKET`):
/// rows of four are what keeps the packet's rays close on the 1 M-triangle
/// scenes, where eight rays per packet beat sixteen (BENCHMARKS.md).
pub const TILE_WIDTH: usize = 4;
pub const TILE_HEIGHT: usize = PACKET / TILE_WIDTH;

/// Hits of every pixel, row by row from the top-left, cast in tiles (one
/// ray packet each) over the pixels the camera's stride renders; the
/// others stay `None`.
pub fn render_hits(scene: &SimScene, spec: &CameraSpec, pose: &Pose) -> Vec<Option<Hit>> {
    let eye = pose.eye.map(|v| v as f32);
    let camera = CameraRays::new(spec, pose);
    let (w, h) = (spec.width, spec.height);
    let s = spec.stride.max(1);
    // The rendered pixels as a (sw × sh) grid of full-image pixels.
    let (sw, sh) = (w.div_ceil(s), h.div_ceil(s));
    let mut out = vec![None; w * h];
    let band_rows = TILE_HEIGHT * s;
    let tile_rows = |(tj, band): (usize, &mut [Option<Hit>])| {
        let mut dirs = Vec::with_capacity(PACKET);
        let mut at = Vec::with_capacity(PACKET);
        for ti in 0..sw.div_ceil(TILE_WIDTH) {
            dirs.clear();
            at.clear();
            for dj in 0..TILE_HEIGHT {
                for di in 0..TILE_WIDTH {
                    let (si, sj) = (ti * TILE_WIDTH + di, tj * TILE_HEIGHT + dj);
                    if si < sw && sj < sh {
                        let (i, j) = (si * s, sj * s);
                        dirs.push(camera.ray(i, j));
                        at.push((j - tj * band_rows) * w + i);
                    }
                }
            }
            let hits = scene.bvh.cast_packet(eye, &dirs, f32::INFINITY);
            for (k, &p) in at.iter().enumerate() {
                band[p] = hits[k];
            }
        }
    };
    // Small images: one thread (environments are the parallel unit).
    if sw * sh >= 64 * 1024 {
        out.par_chunks_mut(band_rows * w)
            .enumerate()
            .for_each(tile_rows);
    } else {
        out.chunks_mut(band_rows * w)
            .enumerate()
            .for_each(tile_rows);
    }
    if s > 1 && !spec.resampled_to.is_empty() {
        // The resamples' pixels off the stride's grid, row by row, a
        // packet at a time (neighbours in a row stay close).
        let mut extra = vec![false; w * h];
        for &[tw, th] in &spec.resampled_to {
            for j in (0..th).map(|j| nearest_source(j, h, th)) {
                for i in (0..tw).map(|i| nearest_source(i, w, tw)) {
                    extra[j * w + i] |= i % s != 0 || j % s != 0;
                }
            }
        }
        let pixels: Vec<usize> = (0..w * h).filter(|&p| extra[p]).collect();
        let mut dirs = Vec::with_capacity(PACKET);
        for packet in pixels.chunks(PACKET) {
            dirs.clear();
            dirs.extend(packet.iter().map(|&p| camera.ray(p % w, p / w)));
            let hits = scene.bvh.cast_packet(eye, &dirs, f32::INFINITY);
            for (k, &p) in packet.iter().enumerate() {
                out[p] = hits[k];
            }
        }
    }
    out
}

/// Habitat's depth: 0 where nothing is hit, clipped to [min, max], then
/// normalised when asked.
pub fn depth_from(spec: &DepthSpec, hits: &[Option<Hit>]) -> Vec<f32> {
    hits.iter()
        .map(|h| habitat_depth(spec, h.map_or(0.0, |h| h.t)))
        .collect()
}

/// What the depth camera of `spec` reports for `metres` (0: nothing hit):
/// clipped to [min, max], then normalised when asked.
#[inline]
pub fn habitat_depth(spec: &DepthSpec, metres: f32) -> f32 {
    let (lo, hi) = (spec.min_depth as f32, spec.max_depth as f32);
    let d = metres.clamp(lo, hi);
    if spec.normalize {
        (d - lo) / (hi - lo)
    } else {
        d
    }
}

pub fn rgb_from(scene: &SimScene, hits: &[Option<Hit>]) -> Vec<[u8; 3]> {
    hits.iter()
        .map(|h| h.as_ref().map_or([0, 0, 0], |h| scene.color_at(h)))
        .collect()
}

pub fn semantic_from(scene: &SimScene, hits: &[Option<Hit>]) -> Vec<u32> {
    hits.iter()
        .map(|h| h.map_or(0, |h| scene.instance[h.triangle as usize]))
        .collect()
}

/// Pixels showing an object of `category`.
pub fn goal_mask(scene: &SimScene, semantic: &[u32], category: &str) -> Vec<bool> {
    semantic
        .iter()
        .map(|&id| {
            id != 0
                && scene
                    .objects
                    .get(&id)
                    .is_some_and(|o| o.category == category)
        })
        .collect()
}

/// One time step's observations.
#[derive(Clone, Debug, Default)]
pub struct Observation {
    pub depth: Option<Vec<f32>>,
    pub rgb: Option<Vec<[u8; 3]>>,
    pub semantic: Option<Vec<u32>>,
    pub goal_mask: Option<Vec<bool>>,
    /// Habitat's `gps` (forward, right of the start, metres).
    pub gps: [f32; 2],
    /// Habitat's `compass` (radians, positive after turning left).
    pub compass: f32,
    /// Habitat's `objectgoal`: the task category id.
    pub objectgoal: u32,
}

/// Renders what `suite` asks for from one agent pose.
pub fn observe(
    scene: &SimScene,
    suite: &SensorSuite,
    position: [f64; 3],
    yaw: f64,
    pitch: f64,
    category: &str,
) -> Observation {
    let mut obs = Observation::default();
    let mut cache: Vec<(CameraSpec, Vec<Option<Hit>>)> = Vec::new();
    let mut hits_for = |spec: &CameraSpec| -> usize {
        if let Some(k) = cache.iter().position(|(s, _)| s == spec) {
            return k;
        }
        let pose = camera_pose(spec, position, yaw, pitch);
        cache.push((spec.clone(), render_hits(scene, spec, &pose)));
        cache.len() - 1
    };
    let depth_k = suite.depth.as_ref().map(|d| hits_for(&d.camera));
    let rgb_k = suite.rgb.as_ref().map(&mut hits_for);
    let sem_k = suite.semantic.as_ref().map(&mut hits_for);
    if let (Some(d), Some(k)) = (&suite.depth, depth_k) {
        obs.depth = Some(depth_from(d, &cache[k].1));
    }
    if let Some(k) = rgb_k {
        obs.rgb = Some(rgb_from(scene, &cache[k].1));
    }
    if let Some(k) = sem_k {
        let sem = semantic_from(scene, &cache[k].1);
        obs.goal_mask = Some(goal_mask(scene, &sem, category));
        obs.semantic = Some(sem);
    }
    obs
}
