//! A segmenter run's scores (per-class IoU, goal-mask precision/recall,
//! detection) on the frames `hlpo train segmenter` renders from another
//! dataset's episodes, as JSON; with MIN_P, goal classes only at that
//! softmax probability or more (`hlpo eval --segmenter-confidence`).
//!
//!   cargo run --release -p hlpo-rl --example segmenter_scores -- RUN DATASET SPLIT [MIN_P]
fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 && args.len() != 5 {
        eprintln!("usage: segmenter_scores RUN DATASET SPLIT [MIN_P]");
        std::process::exit(2);
    }
    let fail = |e: String| -> ! {
        eprintln!("error: {e}");
        std::process::exit(1)
    };
    let seg = hlpo_rl::segmenter::LoadedSegmenter::load(std::path::Path::new(&args[1]))
        .unwrap_or_else(|e| fail(e));
    let min_p: f32 = args
        .get(4)
        .map_or(Ok(0.0), |p| p.parse())
        .unwrap_or_else(|e| fail(format!("MIN_P: {e}")));
    let seg = seg.with_min_confidence(min_p).unwrap_or_else(|e| fail(e));
    let dataset = std::path::Path::new(&args[2]);
    let scenes = dataset
        .canonicalize()
        .map_err(|e| format!("{}: {e}", dataset.display()))
        .unwrap_or_else(|e| fail(e));
    let scenes = scenes.parent().unwrap_or(std::path::Path::new("."));
    let tasks = hlpo_rl::train::dataset_tasks(&[(dataset, scenes)], &args[3], &Default::default())
        .unwrap_or_else(|(d, e)| fail(format!("{}: {e}", d.display())));
    let frames = hlpo_rl::segmenter::render_frames(&tasks, &seg.run.segmenter);
    let scores = hlpo_rl::segmenter::score(&frames, &seg.classify_all(&frames));
    println!("{}", serde_json::to_string(&scores).expect("plain data"));
}
