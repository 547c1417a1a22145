#![no_main]
//! Any bytes named `*.ply`: opening and streaming must return, never panic.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    ingest::fuzzing::scan_bytes("input.ply", data);
});
