#![no_main]
//! Any bytes as a scene folder's scene.json.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(m) = scene::folder::SceneManifest::parse(std::path::Path::new("scene.json"), data) {
        let glb = m.glb.clone().expect("a parsed manifest names its mesh");
        assert!(!glb.contains('/') && !glb.contains('\\'));
        // What it writes parses back to the same manifest.
        let text = serde_json::to_vec(&m.to_value()).unwrap();
        let again = scene::folder::SceneManifest::parse(std::path::Path::new("scene.json"), &text);
        assert_eq!(again.ok().map(|a| a.to_value()), Some(m.to_value()));
    }
});
