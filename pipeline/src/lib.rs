//! `hlpo pipeline`: the whole chain, from a Leica export (or the embedded
//! virtual sample) to an evaluated agent and a report folder, by running the
//! stage tools themselves (`virtualscan`, `scan2scene`, `mklandmarks`,
//! `roomstats`, `mkepisodes`, `hlpo eval`) as separate processes with the
//! command lines a user would type; the summary lists them so each stage
//! can be rerun by hand.
//!
//! Currency: a stage is skipped when its key (the tool binary's size and
//! modification time, its arguments, and the bytes of its inputs) matches
//! the one recorded in `pipeline.json` and its outputs still hash as
//! recorded; a hand edit of an output (say `landmarks.json` through
//! `mklandmarks serve`) reruns that stage, which keeps the edit, and every
//! stage after it whose inputs changed.

use scene::hash::Fnv1a64;
use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::ffi::OsString;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// AI2-THOR / ProcTHOR houses (Apache-2.0, see
/// `pipeline/houses/LICENSE`) whose typed rooms give the
/// default object-to-room statistic: real houses, none of them the scene
/// being evaluated.
const HOUSES: &[(&str, &[u8])] = &[
    ("1310", include_bytes!("../houses/1310.json")),
    ("143", include_bytes!("../houses/143.json")),
    ("746", include_bytes!("../houses/746.json")),
    ("house_3703", include_bytes!("../houses/house_3703.json")),
    ("train_4", include_bytes!("../houses/train_4.json")),
];

/// BEHAVIOR-1K's room/object lists (MIT, see `stats/data/behavior/LICENSE`):
/// 368 typed rooms of 51 scenes counted with the houses (issue 24), mapped
/// by `roomstats --behavior`.
const BEHAVIOR_ROOMS: &[u8] =
    include_bytes!("../../stats/data/behavior/combined_room_object_list.json");

#[derive(Clone, Debug)]
pub struct Options {
    /// Scan or mesh exports; empty: the embedded sample (`virtualscan
    /// --sample`).
    pub scans: Vec<PathBuf>,
    /// Object annotations (objects.json); the sample brings its own.
    pub objects: Option<PathBuf>,
    pub out: PathBuf,
    /// A statistic to use instead of the one from the embedded houses.
    pub room_stats: Option<PathBuf>,
    /// The robot's URDF (default: Habitat's agent): the landmarks stage
    /// records its body, the episodes follow it, the evaluation runs it.
    pub urdf: Option<PathBuf>,
    pub episodes_per_scene: usize,
    /// Episodes each agent is evaluated on (the first N of the split).
    pub eval_episodes: usize,
    pub record_episodes: usize,
    /// Trained policies (`SKILL=RUN`) for the RL agents; none given: the
    /// runs in `OUT/runs/<skill>/` that hold a `model.bpk`.
    pub policies: Vec<(String, PathBuf)>,
    /// The shipped trained skills (`models/`), for every skill neither
    /// `policies` nor `OUT/runs/` gives; `None`: those rows are left out.
    pub shipped: Option<Shipped>,
    /// A segmenter for the learned semantic column (`hlpo eval
    /// --segmenter`: a `hlpo train segmenter` run or `MODEL.onnx`);
    /// `None`: the one `shipped` holds, if any.
    pub segmenter: Option<PathBuf>,
    /// The evaluation's semantic columns (`gt`, `learned`, `noisy`, in
    /// `hlpo eval --semantic`'s order); `None`: `gt,learned` when a
    /// segmenter is given or shipped, else `gt,noisy`.
    pub semantic: Option<Vec<String>>,
    /// `hlpo eval --segmenter-confidence`: the segmenter's goal classes
    /// only at this softmax probability or more (a run's segmenter only).
    pub segmenter_confidence: Option<f32>,
    pub seed: u64,
    /// Rerun every stage.
    pub force: bool,
    /// Where the stage tools are (the folder of this executable).
    pub tools: PathBuf,
}

/// A models folder: `PRESET/SKILL/` run folders listed in its `SHA256SUMS`
/// (`agents::registry::SHIPPED` says which policy each one is).
#[derive(Clone, Debug)]
pub struct Shipped {
    pub dir: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{0}")]
    Setup(String),
    #[error("stage `{stage}` failed ({status}): {command}")]
    Stage {
        stage: String,
        status: String,
        command: String,
    },
}

fn file_err(path: &Path, e: impl std::fmt::Display) -> PipelineError {
    PipelineError::File {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// Files a stage writes that are not part of its reproducible output.
fn is_volatile(path: &Path) -> bool {
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
    matches!(name, "timings.json" | "throughput.jsonl") || name.ends_with(".partial")
}

/// Every file under `path` (itself if a file), sorted, volatile ones left
/// out.
fn files_under(path: &Path) -> Result<Vec<PathBuf>, PipelineError> {
    let mut out = Vec::new();
    if path.is_file() {
        out.push(path.to_owned());
    } else if path.is_dir() {
        let mut entries: Vec<PathBuf> = std::fs::read_dir(path)
            .map_err(|e| file_err(path, format!("cannot list: {e}")))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .collect();
        entries.sort();
        for e in entries {
            out.extend(files_under(&e)?);
        }
    }
    out.retain(|p| !is_volatile(p));
    Ok(out)
}

fn hash_file(path: &Path, h: &mut Fnv1a64) -> Result<(), PipelineError> {
    let mut f =
        std::fs::File::open(path).map_err(|e| file_err(path, format!("cannot read: {e}")))?;
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f
            .read(&mut buf)
            .map_err(|e| file_err(path, format!("cannot read: {e}")))?;
        if n == 0 {
            return Ok(());
        }
        h.words(&buf[..n]);
    }
}

/// Hash of each file under `paths`, keyed by its path relative to `root`
/// (a missing path has no entries).
pub fn hashes(root: &Path, paths: &[PathBuf]) -> Result<BTreeMap<String, String>, PipelineError> {
    let mut out = BTreeMap::new();
    for p in paths {
        for f in files_under(p)? {
            let mut h = Fnv1a64::default();
            hash_file(&f, &mut h)?;
            let rel = f.strip_prefix(root).unwrap_or(&f);
            out.insert(rel.to_string_lossy().replace('\\', "/"), h.hex());
        }
    }
    Ok(out)
}

/// One tool run.
struct Stage {
    name: String,
    tool: &'static str,
    args: Vec<OsString>,
    inputs: Vec<PathBuf>,
    outputs: Vec<PathBuf>,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
struct Record {
    key: String,
    outputs: BTreeMap<String, String>,
    command: String,
    seconds: f64,
}

/// What `pipeline.json` keeps between runs.
#[derive(Debug, Default, Serialize, Deserialize)]
struct Ledger {
    stages: BTreeMap<String, Record>,
}

#[derive(Clone, Debug, Serialize)]
pub struct StageReport {
    pub name: String,
    pub command: String,
    pub seconds: f64,
    pub reused: bool,
}

/// What one pipeline run did.
#[derive(Debug, Serialize)]
pub struct Report {
    pub out: PathBuf,
    pub stages: Vec<StageReport>,
    pub report: PathBuf,
    pub results: Value,
    pub skipped: Vec<String>,
}

fn quote(a: &std::ffi::OsStr) -> String {
    let s = a.to_string_lossy();
    if !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=,:+".contains(c))
    {
        s.into_owned()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

struct Runner<'a> {
    opts: &'a Options,
    ledger: Ledger,
    ledger_path: PathBuf,
    reports: Vec<StageReport>,
}

/// The executable of stage tool `tool` in the folder `tools`.
fn tool_path(tools: &Path, tool: &str) -> PathBuf {
    tools.join(format!("{tool}{}", std::env::consts::EXE_SUFFIX))
}

/// Write `bytes` to `path` (atomically) unless it already holds them, so a
/// rerun leaves current files and their times alone.
fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<(), PipelineError> {
    if std::fs::read(path).ok().as_deref() != Some(bytes) {
        scene::output::write_atomic(path, bytes).map_err(|e| file_err(path, e))?;
    }
    Ok(())
}

impl Runner<'_> {
    fn tool_path(&self, tool: &str) -> PathBuf {
        tool_path(&self.opts.tools, tool)
    }

    fn key(&self, stage: &Stage) -> Result<String, PipelineError> {
        let mut h = Fnv1a64::default();
        let tool = self.tool_path(stage.tool);
        let meta = std::fs::metadata(&tool).map_err(|e| file_err(&tool, e))?;
        let mtime = meta
            .modified()
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        h.words(stage.tool.as_bytes());
        h.words(&meta.len().to_le_bytes());
        h.words(&mtime.to_le_bytes());
        for a in &stage.args {
            h.words(a.as_encoded_bytes());
        }
        for (path, hash) in hashes(&self.opts.out, &stage.inputs)? {
            h.words(path.as_bytes());
            h.words(hash.as_bytes());
        }
        Ok(h.hex())
    }

    fn run(&mut self, stage: Stage) -> Result<(), PipelineError> {
        let tool = self.tool_path(stage.tool);
        let command = std::iter::once(stage.tool.to_string())
            .chain(stage.args.iter().map(|a| quote(a)))
            .collect::<Vec<_>>()
            .join(" ");
        let key = self.key(&stage)?;
        let current = self.ledger.stages.get(&stage.name).is_some_and(|r| {
            r.key == key && hashes(&self.opts.out, &stage.outputs).is_ok_and(|h| h == r.outputs)
        });
        let step = self.reports.len() + 1;
        if current && !self.opts.force {
            eprintln!("[{step}] {}: current, reused", stage.name);
            self.reports.push(StageReport {
                name: stage.name,
                command,
                seconds: 0.0,
                reused: true,
            });
            return Ok(());
        }
        eprintln!("[{step}] {}: {command}", stage.name);
        let logs = self.opts.out.join("logs");
        std::fs::create_dir_all(&logs).map_err(|e| file_err(&logs, e))?;
        let log = logs.join(format!("{}.out", stage.name));
        let started = Instant::now();
        let output = std::process::Command::new(&tool)
            .args(&stage.args)
            .stderr(std::process::Stdio::inherit())
            .output()
            .map_err(|e| file_err(&tool, format!("cannot run: {e}")))?;
        let seconds = (started.elapsed().as_secs_f64() * 10.0).round() / 10.0;
        std::fs::write(&log, &output.stdout).map_err(|e| file_err(&log, e))?;
        if !output.status.success() {
            self.ledger.stages.remove(&stage.name);
            self.save_ledger()?;
            return Err(PipelineError::Stage {
                stage: stage.name,
                status: output.status.to_string(),
                command,
            });
        }
        let record = Record {
            key,
            outputs: hashes(&self.opts.out, &stage.outputs)?,
            command: command.clone(),
            seconds,
        };
        self.ledger.stages.insert(stage.name.clone(), record);
        self.save_ledger()?;
        self.reports.push(StageReport {
            name: stage.name,
            command,
            seconds,
            reused: false,
        });
        Ok(())
    }

    fn save_ledger(&self) -> Result<(), PipelineError> {
        let v = serde_json::to_value(&self.ledger).expect("ledger JSON");
        scene::output::write_json(&self.ledger_path, &v).map_err(|e| file_err(&self.ledger_path, e))
    }
}

fn os(s: impl Into<OsString>) -> OsString {
    s.into()
}

/// The scene folder's files a later stage reads (everything but timings).
const SCENE_FILES: &[&str] = &[
    "scene.glb",
    "scene.json",
    "scene.semantic.glb",
    "scene.semantic.txt",
    "objects.json",
    "preview.png",
];

/// The files a `--segmenter` reads: `MODEL.onnx` and its JSON, or a
/// segmenter run's config and weights.
fn segmenter_files(seg: &Path) -> [PathBuf; 2] {
    if sim::segment::is_onnx_model(seg) {
        [seg.to_owned(), sim::segment::onnx_spec_path(seg)]
    } else {
        [seg.join("config.json"), seg.join("model.bpk")]
    }
}

/// Run the chain. Outputs under `opts.out`: `scans.e57` + `truth/` (sample),
/// `scene/`, `stats/`, `episodes/`, `eval/`, `report/`, `logs/`,
/// `pipeline.json`.
pub fn run(opts: &Options) -> Result<Report, PipelineError> {
    let out = &opts.out;
    for p in opts
        .scans
        .iter()
        .chain(&opts.objects)
        .chain(&opts.room_stats)
        .chain(&opts.urdf)
    {
        if !p.is_file() {
            return Err(file_err(p, "no such file"));
        }
    }
    if let Some(seg) = &opts.segmenter {
        if let Some(p) = segmenter_files(seg).iter().find(|p| !p.is_file()) {
            return Err(file_err(p, "no such file (--segmenter)"));
        }
    }
    match (&opts.segmenter, opts.segmenter_confidence) {
        (None, Some(_)) => {
            return Err(PipelineError::Setup(
                "--segmenter-confidence without --segmenter: nothing would read it".into(),
            ))
        }
        // Refused here, not by the eval stage after the others ran.
        (Some(seg), Some(_)) if sim::segment::is_onnx_model(seg) => {
            return Err(PipelineError::Setup(
                "--segmenter-confidence is for a `hlpo train segmenter` run: an ONNX model's scores are not known to be logits".into(),
            ))
        }
        _ => {}
    }
    // Trained skills: those given, else the runs found in OUT/runs/SKILL.
    let found;
    let opts = if opts.policies.is_empty() {
        found = Options {
            policies: agents::registry::policy_keys()
                .into_iter()
                .map(|s| (s.to_string(), opts.out.join("runs").join(s)))
                .filter(|(_, run)| run.join("model.bpk").is_file())
                .collect(),
            ..opts.clone()
        };
        &found
    } else {
        opts
    };
    for (skill, run) in &opts.policies {
        if !run.join("model.bpk").is_file() {
            return Err(file_err(
                run,
                format!("not a training run (no model.bpk) for `{skill}`"),
            ));
        }
    }
    // The shipped skills fill in the rest, their digests checked first (a
    // truncated or replaced file stops the run here, named).
    let mut shipped_files = Vec::new();
    let mut shipped_skills = Vec::new();
    if let Some(m) = &opts.shipped {
        let listed = agents::registry::shipped_runs(&m.dir).map_err(PipelineError::Setup)?;
        for run in listed {
            if opts.policies.iter().any(|(s, _)| s == run.key) {
                continue;
            }
            let files = [
                format!("{}/config.json", run.dir()),
                format!("{}/model.bpk", run.dir()),
            ];
            let names: Vec<&str> = files.iter().map(String::as_str).collect();
            let checked = scene::checksums::verify(&m.dir, &names).map_err(PipelineError::Setup)?;
            shipped_files.extend(checked.into_iter().map(|(path, _)| path));
            shipped_skills.push(run);
        }
    }
    // The learned column's segmenter: the one given, else the shipped one
    // (checked like the skills; `hlpo eval --models` loads it).
    let mut shipped_segmenter = false;
    if let (None, Some(m)) = (&opts.segmenter, &opts.shipped) {
        if sim::segment::ships_segmenter(&m.dir).map_err(PipelineError::Setup)? {
            let checked = scene::checksums::verify(&m.dir, &sim::segment::SHIPPED_FILES)
                .map_err(PipelineError::Setup)?;
            shipped_files.extend(checked.into_iter().map(|(path, _)| path));
            shipped_segmenter = true;
        }
    }
    if let (Some(m), false) = (&opts.shipped, shipped_files.is_empty()) {
        shipped_files.push(m.dir.join(scene::checksums::MANIFEST));
    }
    let learned = opts.segmenter.is_some() || shipped_segmenter;
    let semantic = match &opts.semantic {
        None if learned => "gt,learned".to_string(),
        None => "gt,noisy".to_string(),
        Some(modes) => {
            if let Some(m) = modes
                .iter()
                .find(|m| !["gt", "learned", "noisy"].contains(&m.as_str()))
            {
                return Err(PipelineError::Setup(format!(
                    "--semantic {m}: not a semantic mode (gt, learned, noisy)"
                )));
            }
            if modes.is_empty() {
                return Err(PipelineError::Setup("--semantic: no mode given".into()));
            }
            if modes.iter().any(|m| m == "learned") && !learned {
                return Err(PipelineError::Setup(
                    "--semantic learned needs --segmenter RUN|MODEL.onnx or a models folder that ships a segmenter".into(),
                ));
            }
            modes.join(",")
        }
    };
    let mut needed = vec![
        "scan2scene",
        "mklandmarks",
        "roomstats",
        "mkepisodes",
        "hlpo",
    ];
    if opts.scans.is_empty() {
        needed.push("virtualscan");
    }
    for t in &needed {
        let p = tool_path(&opts.tools, t);
        if !p.is_file() {
            return Err(PipelineError::Setup(format!(
                "{}: the stage tool `{t}` is not there; build every tool first: `cargo build --release --workspace --bins`",
                p.display()
            )));
        }
    }
    std::fs::create_dir_all(out).map_err(|e| file_err(out, format!("cannot create: {e}")))?;
    let ledger_path = out.join("pipeline.json");
    let ledger = if ledger_path.exists() {
        let bytes = std::fs::read(&ledger_path).map_err(|e| file_err(&ledger_path, e))?;
        serde_json::from_slice(&bytes)
            .map_err(|e| file_err(&ledger_path, format!("not a pipeline ledger: {e}")))?
    } else {
        Ledger::default()
    };
    let mut r = Runner {
        opts,
        ledger,
        ledger_path,
        reports: Vec::new(),
    };
    let mut skipped = Vec::new();

    // 1. Scans: the embedded sample, or the user's.
    let (scans, objects): (Vec<PathBuf>, Option<PathBuf>) = if opts.scans.is_empty() {
        r.run(Stage {
            name: "scans".into(),
            tool: "virtualscan",
            args: vec![os("--sample"), os("--no-ptx"), os("--out"), out.into()],
            inputs: vec![],
            outputs: vec![out.join("scans.e57"), out.join("truth")],
        })?;
        (
            vec![out.join("scans.e57")],
            Some(out.join("truth/objects.json")),
        )
    } else {
        (opts.scans.clone(), opts.objects.clone())
    };

    // 2. The scene.
    let scene = out.join("scene");
    let mut args: Vec<OsString> = scans.iter().map(|p| p.into()).collect();
    args.extend([os("--out"), scene.clone().into()]);
    if let Some(o) = &objects {
        args.extend([os("--objects"), o.into()]);
    }
    args.push(os("--json"));
    let scene_files: Vec<PathBuf> = SCENE_FILES.iter().map(|f| scene.join(f)).collect();
    // Without objects the folder's objects.json is the proposals' output,
    // and the semantic files with scene.json (whose `semantic` entry and
    // hashes it updates) the semantic stage's, not the build's.
    let proposing = objects.is_none();
    let build_outputs: Vec<PathBuf> = if proposing {
        vec![scene.join("scene.glb"), scene.join("preview.png")]
    } else {
        scene_files.clone()
    };
    r.run(Stage {
        name: "build".into(),
        tool: "scan2scene",
        args: std::iter::once(os("build")).chain(args).collect(),
        inputs: scans.iter().cloned().chain(objects.clone()).collect(),
        outputs: build_outputs,
    })?;

    // 2b. A building without annotations: object proposals from the mesh
    // (a rerun keeps every label a person gave), and once some are
    // labelled, the semantic files from them.
    let objects_file = scene.join(scene::folder::OBJECTS);
    let mut goal_objects = 0;
    if proposing {
        r.run(Stage {
            name: "propose".into(),
            tool: "mklandmarks",
            args: vec![
                os("object"),
                os("propose"),
                scene.clone().into(),
                os("--json"),
            ],
            inputs: vec![scene.join("scene.glb")],
            outputs: vec![
                objects_file.clone(),
                scene.join(landmarks::propose::PICTURE),
            ],
        })?;
        let listed = scene::objects::read(&objects_file).map_err(|e| PipelineError::File {
            path: e.path,
            message: e.message,
        })?;
        goal_objects = listed
            .iter()
            .filter(|o| scene::vocab::objectnav_index(&o.category).is_some())
            .count();
        if goal_objects > 0 {
            r.run(Stage {
                name: "semantic".into(),
                tool: "scan2scene",
                args: vec![os("semantic"), scene.clone().into(), os("--json")],
                inputs: vec![scene.join("scene.glb"), objects_file.clone()],
                outputs: vec![
                    scene.join("scene.semantic.glb"),
                    scene.join("scene.semantic.txt"),
                    scene.join("scene.json"),
                ],
            })?;
        } else {
            let unlabelled = listed.len();
            let message = format!(
                "episodes and evaluation: {unlabelled} object proposals in {}, none of them labelled with an ObjectNav category yet (ObjectNav goals are objects). Label them in the browser — `mklandmarks serve {}` (click a box, pick its category; draw what was missed) — or from the command line — `mklandmarks object set {} --id ID --category CATEGORY` (also `object add`, `move`, `remove`) — then run this command again: it goes on from here",
                objects_file.display(),
                scene.display(),
                scene.display()
            );
            skipped.push(message);
        }
    }

    // 3. The object-to-room statistic: over the embedded houses, unless given.
    let stats = match &opts.room_stats {
        Some(p) => p.clone(),
        None => {
            let houses = out.join("stats/houses");
            std::fs::create_dir_all(&houses).map_err(|e| file_err(&houses, e))?;
            let mut folders = Vec::new();
            for (name, bytes) in HOUSES {
                let file = houses.join(format!("{name}.json"));
                write_if_changed(&file, bytes)?;
                let folder = out.join("stats/thor").join(name);
                r.run(Stage {
                    name: format!("import-{name}"),
                    tool: "mklandmarks",
                    args: vec![
                        os("import-ai2thor"),
                        file.clone().into(),
                        os("--out"),
                        folder.clone().into(),
                    ],
                    inputs: vec![file],
                    outputs: vec![folder.clone()],
                })?;
                folders.push(folder);
            }
            let behavior = out.join("stats/behavior/combined_room_object_list.json");
            std::fs::create_dir_all(behavior.parent().expect("a file in a folder"))
                .map_err(|e| file_err(&behavior, e))?;
            write_if_changed(&behavior, BEHAVIOR_ROOMS)?;
            let json = out.join("stats/room_stats.json");
            let mut args: Vec<OsString> = folders.iter().map(|f| f.into()).collect();
            args.extend([os("--behavior"), behavior.clone().into()]);
            args.extend([os("--out"), json.clone().into(), os("--json")]);
            let mut inputs = folders;
            inputs.push(behavior);
            r.run(Stage {
                name: "roomstats".into(),
                tool: "roomstats",
                args,
                inputs,
                outputs: vec![
                    json.clone(),
                    json.with_extension("png"),
                    json.with_extension("csv"),
                ],
            })?;
            json
        }
    };

    // 4. Rooms and landmarks, typed by the statistic. landmarks.json is an
    // output, not an input: a hand edit makes the outputs stale and reruns
    // `auto`, which keeps it.
    let landmarks = scene.join("landmarks.json");
    // The body, when given: chosen here once (auto records it), run by eval.
    let body_args: Vec<OsString> = match &opts.urdf {
        Some(u) => vec![os("--urdf"), u.clone().into()],
        None => Vec::new(),
    };
    let mut args = vec![
        os("auto"),
        scene.clone().into(),
        os("--stats"),
        stats.clone().into(),
        os("--json"),
    ];
    args.extend(body_args.iter().cloned());
    r.run(Stage {
        name: "landmarks".into(),
        tool: "mklandmarks",
        args,
        inputs: scene_files
            .iter()
            .cloned()
            .chain([stats.clone()])
            .chain(opts.urdf.clone())
            .collect(),
        outputs: vec![landmarks.clone(), scene.join("landmarks.png")],
    })?;

    let report_dir = out.join("report");
    let episodes = out.join("episodes");
    let eval = out.join("eval");
    let has_objects = objects.is_some() || goal_objects > 0;
    if has_objects {
        // 5. Episodes.
        r.run(Stage {
            name: "episodes".into(),
            tool: "mkepisodes",
            args: vec![
                scene.clone().into(),
                os("--out"),
                episodes.clone().into(),
                os("--splits"),
                os("val=1"),
                os("--episodes-per-scene"),
                os(opts.episodes_per_scene.to_string()),
                os("--seed"),
                os(opts.seed.to_string()),
                os("--json"),
            ],
            inputs: scene_files
                .iter()
                .cloned()
                .chain([landmarks.clone()])
                .collect(),
            outputs: vec![episodes.clone()],
        })?;

        // 6. Evaluation: the classical agents, the RL ones whose policies
        // are given.
        let given: Vec<&str> = opts
            .policies
            .iter()
            .map(|(s, _)| s.as_str())
            .chain(shipped_skills.iter().map(|r| r.key))
            .collect();
        let agents = agents::registry::REGISTRY
            .iter()
            .filter(|a| a.policies.iter().all(|n| given.contains(n)))
            .map(|a| a.name)
            .collect::<Vec<_>>()
            .join(",");
        let mut args = vec![
            os("eval"),
            os("--dataset"),
            episodes.clone().into(),
            os("--split"),
            os("val"),
            os("--agent"),
            os(agents),
            os("--semantic"),
            os(&semantic),
            os("--room-stats"),
            stats.clone().into(),
            os("--episodes"),
            os(opts.eval_episodes.to_string()),
            os("--seed"),
            os(opts.seed.to_string()),
            os("--record"),
            report_dir.join("recordings").into(),
            os("--record-episodes"),
            os(opts.record_episodes.to_string()),
            os("--out"),
            eval.clone().into(),
            os("--json"),
        ];
        args.extend(body_args);
        let mut inputs: Vec<PathBuf> = scene_files
            .iter()
            .cloned()
            .chain([landmarks.clone(), episodes.clone(), stats.clone()])
            .chain(opts.urdf.clone())
            .collect();
        for (skill, run) in &opts.policies {
            let mut spec = OsString::from(format!("{skill}="));
            spec.push(run);
            args.extend([os("--policy"), spec]);
            inputs.extend([run.join("model.bpk"), run.join("config.json")]);
        }
        if let Some(seg) = &opts.segmenter {
            args.extend([os("--segmenter"), seg.clone().into()]);
            inputs.extend(segmenter_files(seg));
        }
        if let Some(p) = opts.segmenter_confidence {
            args.extend([os("--segmenter-confidence"), os(p.to_string())]);
        }
        if let (Some(m), false) = (&opts.shipped, shipped_files.is_empty()) {
            args.extend([os("--models"), m.dir.clone().into()]);
            inputs.extend(shipped_files.iter().cloned());
        }
        r.run(Stage {
            name: "eval".into(),
            tool: "hlpo",
            args,
            inputs,
            outputs: vec![eval.clone(), report_dir.join("recordings")],
        })?;
    }

    // 7. The report folder.
    // Every trained skill's run folder, for its training curves.
    let trained: Vec<(String, PathBuf)> = opts
        .policies
        .iter()
        .cloned()
        .chain(shipped_skills.iter().filter_map(|run| {
            let m = opts.shipped.as_ref()?;
            Some((run.key.to_string(), m.dir.join(run.dir())))
        }))
        .collect();
    let results = write_report(
        opts, &trained, &r.reports, &scene, &stats, &eval, &episodes, &skipped,
    )?;
    Ok(Report {
        out: out.clone(),
        stages: r.reports,
        report: report_dir,
        results,
        skipped,
    })
}

/// For the virtual sample: how many truth rooms a landmark covers (its
/// outline holds the truth centre) and how many of those are typed right.
fn landmarks_against_truth(truth: &Path, landmarks: &Path) -> Option<Value> {
    let truth: Value = serde_json::from_slice(&std::fs::read(truth).ok()?).ok()?;
    let rooms = landmarks::quality::truth_rooms(&truth).ok()?;
    let marks = landmarks::file::Landmarks::read(landmarks).ok()?;
    let (mut found, mut typed) = (0, 0);
    for t in &rooms {
        let c = [t.centre[0], t.centre[2]];
        if let Some(m) = marks
            .rooms
            .iter()
            .find(|m| landmarks::file::contains(&m.polygon, c))
        {
            found += 1;
            typed += usize::from(m.room_type == t.room_type);
        }
    }
    Some(json!({"rooms": rooms.len(), "found": found, "typed_right": typed}))
}

fn copy_into(from: &Path, dir: &Path, name: &str) -> Result<Option<String>, PipelineError> {
    if !from.is_file() {
        return Ok(None);
    }
    let bytes = std::fs::read(from).map_err(|e| file_err(from, e))?;
    write_if_changed(&dir.join(name), &bytes)?;
    Ok(Some(name.to_string()))
}

#[allow(clippy::too_many_arguments)]
fn write_report(
    opts: &Options,
    trained: &[(String, PathBuf)],
    stages: &[StageReport],
    scene: &Path,
    stats: &Path,
    eval: &Path,
    episodes: &Path,
    skipped: &[String],
) -> Result<Value, PipelineError> {
    let dir = opts.out.join("report");
    let figures_dir = dir.join("figures");
    std::fs::create_dir_all(&figures_dir).map_err(|e| file_err(&figures_dir, e))?;
    let mut figures: Vec<(String, &str)> = Vec::new();
    for (from, name, what) in [
        (
            scene.join("preview.png"),
            "scene_preview.png",
            "the reconstructed scene from above",
        ),
        (
            scene.join("landmarks.png"),
            "landmarks.png",
            "rooms, centres and types (landmarks)",
        ),
        (
            scene.join(landmarks::propose::PICTURE),
            "objects.png",
            "object proposals (orange, by id) and labelled objects (blue)",
        ),
        (
            stats.with_extension("png"),
            "room_stats.png",
            "P(room type | category), the paper's Fig. 3",
        ),
        (
            episodes.join("geodesic_distances.png"),
            "episode_geodesic_distances.png",
            "episode start-to-goal geodesic distances",
        ),
        (
            episodes.join("goal_categories.png"),
            "episode_goal_categories.png",
            "episodes per goal category",
        ),
    ] {
        if let Some(n) = copy_into(&from, &figures_dir, name)? {
            figures.push((format!("figures/{n}"), what));
        }
    }
    for (skill, run) in trained {
        let name = format!("training_{skill}.png");
        if let Some(n) = copy_into(&run.join("curves.png"), &figures_dir, &name)? {
            figures.push((format!("figures/{n}"), "training curves"));
        }
    }
    // Trajectory maps: the recorder's Fig. 1-style picture of each recorded
    // episode, linked from the summary.
    let recordings = dir.join("recordings");
    let mut trajectories = Vec::new();
    for f in files_under(&recordings)? {
        if f.extension().and_then(|e| e.to_str()) == Some("png") {
            trajectories.push(
                f.strip_prefix(&dir)
                    .unwrap_or(&f)
                    .to_string_lossy()
                    .replace('\\', "/"),
            );
        }
    }
    let results_md = std::fs::read_to_string(eval.join("results.md")).unwrap_or_default();
    let results: Value = std::fs::read(eval.join("results.json"))
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok())
        .unwrap_or(Value::Null);
    if !results_md.is_empty() {
        copy_into(&eval.join("results.md"), &dir, "results.md")?;
        copy_into(&eval.join("results.json"), &dir, "results.json")?;
    }

    let truth_check = landmarks_against_truth(
        &opts.out.join("truth/rooms.json"),
        &scene.join("landmarks.json"),
    );

    let mut md = String::from("# Pipeline report\n\n");
    md.push_str(&format!(
        "Input: {}. Every stage is its own tool; the command lines below rerun them by hand.\n\n",
        if opts.scans.is_empty() {
            "the embedded virtual sample (`virtualscan --sample`)".to_string()
        } else {
            opts.scans
                .iter()
                .map(|p| format!("`{}`", p.display()))
                .collect::<Vec<_>>()
                .join(", ")
        }
    ));
    md.push_str("| stage | command | seconds |\n|---|---|---|\n");
    for s in stages {
        let secs = if s.reused {
            "reused".to_string()
        } else {
            format!("{:.1}", s.seconds)
        };
        md.push_str(&format!("| {} | `{}` | {secs} |\n", s.name, s.command));
    }
    for s in skipped {
        md.push_str(&format!("\nSkipped: {s}.\n"));
    }
    if let Some(t) = &truth_check {
        md.push_str(&format!(
            "\nLandmarks against the virtual scanner's truth rooms: {} of {} truth rooms have a landmark whose outline holds their centre; {} of those have the true type.\n",
            t["found"], t["rooms"], t["typed_right"]
        ));
    }
    if !results_md.is_empty() {
        md.push('\n');
        md.push_str(&results_md.replacen("# Results", "## Results", 1));
    }
    md.push_str("\n## Figures\n\n");
    for (path, what) in &figures {
        md.push_str(&format!("- {what}: [{path}]({path})\n"));
    }
    if !trajectories.is_empty() {
        md.push_str(&format!(
            "\n## Recorded episodes\n\n{} recorded episodes (the first ones of each agent and semantic mode), each an MCAP file beside its trajectory map (open the MCAP in Foxglove):\n\n",
            trajectories.len()
        ));
        for t in &trajectories {
            md.push_str(&format!("- [{t}]({t})\n"));
        }
    }
    let summary_md = dir.join("summary.md");
    scene::output::write_atomic(&summary_md, md.as_bytes())
        .map_err(|e| file_err(&summary_md, e))?;

    // Hashes of every reproducible output: the determinism check compares
    // these between runs (times and logs left out).
    let mut hashed: Vec<PathBuf> = ["scans.e57", "truth", "scene", "stats", "episodes", "eval"]
        .iter()
        .map(|p| opts.out.join(p))
        .collect();
    hashed.push(dir.join("recordings"));
    hashed.push(figures_dir);
    let summary = json!({
        "input": if opts.scans.is_empty() { json!("sample") } else { json!(opts.scans) },
        "stages": stages.iter().map(|s| json!({"name": s.name, "command": s.command})).collect::<Vec<_>>(),
        "results": results,
        "figures": figures.iter().map(|(p, _)| p).collect::<Vec<_>>(),
        "recordings": trajectories,
        "skipped": skipped,
        "landmarks_against_truth": truth_check,
        "hashes": hashes(&opts.out, &hashed)?,
    });
    let timings = dir.join("timings.json");
    let times = json!(stages
        .iter()
        .map(|s| json!({"name": s.name, "seconds": s.seconds, "reused": s.reused}))
        .collect::<Vec<_>>());
    scene::output::write_json(&timings, &times).map_err(|e| file_err(&timings, e))?;
    let summary_json = dir.join("summary.json");
    scene::output::write_json(&summary_json, &summary).map_err(|e| file_err(&summary_json, e))?;
    Ok(summary["results"].clone())
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    /// A stand-in tool: copies its first argument to its second and counts
    /// its runs in `runs.txt` beside itself.
    fn fake_tool(dir: &Path) {
        let p = dir.join("copier");
        std::fs::write(
            &p,
            "#!/bin/sh\necho run >> \"$(dirname \"$0\")/runs.txt\"\ncp \"$1\" \"$2\"\n",
        )
        .unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    }

    fn runs(dir: &Path) -> usize {
        std::fs::read_to_string(dir.join("runs.txt"))
            .map(|s| s.lines().count())
            .unwrap_or(0)
    }

    #[test]
    fn stages_rerun_only_when_inputs_or_outputs_changed() {
        let tools = tempfile::tempdir().unwrap();
        let out = tempfile::tempdir().unwrap();
        fake_tool(tools.path());
        let opts = Options {
            scans: vec![],
            objects: None,
            out: out.path().to_owned(),
            room_stats: None,
            urdf: None,
            episodes_per_scene: 1,
            eval_episodes: 1,
            record_episodes: 0,
            policies: vec![],
            shipped: None,
            segmenter: None,
            semantic: None,
            segmenter_confidence: None,
            seed: 0,
            force: false,
            tools: tools.path().to_owned(),
        };
        let input = out.path().join("in.txt");
        let output = out.path().join("out.txt");
        std::fs::write(&input, "one").unwrap();
        let pass = |force: bool| {
            let opts = Options {
                force,
                ..opts.clone()
            };
            let ledger_path = out.path().join("pipeline.json");
            let ledger = std::fs::read(&ledger_path)
                .ok()
                .map(|b| serde_json::from_slice(&b).unwrap())
                .unwrap_or_default();
            let mut r = Runner {
                opts: &opts,
                ledger,
                ledger_path,
                reports: vec![],
            };
            r.run(Stage {
                name: "copy".into(),
                tool: "copier",
                args: vec![input.clone().into(), output.clone().into()],
                inputs: vec![input.clone()],
                outputs: vec![output.clone()],
            })
            .unwrap();
            r.reports[0].reused
        };
        assert!(!pass(false), "first run");
        assert_eq!(std::fs::read_to_string(&output).unwrap(), "one");
        assert!(pass(false), "nothing changed: reused");
        assert_eq!(runs(tools.path()), 1);
        std::fs::write(&output, "edited by hand").unwrap();
        assert!(!pass(false), "an output changed: rerun");
        assert_eq!(std::fs::read_to_string(&output).unwrap(), "one");
        std::fs::write(&input, "two").unwrap();
        assert!(!pass(false), "an input changed: rerun");
        assert_eq!(std::fs::read_to_string(&output).unwrap(), "two");
        assert!(pass(false));
        assert!(!pass(true), "--force");
        assert_eq!(runs(tools.path()), 4);
    }

    #[test]
    fn hashes_see_every_byte_and_skip_volatile_files() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir(d.join("sub")).unwrap();
        std::fs::write(d.join("sub/a.bin"), vec![7u8; 1 << 21]).unwrap();
        std::fs::write(d.join("sub/timings.json"), "1.2 s").unwrap();
        let first = hashes(d, &[d.join("sub")]).unwrap();
        assert_eq!(first.keys().collect::<Vec<_>>(), ["sub/a.bin"]);
        std::fs::write(d.join("sub/timings.json"), "3.4 s").unwrap();
        assert_eq!(hashes(d, &[d.join("sub")]).unwrap(), first);
        let mut bytes = vec![7u8; 1 << 21];
        bytes[(1 << 20) + 3] = 8;
        std::fs::write(d.join("sub/a.bin"), &bytes).unwrap();
        assert_ne!(hashes(d, &[d.join("sub")]).unwrap(), first);
        // Word hashing plus the length: split points matter.
        let (mut x, mut y) = (Fnv1a64::default(), Fnv1a64::default());
        x.words(b"ab").words(b"c");
        y.words(b"a").words(b"bc");
        assert_ne!(x.hex(), y.hex());
    }

    #[test]
    fn command_lines_are_quoted_for_a_shell() {
        assert_eq!(quote(std::ffi::OsStr::new("--out")), "--out");
        assert_eq!(quote(std::ffi::OsStr::new("my lab.e57")), "'my lab.e57'");
        assert_eq!(quote(std::ffi::OsStr::new("it's")), "'it'\\''s'");
    }
}
