//! Frames per second of a segmenter run's forward pass, one frame at a
//! time as `hlpo eval --semantic learned` calls it.
//!
//!   cargo run --release -p hlpo-rl --example segmenter_speed -- RUN [FRAMES]
use sim::segment::Segmenter;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let run = std::path::Path::new(args.get(1).expect("usage: segmenter_speed RUN [FRAMES]"));
    let frames: usize = args.get(2).map_or(500, |s| s.parse().expect("FRAMES"));
    let seg = hlpo_rl::segmenter::LoadedSegmenter::load(run).unwrap_or_else(|e| panic!("{e}"));
    let [w, h] = seg.input_size();
    let mut rng = scene::rng::SplitMix64::seeded(1);
    let rgb: Vec<[u8; 3]> = (0..w * h)
        .map(|_| {
            [
                rng.below(256) as u8,
                rng.below(256) as u8,
                rng.below(256) as u8,
            ]
        })
        .collect();
    let t = std::time::Instant::now();
    let mut sum = 0usize;
    for _ in 0..frames {
        sum += seg
            .classify(&rgb)
            .iter()
            .map(|&c| c as usize)
            .sum::<usize>();
    }
    let s = t.elapsed().as_secs_f64();
    println!(
        "{w} x {h}: {frames} frames in {s:.2} s, {:.2} ms a frame ({sum})",
        1e3 * s / frames as f64
    );
}
