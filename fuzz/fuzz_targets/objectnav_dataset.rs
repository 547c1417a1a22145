#![no_main]
//! Any JSON as an ObjectNav-v1 file read by the simulator (episodes, goals,
//! category maps, landmarks): reading must return, never panic.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(v) = serde_json::from_slice::<serde_json::Value>(data) {
        let mut ds = sim::dataset::Dataset::default();
        if ds.add(&v, std::path::Path::new("fuzz.json.gz")).is_ok() {
            for e in &ds.episodes {
                let _ = e.goals_key();
            }
            let _ = ds.scene_ids();
        }
    }
});
