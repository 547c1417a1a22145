//! The bad-input corpus runner (`tests/bad_inputs/<tool>/<case>/`), shared
//! by every tool's test suite.
//!
//! A case is a folder with `case.json` — `{"args": [...], "error": "…",
//! "why": "…"}` — and the input files it needs. The runner copies the folder
//! to a temporary one, runs the tool there (arguments relative to it) and
//! checks: exit status 1 (2 for a usage error, `"status": 2`), one `error: ` line on stderr holding the expected
//! text, no panic, and the folder exactly as it was (no new file, partial or
//! not; no input changed or removed).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    args: Vec<String>,
    error: String,
    why: String,
    /// Exit status: 1, or 2 for a command-line usage error (clap's).
    #[serde(default = "one")]
    status: i32,
}

fn one() -> i32 {
    1
}

fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let p = e.expect("entry").path();
            let rel = p.strip_prefix(dir).expect("under dir").to_path_buf();
            if p.is_dir() {
                out.insert(rel, b"<dir>".to_vec());
                stack.push(p);
            } else {
                out.insert(rel, std::fs::read(&p).expect("readable"));
            }
        }
    }
    out
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("temp folder");
    for e in std::fs::read_dir(from).expect("case folder") {
        let p = e.expect("entry").path();
        let name = p.file_name().expect("name");
        if name == "case.json" {
            continue;
        }
        if p.is_dir() {
            copy_dir(&p, &to.join(name));
        } else {
            std::fs::copy(&p, to.join(name)).expect("copy");
        }
    }
}

/// Run every case of `corpus/<tool>` against `exe`; panics listing the
/// cases that failed. Returns how many ran.
pub fn run_corpus(corpus: &Path, tool: &str, exe: &str) -> usize {
    let dir = corpus.join(tool);
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("entry").path())
        .filter(|p| p.join("case.json").is_file())
        .collect();
    cases.sort();
    assert!(!cases.is_empty(), "{}: no cases", dir.display());
    let mut failures = Vec::new();
    for case_dir in &cases {
        let name = case_dir
            .file_name()
            .expect("name")
            .to_string_lossy()
            .into_owned();
        let text = std::fs::read(case_dir.join("case.json")).expect("case.json");
        let case: Case = serde_json::from_slice(&text)
            .unwrap_or_else(|e| panic!("{}: bad case.json: {e}", case_dir.display()));
        let work = tempfile::tempdir().expect("temp dir");
        copy_dir(case_dir, work.path());
        let before = snapshot(work.path());
        let out = Command::new(exe)
            .args(&case.args)
            .current_dir(work.path())
            .output()
            .expect("tool runs");
        let stderr = String::from_utf8_lossy(&out.stderr);
        let after = snapshot(work.path());
        let mut wrong = Vec::new();
        if out.status.code() != Some(case.status) {
            wrong.push(format!(
                "exit status {:?}, not {}",
                out.status.code(),
                case.status
            ));
        }
        if stderr.contains("panicked") {
            wrong.push("panicked".into());
        }
        let error_lines: Vec<&str> = stderr
            .lines()
            .filter(|l| l.starts_with("error: "))
            .collect();
        if error_lines.len() != 1 || !error_lines[0].contains(&case.error) {
            wrong.push(format!("expected one `error: …{}…` line", case.error));
        }
        if after != before {
            let added: Vec<_> = after.keys().filter(|k| !before.contains_key(*k)).collect();
            let changed: Vec<_> = before
                .iter()
                .filter(|(k, v)| after.get(*k) != Some(v))
                .map(|(k, _)| k)
                .collect();
            wrong.push(format!(
                "the folder changed: new {added:?}, changed or removed {changed:?}"
            ));
        }
        if !wrong.is_empty() {
            failures.push(format!(
                "{tool}/{name} ({}): {}\n  stderr: {}",
                case.why,
                wrong.join("; "),
                stderr.trim()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "bad-input cases failed:\n{}",
        failures.join("\n")
    );
    cases.len()
}

/// `tests/bad_inputs` of the workspace, from a crate's manifest folder.
pub fn corpus_dir(manifest_dir: &str) -> PathBuf {
    Path::new(manifest_dir).join("../tests/bad_inputs")
}
