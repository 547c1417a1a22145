#![no_main]
//! Any bytes as a user's ONNX segmenter (`hlpo eval --segmenter
//! MODEL.onnx`): up to the first zero byte its JSON, after it the model.
//! Parsing the JSON, decoding the model, checking one against the other
//! and the trial run must return an error or a segmenter, never panic
//! (libfuzzer's panic hook aborts before the loader's catch_unwind).
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let cut = data.iter().position(|&b| b == 0).unwrap_or(data.len());
    let Ok(spec) = onnx_segmenter::OnnxSpec::parse(&data[..cut]) else {
        return;
    };
    // Keep trial frames small: a huge input is a slow case, not a bug.
    if spec.width * spec.height > 256 * 256 {
        return;
    }
    let _ = onnx_segmenter::OnnxSegmenter::from_bytes(spec, data.get(cut + 1..).unwrap_or(&[]));
});
