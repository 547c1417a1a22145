#![no_main]
//! Any bytes as a segmenter run's `config.json` (`hlpo eval --segmenter`):
//! parsing and its checks must return, never panic.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = hlpo_rl::segmenter::SegmenterRun::parse(data);
});
