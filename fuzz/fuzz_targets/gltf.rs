#![no_main]
//! Any bytes named `*.gltf` (and `.glb`): mesh reading must return, never panic.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    ingest::fuzzing::mesh_bytes("input.gltf", data);
    ingest::fuzzing::mesh_bytes("input.glb", data);
});
