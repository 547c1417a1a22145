//! PPO update throughput of one skill network on random inputs: samples/s
//! of one mini-batch's forward + backward over whole recurrent sequences +
//! global-norm clip + AdamW step, and of the rollout's one-step forward. `bench/ppo_vs_torch.py` runs the same shapes
//! in PyTorch.
//!
//! cargo run --release -p hlpo-rl --example ppo_update_bench -- [preset] [skill] [repeats]

use burn::module::Module;
use burn::tensor::{Device, Int, Tensor, TensorData};
use hlpo_rl::nets::Inputs;
use hlpo_rl::{flat, ppo};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let preset = args.get(1).map(String::as_str).unwrap_or("cpu-small");
    let skill = args.get(2).map(String::as_str).unwrap_or("pointnav");
    let repeats: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(5);
    let p =
        hlpo_rl::presets::preset(preset, skill.parse().expect("skill")).expect("unknown preset");
    let device = Device::flex().autodiff();
    device.seed(1);
    let mut model = p.net.init(&device);
    let mut params = flat::params(&model);
    let n_params = params.len();
    let mut opt = ppo::AdamW::new(n_params, p.ppo.adam_eps, p.ppo.weight_decay);
    let (t, n) = (p.ppo.rollout, p.envs / p.ppo.minibatches);
    let mut rng = scene::rng::SplitMix64::keyed(7, "bench");
    let mut rand = |k: usize| (0..k).map(|_| rng.f64() as f32).collect::<Vec<f32>>();
    let rows = t * n;
    let cfg = &p.net;
    let frames = rand(rows * cfg.frame_size());
    let vectors = rand(rows * cfg.vector_inputs);
    let inputs = |d: &Device, steps: usize| {
        Inputs::from_host(
            cfg,
            d,
            frames[..steps * n * cfg.frame_size()].to_vec(),
            vectors[..steps * n * cfg.vector_inputs].to_vec(),
            vec![1; steps * n],
            vec![0; steps * n],
            vec![1.0; steps * n],
            steps,
            n,
        )
    };
    let mut update = Vec::new();
    let mut rollout = Vec::new();
    for _ in 0..repeats {
        let start = Instant::now();
        let out = model.forward(
            inputs(&device, t),
            Tensor::zeros([n, cfg.state_size()], &device),
        );
        let targets = ppo::LossTargets {
            actions: Tensor::<2, Int>::from_data(
                TensorData::new(vec![1i64; rows], [rows, 1]),
                &device,
            ),
            old_log_probs: Tensor::from_data(TensorData::new(vec![-1.3f32; rows], [rows]), &device),
            old_values: Tensor::zeros([rows], &device),
            advantages: Tensor::ones([rows], &device),
            returns: Tensor::ones([rows], &device),
            // PyTorch's side has no teacher term (plain PPO, as trained by default).
            teacher: None,
        };
        let loss = ppo::ppo_loss(out.logits, out.values, &targets, &p.ppo);
        let g = loss.total.backward();
        let mut grads = flat::grads(&model, &g);
        assert_eq!(grads.len(), n_params);
        ppo::clip_global_norm(&mut grads, p.ppo.max_grad_norm);
        opt.update(&mut params, &grads, p.ppo.lr);
        model = flat::load(model, &params);
        update.push(rows as f64 / start.elapsed().as_secs_f64());
        let plain = model.valid();
        let d = Device::flex();
        let start = Instant::now();
        for _ in 0..t {
            let out = plain.forward(inputs(&d, 1), Tensor::zeros([n, cfg.state_size()], &d));
            let _ = out.logits.into_data();
        }
        rollout.push(rows as f64 / start.elapsed().as_secs_f64());
    }
    update.sort_by(f64::total_cmp);
    rollout.sort_by(f64::total_cmp);
    // The weights after the updates, bit for bit (FNV-1a over their bytes,
    // as the trainer's replica fingerprint hashes them, without the
    // optimiser): equal hashes mean the same numerics (a backend or thread
    // setting that reorders sums shows).
    let mut weights_hash = scene::hash::Fnv1a64::default();
    for x in &params {
        weights_hash.bytes(&x.to_bits().to_le_bytes());
    }
    println!(
        "{preset} {skill}: {n_params} parameters, update {:.0} samples/s, rollout forward {:.0} samples/s (medians of {repeats}); weights after the updates: FNV-1a {}",
        update[repeats / 2],
        rollout[repeats / 2],
        weights_hash.hex()
    );
}
