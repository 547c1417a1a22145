#![no_main]
//! Any text as a Matterport3D .house file.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(h) = landmarks::import::house::parse(&String::from_utf8_lossy(data)) {
        assert_eq!(h.object_count, h.objects["objects"].as_array().map_or(0, |a| a.len()));
    }
});
