#![no_main]
//! Any text as a URDF: substitution, parsing and measuring must return.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(a) = landmarks::body::Body::from_urdf_text(&text, std::path::Path::new("/nonexistent"), Some("camera")) {
        assert!(a.radius >= 0.0 && !a.height.is_nan());
    }
});
