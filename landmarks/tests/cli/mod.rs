//! The `mklandmarks` binary of this build, for the tests that drive it
//! (apart from `common`, which the examples include too and which cannot
//! name a binary).

/// Runs `mklandmarks` with `args`.
pub fn mklandmarks(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_mklandmarks"))
        .args(args)
        .output()
        .unwrap()
}
