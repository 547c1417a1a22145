//! The PPO / DD-PPO trainer. Workers each own their environments and a
//! replica of the network; every mini-batch they compute gradients, average
//! them (all-reduce, mean, summed in rank order so every replica gets the
//! same bits), clip the global norm and take the same AdamW step, so the
//! replicas stay identical. Workers are threads of one process, or MPI
//! processes of one worker each (`rl::comm`); only rank 0 writes files.
//!
//! A run folder holds `config.json`, `metrics.jsonl`/`metrics.csv` (one
//! row per update), `curves.png`, `model.bpk` (burn record of the latest
//! parameters) and `checkpoint/` (model, optimiser moments, every
//! environment's state, generator states and the metrics window),
//! replaced atomically every `checkpoint_every` updates; `--resume`
//! continues from it to the numbers an uninterrupted run gives.

use crate::comm::{self, Processes, SingleProcess};
pub use crate::curves::Metrics;
use crate::flat::{self, floats};
use crate::nets::{Inputs, Policy};
use crate::ppo::{self, AdamW, LossTargets};
use crate::presets::{Preset, Skill};
use crate::tasks::{self, EpisodeStats, TaskData, TaskEnv, TaskParams, TaskState};
use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use scene::rng::SplitMix64;
use sim::env::Action;
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Barrier, Mutex};
use std::time::Instant;

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrainConfig {
    pub preset: Preset,
    pub task: TaskParams,
    pub workers: usize,
    pub seed: u64,
    /// Environment steps to train for, over all workers.
    pub steps: u64,
    pub checkpoint_every: usize,
    /// Finished episodes the logged means are taken over.
    pub window: usize,
    /// The SHA-256 of the `model.bpk` the weights started from instead of
    /// the seeded initialisation (`hlpo train --init-from`: fine-tuning a
    /// trained skill, e.g. on a user's own buildings). Left out of the
    /// JSON when the run started from the seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub init_sha256: Option<String>,
}

impl TrainConfig {
    /// `run/config.json` as `hlpo train` wrote it, errors naming the file.
    pub fn read_run(run: &Path) -> Result<TrainConfig, String> {
        let cfg_path = run.join("config.json");
        let bytes = std::fs::read(&cfg_path).map_err(|e| format!("{}: {e}", cfg_path.display()))?;
        serde_json::from_slice(&bytes)
            .map_err(|e| format!("{}: not a training run's config: {e}", cfg_path.display()))
    }
}

/// `run/model.bpk` loaded into `preset`'s network, errors naming the file.
pub fn read_run_model(run: &Path, preset: &Preset, device: &Device) -> Result<Policy, String> {
    let model_path = run.join("model.bpk");
    preset
        .net
        .init(device)
        .try_load_file(&model_path)
        .map_err(|e| format!("{}: {e:?}", model_path.display()))
}

/// Weights to start a run from: a trained run's `model.bpk`.
pub struct InitialWeights {
    pub params: Vec<f32>,
    pub sha256: String,
}

/// Reads the weights of the run (or shipped skill) folder `run` for a run
/// of `preset`: its `config.json` must be a run of the same skill and
/// network, so a file of another preset is refused, naming it.
pub fn initial_weights(run: &Path, preset: &Preset) -> Result<InitialWeights, String> {
    let saved = TrainConfig::read_run(run)?;
    if saved.preset.skill != preset.skill
        || saved.preset.image != preset.image
        || saved.preset.net != preset.net
    {
        return Err(format!(
            "{}: a run of {} with preset {}, not of {} with preset {} (the skill, inputs and network must be the same)",
            run.join("config.json").display(),
            saved.preset.skill.name(),
            saved.preset.name,
            preset.skill.name(),
            preset.name
        ));
    }
    let model = read_run_model(run, preset, &Device::flex())?;
    let model_path = run.join("model.bpk");
    let model_bytes =
        std::fs::read(&model_path).map_err(|e| format!("{}: {e}", model_path.display()))?;
    Ok(InitialWeights {
        params: flat::params(&model),
        sha256: scene::checksums::sha256_hex(&model_bytes),
    })
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DeviceKind {
    Cpu,
    Cuda,
}

pub fn device(kind: DeviceKind) -> Result<Device, String> {
    match kind {
        DeviceKind::Cpu => Ok(Device::flex()),
        #[cfg(feature = "cuda")]
        DeviceKind::Cuda => Ok(Device::cuda(0)),
        #[cfg(not(feature = "cuda"))]
        DeviceKind::Cuda => {
            Err("this hlpo was built without CUDA (cargo build --features cuda)".into())
        }
    }
}

/// burn-autodiff 0.22.1 deadlocks when one thread builds a graph while
/// another runs `backward` (its graph registry's locks are taken in
/// opposite orders), so the workers' autodiff work is serialised; their
/// rollouts still run side by side.
static AUTODIFF: Mutex<()> = Mutex::new(());

pub(crate) fn autodiff_lock() -> std::sync::MutexGuard<'static, ()> {
    AUTODIFF.lock().unwrap_or_else(|e| e.into_inner())
}

static INIT: Mutex<()> = Mutex::new(());

/// The module `init` makes, drawn right after seeding `device` and with
/// its parameter ids renumbered (`flat::renumber`, which also draws every
/// lazily initialised parameter): burn's initialisers draw from one
/// process-wide generator, so two models initialised at once on two
/// threads (tests, a trainer beside a segmenter) would interleave their
/// draws; under this lock each gets exactly its seed's values.
pub fn seeded_init<M: Module>(device: &Device, seed: u64, init: impl FnOnce() -> M) -> M {
    let _guard = INIT.lock().unwrap_or_else(|e| e.into_inner());
    device.seed(seed);
    flat::renumber(init())
}

/// The gradient all-reduce a worker's update calls.
pub trait Reduce {
    /// The mean over all workers of `v`, the same bits on every one.
    fn mean(&self, rank: usize, v: Vec<f32>) -> Vec<f32>;
}

/// Worker threads of one process: sum in rank order, then scale
/// (`comm::mean_in_rank_order`), so every worker computes the same bits.
pub struct AllReduce {
    workers: usize,
    barrier: Barrier,
    slots: Mutex<Vec<Vec<f32>>>,
}

impl AllReduce {
    pub fn new(workers: usize) -> AllReduce {
        AllReduce {
            workers,
            barrier: Barrier::new(workers),
            slots: Mutex::new(vec![Vec::new(); workers]),
        }
    }
}

impl Reduce for AllReduce {
    fn mean(&self, rank: usize, v: Vec<f32>) -> Vec<f32> {
        if self.workers == 1 {
            return v;
        }
        self.slots.lock().unwrap()[rank] = v;
        self.barrier.wait();
        let out = comm::mean_in_rank_order(&self.slots.lock().unwrap());
        // Nobody overwrites a slot before everyone has read them all.
        self.barrier.wait();
        out
    }
}

/// One worker per process: the processes' mean.
struct ProcessReduce<'a>(&'a dyn Processes);

impl Reduce for ProcessReduce<'_> {
    fn mean(&self, _rank: usize, v: Vec<f32>) -> Vec<f32> {
        self.0.mean(v)
    }
}

/// One worker: its environments, its replica, the inputs of the next step.
pub struct Worker {
    pub rank: usize,
    pub envs: Vec<TaskEnv>,
    rng: SplitMix64,
    pub model: Policy,
    pub params: Vec<f32>,
    pub opt: AdamW,
    frames: Vec<f32>,
    vectors: Vec<f32>,
    prev_actions: Vec<i64>,
    masks: Vec<f32>,
    categories: Vec<i64>,
    pub state: Vec<f32>,
    device: Device,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct WorkerState {
    rng: u64,
    envs: Vec<TaskState>,
    masks: Vec<f32>,
    rnn_state: Vec<f32>,
}

/// What one worker's update reports.
#[derive(Default)]
pub struct UpdateReport {
    pub episodes: Vec<EpisodeStats>,
    pub action_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub grad_norm: f64,
    pub teacher_loss: f64,
    pub rollout_s: f64,
    pub update_s: f64,
    /// Of the rollout: the policy's forward passes, and rendering (the
    /// environments' share of their steps spent in `Env::observe`, applied
    /// to the steps' wall time), seconds.
    pub forward_s: f64,
    pub render_s: f64,
}

impl UpdateReport {
    /// For the other processes: floats as bits (a diverged loss is NaN,
    /// which JSON has no number for).
    fn to_bytes(&self) -> Vec<u8> {
        let floats = [
            self.action_loss,
            self.value_loss,
            self.entropy,
            self.grad_norm,
            self.teacher_loss,
            self.rollout_s,
            self.update_s,
            self.forward_s,
            self.render_s,
        ]
        .map(f64::to_bits);
        serde_json::to_vec(&(&self.episodes, floats)).expect("a report serialises")
    }

    fn from_bytes(bytes: &[u8]) -> UpdateReport {
        let (episodes, f): (Vec<EpisodeStats>, [u64; 9]) =
            serde_json::from_slice(bytes).expect("a report from a worker of this build");
        let f = f.map(f64::from_bits);
        UpdateReport {
            episodes,
            action_loss: f[0],
            value_loss: f[1],
            entropy: f[2],
            grad_norm: f[3],
            teacher_loss: f[4],
            rollout_s: f[5],
            update_s: f[6],
            forward_s: f[7],
            render_s: f[8],
        }
    }
}

struct Rollout {
    frames: Vec<f32>,
    vectors: Vec<f32>,
    prev_actions: Vec<i64>,
    categories: Vec<i64>,
    masks: Vec<f32>,
    actions: Vec<i64>,
    log_probs: Vec<f32>,
    values: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<bool>,
    /// The teacher's action at every step (empty without a teacher term).
    teacher: Vec<i64>,
    state0: Vec<f32>,
}

impl Worker {
    fn saved_state(&self) -> WorkerState {
        WorkerState {
            rng: self.rng.state(),
            envs: self.envs.iter().map(|e| e.state()).collect(),
            masks: self.masks.clone(),
            rnn_state: self.state.clone(),
        }
    }

    /// FNV-1a over the parameters and optimiser state: replicas must agree.
    fn fingerprint(&self) -> u64 {
        let mut h = scene::hash::Fnv1a64::default();
        for x in &self.params {
            h.bytes(&x.to_bits().to_le_bytes());
        }
        h.bytes(&self.opt.to_bytes()).finish()
    }

    fn fill_inputs(&mut self, preset: &Preset) {
        self.frames.clear();
        self.vectors.clear();
        self.categories.clear();
        for e in &self.envs {
            let obs = e.observe();
            e.encode(preset, &obs, &mut self.frames, &mut self.vectors);
            self.categories
                .push(tasks::category_index(&e.env.episode.object_category));
        }
        self.prev_actions = self.envs.iter().map(|e| e.prev_action).collect();
    }

    /// The next step's inputs (one step of every environment) and state.
    fn current_inputs(&self, preset: &Preset, device: &Device) -> (Inputs, Tensor<2>) {
        let n = self.envs.len();
        let inputs = Inputs::from_host(
            &preset.net,
            device,
            self.frames.clone(),
            self.vectors.clone(),
            self.prev_actions.clone(),
            self.categories.clone(),
            self.masks.clone(),
            1,
            n,
        );
        let state = TensorData::new(self.state.clone(), [n, preset.net.state_size()]);
        (inputs, Tensor::from_data(state, device))
    }

    /// One rollout of `preset.ppo.rollout` steps; with the bootstrap
    /// values and the seconds spent in the policy's forward passes and,
    /// of the environments' steps, rendering.
    fn rollout(
        &mut self,
        preset: &Preset,
        episodes: &mut Vec<EpisodeStats>,
        teach: bool,
    ) -> (Rollout, Vec<f32>, f64, f64) {
        let n = self.envs.len();
        let (mut forward_s, mut envs_s) = (0.0, 0.0);
        for e in &mut self.envs {
            e.step_s = 0.0;
            e.render_s = 0.0;
        }
        let t_len = preset.ppo.rollout;
        let (plain, device) = {
            let _guard = autodiff_lock();
            (self.model.valid(), self.device.clone().without_autodiff())
        };
        let mut r = Rollout {
            frames: Vec::with_capacity(t_len * n * preset.net.frame_size()),
            vectors: Vec::new(),
            prev_actions: Vec::new(),
            categories: Vec::new(),
            masks: Vec::new(),
            actions: Vec::new(),
            log_probs: Vec::new(),
            values: Vec::new(),
            rewards: Vec::new(),
            dones: Vec::new(),
            teacher: Vec::new(),
            state0: self.state.clone(),
        };
        for _ in 0..t_len {
            let (inputs, state) = self.current_inputs(preset, &device);
            let started = Instant::now();
            let out = plain.forward(inputs, state);
            let logits = floats(out.logits.into_data());
            let values = floats(out.values.into_data());
            self.state = floats(out.state.into_data());
            forward_s += started.elapsed().as_secs_f64();
            let k = preset.net.actions;
            let mut actions = Vec::with_capacity(n);
            for e in 0..n {
                let (a, lp) = sample_action(&logits[e * k..(e + 1) * k], &mut self.rng);
                actions.push(a);
                r.log_probs.push(lp);
            }
            r.frames.extend_from_slice(&self.frames);
            r.vectors.extend_from_slice(&self.vectors);
            r.prev_actions.extend_from_slice(&self.prev_actions);
            r.categories.extend_from_slice(&self.categories);
            r.masks.extend_from_slice(&self.masks);
            r.actions.extend(actions.iter().map(|&a| a as i64));
            r.values.extend(values);
            if teach {
                for e in &self.envs {
                    let a = e.teacher_action().unwrap_or(Action::Stop);
                    r.teacher.push(a as i64);
                }
            }
            let started = Instant::now();
            let steps = step_envs(&mut self.envs, &actions);
            envs_s += started.elapsed().as_secs_f64();
            self.frames.clear();
            self.vectors.clear();
            self.categories.clear();
            for (e, (reward, stats, obs)) in steps.into_iter().enumerate() {
                r.rewards.push(reward as f32);
                let done = stats.is_some();
                r.dones.push(done);
                self.masks[e] = if done { 0.0 } else { 1.0 };
                if let Some(st) = stats {
                    episodes.push(st);
                }
                let env = &self.envs[e];
                env.encode(preset, &obs, &mut self.frames, &mut self.vectors);
                self.categories
                    .push(tasks::category_index(&env.env.episode.object_category));
            }
            self.prev_actions = self.envs.iter().map(|e| e.prev_action).collect();
        }
        // The critic on the observation after the last step bootstraps GAE.
        let (inputs, state) = self.current_inputs(preset, &device);
        let started = Instant::now();
        let next = floats(plain.forward(inputs, state).values.into_data());
        forward_s += started.elapsed().as_secs_f64();
        let (step_s, render_s) = self
            .envs
            .iter()
            .fold((0.0, 0.0), |(a, b), e| (a + e.step_s, b + e.render_s));
        let render_s = envs_s * render_s / step_s.max(1e-12);
        (r, next, forward_s, render_s)
    }

    /// One rollout and PPO's epochs over it.
    pub fn iterate<R: Reduce + ?Sized>(
        &mut self,
        preset: &Preset,
        reduce: &R,
        run_steps: u64,
    ) -> UpdateReport {
        for e in &mut self.envs {
            e.run_steps = run_steps;
        }
        let mut report = UpdateReport::default();
        let t0 = Instant::now();
        let teacher_weight = preset.ppo.teacher_weight(run_steps);
        let teach = teacher_weight > 0.0 && tasks::has_teacher(preset.skill, preset.image.map);
        let (r, next, forward_s, render_s) = self.rollout(preset, &mut report.episodes, teach);
        report.rollout_s = t0.elapsed().as_secs_f64();
        report.forward_s = forward_s;
        report.render_s = render_s;
        let t1 = Instant::now();
        let n = self.envs.len();
        let t_len = preset.ppo.rollout;
        let p = &preset.ppo;
        // GAE per environment (its column of the time-major rollout).
        let mut adv = vec![0.0f32; t_len * n];
        let mut ret = vec![0.0f32; t_len * n];
        for e in 0..n {
            let col = |v: &[f32]| (0..t_len).map(|t| v[t * n + e]).collect::<Vec<f32>>();
            let dones: Vec<bool> = (0..t_len).map(|t| r.dones[t * n + e]).collect();
            let (a, g) = ppo::gae(
                &col(&r.rewards),
                &col(&r.values),
                &dones,
                next[e],
                p.gamma,
                p.lambda,
            );
            for t in 0..t_len {
                adv[t * n + e] = a[t];
                ret[t * n + e] = g[t];
            }
        }
        if p.normalize_advantage {
            let m = adv.iter().map(|&x| x as f64).sum::<f64>() / adv.len() as f64;
            let var = adv.iter().map(|&x| (x as f64 - m).powi(2)).sum::<f64>() / adv.len() as f64;
            let sd = var.sqrt() + 1e-5;
            adv.iter_mut()
                .for_each(|x| *x = ((*x as f64 - m) / sd) as f32);
        }
        let f = preset.net.frame_size();
        let v = preset.net.vector_inputs;
        let s = preset.net.state_size();
        let per = n / p.minibatches.max(1);
        let mut batches = 0.0;
        for _ in 0..p.epochs {
            let order = self.rng.permutation(n);
            for mb in 0..p.minibatches {
                let envs = &order[mb * per..(mb + 1) * per];
                let rows: Vec<usize> = (0..t_len)
                    .flat_map(|t| envs.iter().map(move |&e| t * n + e))
                    .collect();
                let gather_f = |src: &[f32], w: usize| {
                    let mut out = Vec::with_capacity(rows.len() * w);
                    for &i in &rows {
                        out.extend_from_slice(&src[i * w..(i + 1) * w]);
                    }
                    out
                };
                let gather_i = |src: &[i64]| rows.iter().map(|&i| src[i]).collect::<Vec<i64>>();
                let d = &self.device;
                // Every autodiff tensor of the step lives and dies inside
                // the lock (declared first, it is dropped last).
                let g = {
                    let _guard = autodiff_lock();
                    let inputs = Inputs::from_host(
                        &preset.net,
                        d,
                        gather_f(&r.frames, f),
                        gather_f(&r.vectors, v),
                        gather_i(&r.prev_actions),
                        gather_i(&r.categories),
                        gather_f(&r.masks, 1),
                        t_len,
                        envs.len(),
                    );
                    let mut state0 = Vec::with_capacity(envs.len() * s);
                    for &e in envs {
                        state0.extend_from_slice(&r.state0[e * s..(e + 1) * s]);
                    }
                    let state = Tensor::from_data(TensorData::new(state0, [envs.len(), s]), d);
                    let out = self.model.forward(inputs, state);
                    let k = rows.len();
                    let one = |x: Vec<f32>| Tensor::<1>::from_data(TensorData::new(x, [k]), d);
                    let targets = LossTargets {
                        actions: Tensor::<2, Int>::from_data(
                            TensorData::new(gather_i(&r.actions), [k, 1]),
                            d,
                        ),
                        old_log_probs: one(gather_f(&r.log_probs, 1)),
                        old_values: one(gather_f(&r.values, 1)),
                        advantages: one(gather_f(&adv, 1)),
                        returns: one(gather_f(&ret, 1)),
                        teacher: teach.then(|| {
                            let labels = TensorData::new(gather_i(&r.teacher), [k, 1]);
                            (Tensor::<2, Int>::from_data(labels, d), teacher_weight)
                        }),
                    };
                    let loss = ppo::ppo_loss(out.logits, out.values, &targets, p);
                    let grads = loss.total.backward();
                    let g = flat::grads(&self.model, &grads);
                    report.action_loss += loss.action.into_scalar::<f32>() as f64;
                    report.value_loss += loss.value.into_scalar::<f32>() as f64;
                    report.entropy += loss.entropy.into_scalar::<f32>() as f64;
                    report.teacher_loss += loss.teacher.into_scalar::<f32>() as f64;
                    g
                };
                let mut g = reduce.mean(self.rank, g);
                report.grad_norm += ppo::clip_global_norm(&mut g, p.max_grad_norm) as f64;
                self.opt.update(&mut self.params, &g, p.lr);
                {
                    let _guard = autodiff_lock();
                    self.model = flat::load(self.model.clone(), &self.params);
                }
                batches += 1.0;
            }
        }
        report.action_loss /= batches;
        report.value_loss /= batches;
        report.entropy /= batches;
        report.grad_norm /= batches;
        report.teacher_loss /= batches;
        report.update_s = t1.elapsed().as_secs_f64();
        report
    }
}

/// Draws from the softmax of `logits`; returns the action and its
/// log-probability.
pub fn sample_action(logits: &[f32], rng: &mut SplitMix64) -> (Action, f32) {
    let m = logits.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let exps: Vec<f64> = logits.iter().map(|&l| (l as f64 - m).exp()).collect();
    let z: f64 = exps.iter().sum();
    let u = rng.f64() * z;
    let mut acc = 0.0;
    let mut pick = exps.len() - 1;
    for (i, e) in exps.iter().enumerate() {
        acc += e;
        if u < acc {
            pick = i;
            break;
        }
    }
    let lp = (logits[pick] as f64 - m - z.ln()) as f32;
    (crate::tasks::ACTIONS[pick], lp)
}

fn step_envs(
    envs: &mut [TaskEnv],
    actions: &[Action],
) -> Vec<(f64, Option<EpisodeStats>, sim::sensors::Observation)> {
    use rayon::prelude::*;
    envs.par_iter_mut()
        .zip(actions.par_iter())
        .map(|(e, &a)| e.step(a))
        .collect()
}

#[derive(serde::Serialize, serde::Deserialize)]
pub struct Checkpoint {
    update: usize,
    env_steps: u64,
    episodes: usize,
    window: VecDeque<EpisodeStats>,
    workers: Vec<WorkerState>,
}

impl Checkpoint {
    /// Reads `state.json` and checks it fits `config` and data of
    /// `scenes` scenes and `tasks` episodes (every length and index the
    /// restore will use), so a damaged file is an error, not a panic.
    pub fn parse(
        bytes: &[u8],
        config: &TrainConfig,
        scenes: usize,
        tasks: usize,
    ) -> Result<Checkpoint, String> {
        let ck: Checkpoint = serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
        let p = &config.preset;
        if ck.workers.len() != config.workers {
            return Err(format!(
                "{} workers saved, {} asked for",
                ck.workers.len(),
                config.workers
            ));
        }
        for (k, w) in ck.workers.iter().enumerate() {
            if w.envs.len() != p.envs || w.masks.len() != p.envs {
                return Err(format!(
                    "worker {k}: {} environments saved, the preset has {}",
                    w.envs.len(),
                    p.envs
                ));
            }
            if w.rnn_state.len() != p.envs * p.net.state_size() {
                return Err(format!(
                    "worker {k}: recurrent state of {} floats, the network needs {}",
                    w.rnn_state.len(),
                    p.envs * p.net.state_size()
                ));
            }
            for (i, e) in w.envs.iter().enumerate() {
                let bad = e.scene >= scenes
                    || e.task.is_some_and(|t| t >= tasks)
                    || !(0..=p.net.actions as i64).contains(&e.prev_action)
                    || e.seen.len() * 64 < e.seen_cells;
                if bad {
                    return Err(format!("worker {k}, environment {i}: indices out of range"));
                }
            }
        }
        Ok(ck)
    }
}

pub struct Trainer {
    pub config: TrainConfig,
    pub data: Arc<TaskData>,
    /// This process's workers: all of them, or under MPI the one of its rank.
    pub workers: Vec<Worker>,
    processes: Box<dyn Processes>,
    pub update: usize,
    pub env_steps: u64,
    episodes: usize,
    window: VecDeque<EpisodeStats>,
    pub history: Vec<Metrics>,
    pub timings: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("{0}")]
    Setup(String),
    #[error("{path}: {why}")]
    File { path: PathBuf, why: String },
}

fn file_err(path: &Path, why: impl std::fmt::Display) -> TrainError {
    TrainError::File {
        path: path.to_owned(),
        why: why.to_string(),
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| file_err(&tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| file_err(path, e))
}

impl Trainer {
    /// A trainer whose workers are threads of this process.
    pub fn new(
        config: TrainConfig,
        data: Arc<TaskData>,
        device: Device,
    ) -> Result<Trainer, TrainError> {
        Self::with_processes(config, data, device, Box::new(SingleProcess))
    }

    /// A trainer on `processes`: with more than one, this process runs the
    /// worker of its rank (`config.workers` must be their number).
    pub fn with_processes(
        config: TrainConfig,
        data: Arc<TaskData>,
        device: Device,
        processes: Box<dyn Processes>,
    ) -> Result<Trainer, TrainError> {
        let p = &config.preset;
        if config.workers == 0 {
            return Err(TrainError::Setup("--workers must be at least 1".into()));
        }
        let distributed = processes.size() > 1;
        if distributed && config.workers != processes.size() {
            return Err(TrainError::Setup(format!(
                "{} workers asked for on {} MPI processes: one worker per process",
                config.workers,
                processes.size()
            )));
        }
        if !p.envs.is_multiple_of(p.ppo.minibatches.max(1)) || p.envs < p.ppo.minibatches {
            return Err(TrainError::Setup(format!(
                "{} environments do not split into {} mini-batches",
                p.envs, p.ppo.minibatches
            )));
        }
        if config.task.agent_map != p.image.map {
            return Err(TrainError::Setup(format!(
                "preset {} {} a map input but the task {} a map: they must agree",
                p.name,
                if p.image.map { "has" } else { "has no" },
                if config.task.agent_map {
                    "keeps"
                } else {
                    "keeps no"
                }
            )));
        }
        let camera_height = data
            .scenes
            .first()
            .ok_or_else(|| TrainError::Setup("no scenes to train on".into()))?
            .agent
            .camera_height;
        let sim = Arc::new(tasks::sim_config(p, &config.task, camera_height));
        let ad = device.autodiff();
        // The replicas copy the first.
        let mut model = seeded_init(&ad, config.seed, || p.net.init(&ad));
        let mut params = flat::params(&model);
        if distributed {
            // Every process initialised from the same seed; rank 0's copy
            // makes sure (cheap, once).
            params = flat::from_le_bytes(&processes.broadcast(flat::to_le_bytes(&params)));
            model = flat::load(model, &params);
        }
        let ranks = if distributed {
            processes.rank()..processes.rank() + 1
        } else {
            0..config.workers
        };
        let mut workers = Vec::new();
        for rank in ranks {
            let mut envs = Vec::new();
            for i in 0..p.envs {
                let rng =
                    SplitMix64::keyed(config.seed, &format!("{}-env-{rank}-{i}", p.skill.name()));
                envs.push(
                    TaskEnv::new(p.skill, config.task.clone(), sim.clone(), data.clone(), rng)
                        .map_err(TrainError::Setup)?,
                );
            }
            let mut w = Worker {
                rank,
                envs,
                rng: SplitMix64::keyed(config.seed, &format!("actions-{rank}")),
                model: model.clone(),
                params: params.clone(),
                opt: AdamW::new(params.len(), p.ppo.adam_eps, p.ppo.weight_decay),
                frames: Vec::new(),
                vectors: Vec::new(),
                prev_actions: vec![0; p.envs],
                masks: vec![0.0; p.envs],
                categories: Vec::new(),
                state: vec![0.0; p.envs * p.net.state_size()],
                device: ad.clone(),
            };
            w.fill_inputs(p);
            workers.push(w);
        }
        Ok(Trainer {
            config,
            data,
            workers,
            processes,
            update: 0,
            env_steps: 0,
            episodes: 0,
            window: VecDeque::new(),
            history: Vec::new(),
            timings: true,
        })
    }

    /// Every replica's weights replaced by `params` before the first
    /// update (the optimiser's moments stay zero).
    pub fn start_from(&mut self, params: &[f32]) -> Result<(), TrainError> {
        for w in &mut self.workers {
            if params.len() != w.params.len() {
                return Err(TrainError::Setup(format!(
                    "the initial weights hold {} parameters, the network {}",
                    params.len(),
                    w.params.len()
                )));
            }
            w.params = params.to_vec();
            w.model = flat::load(w.model.clone(), params);
        }
        Ok(())
    }

    pub fn steps_per_update(&self) -> u64 {
        (self.config.workers * self.config.preset.envs * self.config.preset.ppo.rollout) as u64
    }

    /// Whether this process writes the run's files (rank 0).
    pub fn is_root(&self) -> bool {
        self.processes.rank() == 0
    }

    /// One update on every worker (in parallel) and its metrics row.
    pub fn step(&mut self) -> Metrics {
        let reduce = AllReduce::new(self.workers.len());
        let preset = &self.config.preset;
        let reports: Vec<UpdateReport> = if self.processes.size() > 1 {
            let local =
                self.workers[0].iterate(preset, &ProcessReduce(&*self.processes), self.env_steps);
            // Every process keeps the same metrics: all reports, rank order.
            let all = self.processes.all_gather(&local.to_bytes());
            all.iter().map(|b| UpdateReport::from_bytes(b)).collect()
        } else if self.workers.len() == 1 {
            vec![self.workers[0].iterate(preset, &reduce, self.env_steps)]
        } else {
            std::thread::scope(|s| {
                let handles: Vec<_> = self
                    .workers
                    .iter_mut()
                    .map(|w| {
                        let reduce = &reduce;
                        let steps = self.env_steps;
                        s.spawn(move || w.iterate(preset, reduce, steps))
                    })
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("worker panicked"))
                    .collect()
            })
        };
        self.update += 1;
        self.env_steps += self.steps_per_update();
        let k = reports.len() as f64;
        let mean = |f: &dyn Fn(&UpdateReport) -> f64| reports.iter().map(f).sum::<f64>() / k;
        for r in &reports {
            for e in &r.episodes {
                self.episodes += 1;
                self.window.push_back(e.clone());
                if self.window.len() > self.config.window {
                    self.window.pop_front();
                }
            }
        }
        let w = self.window.len().max(1) as f64;
        let wmean = |f: &dyn Fn(&EpisodeStats) -> f64| self.window.iter().map(f).sum::<f64>() / w;
        let rollout_s = reports.iter().map(|r| r.rollout_s).fold(0.0, f64::max);
        let update_s = reports.iter().map(|r| r.update_s).fold(0.0, f64::max);
        let m = Metrics {
            update: self.update,
            env_steps: self.env_steps,
            episodes: self.episodes,
            reward: wmean(&|e| e.reward),
            success: wmean(&|e| e.success),
            spl: wmean(&|e| e.spl),
            soft_spl: wmean(&|e| e.soft_spl),
            distance_to_goal: wmean(&|e| e.distance_to_goal),
            area_m2: wmean(&|e| e.area_m2),
            episode_steps: wmean(&|e| e.steps as f64),
            collisions: wmean(&|e| e.collisions as f64),
            action_loss: mean(&|r| r.action_loss),
            value_loss: mean(&|r| r.value_loss),
            entropy: mean(&|r| r.entropy),
            grad_norm: mean(&|r| r.grad_norm),
            teacher_loss: mean(&|r| r.teacher_loss),
            env_steps_per_s: self
                .timings
                .then(|| self.steps_per_update() as f64 / rollout_s.max(1e-9)),
            update_samples_per_s: self.timings.then(|| {
                (self.steps_per_update() as usize * preset.ppo.epochs) as f64 / update_s.max(1e-9)
            }),
            rollout_forward_share: self
                .timings
                .then(|| mean(&|r| r.forward_s / r.rollout_s.max(1e-9))),
            rollout_render_share: self
                .timings
                .then(|| mean(&|r| r.render_s / r.rollout_s.max(1e-9))),
        };
        self.history.push(m.clone());
        m
    }

    /// Writes `checkpoint/` atomically (into `checkpoint.tmp/`, then
    /// swapped in) and `model.bpk`. Every process calls it: the workers'
    /// states are gathered to rank 0, which writes. First the replicas are
    /// compared (parameters and optimiser moments): a divergence is an
    /// error, not a silently wrong run.
    pub fn save(&self, run: &Path) -> Result<(), TrainError> {
        let local: Vec<(WorkerState, u64)> = self
            .workers
            .iter()
            .map(|w| (w.saved_state(), w.fingerprint()))
            .collect();
        let all: Vec<(WorkerState, u64)> = if self.processes.size() > 1 {
            let bytes = serde_json::to_vec(&local).expect("worker states serialise");
            self.processes
                .all_gather(&bytes)
                .iter()
                .flat_map(|b| {
                    serde_json::from_slice::<Vec<(WorkerState, u64)>>(b)
                        .expect("worker states from this build")
                })
                .collect()
        } else {
            local
        };
        if let Some(k) = all.iter().position(|(_, f)| *f != all[0].1) {
            return Err(TrainError::Setup(format!(
                "DD-PPO replicas diverged: worker {k}'s parameters or optimiser state differ from worker 0's"
            )));
        }
        if !self.is_root() {
            return Ok(());
        }
        let tmp = run.join("checkpoint.tmp");
        let _ = std::fs::remove_dir_all(&tmp);
        std::fs::create_dir_all(&tmp).map_err(|e| file_err(&tmp, e))?;
        let w0 = &self.workers[0];
        w0.model
            .clone()
            .save_file(tmp.join("model.bpk"))
            .map_err(|e| file_err(&tmp.join("model.bpk"), format!("{e:?}")))?;
        std::fs::write(tmp.join("optimizer.bin"), w0.opt.to_bytes())
            .map_err(|e| file_err(&tmp.join("optimizer.bin"), e))?;
        let ck = Checkpoint {
            update: self.update,
            env_steps: self.env_steps,
            episodes: self.episodes,
            window: self.window.clone(),
            workers: all.into_iter().map(|(w, _)| w).collect(),
        };
        let json = serde_json::to_vec(&ck).expect("checkpoint serialises");
        std::fs::write(tmp.join("state.json"), json).map_err(|e| file_err(&tmp, e))?;
        let dst = run.join("checkpoint");
        let old = run.join("checkpoint.old");
        let _ = std::fs::remove_dir_all(&old);
        if dst.exists() {
            std::fs::rename(&dst, &old).map_err(|e| file_err(&dst, e))?;
        }
        std::fs::rename(&tmp, &dst).map_err(|e| file_err(&dst, e))?;
        let _ = std::fs::remove_dir_all(&old);
        let model = std::fs::read(dst.join("model.bpk")).map_err(|e| file_err(&dst, e))?;
        write_atomic(&run.join("model.bpk"), &model)
    }

    /// Reads the checkpoint `save` wrote and parses its state (rank 0's
    /// part of a restore).
    fn read_checkpoint(&self, run: &Path) -> Result<(SavedCheckpoint, Checkpoint), TrainError> {
        let mut dir = run.join("checkpoint");
        if !dir.join("state.json").is_file() && run.join("checkpoint.old/state.json").is_file() {
            // Killed between the two renames: the previous one is whole.
            dir = run.join("checkpoint.old");
        }
        let state_path = dir.join("state.json");
        let state = std::fs::read(&state_path).map_err(|e| file_err(&state_path, e))?;
        let ck = self
            .parse_checkpoint(&state)
            .map_err(|e| file_err(&state_path, e))?;
        let model_path = dir.join("model.bpk");
        let model = self.workers[0]
            .model
            .clone()
            .try_load_file(&model_path)
            .map_err(|e| file_err(&model_path, format!("{e:?}")))?;
        let opt_path = dir.join("optimizer.bin");
        let optimizer = std::fs::read(&opt_path).map_err(|e| file_err(&opt_path, e))?;
        let saved = SavedCheckpoint {
            state_path,
            state,
            params: flat::params(&model),
            optimizer,
        };
        Ok((saved, ck))
    }

    fn parse_checkpoint(&self, state: &[u8]) -> Result<Checkpoint, String> {
        Checkpoint::parse(
            state,
            &self.config,
            self.data.scenes.len(),
            self.data.tasks.len(),
        )
    }

    /// Restores the state `save` wrote (the configuration must match).
    /// Every process calls it; rank 0 reads the files and sends them, the
    /// others parse what they are sent.
    pub fn restore(&mut self, run: &Path) -> Result<(), TrainError> {
        let (saved, ck) = if self.processes.size() == 1 {
            self.read_checkpoint(run)?
        } else if self.is_root() {
            let read = self.read_checkpoint(run);
            let message = match &read {
                Ok((saved, _)) => saved.to_bytes(),
                Err(e) => comm::pack(&[b"error", e.to_string().as_bytes()]),
            };
            self.processes.broadcast(message);
            read?
        } else {
            let saved = SavedCheckpoint::from_bytes(&self.processes.broadcast(Vec::new()))
                .map_err(|e| TrainError::Setup(format!("rank 0: {e}")))?;
            let ck = self
                .parse_checkpoint(&saved.state)
                .map_err(|e| file_err(&saved.state_path, e))?;
            (saved, ck)
        };
        let opt_path = saved.state_path.with_file_name("optimizer.bin");
        let camera_height = self.data.scenes[0].agent.camera_height;
        let p = &self.config.preset;
        let sim = Arc::new(tasks::sim_config(p, &self.config.task, camera_height));
        for w in self.workers.iter_mut() {
            let s = &ck.workers[w.rank];
            w.opt
                .load_bytes(&saved.optimizer)
                .map_err(|e| file_err(&opt_path, e))?;
            w.params = saved.params.clone();
            w.model = flat::load(w.model.clone(), &saved.params);
            w.rng = SplitMix64::from_state(s.rng);
            w.envs = s
                .envs
                .iter()
                .map(|e| {
                    TaskEnv::restore(
                        p.skill,
                        self.config.task.clone(),
                        sim.clone(),
                        self.data.clone(),
                        e,
                    )
                })
                .collect::<Result<_, _>>()
                .map_err(|e| file_err(&saved.state_path, e))?;
            w.masks = s.masks.clone();
            w.state = s.rnn_state.clone();
            w.fill_inputs(p);
        }
        self.update = ck.update;
        self.env_steps = ck.env_steps;
        self.episodes = ck.episodes;
        self.window = ck.window;
        Ok(())
    }
}

/// A checkpoint's files as rank 0 read them, for every process.
struct SavedCheckpoint {
    state_path: PathBuf,
    state: Vec<u8>,
    params: Vec<f32>,
    optimizer: Vec<u8>,
}

impl SavedCheckpoint {
    fn to_bytes(&self) -> Vec<u8> {
        let params = flat::to_le_bytes(&self.params);
        let path = self.state_path.to_string_lossy();
        comm::pack(&[
            b"ok",
            path.as_bytes(),
            &self.state,
            &params,
            &self.optimizer,
        ])
    }

    fn from_bytes(bytes: &[u8]) -> Result<SavedCheckpoint, String> {
        match comm::unpack(bytes).as_deref() {
            Some([b"ok", path, state, params, optimizer]) => Ok(SavedCheckpoint {
                state_path: PathBuf::from(String::from_utf8_lossy(path).into_owned()),
                state: state.to_vec(),
                params: flat::from_le_bytes(params),
                optimizer: optimizer.to_vec(),
            }),
            Some([b"error", why]) => Err(String::from_utf8_lossy(why).into_owned()),
            _ => Err("a garbled checkpoint message".into()),
        }
    }
}

/// PointNav's random goals per scene level (besides landmark centres).
pub const POINTNAV_RANDOM_GOALS: usize = 48;

/// Loads the scenes (and the ObjectNav episodes, which GoalReacher and E2E
/// need) of a dataset split.
pub fn load_data(
    dataset: &Path,
    split: &str,
    scenes_dir: &Path,
    agent: &landmarks::body::Body,
    skill: Skill,
) -> Result<TaskData, String> {
    load_datasets(&[(dataset, scenes_dir)], split, agent, skill).map_err(|(_, e)| e)
}

/// `load_data` over several (dataset, scenes folder) pairs, in order: the
/// scenes and episodes of all of them (truth meshes and their
/// reconstructions side by side, say), as if one dataset listed them. An
/// error comes with the dataset it is about.
pub fn load_datasets<'a>(
    datasets: &[(&'a Path, &Path)],
    split: &str,
    agent: &landmarks::body::Body,
    skill: Skill,
) -> Result<TaskData, (&'a Path, String)> {
    let all = dataset_tasks(datasets, split, agent)?;
    let mut scenes: Vec<Arc<sim::world::SimScene>> = Vec::new();
    for t in &all {
        if !scenes.iter().any(|s| Arc::ptr_eq(s, &t.scene)) {
            scenes.push(t.scene.clone());
        }
    }
    let tasks = if matches!(skill, Skill::Reacher | Skill::E2e) {
        all
    } else {
        Vec::new()
    };
    Ok(TaskData::new(scenes, tasks, POINTNAV_RANDOM_GOALS))
}

/// The episodes of one or several (dataset, scenes folder) pairs' `split`,
/// prepared for `agent`, in the order given; an error names its dataset.
pub fn dataset_tasks<'a>(
    datasets: &[(&'a Path, &Path)],
    split: &str,
    agent: &landmarks::body::Body,
) -> Result<Vec<sim::prepare::Task>, (&'a Path, String)> {
    let mut tasks = Vec::new();
    for &(dataset, scenes_dir) in datasets {
        let fail = |e: String| (dataset, e);
        let ds = sim::dataset::Dataset::read(dataset, split).map_err(|e| fail(e.to_string()))?;
        let prepared =
            sim::prepare::prepare(&ds, scenes_dir, agent, None).map_err(|e| fail(e.to_string()))?;
        tasks.extend(prepared.tasks);
    }
    Ok(tasks)
}

/// What `hlpo train` is asked to do.
pub struct RunOptions {
    pub config: TrainConfig,
    pub out: PathBuf,
    pub resume: bool,
    pub device: Device,
    /// MPI's processes (`comm::from_launcher`); `None`: this process alone.
    pub processes: Option<Box<dyn Processes>>,
    /// The weights to start from (`config.init_sha256` names them).
    pub init: Option<Vec<f32>>,
}

fn jsonl(rows: &[Metrics]) -> String {
    let mut s = String::new();
    for m in rows {
        let mut m = m.clone();
        m.env_steps_per_s = None;
        m.update_samples_per_s = None;
        m.rollout_forward_share = None;
        m.rollout_render_share = None;
        s += &serde_json::to_string(&m).expect("metrics serialise");
        s.push('\n');
    }
    s
}

fn csv(rows: &[Metrics]) -> String {
    let mut s = String::from(
        "update,env_steps,episodes,reward,success,spl,soft_spl,distance_to_goal,area_m2,episode_steps,collisions,action_loss,value_loss,entropy,grad_norm,teacher_loss\n",
    );
    for m in rows {
        s += &format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            m.update,
            m.env_steps,
            m.episodes,
            m.reward,
            m.success,
            m.spl,
            m.soft_spl,
            m.distance_to_goal,
            m.area_m2,
            m.episode_steps,
            m.collisions,
            m.action_loss,
            m.value_loss,
            m.entropy,
            m.grad_norm,
            m.teacher_loss
        );
    }
    s
}

/// Every process calls it (the checkpoint gathers their states); rank 0
/// writes, and its outcome is every process's.
fn write_outputs(t: &Trainer, out: &Path, throughput: &mut String) -> Result<(), TrainError> {
    let written = t.save(out).and_then(|()| {
        if !t.is_root() {
            return Ok(());
        }
        write_atomic(&out.join("metrics.jsonl"), jsonl(&t.history).as_bytes())?;
        write_atomic(&out.join("metrics.csv"), csv(&t.history).as_bytes())?;
        let skill = t.config.preset.skill;
        let png = scene::draw::png_bytes(&crate::curves::render(skill, &t.history));
        write_atomic(&out.join("curves.png"), &png)?;
        append_throughput(out, throughput)
    });
    comm::agree(&*t.processes, written, TrainError::Setup)
}

/// Appends the timings gathered since the last checkpoint (they are not
/// part of the reproducible metrics).
fn append_throughput(out: &Path, rows: &mut String) -> Result<(), TrainError> {
    let path = out.join("throughput.jsonl");
    let mut all = std::fs::read_to_string(&path).unwrap_or_default();
    all += rows;
    rows.clear();
    write_atomic(&path, all.as_bytes())
}

/// Checks the run folder against the options (rank 0's part of `run`).
fn check_run_folder(opts: &RunOptions) -> Result<(), TrainError> {
    let config_path = opts.out.join("config.json");
    if opts.resume {
        let bytes = std::fs::read(&config_path).map_err(|e| file_err(&config_path, e))?;
        let saved: TrainConfig =
            serde_json::from_slice(&bytes).map_err(|e| file_err(&config_path, e))?;
        let same = TrainConfig {
            steps: opts.config.steps,
            ..saved.clone()
        };
        if same != opts.config {
            return Err(file_err(
                &config_path,
                "the run was started with other settings (only --steps may change on --resume)",
            ));
        }
    } else if config_path.exists() {
        return Err(file_err(
            &opts.out,
            "already holds a run: pass --resume to continue it, or another --out",
        ));
    }
    Ok(())
}

/// Trains (or resumes) a run; `progress` sees every update's metrics.
/// Under MPI every process calls it; only rank 0 writes files.
pub fn run(
    mut opts: RunOptions,
    data: Arc<TaskData>,
    progress: &mut dyn FnMut(&Metrics),
) -> Result<Trainer, TrainError> {
    let processes = opts
        .processes
        .take()
        .unwrap_or_else(|| Box::new(SingleProcess));
    let root = processes.rank() == 0;
    let checked = if root {
        check_run_folder(&opts)
    } else {
        Ok(())
    };
    comm::agree(&*processes, checked, TrainError::Setup)?;
    let out = &opts.out;
    // Built before the folder is made: a setup error leaves nothing.
    let mut t = Trainer::with_processes(opts.config.clone(), data, opts.device, processes)?;
    let made = if root {
        std::fs::create_dir_all(out).map_err(|e| file_err(out, e))
    } else {
        Ok(())
    };
    comm::agree(&*t.processes, made, TrainError::Setup)?;
    if let Some(params) = &opts.init {
        t.start_from(params)?;
    }
    if opts.resume {
        t.restore(out)?;
        if root {
            let path = out.join("metrics.jsonl");
            let text = std::fs::read_to_string(&path).unwrap_or_default();
            for line in text.lines() {
                let m: Metrics = serde_json::from_str(line).map_err(|e| file_err(&path, e))?;
                if m.update <= t.update {
                    t.history.push(m);
                }
            }
        }
    }
    let config_written = if root {
        write_atomic(
            &out.join("config.json"),
            &serde_json::to_vec_pretty(&opts.config).expect("config serialises"),
        )
    } else {
        Ok(())
    };
    comm::agree(&*t.processes, config_written, TrainError::Setup)?;
    let every = opts.config.checkpoint_every.max(1);
    let mut throughput = String::new();
    while t.env_steps < opts.config.steps {
        let m = t.step();
        // The rollout's shares: policy forward, rendering, and the rest
        // (environment logic, the agent's map, encoding, teacher, sampling).
        let (forward, render) = (
            m.rollout_forward_share.unwrap_or(0.0),
            m.rollout_render_share.unwrap_or(0.0),
        );
        throughput += &format!(
            "{{\"update\":{},\"env_steps_per_s\":{:.1},\"update_samples_per_s\":{:.1},\
             \"rollout_forward_share\":{forward:.3},\"rollout_render_share\":{render:.3},\
             \"rollout_env_share\":{:.3}}}\n",
            m.update,
            m.env_steps_per_s.unwrap_or(0.0),
            m.update_samples_per_s.unwrap_or(0.0),
            1.0 - forward - render
        );
        progress(&m);
        if t.update % every == 0 {
            write_outputs(&t, out, &mut throughput)?;
        }
    }
    write_outputs(&t, out, &mut throughput)?;
    Ok(t)
}
