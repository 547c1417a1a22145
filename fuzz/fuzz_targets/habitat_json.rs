#![no_main]
//! Any bytes as a Habitat ObjectNav content file (plain JSON or gzip):
//! reading and checking must return.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(v) = serde_json::from_slice::<serde_json::Value>(data) {
        let _ = export::habitat::check_content(&v);
    }
    let dir = std::env::temp_dir().join(format!("habitat_json_fuzz_{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("in.json.gz");
    if std::fs::write(&path, data).is_ok() {
        if let Ok(v) = export::habitat::read_gz(&path) {
            let _ = export::habitat::check_content(&v);
        }
    }
});
