//! The data-preparation module's segmenter (the paper's Φ_semantic, SOLOv2
//! there): a small encoder–decoder that labels every pixel of an RGB frame
//! with one of the 21 ObjectNav categories or background
//! (`sim::segment::CLASSES`), trained by `hlpo train segmenter` on frames
//! our simulator renders along the oracle's paths on training buildings,
//! labelled by the semantic camera, with brightness, colour, noise and blur
//! augmentation so it does not learn the virtual buildings' exact flat
//! colours. At evaluation it is a `sim::segment::Segmenter`: the goal mask
//! of `hlpo eval --semantic learned`.
//!
//! A run folder holds `config.json`, `model.bpk`, `metrics.jsonl` (one row
//! per epoch: training loss, held-out per-class IoU, goal-mask precision
//! and recall), `scores.json` (the last row) and `curves.png`. Same frames,
//! configuration and seed ⇒ the same bytes (the augmentation and the order
//! are drawn from keyed generators; burn's initialiser is seeded once).

use crate::flat;
use crate::plain_unet::{PlainConv, PlainLevel, PlainNorm, PlainUNet, Planes};
use crate::ppo::{clip_global_norm, AdamW};
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, PaddingConfig2d};
use burn::tensor::activation::{log_softmax, relu};
use burn::tensor::{Device, Int, Tensor, TensorData};
use scene::rng::SplitMix64;
use sim::env::{Action, Env, SimConfig};
use sim::prepare::Task;
use sim::segment::CLASSES;
use sim::sensors::{CameraSpec, DepthSpec, SensorSuite};
use std::path::Path;
use std::sync::Arc;

/// The network's shape and how it is trained.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SegmenterConfig {
    /// The RGB frame it reads (both divisible by 4: two stride-2 levels).
    pub width: usize,
    pub height: usize,
    pub hfov_deg: f64,
    /// The first level's channels; the next two have 2× and 4×.
    pub base_channels: usize,
    /// The decoder's convolutions: 3 (× 3) or 1 (× 1, a third of the
    /// network's multiply-adds; the encoder's 3 × 3 and the skips carry
    /// the spatial detail).
    #[serde(default = "three")]
    pub decoder_kernel: usize,
    /// Frames: one every `frame_every` steps of the oracle's path from each
    /// episode's start, at most `frames_per_episode`.
    pub frame_every: usize,
    pub frames_per_episode: usize,
    pub epochs: usize,
    pub batch: usize,
    /// AdamW's rate, falling linearly to 0 over the run.
    pub lr: f32,
    pub weight_decay: f32,
    pub max_grad_norm: f32,
    pub augment: Augment,
    pub seed: u64,
}

/// Per-frame photometric augmentation (training frames only).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Augment {
    /// A frame's brightness is scaled by 1 ± this (uniform).
    pub brightness: f32,
    /// Each channel's gain by 1 ± this.
    pub colour: f32,
    /// Gaussian noise on every value (σ, in [0, 1] units).
    pub noise: f32,
    /// Probability of a 3 × 3 box blur.
    pub blur: f64,
}

impl Default for SegmenterConfig {
    fn default() -> Self {
        SegmenterConfig {
            width: 64,
            height: 48,
            hfov_deg: 79.0,
            base_channels: 8,
            decoder_kernel: 3,
            frame_every: 8,
            frames_per_episode: 15,
            epochs: 8,
            batch: 32,
            lr: 5e-3,
            weight_decay: 1e-4,
            max_grad_norm: 1.0,
            augment: Augment {
                brightness: 0.3,
                colour: 0.1,
                noise: 0.03,
                blur: 0.5,
            },
            seed: 0,
        }
    }
}

fn three() -> usize {
    3
}

impl SegmenterConfig {
    pub fn check(&self) -> Result<(), String> {
        if self.width == 0
            || self.height == 0
            || !self.width.is_multiple_of(4)
            || !self.height.is_multiple_of(4)
        {
            return Err(format!(
                "segmenter frame {} × {}: both sides must be positive multiples of 4",
                self.width, self.height
            ));
        }
        if self.width > 4096 || self.height > 4096 {
            return Err(format!(
                "segmenter frame {} × {}: at most 4096 a side",
                self.width, self.height
            ));
        }
        if !(4..=256).contains(&self.base_channels) || !self.base_channels.is_multiple_of(4) {
            return Err(format!(
                "segmenter base channels {}: a multiple of 4 from 4 to 256 (group norm of 4 groups)",
                self.base_channels
            ));
        }
        if self.decoder_kernel != 1 && self.decoder_kernel != 3 {
            return Err(format!(
                "segmenter decoder kernel {}: 1 or 3",
                self.decoder_kernel
            ));
        }
        if self.frame_every == 0 || self.frames_per_episode == 0 || self.batch == 0 {
            return Err("segmenter frame spacing, frames per episode and batch must be ≥ 1".into());
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(format!("segmenter learning rate {}: must be > 0", self.lr));
        }
        Ok(())
    }

    /// The camera its frames come from (habitat's ObjectNav camera pose).
    pub fn camera(&self, camera_height: f64) -> CameraSpec {
        CameraSpec {
            width: self.width,
            height: self.height,
            hfov_deg: self.hfov_deg,
            position: [0.0, camera_height, 0.0],
            stride: 1,
            resampled_to: Vec::new(),
        }
    }

    pub fn init(&self, device: &Device) -> SegNet {
        self.init_with_head(device, CLASSES)
    }

    /// The same U-Net with `outputs` channels out of its head (the depth
    /// network's is one).
    pub fn init_with_head(&self, device: &Device, outputs: usize) -> SegNet {
        let b = self.base_channels;
        let conv = |cin: usize, cout: usize, k: usize, stride: usize, bias: bool| {
            Conv2dConfig::new([cin, cout], [k, k])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(k / 2, k / 2, k / 2, k / 2))
                .with_bias(bias)
                .init(device)
        };
        let norm = |c: usize| GroupNormConfig::new(4, c).init(device);
        let level_k = |cin: usize, cout: usize, k: usize, stride: usize| ConvNorm {
            conv: conv(cin, cout, k, stride, false),
            norm: norm(cout),
        };
        let level = |cin: usize, cout: usize, stride: usize| level_k(cin, cout, 3, stride);
        let k = self.decoder_kernel;
        SegNet {
            enc1: level(3, b, 1),
            enc2: level(b, 2 * b, 2),
            enc3: level(2 * b, 4 * b, 2),
            middle: level(4 * b, 4 * b, 1),
            dec2: level_k(6 * b, 2 * b, k, 1),
            dec1: level_k(3 * b, b, k, 1),
            head: conv(b, outputs, 1, 1, true),
        }
    }
}

#[derive(Module, Debug)]
pub struct ConvNorm {
    conv: Conv2d,
    norm: GroupNorm,
}

impl ConvNorm {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        relu(self.norm.forward(self.conv.forward(x)))
    }
}

/// A U-Net of three levels: 3 × 3 convolutions with group norm, stride-2
/// downsampling, nearest upsampling with skip connections, a 1 × 1 head.
#[derive(Module, Debug)]
pub struct SegNet {
    enc1: ConvNorm,
    enc2: ConvNorm,
    enc3: ConvNorm,
    middle: ConvNorm,
    dec2: ConvNorm,
    dec1: ConvNorm,
    head: Conv2d,
}

/// Nearest-neighbour upsampling by 2 (reshapes and a broadcast: autodiff
/// through it is a sum).
fn up2(x: Tensor<4>) -> Tensor<4> {
    let [n, c, h, w] = x.dims();
    x.reshape([n, c, h, 1, w, 1])
        .expand([n, c, h, 2, w, 2])
        .reshape([n, c, 2 * h, 2 * w])
}

impl SegNet {
    /// `[n, 3, h, w]` normalised RGB → `[n, outputs, h, w]` (the
    /// segmenter's logits of its `CLASSES`).
    pub fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let e1 = self.enc1.forward(x);
        let e2 = self.enc2.forward(e1.clone());
        let e3 = self.enc3.forward(e2.clone());
        let m = self.middle.forward(e3);
        let d2 = self.dec2.forward(Tensor::cat(vec![up2(m), e2], 1));
        let d1 = self.dec1.forward(Tensor::cat(vec![up2(d2), e1], 1));
        self.head.forward(d1)
    }
}

/// Labelled frames: RGB bytes, a class and a depth per pixel, frame-major.
#[derive(Clone, Debug, Default)]
pub struct FrameSet {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[u8; 3]>,
    pub labels: Vec<u8>,
    /// Planar depth in metres (the depth camera's, unclipped); 0 where
    /// the ray hits nothing.
    pub depth: Vec<f32>,
    /// Per frame: its episode's goal class (`None` outside the 21).
    pub goals: Vec<Option<u8>>,
}

impl FrameSet {
    pub fn len(&self) -> usize {
        self.goals.len()
    }
    pub fn is_empty(&self) -> bool {
        self.goals.is_empty()
    }
    pub(crate) fn pixels(&self) -> usize {
        self.width * self.height
    }
}

/// Frames along the oracle's path of every task (in task order; each
/// episode's own frames in step order), labelled by the semantic camera
/// and the depth camera (both share the RGB camera's rays).
pub fn render_frames(tasks: &[Task], cfg: &SegmenterConfig) -> FrameSet {
    use rayon::prelude::*;
    let per_task: Vec<FrameSet> = tasks.par_iter().map(|t| episode_frames(t, cfg)).collect();
    let mut all = FrameSet {
        width: cfg.width,
        height: cfg.height,
        ..FrameSet::default()
    };
    for f in per_task {
        all.rgb.extend(f.rgb);
        all.labels.extend(f.labels);
        all.depth.extend(f.depth);
        all.goals.extend(f.goals);
    }
    all
}

fn episode_frames(t: &Task, cfg: &SegmenterConfig) -> FrameSet {
    let camera = cfg.camera(t.scene.agent.camera_height);
    let config = Arc::new(SimConfig {
        sensors: SensorSuite {
            depth: Some(DepthSpec {
                camera: camera.clone(),
                min_depth: 0.0,
                max_depth: f64::INFINITY,
                normalize: false,
            }),
            rgb: Some(camera.clone()),
            semantic: Some(camera),
        },
        ..SimConfig::default()
    });
    let mut out = FrameSet {
        width: cfg.width,
        height: cfg.height,
        ..FrameSet::default()
    };
    let Ok(mut env) = Env::new(
        t.scene.clone(),
        config,
        t.episode.clone(),
        t.goal.clone(),
        t.category_id,
    ) else {
        // `prepare` has already left out (and counted) episodes that
        // cannot start.
        return out;
    };
    let goal = sim::segment::class_of(&t.episode.object_category);
    loop {
        let last = env.done;
        if env.steps % cfg.frame_every == 0 || last {
            let obs = env.observe();
            let (Some(rgb), Some(sem), Some(depth)) = (obs.rgb, obs.semantic, obs.depth) else {
                break;
            };
            out.labels.extend(sem.iter().map(|&id| {
                t.scene
                    .objects
                    .get(&id)
                    .and_then(|o| sim::segment::class_of(&o.category))
                    .unwrap_or(0)
            }));
            out.rgb.extend(rgb);
            out.depth.extend(depth);
            out.goals.push(goal);
            if out.len() >= cfg.frames_per_episode {
                break;
            }
        }
        if last {
            break;
        }
        let a = agents::classical::oracle_action(&env);
        env.step(a);
        if a == Action::Stop {
            env.done = true;
        }
    }
    out
}

/// A frame's channels as planes `[3][n]`: value / 255 · `bright` · the
/// channel's `gain` (in that order: the augmentation's bits).
fn unit_planes(rgb: &[[u8; 3]], bright: f32, gain: [f32; 3]) -> Vec<f32> {
    let n = rgb.len();
    let mut v = vec![0.0f32; 3 * n];
    for (k, p) in rgb.iter().enumerate() {
        for c in 0..3 {
            v[c * n + k] = p[c] as f32 / 255.0 * bright * gain[c];
        }
    }
    v
}

/// A frame as the network reads it: `[3, h, w]` in [−0.5, 0.5].
pub(crate) fn normalised(rgb: &[[u8; 3]], w: usize, h: usize) -> Planes {
    let mut v = unit_planes(rgb, 1.0, [1.0; 3]);
    for x in v.iter_mut() {
        *x -= 0.5;
    }
    Planes { c: 3, h, w, v }
}

/// `normalised` with the augmentation drawn from `rng`.
pub(crate) fn augmented(
    rgb: &[[u8; 3]],
    w: usize,
    h: usize,
    a: &Augment,
    rng: &mut SplitMix64,
) -> Vec<f32> {
    let n = w * h;
    let uniform = |rng: &mut SplitMix64, r: f32| 1.0 + r * (2.0 * rng.f64() as f32 - 1.0);
    let bright = uniform(rng, a.brightness);
    let gains = [
        uniform(rng, a.colour),
        uniform(rng, a.colour),
        uniform(rng, a.colour),
    ];
    let blur = rng.f64() < a.blur;
    let mut v = unit_planes(rgb, bright, gains);
    if blur {
        let src = v.clone();
        for c in 0..3 {
            for j in 0..h {
                for i in 0..w {
                    let (mut s, mut m) = (0.0f32, 0.0f32);
                    for dj in j.saturating_sub(1)..=(j + 1).min(h - 1) {
                        for di in i.saturating_sub(1)..=(i + 1).min(w - 1) {
                            s += src[c * n + dj * w + di];
                            m += 1.0;
                        }
                    }
                    v[c * n + j * w + i] = s / m;
                }
            }
        }
    }
    for x in v.iter_mut() {
        *x = (*x + a.noise * scene::rng::hash_normal(rng.next_u64()) as f32).clamp(0.0, 1.0) - 0.5;
    }
    v
}

/// Per-class loss weights from the training labels' frequencies:
/// sqrt(most common / this), at most 10; 0 for classes never seen.
pub fn class_weights(labels: &[u8]) -> Vec<f32> {
    let mut count = [0u64; CLASSES];
    for &l in labels {
        count[l as usize] += 1;
    }
    let most = count.iter().copied().max().unwrap_or(0).max(1) as f64;
    count
        .iter()
        .map(|&c| {
            if c == 0 {
                0.0
            } else {
                (most / c as f64).sqrt().min(10.0) as f32
            }
        })
        .collect()
}

/// Held-out figures of a segmenter.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Scores {
    pub frames: usize,
    pub pixel_accuracy: f64,
    /// IoU per class over all frames' pixels (`null` where the class is in
    /// neither the labels nor the predictions), background first.
    pub iou: Vec<Option<f64>>,
    /// The mean of `iou` over the goal categories that occur in the labels.
    pub mean_iou: f64,
    /// The goal mask (pixels of the frame's episode goal): precision and
    /// recall over all frames' pixels.
    pub goal_precision: f64,
    pub goal_recall: f64,
    /// Frames where the goal is in view (≥ `DETECT_PX` labelled pixels)
    /// and where the goal mask has ≥ `DETECT_PX` pixels: of the first, the
    /// share detected; of the second, the share with the goal in view.
    pub goal_frames: usize,
    pub detection_recall: f64,
    pub detection_precision: f64,
}

/// Pixels that make a goal "in view" for the detection rates (the
/// classical map takes a goal from a single pixel).
pub const DETECT_PX: usize = 1;

/// `predicted` against `frames`' labels.
pub fn score(frames: &FrameSet, predicted: &[u8]) -> Scores {
    let px = frames.pixels();
    let mut inter = [0u64; CLASSES];
    let mut in_label = [0u64; CLASSES];
    let mut in_pred = [0u64; CLASSES];
    let mut right = 0u64;
    let (mut tp, mut fp, mut fneg) = (0u64, 0u64, 0u64);
    let (mut seen, mut detected, mut flagged) = (0usize, 0usize, 0usize);
    assert_eq!(
        predicted.len(),
        frames.labels.len(),
        "a class per labelled pixel"
    );
    let per_frame = frames.labels.chunks(px).zip(predicted.chunks(px));
    for (&goal, (labels, classes)) in frames.goals.iter().zip(per_frame) {
        let (mut g_label, mut g_pred) = (0usize, 0usize);
        for (&l, &p) in labels.iter().zip(classes) {
            in_label[l as usize] += 1;
            in_pred[p as usize] += 1;
            if l == p {
                inter[l as usize] += 1;
                right += 1;
            }
            let (gl, gp) = (Some(l) == goal, Some(p) == goal);
            g_label += gl as usize;
            g_pred += gp as usize;
            tp += (gl && gp) as u64;
            fp += (!gl && gp) as u64;
            fneg += (gl && !gp) as u64;
        }
        let (visible, shown) = (g_label >= DETECT_PX, g_pred >= DETECT_PX);
        seen += visible as usize;
        detected += (visible && shown) as usize;
        flagged += shown as usize;
    }
    let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let iou: Vec<Option<f64>> = (0..CLASSES)
        .map(|c| {
            let union = in_label[c] + in_pred[c] - inter[c];
            (union > 0).then(|| inter[c] as f64 / union as f64)
        })
        .collect();
    let goal_ious: Vec<f64> = (1..CLASSES)
        .filter(|&c| in_label[c] > 0)
        .filter_map(|c| iou[c])
        .collect();
    Scores {
        frames: frames.len(),
        pixel_accuracy: ratio(right, frames.labels.len() as u64),
        mean_iou: if goal_ious.is_empty() {
            0.0
        } else {
            goal_ious.iter().sum::<f64>() / goal_ious.len() as f64
        },
        iou,
        goal_precision: ratio(tp, tp + fp),
        goal_recall: ratio(tp, tp + fneg),
        goal_frames: seen,
        detection_recall: ratio(detected as u64, seen as u64),
        detection_precision: ratio(detected as u64, flagged as u64),
    }
}

/// The class of every pixel of `rgb` (frames of `w × h`), frame by frame
/// through the plain forward pass evaluation runs (goal classes below
/// `min_p`: background).
fn classify_frames(net: &PlainUNet, rgb: &[[u8; 3]], w: usize, h: usize, min_p: f32) -> Vec<u8> {
    use rayon::prelude::*;
    let px = w * h;
    let per_frame: Vec<Vec<u8>> = rgb
        .par_chunks(px)
        .map(|f| net.confident_classes(normalised(f, w, h), min_p))
        .collect();
    per_frame.concat()
}

/// A tensor's values (`f32` parameters).
fn values<const D: usize>(t: &burn::module::Param<Tensor<D>>) -> Vec<f32> {
    flat::floats(t.val().into_data())
}

fn plain_conv(c: &Conv2d) -> PlainConv {
    let [cout, cin, k, _] = c.weight.val().dims();
    PlainConv {
        cin,
        cout,
        k,
        stride: c.stride[0],
        weight: values(&c.weight),
        bias: c.bias.as_ref().map_or(vec![0.0; cout], values),
    }
}

fn plain_level(l: &ConvNorm) -> PlainLevel {
    PlainLevel {
        conv: plain_conv(&l.conv),
        norm: PlainNorm {
            groups: l.norm.num_groups,
            epsilon: l.norm.epsilon,
            gamma: l
                .norm
                .gamma
                .as_ref()
                .map(values)
                .expect("affine group norm"),
            beta: l.norm.beta.as_ref().map(values).expect("affine group norm"),
        },
    }
}

impl SegNet {
    /// The same network as plain layers (its weights copied).
    pub fn plain(&self) -> PlainUNet {
        PlainUNet {
            enc1: plain_level(&self.enc1),
            enc2: plain_level(&self.enc2),
            enc3: plain_level(&self.enc3),
            middle: plain_level(&self.middle),
            dec2: plain_level(&self.dec2),
            dec1: plain_level(&self.dec1),
            head: plain_conv(&self.head),
        }
    }
}

/// One row of `metrics.jsonl`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpochRow {
    pub epoch: usize,
    /// Training frames seen so far (augmented).
    pub frames_seen: u64,
    /// Mean weighted cross-entropy over the epoch's batches.
    pub loss: f64,
    pub held_out: Scores,
}

/// What a run folder's `config.json` records.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SegmenterRun {
    pub segmenter: SegmenterConfig,
    pub train_frames: usize,
    pub held_out_frames: usize,
    pub class_weights: Vec<f32>,
    /// The categories behind classes 1…: `scene::vocab::OBJECTNAV_CATEGORIES`.
    pub classes: Vec<String>,
}

impl SegmenterRun {
    /// A run's `config.json`, checked: settings the network can be built
    /// from, and classes that are the 21 ObjectNav categories in order.
    pub fn parse(bytes: &[u8]) -> Result<SegmenterRun, String> {
        let run: SegmenterRun = serde_json::from_slice(bytes)
            .map_err(|e| format!("not a segmenter run's config: {e}"))?;
        run.segmenter.check()?;
        let expected: Vec<String> = scene::vocab::OBJECTNAV_CATEGORIES
            .iter()
            .map(|(c, _)| c.to_string())
            .collect();
        if run.classes != expected {
            return Err(
                "its classes are not the 21 ObjectNav categories in habitat's order".into(),
            );
        }
        if run.class_weights.len() != CLASSES || run.class_weights.iter().any(|w| !w.is_finite()) {
            return Err(format!("class_weights: {CLASSES} finite numbers expected"));
        }
        Ok(run)
    }
}

/// Trains on `train`, scoring `held_out` after every epoch, into `out`
/// (created; refused if it holds a run). `progress` gets each epoch's row.
pub fn train(
    cfg: &SegmenterConfig,
    train: &FrameSet,
    held_out: &FrameSet,
    device: &Device,
    out: &Path,
    progress: &mut dyn FnMut(&EpochRow),
) -> Result<Vec<EpochRow>, String> {
    cfg.check()?;
    check_run_inputs(train, held_out, out)?;
    let px = cfg.width * cfg.height;
    let weights = class_weights(&train.labels);
    let mut rows = Vec::new();
    let model = fit(
        cfg,
        CLASSES,
        train,
        device,
        &mut |net_out, batch, ad| {
            let rows_n = batch.len() * px;
            let mut labels = Vec::with_capacity(rows_n);
            let mut pixel_weights = Vec::with_capacity(rows_n);
            for &f in batch {
                for &l in &train.labels[f * px..(f + 1) * px] {
                    labels.push(l as i64);
                    pixel_weights.push(weights[l as usize]);
                }
            }
            let weight_sum: f32 = pixel_weights.iter().sum();
            let logits = net_out.permute([0, 2, 3, 1]).reshape([rows_n, CLASSES]);
            let target = Tensor::<2, Int>::from_data(TensorData::new(labels, [rows_n, 1]), ad);
            let pw = Tensor::<1>::from_data(TensorData::new(pixel_weights, [rows_n]), ad);
            let nll = log_softmax(logits, 1)
                .gather(1, target)
                .reshape([rows_n])
                .neg();
            (nll * pw).sum().div_scalar(weight_sum.max(1e-6))
        },
        &mut |epoch, frames_seen, loss, model| {
            let predicted =
                classify_frames(&model.plain(), &held_out.rgb, cfg.width, cfg.height, 0.0);
            let row = EpochRow {
                epoch,
                frames_seen,
                loss,
                held_out: score(held_out, &predicted),
            };
            progress(&row);
            rows.push(row);
        },
    );
    let run = SegmenterRun {
        segmenter: cfg.clone(),
        train_frames: train.len(),
        held_out_frames: held_out.len(),
        class_weights: weights,
        classes: scene::vocab::OBJECTNAV_CATEGORIES
            .iter()
            .map(|(c, _)| c.to_string())
            .collect(),
    };
    let series = [
        (
            "TRAINING LOSS",
            rows.iter().map(|r| r.loss).collect(),
            [200, 40, 40],
        ),
        (
            "HELD-OUT MEAN IOU",
            rows.iter().map(|r| r.held_out.mean_iou).collect(),
            [40, 90, 200],
        ),
        (
            "HELD-OUT GOAL RECALL",
            rows.iter().map(|r| r.held_out.goal_recall).collect(),
            [40, 150, 60],
        ),
    ];
    let frames_seen: Vec<u64> = rows.iter().map(|r| r.frames_seen).collect();
    write_run_folder(
        out,
        &pretty(&run),
        &rows,
        rows.last().map(|r| &r.held_out),
        &frames_seen,
        &series,
        &model,
    )?;
    Ok(rows)
}

/// What every trainer here refuses before it starts: no frames, or an
/// `out` that already holds a run.
pub(crate) fn check_run_inputs(
    train: &FrameSet,
    held_out: &FrameSet,
    out: &Path,
) -> Result<(), String> {
    if train.is_empty() || held_out.is_empty() {
        return Err(format!(
            "no frames to {} on (training {}, held-out {}): the datasets' episodes gave none",
            if train.is_empty() { "train" } else { "score" },
            train.len(),
            held_out.len()
        ));
    }
    if out.join("model.bpk").exists() {
        return Err(format!(
            "{}: already holds a run (model.bpk); choose another --out",
            out.display()
        ));
    }
    Ok(())
}

/// The U-Net of `cfg` with `outputs` head channels, trained on `train`'s
/// augmented frames: `cfg.epochs` passes in a keyed order, `cfg.batch`
/// frames a step, AdamW at a rate falling linearly to 0, the gradient's
/// norm clipped. `batch_loss` turns the network's `[n, outputs, h, w]`
/// output on a batch (the frames' indices) into the loss; `epoch_done`
/// gets (epoch, frames seen, mean loss, the network) after every pass.
pub(crate) fn fit(
    cfg: &SegmenterConfig,
    outputs: usize,
    train: &FrameSet,
    device: &Device,
    batch_loss: &mut dyn FnMut(Tensor<4>, &[usize], &Device) -> Tensor<1>,
    epoch_done: &mut dyn FnMut(usize, u64, f64, &SegNet),
) -> SegNet {
    let (w, h, px) = (cfg.width, cfg.height, cfg.width * cfg.height);
    let ad = device.clone().autodiff();
    let mut model = crate::train::seeded_init(&ad, cfg.seed, || cfg.init_with_head(&ad, outputs));
    let mut params = flat::params(&model);
    let mut opt = AdamW::new(params.len(), 1e-8, cfg.weight_decay);
    let batches_per_epoch = train.len().div_ceil(cfg.batch);
    let total = (batches_per_epoch * cfg.epochs).max(1);
    let mut seen = 0u64;
    let mut done = 0usize;
    for epoch in 1..=cfg.epochs {
        let order = SplitMix64::keyed(cfg.seed, &format!("segmenter-epoch-{epoch}"))
            .permutation(train.len());
        let mut loss_sum = 0.0f64;
        for batch in order.chunks(cfg.batch) {
            let mut input = Vec::with_capacity(batch.len() * 3 * px);
            for &f in batch {
                let mut frng = SplitMix64::keyed(cfg.seed, &format!("augment-{epoch}-{f}"));
                input.extend(augmented(
                    &train.rgb[f * px..(f + 1) * px],
                    w,
                    h,
                    &cfg.augment,
                    &mut frng,
                ));
            }
            // burn-autodiff's graph registry (see `train::autodiff_lock`).
            let _guard = crate::train::autodiff_lock();
            let x = Tensor::from_data(TensorData::new(input, [batch.len(), 3, h, w]), &ad);
            let loss = batch_loss(model.forward(x), batch, &ad);
            let value = flat::floats(loss.clone().into_data())[0] as f64;
            let grads = loss.backward();
            let mut g = flat::grads(&model, &grads);
            clip_global_norm(&mut g, cfg.max_grad_norm);
            let lr = cfg.lr * (1.0 - done as f32 / total as f32);
            opt.update(&mut params, &g, lr);
            model = flat::load(model, &params);
            done += 1;
            seen += batch.len() as u64;
            loss_sum += value;
        }
        epoch_done(
            epoch,
            seen,
            loss_sum / batches_per_epoch as f64,
            &model.valid(),
        );
    }
    model.valid()
}

pub(crate) fn file_err(p: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", p.display())
}

/// A run folder (`config.json`, `metrics.jsonl` of `rows`, `scores.json`
/// of the last held-out scores, `curves.png` of `series` against frames
/// seen, `model.bpk`), written beside `out` and renamed into place.
pub(crate) fn write_run_folder<R: serde::Serialize, S: serde::Serialize>(
    out: &Path,
    config_json: &str,
    rows: &[R],
    last_scores: Option<&S>,
    frames_seen: &[u64],
    series: &[(&str, Vec<f64>, [u8; 3])],
    model: &SegNet,
) -> Result<(), String> {
    let name = out
        .file_name()
        .ok_or_else(|| file_err(out, "not a folder name"))?
        .to_string_lossy();
    let tmp = out.with_file_name(format!(".{name}.tmp"));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).map_err(|e| file_err(&tmp, e))?;
    let write = |name: &str, bytes: &[u8]| {
        let p = tmp.join(name);
        std::fs::write(&p, bytes).map_err(|e| file_err(&p, e))
    };
    write("config.json", config_json.as_bytes())?;
    let mut lines = String::new();
    for r in rows {
        lines += &serde_json::to_string(r).map_err(|e| e.to_string())?;
        lines.push('\n');
    }
    write("metrics.jsonl", lines.as_bytes())?;
    if let Some(last) = last_scores {
        write("scores.json", pretty(last).as_bytes())?;
    }
    let curves = crate::curves::render_series(frames_seen, "TRAINING FRAMES", series);
    write("curves.png", &scene::draw::png_bytes(&curves))?;
    model
        .clone()
        .save_file(tmp.join("model.bpk"))
        .map_err(|e| file_err(&tmp.join("model.bpk"), format!("{e:?}")))?;
    // An empty --out made beforehand is replaced; one holding a run was
    // refused before training.
    let _ = std::fs::remove_dir(out);
    std::fs::rename(&tmp, out).map_err(|e| file_err(out, e))
}

/// Pretty JSON ending in a newline.
pub(crate) fn pretty<T: serde::Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).expect("plain data") + "\n"
}

/// A run folder of either network: `config.json` read by `parse`, then
/// `model.bpk` as the U-Net `shape` gives (its settings and head
/// channels), as the plain forward pass; errors name the file.
pub(crate) fn load_run<C>(
    run: &Path,
    parse: fn(&[u8]) -> Result<C, String>,
    shape: fn(&C) -> (&SegmenterConfig, usize),
) -> Result<(C, PlainUNet), String> {
    let cfg_path = run.join("config.json");
    let bytes = std::fs::read(&cfg_path).map_err(|e| file_err(&cfg_path, e))?;
    let cfg = parse(&bytes).map_err(|e| file_err(&cfg_path, e))?;
    let model_path = run.join("model.bpk");
    let (network, outputs) = shape(&cfg);
    let device = Device::flex();
    let model = network
        .init_with_head(&device, outputs)
        .try_load_file(&model_path)
        .map_err(|e| file_err(&model_path, format!("{e:?}")))?;
    let net = model.plain();
    Ok((cfg, net))
}

/// The shipped segmenter's goal classes count only at this softmax
/// probability or more: chosen on the validation buildings (truth
/// 2014–2015, reconstructed 2012–2013, 84 episodes, five agents; 136 of
/// 420 successes against 77 at the arg max; BENCHMARKS.md), never on the
/// test buildings.
pub const SHIPPED_MIN_CONFIDENCE: f32 = 0.8;

/// A trained segmenter at evaluation (the plain forward pass).
pub struct LoadedSegmenter {
    pub run: SegmenterRun,
    net: PlainUNet,
    /// A pixel is a goal category only at this softmax probability or
    /// more (0: the arg max, as trained and scored).
    pub min_confidence: f32,
}

impl LoadedSegmenter {
    /// `run/config.json` and `run/model.bpk` as `hlpo train segmenter`
    /// wrote them.
    pub fn load(run: &Path) -> Result<LoadedSegmenter, String> {
        let (cfg, net) = load_run(run, SegmenterRun::parse, |c| (&c.segmenter, CLASSES))?;
        Ok(LoadedSegmenter {
            run: cfg,
            net,
            min_confidence: 0.0,
        })
    }

    /// The segmenter a models folder ships (`sim::segment::SHIPPED_DIR`), its
    /// `config.json` and `model.bpk` checked against the folder's
    /// `SHA256SUMS` first, at the confidence chosen for it
    /// (`SHIPPED_MIN_CONFIDENCE`); with `model.bpk`'s SHA-256. `Ok(None)`
    /// when the manifest lists no segmenter.
    pub fn load_shipped(models: &Path) -> Result<Option<(LoadedSegmenter, String)>, String> {
        if !sim::segment::ships_segmenter(models)? {
            return Ok(None);
        }
        let mut checked = scene::checksums::verify(models, &sim::segment::SHIPPED_FILES)?;
        let (_, model_sha256) = checked.pop().expect("model.bpk was checked last");
        let seg = LoadedSegmenter::load(&models.join(sim::segment::SHIPPED_DIR))?
            .with_min_confidence(SHIPPED_MIN_CONFIDENCE)?;
        Ok(Some((seg, model_sha256)))
    }

    /// Goal categories only where the network's probability is at least
    /// `p` (in [0, 1); 0 is the arg max).
    pub fn with_min_confidence(mut self, p: f32) -> Result<LoadedSegmenter, String> {
        if !(0.0..1.0).contains(&p) {
            return Err(format!("segmenter confidence {p}: a probability in [0, 1)"));
        }
        self.min_confidence = p;
        Ok(self)
    }

    /// Classes of `frames`' pixels (frames of the segmenter's size).
    pub fn classify_all(&self, frames: &FrameSet) -> Vec<u8> {
        classify_frames(
            &self.net,
            &frames.rgb,
            frames.width,
            frames.height,
            self.min_confidence,
        )
    }
}

impl sim::segment::Segmenter for LoadedSegmenter {
    fn input_size(&self) -> [usize; 2] {
        [self.run.segmenter.width, self.run.segmenter.height]
    }
    fn classify(&self, rgb: &[[u8; 3]]) -> Vec<u8> {
        let [w, h] = self.input_size();
        self.net
            .confident_classes(normalised(rgb, w, h), self.min_confidence)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(w: usize, h: usize, labels: Vec<u8>, goals: Vec<Option<u8>>) -> FrameSet {
        let rgb = labels.iter().map(|&l| [l * 10, 0, 0]).collect();
        FrameSet {
            width: w,
            height: h,
            rgb,
            labels,
            goals,
            ..Default::default()
        }
    }

    #[test]
    fn scores_match_a_hand_count() {
        // Two 2 × 2 frames; goal class 3 in both.
        let truth = frames(2, 2, vec![0, 3, 3, 5, 0, 0, 5, 5], vec![Some(3), Some(3)]);
        let predicted = [0, 3, 0, 3, 0, 3, 5, 0];
        let s = score(&truth, &predicted);
        // Right: frame 1 pixels 0, 1; frame 2 pixels 0, 2 → 4 of 8.
        assert_eq!(s.pixel_accuracy, 0.5);
        // Class 3: labels {1, 2}, predicted {1, 3, 5}: 1 ∩, 4 ∪.
        assert_eq!(s.iou[3], Some(0.25));
        // Class 5: labels {3, 6, 7}, predicted {6}: 1 ∩, 3 ∪.
        assert!((s.iou[5].unwrap() - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.iou[7], None);
        assert!((s.mean_iou - (0.25 + 1.0 / 3.0) / 2.0).abs() < 1e-12);
        // The goal mask: 1 true positive, 2 false positives, 1 miss.
        assert!((s.goal_precision - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(s.goal_recall, 0.5);
        // The goal in view in frame 1 only, flagged in both.
        assert_eq!(s.goal_frames, 1);
        assert_eq!(s.detection_recall, 1.0);
        assert_eq!(s.detection_precision, 0.5);
    }

    #[test]
    fn class_weights_follow_the_frequencies() {
        let w = class_weights(&[0, 0, 0, 0, 0, 0, 0, 0, 0, 4]);
        assert_eq!(w[0], 1.0);
        assert_eq!(w[4], 3.0);
        assert_eq!(w[1], 0.0);
        let rare = class_weights(&[&[0u8; 400][..], &[2]].concat());
        assert_eq!(rare[2], 10.0);
    }

    #[test]
    fn upsampling_repeats_each_value_in_a_2x2_block() {
        let device = Device::flex();
        let x = Tensor::<4>::from_data(
            TensorData::new(vec![1.0f32, 2.0, 3.0, 4.0], [1, 1, 2, 2]),
            &device,
        );
        let y = flat::floats(up2(x).into_data());
        assert_eq!(
            y,
            vec![1.0, 1.0, 2.0, 2.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 3.0, 3.0, 4.0, 4.0]
        );
    }

    /// Frames whose class is a function of colour (red squares class 2,
    /// blue class 7 on grey), different on each side.
    fn synthetic(n: usize, seed: u64) -> FrameSet {
        let (w, h) = (16, 12);
        let mut rng = SplitMix64::keyed(seed, "synthetic");
        let mut f = FrameSet {
            width: w,
            height: h,
            ..Default::default()
        };
        for _ in 0..n {
            let mut rgb = vec![[128u8, 128, 128]; w * h];
            let mut labels = vec![0u8; w * h];
            for (class, colour) in [(2u8, [200u8, 30, 30]), (7, [30, 40, 210])] {
                let (x0, y0) = (rng.below(w - 4), rng.below(h - 4));
                for y in y0..y0 + 4 {
                    for x in x0..x0 + 4 {
                        rgb[y * w + x] = colour;
                        labels[y * w + x] = class;
                    }
                }
            }
            f.rgb.extend(rgb);
            f.labels.extend(labels);
            f.goals.push(Some(2));
        }
        f
    }

    #[test]
    fn training_learns_colour_classes_and_repeats_its_bytes() {
        let cfg = SegmenterConfig {
            width: 16,
            height: 12,
            epochs: 6,
            batch: 8,
            lr: 1e-2,
            ..Default::default()
        };
        let (train_set, held_out) = (synthetic(48, 1), synthetic(16, 2));
        let dir = tempfile::tempdir().unwrap();
        let device = Device::flex();
        let run = |name: &str| {
            let out = dir.path().join(name);
            let rows = train(&cfg, &train_set, &held_out, &device, &out, &mut |_| {}).unwrap();
            (rows, out)
        };
        let (rows, out) = run("a");
        let last = &rows.last().unwrap().held_out;
        // Chance on these frames: the squares are 2 × 16 of 192 pixels.
        assert!(last.iou[2].unwrap() > 0.6, "{last:?}");
        assert!(last.iou[7].unwrap() > 0.6, "{last:?}");
        assert!(rows[0].loss > rows.last().unwrap().loss);
        // What evaluation loads classifies as training scored.
        let loaded = LoadedSegmenter::load(&out).unwrap();
        assert_eq!(score(&held_out, &loaded.classify_all(&held_out)), *last);
        let (_, again) = run("b");
        for f in ["model.bpk", "metrics.jsonl", "config.json", "curves.png"] {
            assert_eq!(
                std::fs::read(out.join(f)).unwrap(),
                std::fs::read(again.join(f)).unwrap(),
                "{f}"
            );
        }
        // A run folder is not trained over.
        let e = train(&cfg, &train_set, &held_out, &device, &out, &mut |_| {}).unwrap_err();
        assert!(e.contains("already holds a run"), "{e}");
    }

    #[test]
    fn the_plain_forward_pass_is_burns() {
        let device = Device::flex();
        for kernel in [3, 1] {
            let cfg = SegmenterConfig {
                width: 20,
                height: 12,
                decoder_kernel: kernel,
                ..Default::default()
            };
            let model = crate::train::seeded_init(&device, 7, || cfg.init(&device));
            let mut rng = SplitMix64::keyed(3, "plain");
            let rgb: Vec<[u8; 3]> = (0..2 * 20 * 12)
                .map(|_| {
                    [
                        rng.below(256) as u8,
                        rng.below(256) as u8,
                        rng.below(256) as u8,
                    ]
                })
                .collect();
            let mut input = Vec::new();
            for f in rgb.chunks(240) {
                input.extend(normalised(f, 20, 12).v);
            }
            let x = Tensor::from_data(TensorData::new(input, [2, 3, 12, 20]), &device);
            let theirs = flat::floats(model.forward(x).into_data());
            let plain = model.plain();
            for (f, frame) in rgb.chunks(240).enumerate() {
                let ours = plain.logits(normalised(frame, 20, 12));
                assert_eq!((ours.c, ours.h, ours.w), (CLASSES, 12, 20));
                let want = &theirs[f * CLASSES * 240..(f + 1) * CLASSES * 240];
                let worst = ours
                    .v
                    .iter()
                    .zip(want)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0f32, f32::max);
                assert!(worst < 1e-4, "kernel {kernel}, frame {f}: {worst}");
            }
        }
    }

    #[test]
    fn a_broken_run_folder_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let e = LoadedSegmenter::load(dir.path()).err().unwrap();
        assert!(e.contains("config.json"), "{e}");
        std::fs::write(dir.path().join("config.json"), "{\"segmenter\": 1}").unwrap();
        let e = LoadedSegmenter::load(dir.path()).err().unwrap();
        assert!(e.contains("not a segmenter run's config"), "{e}");
    }
}
