//! A depth network run's scores (abs-rel, RMSE, δ < 1.25ᵏ) on the frames
//! `hlpo train depth` renders from another dataset's episodes, as JSON;
//! with a prior dataset, also those of the prior a network must beat: each
//! pixel's geometric-mean depth over that dataset's frames (the camera's
//! clipping applied), the same for every frame.
//!
//!   cargo run --release -p hlpo-rl --example depth_scores -- RUN DATASET SPLIT [PRIOR_DATASET PRIOR_SPLIT]
use hlpo_rl::depth_net::{score, LoadedDepthNet};
use hlpo_rl::segmenter::{render_frames, FrameSet};
use std::path::Path;

fn fail(e: String) -> ! {
    eprintln!("error: {e}");
    std::process::exit(1)
}

fn frames_of(dataset: &str, split: &str, net: &LoadedDepthNet) -> FrameSet {
    let dataset = Path::new(dataset);
    let scenes = dataset
        .canonicalize()
        .map_err(|e| format!("{}: {e}", dataset.display()))
        .unwrap_or_else(|e| fail(e));
    let scenes = scenes.parent().unwrap_or(Path::new("."));
    let tasks = hlpo_rl::train::dataset_tasks(&[(dataset, scenes)], split, &Default::default())
        .unwrap_or_else(|(d, e)| fail(format!("{}: {e}", d.display())));
    render_frames(&tasks, &net.run.depth.network)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 && args.len() != 6 {
        eprintln!("usage: depth_scores RUN DATASET SPLIT [PRIOR_DATASET PRIOR_SPLIT]");
        std::process::exit(2);
    }
    let net = LoadedDepthNet::load(Path::new(&args[1])).unwrap_or_else(|e| fail(e));
    let frames = frames_of(&args[2], &args[3], &net);
    let cfg = &net.run.depth;
    let ours = score(cfg, &frames, &net.estimate_all(&frames));
    let mut out = serde_json::json!({ "network": ours });
    if args.len() == 6 {
        let prior_frames = frames_of(&args[4], &args[5], &net);
        let px = frames.width * frames.height;
        let (lo, hi) = (cfg.min_depth as f32, cfg.max_depth as f32);
        let mut sum = vec![0.0f64; px];
        let mut n = vec![0u64; px];
        for (k, &d) in prior_frames.depth.iter().enumerate() {
            if d > 0.0 {
                sum[k % px] += d.clamp(lo, hi).ln() as f64;
                n[k % px] += 1;
            }
        }
        let prior: Vec<f32> = sum
            .iter()
            .zip(&n)
            .map(|(&s, &c)| {
                if c == 0 {
                    hi
                } else {
                    (s / c as f64).exp() as f32
                }
            })
            .collect();
        let tiled: Vec<f32> = (0..frames.depth.len()).map(|k| prior[k % px]).collect();
        out["per_pixel_prior"] =
            serde_json::to_value(score(cfg, &frames, &tiled)).expect("plain data");
        out["prior_frames"] = prior_frames.len().into();
    }
    println!("{}", serde_json::to_string(&out).expect("plain data"));
}
