#![no_main]
//! Any text as an AI2-THOR house JSON.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(h) = landmarks::import::ai2thor::parse(&String::from_utf8_lossy(data)) {
        assert!(h.rooms.iter().all(|r| r.area_m2.is_finite()));
    }
});
