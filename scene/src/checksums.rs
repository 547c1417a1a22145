//! `SHA256SUMS` manifests, in the format `sha256sum` writes and `sha256sum
//! -c` checks (`<64 hex digits>  <relative path>` per line): how the trained
//! skills shipped in `models/` are recorded, and checked before they load.

use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The manifest's file name inside the folder it describes.
pub const MANIFEST: &str = "SHA256SUMS";

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Relative path → hex digest, in path order. Refuses what `sha256sum -c`
/// would not read the same way: a digest that is not 64 hex digits, a
/// separator other than two spaces or " *" (binary mode), an absolute
/// path or one leaving the folder, a path listed twice.
pub fn parse(text: &str) -> Result<BTreeMap<String, String>, String> {
    let mut out = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let n = i + 1;
        if line.trim().is_empty() {
            continue;
        }
        let (digest, rest) = line
            .split_at_checked(64)
            .ok_or_else(|| format!("line {n}: does not start with a 64-digit SHA-256 digest"))?;
        if !digest.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(format!("line {n}: {digest:?} is not a hex SHA-256 digest"));
        }
        let path = rest
            .strip_prefix("  ")
            .or_else(|| rest.strip_prefix(" *"))
            .ok_or_else(|| format!("line {n}: expected two spaces between digest and path"))?;
        let p = Path::new(path);
        if path.is_empty()
            || p.is_absolute()
            || p.components()
                .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            return Err(format!(
                "line {n}: {path:?} is not a plain relative path inside the folder"
            ));
        }
        if out
            .insert(path.to_string(), digest.to_ascii_lowercase())
            .is_some()
        {
            return Err(format!("line {n}: {path} is listed twice"));
        }
    }
    Ok(out)
}

/// Checks that `dir/MANIFEST` lists each of `files` and that each file's
/// bytes have the recorded digest; returns their paths and digests. Every
/// error names the file that is missing, unlisted, or not what was shipped.
pub fn verify(dir: &Path, files: &[&str]) -> Result<Vec<(PathBuf, String)>, String> {
    let manifest_path = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&manifest_path)
        .map_err(|e| format!("{}: {e}", manifest_path.display()))?;
    let sums = parse(&text).map_err(|e| format!("{}: {e}", manifest_path.display()))?;
    let mut out = Vec::new();
    for f in files {
        let path = dir.join(f);
        let want = sums
            .get(*f)
            .ok_or_else(|| format!("{}: does not list {f}", manifest_path.display()))?;
        let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let got = sha256_hex(&bytes);
        if &got != want {
            return Err(format!(
                "{}: SHA-256 {got} ({} bytes), but {} records {want}: truncated or replaced",
                path.display(),
                bytes.len(),
                manifest_path.display()
            ));
        }
        out.push((path, got));
    }
    Ok(out)
}

/// The run folders `prefix/NAME/` whose `config.json` and `model.bpk`
/// `dir`'s manifest lists (the skills a models folder ships); empty when
/// `dir` has no manifest at all, an error when it has a broken one.
pub fn listed_runs(dir: &Path, prefix: &str) -> Result<Vec<String>, String> {
    let manifest_path = dir.join(MANIFEST);
    let text = match std::fs::read_to_string(&manifest_path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(format!("{}: {e}", manifest_path.display())),
    };
    let sums = parse(&text).map_err(|e| format!("{}: {e}", manifest_path.display()))?;
    let mut out = Vec::new();
    for path in sums.keys() {
        let Some(name) = path
            .strip_prefix(prefix)
            .and_then(|r| r.strip_prefix('/'))
            .and_then(|r| r.strip_suffix("/model.bpk"))
        else {
            continue;
        };
        if !name.contains('/') && sums.contains_key(&format!("{prefix}/{name}/config.json")) {
            out.push(name.to_string());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digests_match_the_published_sha256_test_vectors() {
        // FIPS 180-2's examples.
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        assert_eq!(
            sha256_hex(b""),
            "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"
        );
    }

    #[test]
    fn manifests_round_trip_and_bad_ones_are_refused_with_the_line() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("a")).unwrap();
        std::fs::write(dir.path().join("a/x.bin"), b"abc").unwrap();
        std::fs::write(dir.path().join("y"), b"").unwrap();
        // As `sha256sum a/x.bin y` prints it.
        let text = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad  a/x.bin\n\
             e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855  y\n";
        assert_eq!(parse(text).unwrap().len(), 2);
        std::fs::write(dir.path().join(MANIFEST), text).unwrap();
        assert_eq!(verify(dir.path(), &["a/x.bin"]).unwrap().len(), 1);
        // A truncated file, an unlisted one, a missing one.
        std::fs::write(dir.path().join("a/x.bin"), b"ab").unwrap();
        let e = verify(dir.path(), &["a/x.bin"]).unwrap_err();
        assert!(e.contains("a/x.bin") && e.contains("truncated"), "{e}");
        let e = verify(dir.path(), &["z"]).unwrap_err();
        assert!(e.contains("does not list z"), "{e}");
        std::fs::remove_file(dir.path().join("y")).unwrap();
        let e = verify(dir.path(), &["y"]).unwrap_err();
        assert!(e.contains("/y"), "{e}");
        let d = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855";
        for (bad, want) in [
            ("abc  x".to_string(), "line 1: does not start"),
            (format!("{}  x", "g".repeat(64)), "not a hex"),
            (format!("{d} x"), "two spaces"),
            (format!("{d}  /etc/passwd"), "plain relative path"),
            (format!("{d}  ../x"), "plain relative path"),
            (format!("{d}  x\n{d}  x"), "line 2: x is listed twice"),
        ] {
            let e = parse(&bad).unwrap_err();
            assert!(e.contains(want), "{bad:?}: {e}");
        }
        // The runs a manifest ships: both files listed, one level deep.
        let listing = format!(
            "{d}  p/a/model.bpk\n{d}  p/a/config.json\n{d}  p/b/model.bpk\n{d}  q/c/model.bpk\n{d}  q/c/config.json\n"
        );
        std::fs::write(dir.path().join(MANIFEST), listing).unwrap();
        assert_eq!(listed_runs(dir.path(), "p").unwrap(), ["a"]);
        assert!(listed_runs(&dir.path().join("none"), "p")
            .unwrap()
            .is_empty());
        // Binary mode's " *" and blank lines read as sha256sum reads them.
        assert_eq!(parse(&format!("\n{d} *x\n")).unwrap()["x"], d);
    }
}
