//! A user's ONNX segmenter on raw frames, as `hlpo eval` calls it: one
//! frame per call, single-threaded (`bench/onnx_peer.py` compares it with
//! onnxruntime and PyTorch on the same model and frames).
//!
//!     cargo run --release -p onnx-segmenter --example onnx_classify -- MODEL.onnx FRAMES.rgb CLASSES.u8
//!
//! FRAMES.rgb: frames of the JSON's size, RGB bytes, row-major, one after
//! another. Writes each pixel's class index in the JSON's list (not the
//! simulator's class) to CLASSES.u8 and prints the median milliseconds per
//! frame.

use onnx_segmenter::OnnxSegmenter;
use sim::segment::Segmenter;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        eprintln!("usage: onnx_classify MODEL.onnx FRAMES.rgb CLASSES.u8");
        std::process::exit(2);
    }
    let seg = OnnxSegmenter::load(std::path::Path::new(&args[1])).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    let [w, h] = seg.input_size();
    let bytes = std::fs::read(&args[2]).expect("frames");
    assert_eq!(bytes.len() % (w * h * 3), 0, "whole {w} × {h} frames");
    // Back from the simulator's class to the JSON's index, which the peers
    // print: unique here, since the bench names every class apart.
    let map = seg.spec.class_map();
    let mut out = Vec::new();
    let mut ms = Vec::new();
    for frame in bytes.chunks(w * h * 3) {
        let rgb: Vec<[u8; 3]> = frame.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
        let t = Instant::now();
        let classes = seg.classify(&rgb);
        ms.push(t.elapsed().as_secs_f64() * 1e3);
        out.extend(
            classes
                .iter()
                .map(|c| map.iter().position(|m| m == c).expect("a listed class") as u8),
        );
    }
    std::fs::write(&args[3], out).expect("classes");
    ms.sort_by(f64::total_cmp);
    println!("{:.3}", ms[ms.len() / 2]);
}
