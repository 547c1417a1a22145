//! Depth from RGB for robots whose camera has no depth (the paper's
//! depth network for the Husky's RGB camera): the segmenter's U-Net with a
//! one-channel head, trained by `hlpo train depth` on the same frames
//! (`segmenter::render_frames`: the oracle's paths on training
//! buildings, the same photometric augmentation) against the depth
//! camera. At evaluation it is a `sim::segment::DepthEstimator`: the
//! depth every agent reads under `hlpo eval --depth learned`.
//!
//! The head's value u is read as log-depth ln(min) + (ln(max) − ln(min))
//! · σ(u), so a prediction always lies in the depth camera's range; the
//! loss is the mean absolute error of log-depth over the pixels that hit
//! something (truth clipped to the range as the camera clips it). The run
//! folder is the segmenter's: `config.json`, `model.bpk`, `metrics.jsonl`
//! (held-out abs-rel, RMSE, δ < 1.25ᵏ per epoch), `scores.json`,
//! `curves.png`; same frames, configuration and seed ⇒ the same bytes.

use crate::plain_unet::PlainUNet;
use crate::segmenter::{
    check_run_inputs, fit, load_run, normalised, pretty, write_run_folder, FrameSet,
    SegmenterConfig,
};
use burn::tensor::activation::sigmoid;
use burn::tensor::{Device, Tensor, TensorData};
use std::path::Path;

/// The network, its training and the depth range it predicts in.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DepthConfig {
    /// The segmenter's U-Net and training settings (its head here has one
    /// channel).
    pub network: SegmenterConfig,
    /// The depth camera's range in metres (habitat's ObjectNav: 0.5–5).
    pub min_depth: f64,
    pub max_depth: f64,
}

impl Default for DepthConfig {
    fn default() -> Self {
        DepthConfig {
            network: SegmenterConfig::default(),
            min_depth: 0.5,
            max_depth: 5.0,
        }
    }
}

impl DepthConfig {
    pub fn check(&self) -> Result<(), String> {
        self.network.check()?;
        let (lo, hi) = (self.min_depth, self.max_depth);
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
            return Err(format!(
                "depth range {lo}–{hi} m: need 0 < min < max, both finite"
            ));
        }
        Ok(())
    }

    /// (ln min, ln max − ln min): log-depth = a + b · σ(u).
    fn log_range(&self) -> (f32, f32) {
        let a = self.min_depth.ln();
        (a as f32, (self.max_depth.ln() - a) as f32)
    }

    /// The truth a pixel is scored against: the camera's clipping (`None`
    /// where nothing is hit).
    fn truth(&self, d: f32) -> Option<f32> {
        (d > 0.0).then(|| d.clamp(self.min_depth as f32, self.max_depth as f32))
    }
}

/// Held-out figures of a depth network, over the pixels that hit
/// something (the usual monocular-depth measures).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DepthScores {
    pub frames: usize,
    pub pixels: u64,
    /// Mean |predicted − truth| / truth.
    pub abs_rel: f64,
    /// √mean (predicted − truth)², metres.
    pub rmse: f64,
    /// Shares of pixels with max(predicted / truth, truth / predicted)
    /// below 1.25, 1.25² and 1.25³.
    pub delta1: f64,
    pub delta2: f64,
    pub delta3: f64,
}

/// `predicted` (metres, a value per pixel of `frames`) against the depth
/// camera's clipped truth.
pub fn score(cfg: &DepthConfig, frames: &FrameSet, predicted: &[f32]) -> DepthScores {
    assert_eq!(predicted.len(), frames.depth.len(), "a depth per pixel");
    let (mut n, mut rel, mut sq) = (0u64, 0.0f64, 0.0f64);
    let mut within = [0u64; 3];
    for (&d, &p) in frames.depth.iter().zip(predicted) {
        let Some(t) = cfg.truth(d) else { continue };
        let (t, p) = (t as f64, p as f64);
        n += 1;
        rel += (p - t).abs() / t;
        sq += (p - t) * (p - t);
        let ratio = (p / t).max(t / p);
        for (k, w) in within.iter_mut().enumerate() {
            *w += (ratio < 1.25f64.powi(k as i32 + 1)) as u64;
        }
    }
    let share = |a: f64| if n == 0 { 0.0 } else { a / n as f64 };
    DepthScores {
        frames: frames.len(),
        pixels: n,
        abs_rel: share(rel),
        rmse: share(sq).sqrt(),
        delta1: share(within[0] as f64),
        delta2: share(within[1] as f64),
        delta3: share(within[2] as f64),
    }
}

/// One row of `metrics.jsonl`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DepthEpochRow {
    pub epoch: usize,
    pub frames_seen: u64,
    /// Mean absolute log-depth error over the epoch's batches.
    pub loss: f64,
    pub held_out: DepthScores,
}

/// What a depth run's `config.json` records.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DepthRun {
    pub depth: DepthConfig,
    pub train_frames: usize,
    pub held_out_frames: usize,
}

impl DepthRun {
    pub fn parse(bytes: &[u8]) -> Result<DepthRun, String> {
        let run: DepthRun = serde_json::from_slice(bytes)
            .map_err(|e| format!("not a depth network run's config: {e}"))?;
        run.depth.check()?;
        Ok(run)
    }
}

/// The depth (metres) of every pixel of `rgb` (frames of `w × h`).
fn estimate_frames(cfg: &DepthConfig, net: &PlainUNet, rgb: &[[u8; 3]]) -> Vec<f32> {
    use rayon::prelude::*;
    let (w, h) = (cfg.network.width, cfg.network.height);
    let per_frame: Vec<Vec<f32>> = rgb
        .par_chunks(w * h)
        .map(|f| estimate_frame(cfg, net, f))
        .collect();
    per_frame.concat()
}

fn estimate_frame(cfg: &DepthConfig, net: &PlainUNet, rgb: &[[u8; 3]]) -> Vec<f32> {
    let (w, h) = (cfg.network.width, cfg.network.height);
    let (a, b) = cfg.log_range();
    let u = net.logits(normalised(rgb, w, h));
    let metres =
        u.v.iter()
            .map(|&u| (a + b / (1.0 + (-u).exp())).exp())
            .collect();
    u.recycle();
    metres
}

/// Trains on `train`, scoring `held_out` after every epoch, into `out`
/// (created; refused if it holds a run). `progress` gets each epoch's row.
pub fn train(
    cfg: &DepthConfig,
    train: &FrameSet,
    held_out: &FrameSet,
    device: &Device,
    out: &Path,
    progress: &mut dyn FnMut(&DepthEpochRow),
) -> Result<Vec<DepthEpochRow>, String> {
    cfg.check()?;
    check_run_inputs(train, held_out, out)?;
    for (set, name) in [(train, "training"), (held_out, "held-out")] {
        if set.depth.len() != set.rgb.len() {
            return Err(format!("the {name} frames have no depth"));
        }
    }
    let px = cfg.network.width * cfg.network.height;
    let (a, b) = cfg.log_range();
    let mut rows = Vec::new();
    let model = fit(
        &cfg.network,
        1,
        train,
        device,
        &mut |net_out, batch, ad| {
            let n = batch.len() * px;
            let (mut target, mut valid) = (Vec::with_capacity(n), Vec::with_capacity(n));
            for &f in batch {
                for &d in &train.depth[f * px..(f + 1) * px] {
                    let t = cfg.truth(d);
                    target.push(t.map_or(0.0, f32::ln));
                    valid.push(t.map_or(0.0, |_| 1.0));
                }
            }
            let count: f32 = valid.iter().sum();
            let predicted = sigmoid(net_out.reshape([n])).mul_scalar(b).add_scalar(a);
            let target = Tensor::<1>::from_data(TensorData::new(target, [n]), ad);
            let valid = Tensor::<1>::from_data(TensorData::new(valid, [n]), ad);
            ((predicted - target).abs() * valid)
                .sum()
                .div_scalar(count.max(1.0))
        },
        &mut |epoch, frames_seen, loss, model| {
            let predicted = estimate_frames(cfg, &model.plain(), &held_out.rgb);
            let row = DepthEpochRow {
                epoch,
                frames_seen,
                loss,
                held_out: score(cfg, held_out, &predicted),
            };
            progress(&row);
            rows.push(row);
        },
    );
    let run = DepthRun {
        depth: cfg.clone(),
        train_frames: train.len(),
        held_out_frames: held_out.len(),
    };
    let series = [
        (
            "TRAINING LOSS (ABS. LOG-DEPTH ERROR)",
            rows.iter().map(|r| r.loss).collect(),
            [200, 40, 40],
        ),
        (
            "HELD-OUT ABS-REL",
            rows.iter().map(|r| r.held_out.abs_rel).collect(),
            [40, 90, 200],
        ),
        (
            "HELD-OUT DELTA < 1.25",
            rows.iter().map(|r| r.held_out.delta1).collect(),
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

/// A trained depth network at evaluation (the plain forward pass).
pub struct LoadedDepthNet {
    pub run: DepthRun,
    net: PlainUNet,
}

impl LoadedDepthNet {
    /// `run/config.json` and `run/model.bpk` as `hlpo train depth` wrote
    /// them.
    pub fn load(run: &Path) -> Result<LoadedDepthNet, String> {
        let (cfg, net) = load_run(run, DepthRun::parse, |c| (&c.depth.network, 1))?;
        Ok(LoadedDepthNet { run: cfg, net })
    }

    /// Depths of `frames`' pixels (frames of the network's size).
    pub fn estimate_all(&self, frames: &FrameSet) -> Vec<f32> {
        estimate_frames(&self.run.depth, &self.net, &frames.rgb)
    }
}

impl sim::segment::DepthEstimator for LoadedDepthNet {
    fn input_size(&self) -> [usize; 2] {
        [self.run.depth.network.width, self.run.depth.network.height]
    }
    fn hfov_deg(&self) -> f64 {
        self.run.depth.network.hfov_deg
    }
    fn estimate(&self, rgb: &[[u8; 3]]) -> Vec<f32> {
        estimate_frame(&self.run.depth, &self.net, rgb)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scene::rng::SplitMix64;

    #[test]
    fn scores_match_a_hand_count() {
        let cfg = DepthConfig::default();
        // One 2 × 2 frame: truths 1, 2, nothing, 10 (clipped to 5).
        let frames = FrameSet {
            width: 2,
            height: 2,
            rgb: vec![[0; 3]; 4],
            labels: vec![0; 4],
            depth: vec![1.0, 2.0, 0.0, 10.0],
            goals: vec![None],
        };
        let s = score(&cfg, &frames, &[1.2, 1.0, 3.0, 5.0]);
        assert_eq!(s.pixels, 3);
        // |1.2 − 1| / 1 = 0.2, |1 − 2| / 2 = 0.5, 0: mean 0.7 / 3.
        assert!((s.abs_rel - 0.7 / 3.0).abs() < 1e-6, "{s:?}");
        // (0.04 + 1 + 0) / 3, rooted.
        assert!((s.rmse - (1.04f64 / 3.0).sqrt()).abs() < 1e-6, "{s:?}");
        // Ratios 1.2, 2, 1: below 1.25 two, below 1.5625 two, below
        // 1.953 two (2 is above 1.25³).
        assert!((s.delta1 - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.delta2 - 2.0 / 3.0).abs() < 1e-12);
        assert!((s.delta3 - 2.0 / 3.0).abs() < 1e-12);
    }

    /// Frames of a corridor-like view in perspective: floor rows (brown,
    /// a little texture) at the depth their row gives, 4 / (row − 4) m,
    /// and above the floor's far edge (a random row) a grey wall at that
    /// edge's depth: the depth is read from where the floor ends, as in
    /// our buildings' frames.
    fn synthetic(n: usize, seed: u64) -> FrameSet {
        let (w, h) = (16, 12);
        let row_depth = |r: usize| 4.0 / (r as f32 - 4.0);
        let mut rng = SplitMix64::keyed(seed, "synthetic-depth");
        let mut f = FrameSet {
            width: w,
            height: h,
            ..Default::default()
        };
        for _ in 0..n {
            let edge = 6 + rng.below(4);
            for r in 0..h {
                for _ in 0..w {
                    let floor = r >= edge;
                    let t = rng.below(20) as u8;
                    f.rgb.push(if floor {
                        [120 + t, 80 + t, 40]
                    } else {
                        [170 + t, 170 + t, 170 + t]
                    });
                    f.depth.push(row_depth(if floor { r } else { edge }));
                }
            }
            f.labels.extend(vec![0u8; w * h]);
            f.goals.push(None);
        }
        f
    }

    #[test]
    fn training_learns_depth_from_colour_and_repeats_its_bytes() {
        let cfg = DepthConfig {
            network: SegmenterConfig {
                width: 16,
                height: 12,
                epochs: 10,
                batch: 8,
                lr: 1e-2,
                augment: crate::segmenter::Augment {
                    brightness: 0.0,
                    colour: 0.0,
                    noise: 0.01,
                    blur: 0.0,
                },
                ..Default::default()
            },
            ..Default::default()
        };
        let (train_set, held_out) = (synthetic(96, 1), synthetic(16, 2));
        let dir = tempfile::tempdir().unwrap();
        let device = Device::flex();
        let run = |name: &str| {
            let out = dir.path().join(name);
            let rows = train(&cfg, &train_set, &held_out, &device, &out, &mut |_| {}).unwrap();
            (rows, out)
        };
        let (rows, out) = run("a");
        let (first, last) = (&rows[0].held_out, &rows.last().unwrap().held_out);
        // Predicting the range's geometric middle (1.58 m) everywhere
        // scores abs-rel 0.76 on these depths (0.57–2 m); the first epoch
        // 0.22, the last 0.03.
        let middle = vec![(0.5f32 * 5.0).sqrt(); held_out.depth.len()];
        let flat = score(&cfg, &held_out, &middle);
        assert!(flat.abs_rel > 0.5, "{flat:?}");
        assert!(last.abs_rel < 0.1, "{first:?} → {last:?}");
        assert!(last.delta1 > 0.95, "{last:?}");
        assert!(rows[0].loss > rows.last().unwrap().loss);
        // What evaluation loads estimates as training scored.
        let loaded = LoadedDepthNet::load(&out).unwrap();
        let again = loaded.estimate_all(&held_out);
        assert_eq!(score(&cfg, &held_out, &again), *last);
        assert!(again.iter().all(|&d| (0.5..=5.0).contains(&d)));
        let (_, other) = run("b");
        for f in ["model.bpk", "metrics.jsonl", "config.json", "curves.png"] {
            assert_eq!(
                std::fs::read(out.join(f)).unwrap(),
                std::fs::read(other.join(f)).unwrap(),
                "{f}"
            );
        }
        let e = train(&cfg, &train_set, &held_out, &device, &out, &mut |_| {}).unwrap_err();
        assert!(e.contains("already holds a run"), "{e}");
    }

    #[test]
    fn a_broken_run_folder_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let e = LoadedDepthNet::load(dir.path()).err().unwrap();
        assert!(e.contains("config.json"), "{e}");
        // A segmenter's config is not a depth network's.
        std::fs::write(
            dir.path().join("config.json"),
            pretty(&crate::segmenter::SegmenterConfig::default()),
        )
        .unwrap();
        let e = LoadedDepthNet::load(dir.path()).err().unwrap();
        assert!(e.contains("not a depth network run's config"), "{e}");
        let mut run = DepthRun {
            depth: DepthConfig::default(),
            train_frames: 1,
            held_out_frames: 1,
        };
        run.depth.min_depth = 6.0;
        std::fs::write(dir.path().join("config.json"), pretty(&run)).unwrap();
        let e = LoadedDepthNet::load(dir.path()).err().unwrap();
        assert!(e.contains("depth range 6–5 m"), "{e}");
        run.depth.min_depth = 0.5;
        std::fs::write(dir.path().join("config.json"), pretty(&run)).unwrap();
        let e = LoadedDepthNet::load(dir.path()).err().unwrap();
        assert!(e.contains("model.bpk"), "{e}");
    }
}
