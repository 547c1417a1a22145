#![no_main]
//! Any bytes as a user's ONNX segmenter (`hlpo eval --segmenter
//! MODEL.onnx`): up to the first zero byte its JSON, after it the model.
//! Parsing the JSON, decoding the model, checking one against the other
//! and the trial run must return an error or a segmenter. A panic of ours
//! is a finding; a panic inside tract is not (onnx-segmenter turns it into
//! the model's error), so the hook lets those unwind to it.
use libfuzzer_sys::fuzz_target;
use std::sync::Once;

static HOOK: Once = Once::new();

fuzz_target!(|data: &[u8]| {
    HOOK.call_once(|| {
        let libfuzzer = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let in_tract = info
                .location()
                .is_some_and(|l| l.file().contains("/tract-"));
            if !in_tract {
                libfuzzer(info);
            }
        }));
    });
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
