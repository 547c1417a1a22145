#![no_main]
//! Any bytes named `*.obj`: mesh reading must return, never panic.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    ingest::fuzzing::mesh_bytes("input.obj", data);
});
