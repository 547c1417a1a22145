#![no_main]
//! Any text as a models folder's SHA256SUMS.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(sums) = scene::checksums::parse(text) {
        for (path, digest) in &sums {
            // Only plain relative paths, and lower-case 64-digit digests.
            assert!(!path.is_empty() && !path.starts_with('/') && !path.contains(".."));
            assert_eq!(digest.len(), 64);
            assert!(digest.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b)));
        }
        // Written back as sha256sum prints it, it parses to the same map.
        let again: String = sums.iter().map(|(p, d)| format!("{d}  {p}\n")).collect();
        assert_eq!(scene::checksums::parse(&again).unwrap(), sums);
    }
});
