//! `tests/bad_inputs/hlpo`: every case is one clear error (expected text,
//! exit status), no panic, and the case's folder left exactly as it was.

#[test]
fn bad_inputs_corpus() {
    let corpus = scene::bad_inputs::corpus_dir(env!("CARGO_MANIFEST_DIR"));
    let ran = scene::bad_inputs::run_corpus(&corpus, "hlpo", env!("CARGO_BIN_EXE_hlpo"));
    assert_eq!(ran, 23, "cases of tests/bad_inputs/hlpo");
}
