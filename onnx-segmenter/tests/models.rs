//! The tiny ONNX models of `tests/fixtures` (made by `make_models.py` with
//! the `onnx` package; `.ci/run` regenerates them and compares bytes)
//! against the class maps numpy computed for them on the same frame, and
//! one clear error for each way a model and its JSON can disagree.

use onnx_segmenter::{spec_path, OnnxSegmenter};
use sim::segment::{class_of, Segmenter};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

struct Expected {
    rgb: Vec<[u8; 3]>,
    tiny_nchw: Vec<u8>,
    green_bed_nhwc: Vec<u8>,
    unet_like: Vec<u8>,
}

fn expected() -> Expected {
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(fixture("expected.json")).unwrap()).unwrap();
    assert_eq!(
        (v["width"].as_u64(), v["height"].as_u64()),
        (Some(16), Some(12))
    );
    let ids = |key: &str, names: &[&str]| -> Vec<u8> {
        v[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|k| {
                let name = names[k.as_u64().unwrap() as usize];
                class_of(name).unwrap_or(0)
            })
            .collect()
    };
    Expected {
        rgb: v["rgb"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| {
                let c: Vec<u8> = p
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_u64().unwrap() as u8)
                    .collect();
                [c[0], c[1], c[2]]
            })
            .collect(),
        tiny_nchw: ids("tiny_nchw", &["background", "bed", "chair"]),
        green_bed_nhwc: ids("green_bed_nhwc", &["background", "bed"]),
        unet_like: ids("unet_like", &["background", "bed", "chair", "sofa"]),
    }
}

/// `model` copied into `dir` with `json` as its JSON.
fn with_json(dir: &Path, model: &str, json: &str) -> PathBuf {
    let to = dir.join(model);
    std::fs::copy(fixture(model), &to).unwrap();
    std::fs::write(spec_path(&to), json).unwrap();
    to
}

fn load_err(path: &Path) -> String {
    match OnnxSegmenter::load(path) {
        Ok(_) => panic!("{} loaded", path.display()),
        Err(e) => e,
    }
}

#[test]
fn tract_gives_numpys_classes_for_scores_and_for_ids() {
    let e = expected();
    let tiny = OnnxSegmenter::load(&fixture("tiny_nchw.onnx")).unwrap();
    assert_eq!(tiny.input_size(), [16, 12]);
    assert_eq!(tiny.classify(&e.rgb), e.tiny_nchw);
    // All three classes occur, so the arg max and the class map are both
    // exercised.
    for c in [0, class_of("bed").unwrap(), class_of("chair").unwrap()] {
        assert!(e.tiny_nchw.contains(&c), "{c}");
    }
    let green = OnnxSegmenter::load(&fixture("green_bed_nhwc.onnx")).unwrap();
    let got = green.classify(&e.rgb);
    assert_eq!(got, e.green_bed_nhwc);
    // The frame's pure-green row is bed, as 2g − r − b > 1.5 says.
    let bed = class_of("bed").unwrap();
    assert!(got[6 * 16..7 * 16].iter().all(|&c| c == bed));
    // Batch norm, pooling, nearest upsampling, a skip concatenation and
    // softmax, with scores at half resolution read back per input pixel.
    let unet = OnnxSegmenter::load(&fixture("unet_like.onnx")).unwrap();
    assert_eq!(unet.classify(&e.rgb), e.unet_like);
    // Same classes from several threads at once (tract runs one thread per
    // call; the plan is shared).
    let again: Vec<Vec<u8>> = std::thread::scope(|s| {
        let h: Vec<_> = (0..4).map(|_| s.spawn(|| tiny.classify(&e.rgb))).collect();
        h.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert!(again.iter().all(|c| *c == e.tiny_nchw));
}

#[test]
fn a_fixed_input_shape_must_be_the_jsons() {
    let dir = tempfile::tempdir().unwrap();
    let spec = |w: usize, h: usize, layout: &str| {
        format!(
            r#"{{"input": {{"width": {w}, "height": {h}, "layout": "{layout}"}}, "classes": ["background", "bed", "chair"]}}"#
        )
    };
    let m = with_json(dir.path(), "fixed_8x8.onnx", &spec(16, 12, "nchw"));
    let e = load_err(&m);
    assert!(
        e.starts_with(&m.display().to_string())
            && e.contains("input `rgb` is 1 × 3 × 8 × 8, but its JSON says 1 × 3 × 12 × 16"),
        "{e}"
    );
    let m = with_json(dir.path(), "fixed_8x8.onnx", &spec(8, 8, "nchw"));
    assert_eq!(OnnxSegmenter::load(&m).unwrap().input_size(), [8, 8]);
    // An NCHW model read as NHWC: its 3 channels are where the JSON puts
    // the height.
    let m = with_json(dir.path(), "tiny_nchw.onnx", &spec(16, 12, "nhwc"));
    let e = load_err(&m);
    assert!(
        e.contains("is 1 × 3 × ? × ?, but its JSON says 1 × 12 × 16 × 3"),
        "{e}"
    );
}

#[test]
fn the_class_list_must_match_the_output_and_the_vocabulary() {
    let dir = tempfile::tempdir().unwrap();
    // The fixture's JSON (its normalisation) with another class list.
    let classes = |model: &str, names: &[&str]| {
        let json = fixture(model).with_extension("json");
        let mut v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(json).unwrap()).unwrap();
        v["classes"] = serde_json::json!(names);
        v.to_string()
    };
    let m = with_json(
        dir.path(),
        "tiny_nchw.onnx",
        &classes("tiny_nchw.onnx", &["background", "bed", "chair", "sofa"]),
    );
    let e = load_err(&m);
    assert!(
        e.contains("output `logits` is 1 × 3 × 12 × 16")
            && e.contains("3 class scores, but its JSON names 4 classes"),
        "{e}"
    );
    let m = with_json(
        dir.path(),
        "tiny_nchw.onnx",
        &classes("tiny_nchw.onnx", &["background", "sofa_bed", "chair"]),
    );
    let e = load_err(&m);
    assert!(
        e.starts_with(&spec_path(&m).display().to_string())
            && e.contains("classes[1] `sofa_bed` is not `background`, an ObjectNav category or an mpcat40 name"),
        "{e}"
    );
    // mpcat40 names that are not goals read as background.
    let m = with_json(
        dir.path(),
        "tiny_nchw.onnx",
        &classes("tiny_nchw.onnx", &["wall", "bed", "door"]),
    );
    let seg = OnnxSegmenter::load(&m).unwrap();
    let want: Vec<u8> = expected()
        .tiny_nchw
        .iter()
        .map(|&c| if c == class_of("bed").unwrap() { c } else { 0 })
        .collect();
    assert_eq!(seg.classify(&expected().rgb), want);
    // Ids beyond the class list: the model's bed is id 1, the JSON names
    // one class. Grey (at load) is background, id 0; the green row is not.
    let m = with_json(
        dir.path(),
        "green_bed_nhwc.onnx",
        &classes("green_bed_nhwc.onnx", &["bed"]),
    );
    let seg = OnnxSegmenter::load(&m).unwrap();
    let e = seg.try_classify(&expected().rgb).err().unwrap();
    assert_eq!(
        e,
        "it output class 1, but its JSON's class list has 1 entries"
    );
}

#[test]
fn broken_and_missing_files_name_themselves() {
    let dir = tempfile::tempdir().unwrap();
    // A truncated model.
    let bytes = std::fs::read(fixture("tiny_nchw.onnx")).unwrap();
    let m = dir.path().join("cut.onnx");
    std::fs::write(&m, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::copy(fixture("tiny_nchw.json"), spec_path(&m)).unwrap();
    let e = load_err(&m);
    assert!(e.starts_with(&m.display().to_string()), "{e}");
    // Not a model at all.
    std::fs::write(&m, b"{\"not\": \"onnx\"}").unwrap();
    let e = load_err(&m);
    assert!(e.starts_with(&m.display().to_string()), "{e}");
    // No JSON beside it.
    let m = dir.path().join("alone.onnx");
    std::fs::copy(fixture("tiny_nchw.onnx"), &m).unwrap();
    let e = load_err(&m);
    assert!(
        e.contains("alone.json: cannot read") && e.contains("needs its JSON beside it"),
        "{e}"
    );
    // No model.
    let e = load_err(&dir.path().join("none.onnx"));
    assert!(e.contains("none.json: cannot read"), "{e}");
    std::fs::copy(fixture("tiny_nchw.json"), dir.path().join("none.json")).unwrap();
    let e = load_err(&dir.path().join("none.onnx"));
    assert!(e.contains("none.onnx: cannot read"), "{e}");
}

#[test]
fn fuzz_findings_are_errors() {
    // A bit flip in an output's name: tract's graph parser panicked on it
    // (`no entry found for key`); it is now refused before tract sees it,
    // and tract's panics are this model's error in any case.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions");
    let data = std::fs::read(dir.join("tract_panics_on_an_unknown_output")).unwrap();
    let cut = data.iter().position(|&b| b == 0).unwrap();
    let spec = onnx_segmenter::OnnxSpec::parse(&data[..cut]).unwrap();
    let e = OnnxSegmenter::from_bytes(spec, &data[cut + 1..])
        .err()
        .unwrap();
    assert!(e.contains("is made by no node of its graph"), "{e}");
}
