#![no_main]
//! Any bytes as a BEHAVIOR-1K room/object list (`roomstats --behavior`):
//! parsed rooms carry vocabulary room types and ObjectNav categories only.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(list) = stats::behavior::parse(data) {
        let cats: Vec<&str> = scene::vocab::OBJECTNAV_CATEGORIES.iter().map(|(c, _)| *c).collect();
        for (t, inside) in &list.rooms {
            assert_eq!(scene::vocab::normalise(t), Some(t.as_str()));
            assert!(inside.iter().all(|c| cats.contains(&c.as_str())));
        }
    }
});
