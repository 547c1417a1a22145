//! The `hlpo` command: its arguments (string choices are `ValueEnum`s, so
//! clap lists them and refuses others), their checks, and the calls into
//! `sim`, `agents`, `hlpo-rl` and `pipeline`. The binary only calls
//! [`main`].

use agents::eval::{self, RecordOptions};
use agents::registry;
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use sim::env::{SimConfig, SuccessRule};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "hlpo",
    version,
    about = "ObjectNav simulation, agents and evaluation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run agents on a dataset split and report habitat-lab's measures.
    Eval(EvalArgs),
    /// Train a skill (pointnav, explore, reacher) or the E2E baseline
    /// (e2e) with PPO / DD-PPO, or a network of the data-preparation
    /// module: the RGB segmenter (segmenter) of the learned semantic
    /// column, depth from RGB (depth).
    Train(TrainArgs),
    /// The whole chain, scans to evaluated agents and a report folder, by
    /// running each stage's tool (the embedded sample unless --scans).
    Pipeline(PipelineArgs),
}

#[derive(clap::Args)]
struct PipelineArgs {
    /// Scan or mesh exports (E57, PTX, PTS, LAS/LAZ, PLY, OBJ, glb); none:
    /// the embedded virtual sample.
    #[arg(long, num_args = 1..)]
    scans: Vec<PathBuf>,
    /// Object annotations (objects.json) for the scans: ObjectNav goals.
    #[arg(long)]
    objects: Option<PathBuf>,
    /// Output folder (scene/, episodes/, eval/, report/, …).
    #[arg(long, default_value = "sample")]
    out: PathBuf,
    /// An object-to-room statistic instead of the one from the embedded
    /// AI2-THOR houses.
    #[arg(long)]
    room_stats: Option<PathBuf>,
    /// The robot's URDF (default: Habitat's ObjectNav agent): the landmarks,
    /// episodes and evaluation are for its body.
    #[arg(long)]
    urdf: Option<PathBuf>,
    #[arg(long, default_value_t = 1000)]
    episodes_per_scene: usize,
    /// Episodes each agent is evaluated on.
    #[arg(long, default_value_t = 50)]
    eval_episodes: usize,
    /// Episodes recorded per agent and semantic mode (MCAP + trajectory
    /// map; an MCAP is a few MB).
    #[arg(long, default_value_t = 2)]
    record_episodes: usize,
    /// Trained policies for the RL agents, SKILL=RUN (repeatable); none
    /// given: the runs in OUT/runs/SKILL that exist.
    #[arg(long)]
    policy: Vec<String>,
    /// The shipped trained skills, for every skill neither --policy nor
    /// OUT/runs gives (default: $HLPO_MODELS, else the source tree's
    /// `models/`).
    #[arg(long)]
    models: Option<PathBuf>,
    /// Leave the shipped skills out (only --policy and OUT/runs).
    #[arg(long)]
    no_shipped: bool,
    /// A segmenter for the learned semantic column (a `hlpo train
    /// segmenter` run folder, or MODEL.onnx with MODEL.json beside it);
    /// default: the models folder's shipped one, at p ≥ 0.8.
    #[arg(long)]
    segmenter: Option<PathBuf>,
    /// The evaluation's semantic columns, comma-separated (gt, learned,
    /// noisy; hlpo eval --semantic); default: gt,learned with a segmenter
    /// (given or shipped), else gt,noisy.
    #[arg(long, value_enum, value_delimiter = ',')]
    semantic: Option<Vec<SemanticArg>>,
    /// With a `hlpo train segmenter` run: its goal classes only at this
    /// softmax probability or more (hlpo eval --segmenter-confidence).
    #[arg(long)]
    segmenter_confidence: Option<f32>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rerun every stage even when its outputs are current.
    #[arg(long)]
    force: bool,
    #[arg(long)]
    json: bool,
}

/// What `hlpo train` trains.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum SkillArg {
    Pointnav,
    Explore,
    Reacher,
    /// The end-to-end baseline's single policy.
    E2e,
    /// The RGB → ObjectNav-category segmenter (`--semantic learned`),
    /// supervised by the semantic camera along the oracle's paths;
    /// scored on --held-out.
    Segmenter,
    /// Depth from RGB (`--depth learned`, for RGB-only robots),
    /// supervised by the depth camera on the segmenter's frames; scored
    /// on --held-out.
    Depth,
}

impl SkillArg {
    /// The RL skill (`None`: the segmenter or the depth network).
    fn skill(self) -> Option<hlpo_rl::presets::Skill> {
        use hlpo_rl::presets::Skill;
        match self {
            SkillArg::Pointnav => Some(Skill::PointNav),
            SkillArg::Explore => Some(Skill::Explore),
            SkillArg::Reacher => Some(Skill::Reacher),
            SkillArg::E2e => Some(Skill::E2e),
            SkillArg::Segmenter | SkillArg::Depth => None,
        }
    }
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum PresetArg {
    /// Small images and networks for a laptop-class CPU.
    CpuSmall,
    /// cpu-small without RGB (depth only; GoalReacher's is already).
    CpuSmallDepth,
    /// cpu-small-depth with an egocentric crop of the agent's own map
    /// stacked on the image (PointNav only; a named variant, not the
    /// paper's input).
    CpuSmallMap,
    /// The paper's supplementary settings.
    Paper,
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum DeviceArg {
    Cpu,
    /// burn's CUDA backend (a build with `--features cuda`).
    Cuda,
}

impl DeviceArg {
    fn kind(self) -> hlpo_rl::train::DeviceKind {
        use hlpo_rl::train::DeviceKind;
        match self {
            DeviceArg::Cpu => DeviceKind::Cpu,
            DeviceArg::Cuda => DeviceKind::Cuda,
        }
    }
}

#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum SuccessArg {
    /// Stop within --success-distance of a view point.
    Habitat,
    /// Stop within 1 m of a visible object of the category.
    Paper,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum SemanticArg {
    /// The semantic camera's ground truth.
    Gt,
    /// The "learned semantic" noise model (--noise-*).
    Noisy,
    /// A trained segmenter's goal mask from the RGB frame (--segmenter).
    Learned,
}

impl SemanticArg {
    fn name(self) -> &'static str {
        match self {
            SemanticArg::Gt => "gt",
            SemanticArg::Noisy => "noisy",
            SemanticArg::Learned => "learned",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum DepthArg {
    /// The depth camera's.
    Gt,
    /// A trained network's, from the RGB frame (--depth-net).
    Learned,
}

#[derive(clap::Args)]
struct TrainArgs {
    #[arg(value_enum)]
    skill: SkillArg,
    /// Dataset folder (ObjectNav-v1); its split's scenes are trained on.
    /// Repeatable: the scenes and episodes of every one, in order (e.g.
    /// truth meshes and their reconstructions).
    #[arg(long, required = true)]
    dataset: Vec<PathBuf>,
    #[arg(long, default_value = "train")]
    split: String,
    /// Where `scene_id`s are looked up; default: each dataset's parent.
    /// With one --dataset only.
    #[arg(long)]
    scenes: Option<PathBuf>,
    /// The skill's preset (default cpu-small; not for the segmenter).
    #[arg(long, value_enum)]
    preset: Option<PresetArg>,
    /// The run folder.
    #[arg(long)]
    out: PathBuf,
    /// Environment steps, over all workers (default 100000; not for the
    /// segmenter, which counts --epochs).
    #[arg(long)]
    steps: Option<u64>,
    /// The segmenter's held-out datasets (buildings no training dataset
    /// holds), scored after every epoch. Repeatable; segmenter only.
    #[arg(long)]
    held_out: Vec<PathBuf>,
    /// The held-out datasets' split.
    #[arg(long, default_value = "val")]
    held_out_split: String,
    /// The segmenter's passes over its training frames (default 8).
    #[arg(long)]
    epochs: Option<usize>,
    /// The segmenter decoder's kernel, 3 or 1 (default 3).
    #[arg(long)]
    decoder_kernel: Option<usize>,
    /// The segmenter's (or depth network's) first-level channels, a
    /// multiple of 4 (default 8; the next levels have 2× and 4×).
    #[arg(long)]
    base_channels: Option<usize>,
    /// DD-PPO workers, each with the preset's environments: threads of this
    /// process (default 1), processes of this machine with
    /// --worker-processes, or under `mpirun -np N` (a build with
    /// `--features mpi`) one per MPI process, N.
    #[arg(long)]
    workers: Option<usize>,
    /// Run the --workers as processes of this machine (this one and
    /// copies of it, linked by a Unix socket) instead of threads: the same
    /// steps bit for bit, and faster on CPU, where the threads' updates
    /// queue on burn-autodiff's process-wide lock.
    #[arg(long)]
    worker_processes: bool,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Continue the run in --out from its checkpoint.
    #[arg(long)]
    resume: bool,
    /// Checkpoint every N updates.
    #[arg(long, default_value_t = 10)]
    checkpoint_every: usize,
    #[arg(long, value_enum, default_value_t = DeviceArg::Cpu)]
    device: DeviceArg,
    /// Environments per worker (default: the preset's).
    #[arg(long)]
    envs: Option<usize>,
    /// Weight of the oracle teacher's cross-entropy in the loss at step 0
    /// (DAgger: the student drives, the geodesic oracle labels its states),
    /// falling linearly to 0 at --teacher-steps; default: the preset's.
    /// PointNav, GoalReacher and E2E only (Explore has no goal field).
    #[arg(long)]
    teacher_coef: Option<f32>,
    /// Environment steps over which the teacher's weight falls to 0.
    #[arg(long)]
    teacher_steps: Option<u64>,
    /// Train on noisy goal masks: the noise model of `hlpo eval --semantic
    /// noisy` at its default rates (misses, false blobs, confused objects)
    /// on every frame the policy sees; the reward and the teacher still
    /// read the true goal. GoalReacher and E2E only (they read the mask).
    #[arg(long)]
    semantic_noise: bool,
    /// Start from the weights of this run folder (or shipped skill folder,
    /// e.g. models/cpu-small-map/pointnav) instead of the seed's: fine-tune
    /// a trained skill, e.g. on reconstructions of your own buildings. It
    /// must be a run of the same skill and preset; config.json records its
    /// model.bpk's SHA-256, and PointNav's curriculum is skipped (the
    /// weights went through it).
    #[arg(long, value_name = "RUN")]
    init_from: Option<PathBuf>,
    /// The robot body (default: habitat's ObjectNav agent); it must be the
    /// body the dataset's episodes and the scenes' landmarks were made for.
    #[command(flatten)]
    body: landmarks::body::BodyArgs,
    /// Print the last update's metrics as JSON.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
struct EvalArgs {
    /// Dataset folder (ObjectNav-v1: `{split}/{split}.json.gz`).
    #[arg(long)]
    dataset: PathBuf,
    #[arg(long)]
    split: String,
    /// Where `scene_id`s are looked up (habitat's `scenes_dir`); default:
    /// the dataset folder's parent.
    #[arg(long)]
    scenes: Option<PathBuf>,
    #[arg(long, help = registry::help())]
    agent: String,
    /// The first N episodes of the split (all by default).
    #[arg(long)]
    episodes: Option<usize>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// One MCAP recording and one top-down picture per episode here
    /// (`DIR/<agent>/episode_<scene>_<id>.{mcap,png}`).
    #[arg(long)]
    record: Option<PathBuf>,
    /// How many episodes (the first ones) `--record` records.
    #[arg(long, default_value_t = 20)]
    record_episodes: usize,
    /// Per-episode rows (`episodes_<agent>.jsonl`) and the summary here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The success rule.
    #[arg(long, value_enum, default_value_t = SuccessArg::Habitat)]
    success: SuccessArg,
    #[arg(long, default_value_t = 0.1)]
    success_distance: f64,
    #[arg(long, default_value_t = 500)]
    max_steps: usize,
    /// Add habitat's `look_up`/`look_down` (30°) to the action space.
    #[arg(long)]
    tilt: bool,
    /// The robot body (default: habitat's ObjectNav agent); it must be the
    /// body the dataset's episodes and the scenes' landmarks were made for.
    #[command(flatten)]
    body: landmarks::body::BodyArgs,
    /// Semantic sensor modes, comma-separated, each a column of the report.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "gt")]
    semantic: Vec<SemanticArg>,
    /// The noisy semantic model's rates: per-frame miss of a goal in view,
    /// per-frame false blob, per-episode confusion of another object.
    #[arg(long, default_value_t = 0.3)]
    noise_miss: f64,
    #[arg(long, default_value_t = 0.1)]
    noise_false_positive: f64,
    #[arg(long, default_value_t = 0.03)]
    noise_confusion: f64,
    /// The segmenter of `--semantic learned`: a `hlpo train segmenter`
    /// run folder, or your own ONNX model (`NAME.onnx` with `NAME.json`
    /// beside it: input size and layout, normalisation, class names);
    /// default: the models folder's (`--models`) shipped segmenter.
    #[arg(long)]
    segmenter: Option<PathBuf>,
    /// With a `hlpo train segmenter` run: a pixel is a goal category only
    /// where the network's softmax probability is at least this (default
    /// 0: its arg max; the shipped segmenter's default is 0.8, chosen on
    /// validation buildings), trading the mask's recall for its precision.
    #[arg(long)]
    segmenter_confidence: Option<f32>,
    /// Where every agent's depth comes from: the depth camera (gt), or a
    /// network reading the RGB frame (learned, --depth-net), as for a
    /// robot with an RGB camera only.
    #[arg(long, value_enum, default_value_t = DepthArg::Gt)]
    depth: DepthArg,
    /// The network of `--depth learned`: a `hlpo train depth` run folder.
    #[arg(long)]
    depth_net: Option<PathBuf>,
    /// The object-to-room statistic (`roomstats`) HLPO's global policy
    /// ranks landmarks with.
    #[arg(long)]
    room_stats: Option<PathBuf>,
    /// With --room-stats, the HLPO agents leave a goal seen only inside
    /// (or at the walls of) landmarks whose type holds the category in
    /// fewer than this share of the statistic's rooms until every
    /// landmark has been explored (a segmenter's confusions fall in any
    /// room; a category fewer than 10 of its rooms hold is never judged);
    /// 0: no goal waits, the paper's controller.
    #[arg(long, default_value_t = agents::skills::IMPLAUSIBLE_SHARE)]
    implausible_share: f64,
    /// A trained policy for the RL agents, as SKILL=RUN (`hlpo train`'s
    /// run folder): pointnav, explore and reacher for `hlpo`, explore and
    /// reacher for `2rl`, e2e for `e2e-rl`. Repeatable.
    #[arg(long)]
    policy: Vec<String>,
    /// Where the shipped trained skills are (`PRESET/SKILL/` run folders
    /// and their `SHA256SUMS`), used for every skill no --policy gives;
    /// default: $HLPO_MODELS, else the source tree's `models/`.
    #[arg(long)]
    models: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

/// Parses the command line and runs the command; errors printed once.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Eval(a) => eval_cmd(a),
        Command::Train(a) => train_cmd(a),
        Command::Pipeline(a) => pipeline_cmd(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn scenes_dir_for(dataset: &std::path::Path, scenes: &Option<PathBuf>) -> Result<PathBuf> {
    Ok(match scenes {
        Some(d) => d.clone(),
        None => dataset
            .canonicalize()
            .with_context(|| format!("{}: cannot open", dataset.display()))?
            .parent()
            .map(|p| p.to_owned())
            .unwrap_or_else(|| PathBuf::from(".")),
    })
}

/// `scenes_dir_for` of every dataset.
fn scenes_dirs_for(datasets: &[PathBuf], scenes: &Option<PathBuf>) -> Result<Vec<PathBuf>> {
    datasets.iter().map(|d| scenes_dir_for(d, scenes)).collect()
}

/// Each dataset beside its scenes folder, as the trainer's loaders take
/// them.
fn pairs<'a>(
    datasets: &'a [PathBuf],
    scenes: &'a [PathBuf],
) -> Vec<(&'a std::path::Path, &'a std::path::Path)> {
    datasets
        .iter()
        .zip(scenes)
        .map(|(d, s)| (d.as_path(), s.as_path()))
        .collect()
}

/// A `--policy SKILL=RUN` argument.
fn parse_policy(spec: &str) -> Result<(&str, &str)> {
    spec.split_once('=')
        .with_context(|| format!("--policy `{spec}`: expected SKILL=RUN"))
}

fn pipeline_cmd(a: PipelineArgs) -> Result<()> {
    let tools = std::env::current_exe()
        .context("cannot find this executable")?
        .parent()
        .map(|p| p.to_owned())
        .unwrap_or_default();
    let mut policies = Vec::new();
    for p in &a.policy {
        let (skill, run) = parse_policy(p)?;
        policies.push((skill.to_string(), PathBuf::from(run)));
    }
    if a.eval_episodes == 0 || a.episodes_per_scene == 0 {
        bail!("--eval-episodes and --episodes-per-scene must be at least 1");
    }
    let opts = pipeline::Options {
        scans: a.scans,
        objects: a.objects,
        out: a.out,
        room_stats: a.room_stats,
        urdf: a.urdf,
        episodes_per_scene: a.episodes_per_scene,
        eval_episodes: a.eval_episodes,
        record_episodes: a.record_episodes,
        policies,
        shipped: (!a.no_shipped).then(|| pipeline::Shipped {
            dir: a.models.unwrap_or_else(hlpo_rl::policy::default_models_dir),
        }),
        segmenter: a.segmenter,
        semantic: a
            .semantic
            .map(|modes| modes.iter().map(|m| m.name().to_string()).collect()),
        segmenter_confidence: a.segmenter_confidence,
        seed: a.seed,
        force: a.force,
        tools,
    };
    let started = std::time::Instant::now();
    let report = pipeline::run(&opts)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let reused = report.stages.iter().filter(|s| s.reused).count();
        println!(
            "{} stages ({} reused) in {:.0} s; report: {}",
            report.stages.len(),
            reused,
            started.elapsed().as_secs_f64(),
            report.report.join("summary.md").display()
        );
        for why in &report.skipped {
            println!("not run: {why}");
        }
    }
    Ok(())
}

fn train_cmd(a: TrainArgs) -> Result<()> {
    use hlpo_rl::{comm, presets, tasks, train};
    let Some(skill) = a.skill.skill() else {
        return train_frames_cmd(a);
    };
    if !a.held_out.is_empty()
        || a.epochs.is_some()
        || a.decoder_kernel.is_some()
        || a.base_channels.is_some()
    {
        bail!(
            "--held-out, --epochs, --decoder-kernel and --base-channels are the segmenter's and the depth network's (hlpo train segmenter|depth)"
        );
    }
    let steps = a.steps.unwrap_or(100_000);
    // First: under mpirun, every process must join the one run or stop.
    let mut processes = comm::from_launcher().map_err(|e| anyhow::anyhow!(e))?;
    if a.worker_processes {
        if processes.is_some() {
            bail!("--worker-processes under an MPI launcher: the MPI processes are the workers (leave it out)");
        }
        let n = a.workers.unwrap_or(1);
        if n < 2 {
            bail!("--worker-processes needs --workers N with N ≥ 2 (got {n})");
        }
        #[cfg(unix)]
        {
            let local =
                comm::local::LocalProcesses::join_or_start(n).map_err(|e| anyhow::anyhow!(e))?;
            processes = Some(Box::new(local));
        }
        #[cfg(not(unix))]
        bail!("--worker-processes needs a Unix system (its workers talk over a Unix socket)");
    }
    let (rank, world) = processes.as_ref().map_or((0, 1), |p| (p.rank(), p.size()));
    let workers = match (a.workers, &processes) {
        (Some(w), Some(_)) if w != world => bail!(
            "--workers {w} under an MPI launcher of {world} processes: one worker per process (leave --workers out)"
        ),
        (_, Some(_)) => world,
        (w, None) => w.unwrap_or(1),
    };
    let preset_name = match a.preset.unwrap_or(PresetArg::CpuSmall) {
        PresetArg::CpuSmall => "cpu-small",
        PresetArg::CpuSmallDepth => "cpu-small-depth",
        PresetArg::CpuSmallMap => "cpu-small-map",
        PresetArg::Paper => "paper",
    };
    let mut preset = presets::preset_for(preset_name, skill).map_err(|e| anyhow::anyhow!(e))?;
    if let Some(n) = a.envs {
        preset.envs = n;
    }
    if let Some(c) = a.teacher_coef {
        if !(c.is_finite() && c >= 0.0) {
            bail!("--teacher-coef {c}: a weight is a finite number ≥ 0");
        }
        if c > 0.0 && !tasks::has_teacher(skill, preset.image.map) {
            bail!(
                "--teacher-coef: {} has no goal field for a teacher (a map-reading one, --preset cpu-small-map, has the frontier explorer)",
                skill.name()
            );
        }
        preset.ppo.teacher_coef = c;
    }
    if let Some(n) = a.teacher_steps {
        preset.ppo.teacher_steps = n;
    }
    if preset.ppo.teacher_coef > 0.0 && preset.ppo.teacher_steps == 0 {
        bail!("--teacher-coef without --teacher-steps: the teacher's weight would be 0 from the start");
    }
    if a.semantic_noise && !preset.image.goal_mask {
        bail!(
            "--semantic-noise: {} does not read the goal mask (GoalReacher and E2E do)",
            skill.name()
        );
    }
    // Before the data loads: a wrong file is named at once.
    let init = match &a.init_from {
        Some(run) => Some(train::initial_weights(run, &preset).map_err(|e| anyhow::anyhow!(e))?),
        None => None,
    };
    let device = train::device(a.device.kind()).map_err(|e| anyhow::anyhow!(e))?;
    let agent_model = a.body.given()?.unwrap_or_default();
    if a.scenes.is_some() && a.dataset.len() > 1 {
        bail!("--scenes with several --dataset: each dataset's scenes are found beside it");
    }
    let scenes_dirs = scenes_dirs_for(&a.dataset, &a.scenes)?;
    let data = train::load_datasets(
        &pairs(&a.dataset, &scenes_dirs),
        &a.split,
        &agent_model,
        skill,
    )
    .map_err(|(d, e)| anyhow::anyhow!("{}: {e}", d.display()))?;
    let mut task = tasks::TaskParams::for_preset(&preset);
    if a.semantic_noise {
        task.semantic_noise = Some(sim::noise::SemanticNoise::default());
    }
    if init.is_some() {
        task.curriculum_steps = 0;
    }
    let config = train::TrainConfig {
        task,
        preset,
        workers,
        seed: a.seed,
        steps,
        checkpoint_every: a.checkpoint_every,
        window: 100,
        init_sha256: init.as_ref().map(|w| w.sha256.clone()),
    };
    let bar = if std::io::stderr().is_terminal() && rank == 0 {
        ProgressBar::new(steps)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{prefix} {bar:30} {pos}/{len} steps {per_sec} ETA {eta} {msg}",
        )
        .expect("template"),
    );
    bar.set_prefix(skill.name());
    let opts = train::RunOptions {
        config,
        out: a.out.clone(),
        resume: a.resume,
        device,
        processes,
        init: init.map(|w| w.params),
    };
    let mut last = None;
    let t = train::run(opts, std::sync::Arc::new(data), &mut |m| {
        bar.set_position(m.env_steps);
        bar.set_message(format!(
            "success {:.2} SPL {:.2} reward {:.2}",
            m.success, m.spl, m.reward
        ));
        if !bar.is_hidden() || rank != 0 {
            return;
        }
        if m.update % 10 == 0 {
            eprintln!(
                "update {} ({} steps): success {:.3} SPL {:.3} distance {:.2} area {:.1} reward {:.2}, {:.0} env steps/s",
                m.update, m.env_steps, m.success, m.spl, m.distance_to_goal, m.area_m2, m.reward,
                m.env_steps_per_s.unwrap_or(0.0)
            );
        }
        last = Some(m.clone());
    })?;
    bar.finish_and_clear();
    let m = t.history.last().cloned().or(last);
    if rank != 0 {
        return Ok(());
    }
    if a.json {
        println!("{}", serde_json::to_string(&m)?);
    } else if let Some(m) = m {
        eprintln!(
            "{}: {} updates, {} steps: success {:.3} SPL {:.3} distance to goal {:.2} m, area {:.1} m² → {}",
            skill.name(), m.update, m.env_steps, m.success, m.spl, m.distance_to_goal, m.area_m2, a.out.display()
        );
    }
    Ok(())
}

/// The SHA-256 of a file the weights table lists.
fn sha256_of(file: &std::path::Path) -> Result<String> {
    let bytes = std::fs::read(file).with_context(|| format!("{}: cannot read", file.display()))?;
    Ok(scene::checksums::sha256_hex(&bytes))
}

/// `hlpo train segmenter|depth`: frames along the oracle's paths of the
/// training and held-out datasets, then the network's run.
fn train_frames_cmd(a: TrainArgs) -> Result<()> {
    use hlpo_rl::{comm, depth_net, segmenter, train};
    let what = match a.skill {
        SkillArg::Depth => "depth network",
        _ => "segmenter",
    };
    let command = match a.skill {
        SkillArg::Depth => "hlpo train depth",
        _ => "hlpo train segmenter",
    };
    // N copies under mpirun would train into one folder at once.
    if comm::from_launcher()
        .map_err(|e| anyhow::anyhow!(e))?
        .is_some()
    {
        bail!("the {what} trains in one process: run {command} without mpirun");
    }
    let refused = [
        ("--preset", a.preset.is_some()),
        ("--steps", a.steps.is_some()),
        ("--workers", a.workers.is_some()),
        ("--worker-processes", a.worker_processes),
        ("--resume", a.resume),
        ("--envs", a.envs.is_some()),
        ("--teacher-coef", a.teacher_coef.is_some()),
        ("--teacher-steps", a.teacher_steps.is_some()),
        ("--semantic-noise", a.semantic_noise),
        ("--init-from", a.init_from.is_some()),
    ];
    if let Some((flag, _)) = refused.iter().find(|(_, given)| *given) {
        bail!("{flag} is for the RL skills; the {what} trains for --epochs in one process");
    }
    if a.held_out.is_empty() {
        bail!("{command} needs --held-out DATASET (buildings it does not train on) to score it");
    }
    if a.scenes.is_some() {
        bail!("--scenes: the {what}'s datasets find their scenes beside them");
    }
    let device = train::device(a.device.kind()).map_err(|e| anyhow::anyhow!(e))?;
    let agent_model = a.body.given()?.unwrap_or_default();
    let cfg = segmenter::SegmenterConfig {
        epochs: a
            .epochs
            .unwrap_or(segmenter::SegmenterConfig::default().epochs),
        decoder_kernel: a
            .decoder_kernel
            .unwrap_or(segmenter::SegmenterConfig::default().decoder_kernel),
        base_channels: a
            .base_channels
            .unwrap_or(segmenter::SegmenterConfig::default().base_channels),
        seed: a.seed,
        ..Default::default()
    };
    let depth_cfg = depth_net::DepthConfig {
        network: cfg.clone(),
        ..Default::default()
    };
    depth_cfg.check().map_err(|e| anyhow::anyhow!(e))?;
    let frames = |datasets: &[PathBuf], split: &str| -> Result<segmenter::FrameSet> {
        let dirs = scenes_dirs_for(datasets, &None)?;
        let tasks = train::dataset_tasks(&pairs(datasets, &dirs), split, &agent_model)
            .map_err(|(d, e)| anyhow::anyhow!("{}: {e}", d.display()))?;
        Ok(segmenter::render_frames(&tasks, &cfg))
    };
    let t0 = std::time::Instant::now();
    let training = frames(&a.dataset, &a.split)?;
    let held_out = frames(&a.held_out, &a.held_out_split)?;
    eprintln!(
        "{what}: {} training frames, {} held-out frames ({} × {}) in {:.0} s",
        training.len(),
        held_out.len(),
        cfg.width,
        cfg.height,
        t0.elapsed().as_secs_f64()
    );
    let last = if let SkillArg::Depth = a.skill {
        let rows = depth_net::train(&depth_cfg, &training, &held_out, &device, &a.out, &mut |r| {
            eprintln!(
                "epoch {}: loss {:.4}, held-out abs-rel {:.3}, RMSE {:.3} m, δ<1.25 {:.3} ({:.0} s)",
                r.epoch, r.loss, r.held_out.abs_rel, r.held_out.rmse, r.held_out.delta1,
                t0.elapsed().as_secs_f64()
            );
        })
        .map_err(|e| anyhow::anyhow!(e))?;
        serde_json::to_string(&rows.last())?
    } else {
        let rows = segmenter::train(&cfg, &training, &held_out, &device, &a.out, &mut |r| {
            eprintln!(
                "epoch {}: loss {:.4}, held-out mean IoU {:.3}, goal precision {:.3} recall {:.3}, detection {:.3}/{:.3} ({:.0} s)",
                r.epoch, r.loss, r.held_out.mean_iou, r.held_out.goal_precision, r.held_out.goal_recall,
                r.held_out.detection_recall, r.held_out.detection_precision, t0.elapsed().as_secs_f64()
            );
        })
        .map_err(|e| anyhow::anyhow!(e))?;
        serde_json::to_string(&rows.last())?
    };
    if a.json {
        println!("{last}");
    } else {
        eprintln!("{what} → {}", a.out.display());
    }
    Ok(())
}

fn eval_cmd(a: EvalArgs) -> Result<()> {
    let agent_model = a.body.given()?.unwrap_or_default();
    let names: Vec<String> = a.agent.split(',').map(|s| s.trim().to_string()).collect();
    // Which weights each trained skill came from, for results.md.
    let mut weights: std::collections::BTreeMap<String, (String, String, String, String)> =
        Default::default();
    let mut ctx = agents::agent::AgentContext {
        room_stats: match &a.room_stats {
            Some(p) => {
                let bytes =
                    std::fs::read(p).with_context(|| format!("{}: cannot read", p.display()))?;
                let s = scene::room_stats::RoomStats::parse(&bytes)
                    .with_context(|| format!("{}: not a room statistic", p.display()))?;
                Some(std::sync::Arc::new(s))
            }
            None => None,
        },
        policies: {
            let mut m = std::collections::BTreeMap::new();
            for spec in &a.policy {
                let (skill, run) = parse_policy(spec)?;
                let loaded = hlpo_rl::policy::LoadedPolicy::load(std::path::Path::new(run))
                    .map_err(|e| anyhow::anyhow!("--policy {spec}: {e}"))?;
                let plays = registry::policy_skill(skill);
                if loaded.skill().name() != plays {
                    bail!(
                        "--policy {spec}: that run trained {}, not {plays}",
                        loaded.skill().name()
                    );
                }
                if registry::policy_reads_map(skill) && !loaded.preset.image.map {
                    bail!(
                        "--policy {spec}: `{skill}` is the {plays} skill reading its own map, but that run's preset {} has no map input",
                        loaded.preset.name
                    );
                }
                let sha = sha256_of(&std::path::Path::new(run).join("model.bpk"))?;
                weights.insert(
                    skill.to_string(),
                    (
                        loaded.preset.name.clone(),
                        loaded.preset.inputs(),
                        "--policy".to_string(),
                        sha,
                    ),
                );
                m.insert(
                    skill.to_string(),
                    std::sync::Arc::new(loaded) as std::sync::Arc<dyn agents::agent::TrainedPolicy>,
                );
            }
            m
        },
        params: agents::skills::HlpoParams {
            implausible_share: a.implausible_share,
            ..Default::default()
        },
    };
    let mut modes: Vec<SemanticArg> = Vec::new();
    for m in &a.semantic {
        if !modes.contains(m) {
            modes.push(*m);
        }
    }
    let models = a
        .models
        .clone()
        .unwrap_or_else(hlpo_rl::policy::default_models_dir);
    // The segmenter, what the weights table says of its inputs, where it
    // came from, and the SHA-256 of its weights.
    let loaded: Option<(
        std::sync::Arc<dyn sim::segment::Segmenter>,
        String,
        String,
        String,
    )> = match (&a.segmenter, modes.contains(&SemanticArg::Learned)) {
        (Some(path), true) if sim::segment::is_onnx_model(path) => {
            if a.segmenter_confidence.is_some() {
                bail!("--segmenter-confidence is for a `hlpo train segmenter` run: an ONNX model's scores are not known to be logits");
            }
            let seg = onnx_segmenter::OnnxSegmenter::load(path)
                .map_err(|e| anyhow::anyhow!("--segmenter: {e}"))?;
            // Its JSON decides the classes as much as the weights do.
            let spec_file = onnx_segmenter::spec_path(path);
            let spec_bytes = std::fs::read(&spec_file)
                .with_context(|| format!("{}: cannot read", spec_file.display()))?;
            let inputs = format!(
                "RGB {} × {} (ONNX, {} classes; JSON SHA-256 {})",
                seg.spec.width,
                seg.spec.height,
                seg.spec.classes.len(),
                &scene::checksums::sha256_hex(&spec_bytes)[..16]
            );
            Some((
                std::sync::Arc::new(seg),
                inputs,
                "--segmenter".into(),
                sha256_of(path)?,
            ))
        }
        (Some(run), true) => {
            let mut seg = hlpo_rl::segmenter::LoadedSegmenter::load(run)
                .map_err(|e| anyhow::anyhow!("--segmenter: {e}"))?;
            let mut inputs = format!(
                "RGB {} × {}",
                seg.run.segmenter.width, seg.run.segmenter.height
            );
            if let Some(p) = a.segmenter_confidence {
                seg = seg
                    .with_min_confidence(p)
                    .map_err(|e| anyhow::anyhow!("--segmenter-confidence: {e}"))?;
                inputs += &format!(", goal classes at p ≥ {p}");
            }
            let sha = sha256_of(&run.join("model.bpk"))?;
            Some((std::sync::Arc::new(seg), inputs, "--segmenter".into(), sha))
        }
        (None, true) => {
            let shipped = hlpo_rl::segmenter::LoadedSegmenter::load_shipped(&models)
                .map_err(|e| anyhow::anyhow!("the shipped segmenter: {e}"))?;
            let Some((mut seg, sha)) = shipped else {
                bail!(
                    "--semantic learned needs --segmenter RUN (a `hlpo train segmenter` run folder, or MODEL.onnx with MODEL.json); the models folder {} ships no segmenter",
                    models.display()
                )
            };
            if let Some(p) = a.segmenter_confidence {
                seg = seg
                    .with_min_confidence(p)
                    .map_err(|e| anyhow::anyhow!("--segmenter-confidence: {e}"))?;
            }
            let inputs = format!(
                "RGB {} × {}, goal classes at p ≥ {}",
                seg.run.segmenter.width, seg.run.segmenter.height, seg.min_confidence
            );
            let from = format!("shipped models/{}", sim::segment::SHIPPED_DIR);
            Some((std::sync::Arc::new(seg), inputs, from, sha))
        }
        (Some(_), false) => {
            bail!("--segmenter without --semantic learned: nothing would read it")
        }
        (None, false) if a.segmenter_confidence.is_some() => {
            bail!("--segmenter-confidence without --semantic learned: nothing would read it")
        }
        (None, false) => None,
    };
    let segmenter = match loaded {
        Some((seg, inputs, from, sha)) => {
            weights.insert(
                "segmenter".to_string(),
                ("-".to_string(), inputs, from, sha),
            );
            Some(sim::segment::SegmenterHandle(seg))
        }
        None => None,
    };
    let depth_estimator = match (a.depth, &a.depth_net) {
        (DepthArg::Learned, Some(run)) => {
            let net = hlpo_rl::depth_net::LoadedDepthNet::load(run)
                .map_err(|e| anyhow::anyhow!("--depth-net: {e}"))?;
            let sha = sha256_of(&run.join("model.bpk"))?;
            let d = &net.run.depth;
            weights.insert(
                "depth".to_string(),
                (
                    "-".to_string(),
                    format!(
                        "RGB {} × {} → depth {}–{} m",
                        d.network.width, d.network.height, d.min_depth, d.max_depth
                    ),
                    "--depth-net".to_string(),
                    sha,
                ),
            );
            Some(sim::segment::DepthEstimatorHandle(std::sync::Arc::new(net)))
        }
        (DepthArg::Learned, None) => {
            bail!("--depth learned needs --depth-net RUN (a `hlpo train depth` run folder)")
        }
        (DepthArg::Gt, Some(_)) => {
            bail!("--depth-net without --depth learned: nothing would read it")
        }
        (DepthArg::Gt, None) => None,
    };
    let shipped = registry::shipped_runs(&models).map_err(|e| anyhow::anyhow!(e))?;
    for n in &names {
        let missing: Vec<&str> = registry::policies_needed(n)
            .iter()
            .copied()
            .filter(|k| !ctx.policies.contains_key(*k))
            .collect();
        for k in &missing {
            let Some(run) = shipped.iter().find(|r| r.key == *k) else {
                continue;
            };
            let skill: hlpo_rl::presets::Skill = run
                .skill()
                .parse()
                .map_err(|e: String| anyhow::anyhow!(e))?;
            // The digest `load_shipped` checked is the weights table's.
            let (loaded, model_sha256) =
                hlpo_rl::policy::LoadedPolicy::load_shipped(&models, run.preset, skill)
                    .map_err(|e| anyhow::anyhow!("the shipped {k} skill: {e}"))?;
            weights.insert(
                k.to_string(),
                (
                    run.preset.to_string(),
                    loaded.preset.inputs(),
                    format!("shipped models/{}", run.dir()),
                    model_sha256,
                ),
            );
            ctx.policies.insert(
                k.to_string(),
                std::sync::Arc::new(loaded) as std::sync::Arc<dyn agents::agent::TrainedPolicy>,
            );
        }
        let missing: Vec<&&str> = missing
            .iter()
            .filter(|k| !ctx.policies.contains_key(**k))
            .collect();
        if !missing.is_empty() {
            bail!(
                "--agent {n} needs trained policies: pass --policy {} (the models folder {} ships {})",
                missing
                    .iter()
                    .map(|k| format!("{k}=RUN"))
                    .collect::<Vec<_>>()
                    .join(" --policy "),
                models.display(),
                if shipped.is_empty() {
                    "none".to_string()
                } else {
                    shipped.iter().map(|r| r.key).collect::<Vec<_>>().join(", ")
                }
            );
        }
        if registry::entry(n).is_none() {
            bail!(
                "--agent: unknown agent `{n}` (known: {})",
                registry::names()
            );
        }
    }
    let rule = match a.success {
        SuccessArg::Habitat => SuccessRule::Habitat,
        SuccessArg::Paper => SuccessRule::Paper { radius: 1.0 },
    };
    for (name, v) in [
        ("--noise-miss", a.noise_miss),
        ("--noise-false-positive", a.noise_false_positive),
        ("--noise-confusion", a.noise_confusion),
        ("--implausible-share", a.implausible_share),
    ] {
        if !(0.0..=1.0).contains(&v) {
            bail!("{name} {v} is not a probability");
        }
    }
    if !(a.success_distance.is_finite() && a.success_distance > 0.0) || a.max_steps == 0 {
        bail!("--success-distance must be > 0 and --max-steps ≥ 1");
    }
    let config = SimConfig {
        success_rule: rule,
        success_distance: a.success_distance,
        max_steps: a.max_steps,
        tilt: a.tilt,
        seed: a.seed,
        depth_estimator,
        ..Default::default()
    };
    let ds = sim::dataset::Dataset::read(&a.dataset, &a.split)?;
    let scenes_dir = scenes_dir_for(&a.dataset, &a.scenes)?;
    let prepared = sim::prepare::prepare(&ds, &scenes_dir, &agent_model, a.episodes)?;
    let mut summaries = Vec::new();
    for mode in &modes {
        let mut config = config.clone();
        let mode = mode.name();
        if mode == "noisy" {
            config.semantic_noise = Some(sim::noise::SemanticNoise {
                miss: a.noise_miss,
                false_positive: a.noise_false_positive,
                confusion: a.noise_confusion,
                ..Default::default()
            });
        }
        if mode == "learned" {
            config.segmenter = segmenter.clone();
        }
        for name in &names {
            let tag = if mode == "gt" {
                name.clone()
            } else {
                format!("{name}-{mode}")
            };
            let record = RecordOptions {
                mcap: a.record.as_ref().map(|d| d.join(&tag)),
                pictures: a.record.as_ref().map(|d| d.join(&tag)),
                episodes: a.record_episodes,
            };
            if let Some(d) = &record.mcap {
                std::fs::create_dir_all(d)
                    .with_context(|| format!("{}: cannot create", d.display()))?;
            }
            let bar = if std::io::stderr().is_terminal() {
                ProgressBar::new(prepared.tasks.len() as u64)
            } else {
                ProgressBar::hidden()
            };
            bar.set_style(
                ProgressStyle::with_template(
                    "{prefix} {bar:30} {pos}/{len} episodes {per_sec} ETA {eta}",
                )
                .expect("template"),
            );
            bar.set_prefix(tag.clone());
            let make = registry::factory(name, &ctx).expect("agent and its policies checked");
            let results = eval::run(&prepared.tasks, &config, &*make, &record, &|| bar.inc(1))?;
            bar.finish_and_clear();
            let summary = eval::summarise(name, mode, &results, &prepared.skipped);
            if let Some(out) = &a.out {
                std::fs::create_dir_all(out)
                    .with_context(|| format!("{}: cannot create", out.display()))?;
                let mut rows = String::new();
                for r in &results {
                    rows += &serde_json::to_string(r)?;
                    rows.push('\n');
                }
                scene::output::write_atomic(
                    &out.join(format!("episodes_{tag}.jsonl")),
                    rows.as_bytes(),
                )?;
            }
            summaries.push(summary);
        }
    }
    if let Some(out) = &a.out {
        let rows = serde_json::to_value(&summaries)?;
        scene::output::write_json(&out.join("summary.json"), &rows)?;
        scene::output::write_json(&out.join("results.json"), &rows)?;
        let mut md = eval::results_markdown(&summaries);
        if a.depth == DepthArg::Learned {
            md += "\nDepth: estimated from the RGB frame by the depth network of --depth-net (every agent, every column), not the depth camera's.\n";
        }
        if a.room_stats.is_some() && a.implausible_share > 0.0 {
            md += &format!("\nThe HLPO agents leave a goal seen only inside (or at the walls of) landmarks whose type holds its category in fewer than {} of the statistic's rooms until every landmark is explored (--implausible-share; 0 is the paper's controller).\n", a.implausible_share);
        }
        if !weights.is_empty() {
            md += "\n## Trained weights\n\n| policy | preset | inputs | from | weights SHA-256 |\n|---|---|---|---|---|\n";
            for (skill, (preset, inputs, from, sha)) in &weights {
                md += &format!("| {skill} | {preset} | {inputs} | {from} | `{sha}` |\n");
            }
        }
        scene::output::write_atomic(&out.join("results.md"), md.as_bytes())?;
    }
    if a.json {
        if summaries.len() == 1 {
            println!("{}", serde_json::to_string(&summaries[0])?);
        } else {
            println!("{}", serde_json::to_string(&summaries)?);
        }
    } else {
        for s in &summaries {
            eprintln!(
                "{} ({}): {} episodes, success {:.3}, SPL {:.3}, SoftSPL {:.3}, distance to goal {:.2} m, {:.1} steps, {:.1} collisions",
                s.agent, s.semantic, s.episodes, s.success, s.spl, s.soft_spl, s.distance_to_goal, s.steps, s.collisions
            );
        }
        for (why, n) in &prepared.skipped {
            eprintln!("skipped {n} episodes: {why}");
        }
    }
    Ok(())
}
