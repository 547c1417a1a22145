#![no_main]
//! Any bytes as landmarks.json, objects.json and room_stats.json: parsing
//! (and typing with a statistic that parsed) must return.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = landmarks::file::Landmarks::parse(data);
    let _ = scene::objects::parse(data);
    if let Ok(s) = scene::room_stats::RoomStats::parse(data) {
        let cats: Vec<&str> = s.categories.iter().map(String::as_str).collect();
        let _ = s.classify(&cats);
    }
});
