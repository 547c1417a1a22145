//! A user's own segmenter for `hlpo eval --semantic learned`: an ONNX
//! model (`NAME.onnx`) with a JSON beside it (`NAME.json`) that names its
//! input size and layout, its normalisation, and the category of each
//! output class. tract runs it on the simulator's RGB frames; the classes
//! it outputs become the goal mask (`sim::segment`).
//!
//! The model takes one float32 image, `1 × 3 × H × W` (`"layout":
//! "nchw"`) or `1 × H × W × 3` (`"nhwc"`), RGB, each value
//! `(pixel / scale − mean[c]) / std[c]`. Its first output is either scores
//! (`1 × K × h × w`, or `1 × h × w × K` for `nhwc`; the class is the arg
//! max) or class ids (any integer type, `1 × h × w` or with a unit channel
//! axis). `h × w` may be smaller than the input (a strided decoder): each
//! input pixel reads its nearest output pixel. `classes` names the K
//! classes in order: `background`, one of the 21 ObjectNav categories, or
//! another mpcat40 name (read as background: never a goal).

use serde::Deserialize;
use sim::segment::Segmenter;
use sim::sensors::nearest_source;
use std::borrow::Cow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::sync::Arc;
use tract_onnx::pb;
use tract_onnx::prelude::*;

pub use sim::segment::onnx_spec_path as spec_path;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    Nchw,
    Nhwc,
}

impl Layout {
    /// The input's shape for a `width × height` RGB frame.
    fn input_shape(self, width: usize, height: usize) -> [usize; 4] {
        match self {
            Layout::Nchw => [1, 3, height, width],
            Layout::Nhwc => [1, height, width, 3],
        }
    }
    fn name(self) -> &'static str {
        match self {
            Layout::Nchw => "nchw",
            Layout::Nhwc => "nhwc",
        }
    }
}

/// The parsed JSON.
#[derive(Clone, Debug, PartialEq)]
pub struct OnnxSpec {
    pub width: usize,
    pub height: usize,
    pub layout: Layout,
    pub scale: f32,
    pub mean: [f32; 3],
    pub std: [f32; 3],
    pub classes: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    input: InputFile,
    #[serde(default)]
    normalise: Option<NormaliseFile>,
    classes: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct InputFile {
    width: usize,
    height: usize,
    #[serde(default)]
    layout: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NormaliseFile {
    scale: f32,
    mean: [f32; 3],
    std: [f32; 3],
}

/// Frames larger than this are not a segmenter's input here (the
/// simulator renders every pixel of it per step).
const MAX_SIDE: usize = 4096;
/// Class ids beyond this are not a class list a person wrote.
const MAX_CLASSES: usize = 65_536;

impl OnnxSpec {
    pub fn parse(bytes: &[u8]) -> Result<OnnxSpec, String> {
        let f: SpecFile = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
        let (w, h) = (f.input.width, f.input.height);
        if !(1..=MAX_SIDE).contains(&w) || !(1..=MAX_SIDE).contains(&h) {
            return Err(format!(
                "input is {w} × {h}: width and height must be 1 to {MAX_SIDE}"
            ));
        }
        let layout = match f.input.layout.as_deref() {
            None | Some("nchw") => Layout::Nchw,
            Some("nhwc") => Layout::Nhwc,
            Some(other) => {
                return Err(format!(
                    "input layout `{other}`: expected \"nchw\" or \"nhwc\""
                ))
            }
        };
        let (scale, mean, std) = match f.normalise {
            Some(n) => (n.scale, n.mean, n.std),
            None => (255.0, [0.0; 3], [1.0; 3]),
        };
        if !(scale.is_finite() && scale > 0.0) {
            return Err(format!("normalise.scale {scale}: must be finite and > 0"));
        }
        if mean.iter().any(|m| !m.is_finite()) || std.iter().any(|s| !(s.is_finite() && *s > 0.0)) {
            return Err(format!(
                "normalise mean {mean:?} / std {std:?}: means must be finite, stds finite and > 0"
            ));
        }
        if f.classes.is_empty() || f.classes.len() > MAX_CLASSES {
            return Err(format!(
                "classes: {} names, expected 1 to {MAX_CLASSES}",
                f.classes.len()
            ));
        }
        for (k, name) in f.classes.iter().enumerate() {
            if category_class(name).is_none() {
                return Err(format!(
                    "classes[{k}] `{name}` is not `background`, an ObjectNav category or an mpcat40 name"
                ));
            }
        }
        if f.classes.iter().all(|c| category_class(c) == Some(0)) {
            return Err(
                "classes: none is one of the 21 ObjectNav categories, so no goal could ever be seen"
                    .into(),
            );
        }
        Ok(OnnxSpec {
            width: w,
            height: h,
            layout,
            scale,
            mean,
            std,
            classes: f.classes,
        })
    }

    /// The simulator's class (`sim::segment`) of each model class.
    pub fn class_map(&self) -> Vec<u8> {
        self.classes
            .iter()
            .map(|c| category_class(c).expect("checked in parse"))
            .collect()
    }

    /// The model's input for an RGB frame of `width × height`.
    pub fn input_values(&self, rgb: &[[u8; 3]]) -> Vec<f32> {
        let n = self.width * self.height;
        assert_eq!(rgb.len(), n, "a frame of the segmenter's size");
        let mut out = vec![0f32; 3 * n];
        for (p, px) in rgb.iter().enumerate() {
            for (c, &value) in px.iter().enumerate() {
                let v = (value as f32 / self.scale - self.mean[c]) / self.std[c];
                let at = match self.layout {
                    Layout::Nchw => c * n + p,
                    Layout::Nhwc => 3 * p + c,
                };
                out[at] = v;
            }
        }
        out
    }
}

/// `background` is 0; an ObjectNav category its class; another mpcat40
/// name background too (a segmenter's `wall` is never a goal).
fn category_class(name: &str) -> Option<u8> {
    if name == "background" {
        return Some(0);
    }
    if let Some(c) = sim::segment::class_of(name) {
        return Some(c);
    }
    scene::vocab::mpcat40_index(name).map(|_| 0)
}

/// What the model's first output holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Output {
    /// Scores of the classes per pixel; `channel_last` for `nhwc`.
    Scores {
        width: usize,
        height: usize,
        channel_last: bool,
    },
    /// One class id per pixel.
    Ids { width: usize, height: usize },
}

pub struct OnnxSegmenter {
    pub spec: OnnxSpec,
    class_map: Vec<u8>,
    output: Output,
    /// The output's shape at the JSON's input, as tract inferred it.
    output_shape: Vec<usize>,
    plan: Arc<TypedRunnableModel>,
}

impl OnnxSegmenter {
    /// `model` and its JSON (`spec_path`); errors name the file at fault.
    pub fn load(model: &Path) -> Result<OnnxSegmenter, String> {
        let spec_file = spec_path(model);
        let spec_bytes = std::fs::read(&spec_file).map_err(|e| {
            format!(
                "{}: cannot read ({e}); an ONNX segmenter needs its JSON beside it",
                spec_file.display()
            )
        })?;
        let spec =
            OnnxSpec::parse(&spec_bytes).map_err(|e| format!("{}: {e}", spec_file.display()))?;
        let bytes =
            std::fs::read(model).map_err(|e| format!("{}: cannot read ({e})", model.display()))?;
        OnnxSegmenter::from_bytes(spec, &bytes).map_err(|e| format!("{}: {e}", model.display()))
    }

    /// The model in `bytes`, checked against `spec` and run once on a grey
    /// frame, so nothing about it fails after the first episode starts.
    pub fn from_bytes(spec: OnnxSpec, bytes: &[u8]) -> Result<OnnxSegmenter, String> {
        build(spec, bytes)
    }

    /// The classes of an RGB frame of the JSON's size, or why the model
    /// gave none (an id outside the class list).
    pub fn try_classify(&self, rgb: &[[u8; 3]]) -> Result<Vec<u8>, String> {
        let values = self.spec.input_values(rgb);
        let shape = self
            .spec
            .layout
            .input_shape(self.spec.width, self.spec.height);
        let input = Tensor::from_shape(&shape, &values).map_err(|e| e.to_string())?;
        let outputs = in_tract("running it", || {
            self.plan
                .run(tvec!(input.into()))
                .map_err(|e| format!("running it: {e}"))
        })?;
        if outputs[0].shape() != self.output_shape.as_slice() {
            return Err(format!(
                "it output {}, where its graph says {}",
                shape_text(outputs[0].shape()),
                shape_text(&self.output_shape)
            ));
        }
        let (w, h) = (self.spec.width, self.spec.height);
        let k = self.class_map.len();
        let mut classes = Vec::with_capacity(w * h);
        match self.output {
            Output::Scores {
                width,
                height,
                channel_last,
            } => {
                let t = outputs[0].cast_to::<f32>().map_err(|e| e.to_string())?;
                let view = t.to_plain_array_view::<f32>().map_err(|e| e.to_string())?;
                let v = row_major(&view);
                let plane = width * height;
                for j in 0..h {
                    let sj = nearest_source(j, height, h);
                    for i in 0..w {
                        let p = sj * width + nearest_source(i, width, w);
                        let score = |c: usize| {
                            if channel_last {
                                v[p * k + c]
                            } else {
                                v[c * plane + p]
                            }
                        };
                        // First maximum wins; NaN never does.
                        let mut best = 0;
                        let mut top = f32::NEG_INFINITY;
                        for c in 0..k {
                            let s = score(c);
                            if s > top {
                                top = s;
                                best = c;
                            }
                        }
                        classes.push(self.class_map[best]);
                    }
                }
            }
            Output::Ids { width, height } => {
                let t = outputs[0].cast_to::<i64>().map_err(|e| e.to_string())?;
                let view = t.to_plain_array_view::<i64>().map_err(|e| e.to_string())?;
                let v = row_major(&view);
                for j in 0..h {
                    let sj = nearest_source(j, height, h);
                    for i in 0..w {
                        let id = v[sj * width + nearest_source(i, width, w)];
                        let Some(&c) = usize::try_from(id)
                            .ok()
                            .and_then(|id| self.class_map.get(id))
                        else {
                            return Err(format!(
                                "it output class {id}, but its JSON's class list has {k} entries"
                            ));
                        };
                        classes.push(c);
                    }
                }
            }
        }
        Ok(classes)
    }
}

/// An output's values in row-major order: borrowed (tract's outputs are
/// contiguous), copied only if a view ever is not.
fn row_major<'a, T: Copy>(view: &'a tract_ndarray::ArrayViewD<'a, T>) -> Cow<'a, [T]> {
    match view.as_slice() {
        Some(values) => Cow::Borrowed(values),
        None => Cow::Owned(view.iter().copied().collect()),
    }
}

impl Segmenter for OnnxSegmenter {
    fn input_size(&self) -> [usize; 2] {
        [self.spec.width, self.spec.height]
    }
    fn classify(&self, rgb: &[[u8; 3]]) -> Vec<u8> {
        // Checked on a frame at load: a failure now is the model's own
        // (an id out of range on this frame), and the trait has no error.
        self.try_classify(rgb)
            .unwrap_or_else(|e| panic!("the ONNX segmenter failed: {e}"))
    }
}

/// tract is third-party code on a user's file: a panic inside it (the
/// fuzz target found `no entry found for key` in its graph parsing, on a
/// model whose output names a value no node makes) is this model's
/// error, not a crash of the evaluation. Only tract's calls are wrapped,
/// so a panic of ours stays one.
fn in_tract<T>(what: &str, f: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|_| {
        Err(format!(
            "the ONNX runtime (tract) failed on this model while {what} (it panicked)"
        ))
    })
}

fn build(spec: OnnxSpec, bytes: &[u8]) -> Result<OnnxSegmenter, String> {
    let onnx = tract_onnx::onnx();
    let proto = in_tract("decoding it", || {
        onnx.proto_model_for_read(&mut &bytes[..])
            .map_err(|e| format!("not an ONNX model ({e})"))
    })?;
    let graph = proto.graph.as_ref().ok_or("not an ONNX model (no graph)")?;
    check_input(graph, &spec)?;
    let output_name = graph
        .output
        .first()
        .map(|o| o.name.clone())
        .ok_or("the model has no output")?;
    // tract panics on an output that nothing makes: say so first.
    let made = graph.node.iter().flat_map(|n| n.output.iter());
    let given = graph.input.iter().map(|i| &i.name);
    if !made.chain(given).any(|name| *name == output_name) {
        return Err(format!(
            "its output `{output_name}` is made by no node of its graph"
        ));
    }
    let shape = spec.layout.input_shape(spec.width, spec.height);
    let typed = in_tract("reading its graph", || {
        onnx.model_for_proto_model(&proto)
            .and_then(|m| m.with_input_fact(0, f32::fact(shape).into()))
            .and_then(|m| m.into_optimized())
            .map_err(|e| format!("tract cannot run it at {}: {e:#}", shape_text(&shape)))
    })?;
    let fact = typed.output_fact(0).map_err(|e| e.to_string())?.clone();
    let Some(out_shape) = fact.shape.as_concrete().map(|s| s.to_vec()) else {
        return Err(format!(
            "its output `{output_name}` has no fixed shape at input {}",
            shape_text(&shape)
        ));
    };
    let output = read_output(&spec, &output_name, fact.datum_type, &out_shape)?;
    let plan = in_tract("planning it", || {
        typed.into_runnable().map_err(|e| e.to_string())
    })?;
    let seg = OnnxSegmenter {
        class_map: spec.class_map(),
        spec,
        output,
        output_shape: out_shape,
        plan,
    };
    let grey = vec![[128u8; 3]; seg.spec.width * seg.spec.height];
    seg.try_classify(&grey)
        .map_err(|e| format!("on a grey frame, {e}"))?;
    Ok(seg)
}

fn shape_text(s: &[usize]) -> String {
    s.iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join(" × ")
}

/// The graph's one image input (inputs that are initialisers are weights
/// in old IR versions) against the JSON: rank 4, float, and every fixed
/// dimension equal to the JSON's.
fn check_input(graph: &pb::GraphProto, spec: &OnnxSpec) -> Result<(), String> {
    let weights: std::collections::HashSet<&str> =
        graph.initializer.iter().map(|t| t.name.as_str()).collect();
    let inputs: Vec<&pb::ValueInfoProto> = graph
        .input
        .iter()
        .filter(|i| !weights.contains(i.name.as_str()))
        .collect();
    let [input] = inputs[..] else {
        return Err(format!(
            "the model has {} inputs; a segmenter takes one image",
            inputs.len()
        ));
    };
    let Some(pb::type_proto::Value::TensorType(t)) =
        input.r#type.as_ref().and_then(|t| t.value.as_ref())
    else {
        return Err(format!("its input `{}` is not a tensor", input.name));
    };
    if t.elem_type != pb::tensor_proto::DataType::Float as i32 {
        return Err(format!(
            "its input `{}` is not float32 (ONNX element type {})",
            input.name, t.elem_type
        ));
    }
    let want = spec.layout.input_shape(spec.width, spec.height);
    let Some(shape) = &t.shape else {
        return Ok(());
    };
    let dims: Vec<Option<i64>> = shape
        .dim
        .iter()
        .map(|d| match d.value {
            Some(pb::tensor_shape_proto::dimension::Value::DimValue(v)) if v > 0 => Some(v),
            _ => None,
        })
        .collect();
    let agrees = dims.len() == 4
        && dims
            .iter()
            .zip(want)
            .all(|(d, w)| d.is_none_or(|d| d as usize == w));
    if !agrees {
        let text: Vec<String> = dims
            .iter()
            .map(|d| d.map_or("?".into(), |d| d.to_string()))
            .collect();
        return Err(format!(
            "its input `{}` is {}, but its JSON says {} ({}: {})",
            input.name,
            text.join(" × "),
            shape_text(&want),
            spec.layout.name(),
            match spec.layout {
                Layout::Nchw => "batch, channels, height, width",
                Layout::Nhwc => "batch, height, width, channels",
            }
        ));
    }
    Ok(())
}

/// Scores or ids, and their plane's size, from the output's type and shape.
fn read_output(
    spec: &OnnxSpec,
    name: &str,
    dt: DatumType,
    shape: &[usize],
) -> Result<Output, String> {
    let k = spec.classes.len();
    let nhwc = spec.layout == Layout::Nhwc;
    let bad = |why: String| {
        Err(format!(
            "its output `{name}` is {} {dt:?}: {why}",
            shape_text(shape)
        ))
    };
    if shape.contains(&0) || shape.first() != Some(&1) {
        return bad("expected a batch of one image".into());
    }
    if dt.is_float() {
        if shape.len() != 4 {
            return bad(format!(
                "scores must be 1 × K × h × w ({}), K = {k} classes",
                if nhwc {
                    "1 × h × w × K for nhwc"
                } else {
                    "nchw"
                }
            ));
        }
        let (channels, height, width) = if nhwc {
            (shape[3], shape[1], shape[2])
        } else {
            (shape[1], shape[2], shape[3])
        };
        if channels != k {
            return bad(format!(
                "{channels} class scores, but its JSON names {k} classes"
            ));
        }
        return Ok(Output::Scores {
            width,
            height,
            channel_last: nhwc,
        });
    }
    if dt.is_signed() || dt.is_unsigned() {
        let (height, width) = match *shape {
            [1, h, w] => (h, w),
            [1, 1, h, w] if !nhwc => (h, w),
            [1, h, w, 1] if nhwc => (h, w),
            _ => return bad("class ids must be 1 × h × w".into()),
        };
        return Ok(Output::Ids { width, height });
    }
    bad("neither float scores nor integer class ids".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(json: &str) -> Result<OnnxSpec, String> {
        OnnxSpec::parse(json.as_bytes())
    }

    #[test]
    fn normalisation_and_layout_by_hand() {
        let s = spec(
            r#"{"input": {"width": 2, "height": 1, "layout": "nchw"},
                "normalise": {"scale": 255, "mean": [0.5, 0.25, 0], "std": [0.5, 0.25, 2]},
                "classes": ["background", "bed"]}"#,
        )
        .unwrap();
        let rgb = [[255, 0, 51], [0, 255, 255]];
        // (1 − 0.5)/0.5, (0 − 0.25)/0.25, (0.2 − 0)/2 and (0 − 0.5)/0.5, (1 − 0.25)/0.25, (1 − 0)/2.
        let planes = [1.0, -1.0, -1.0, 3.0, 0.1, 0.5];
        for (a, b) in s.input_values(&rgb).iter().zip(planes) {
            assert!((a - b).abs() < 1e-6, "{a} {b}");
        }
        let nhwc = OnnxSpec {
            layout: Layout::Nhwc,
            ..s.clone()
        };
        let interleaved = [1.0, -1.0, 0.1, -1.0, 3.0, 0.5];
        for (a, b) in nhwc.input_values(&rgb).iter().zip(interleaved) {
            assert!((a - b).abs() < 1e-6, "{a} {b}");
        }
        assert_eq!(
            s.class_map(),
            vec![0, sim::segment::class_of("bed").unwrap()]
        );
        // Without `normalise`: pixel / 255.
        let plain = spec(r#"{"input": {"width": 1, "height": 1}, "classes": ["bed"]}"#).unwrap();
        assert_eq!(plain.input_values(&[[51, 102, 255]]), vec![0.2, 0.4, 1.0]);
    }

    #[test]
    fn a_panic_inside_tract_is_the_models_error() {
        let e = in_tract("reading its graph", || -> Result<(), String> {
            panic!("no entry found for key")
        })
        .err()
        .unwrap();
        assert_eq!(
            e,
            "the ONNX runtime (tract) failed on this model while reading its graph (it panicked)"
        );
        assert_eq!(in_tract("running it", || Ok(3)), Ok(3));
    }

    #[test]
    fn bad_specs_say_what_is_wrong() {
        for (json, says) in [
            (
                r#"{"input": {"width": 0, "height": 4}, "classes": ["bed"]}"#,
                "width and height must be 1 to 4096",
            ),
            (
                r#"{"input": {"width": 4, "height": 4, "layout": "chw"}, "classes": ["bed"]}"#,
                "input layout `chw`",
            ),
            (
                r#"{"input": {"width": 4, "height": 4}, "normalise": {"scale": 0, "mean": [0,0,0], "std": [1,1,1]}, "classes": ["bed"]}"#,
                "normalise.scale 0",
            ),
            (
                r#"{"input": {"width": 4, "height": 4}, "normalise": {"scale": 1, "mean": [0,0,0], "std": [1,0,1]}, "classes": ["bed"]}"#,
                "stds finite and > 0",
            ),
            (
                r#"{"input": {"width": 4, "height": 4}, "classes": []}"#,
                "classes: 0 names",
            ),
            (
                r#"{"input": {"width": 4, "height": 4}, "classes": ["wall", "background"]}"#,
                "none is one of the 21 ObjectNav categories",
            ),
            (
                r#"{"input": {"width": 4, "height": 4}, "classes": ["bed"], "colour": "bgr"}"#,
                "unknown field `colour`",
            ),
            (
                r#"{"input": {"width": 4, "height": 4}}"#,
                "missing field `classes`",
            ),
        ] {
            let e = spec(json).err().unwrap_or_else(|| panic!("{json} parsed"));
            assert!(e.contains(says), "{json}: {e}");
        }
    }
}
