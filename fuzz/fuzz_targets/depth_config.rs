#![no_main]
//! Any bytes as a depth network run's `config.json` (`hlpo eval
//! --depth-net`): parsing and its checks must return, never panic.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = hlpo_rl::depth_net::DepthRun::parse(data);
});
