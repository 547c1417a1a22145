//! PPO's pieces: generalised advantage estimation, the clipped surrogate
//! loss with clipped value loss and entropy bonus, and the optimiser
//! (AdamW over one flat parameter vector, after the gradient's global norm
//! is clipped).
//!
//! The optimiser is ours, not `burn::optim`: DD-PPO averages gradients
//! across workers as one flat vector anyway, the global-norm clip of
//! PyTorch's `clip_grad_norm_` (burn's `GradientClipping::Norm` clips each
//! tensor on its own) works on that vector, and burn keys optimiser state
//! by random parameter ids that a freshly built model does not share, so
//! a resumed run could not find its moments.

use burn::tensor::activation::log_softmax;
use burn::tensor::{Int, Tensor};

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PpoParams {
    pub gamma: f32,
    pub lambda: f32,
    pub clip: f32,
    pub value_coef: f32,
    pub entropy_coef: f32,
    pub lr: f32,
    pub adam_eps: f32,
    pub weight_decay: f32,
    pub max_grad_norm: f32,
    pub epochs: usize,
    pub minibatches: usize,
    pub rollout: usize,
    pub normalize_advantage: bool,
    /// Weight of the teacher's cross-entropy −log π(a_teacher) in the loss
    /// at step 0 (DAgger with the student driving: the privileged oracle
    /// labels the states the student visits), falling linearly to 0 at
    /// `teacher_steps` environment steps; 0: plain PPO. Absent from
    /// older run folders' configs, which read as plain PPO.
    #[serde(default)]
    pub teacher_coef: f32,
    #[serde(default)]
    pub teacher_steps: u64,
}

impl PpoParams {
    /// The teacher term's weight after `run_steps` environment steps.
    pub fn teacher_weight(&self, run_steps: u64) -> f32 {
        if self.teacher_coef <= 0.0 || run_steps >= self.teacher_steps {
            return 0.0;
        }
        self.teacher_coef * (1.0 - run_steps as f64 / self.teacher_steps as f64) as f32
    }
}

impl Default for PpoParams {
    /// The (and DD-PPO's habitat-baselines) settings: GAE γ 0.99,
    /// λ 0.95, clip 0.2, AdamW lr 2.5e-4, 2 mini-batches, rollout 32.
    fn default() -> Self {
        PpoParams {
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            value_coef: 0.5,
            entropy_coef: 0.01,
            lr: 2.5e-4,
            adam_eps: 1e-5,
            weight_decay: 0.01,
            max_grad_norm: 0.5,
            epochs: 2,
            minibatches: 2,
            rollout: 32,
            // habitat-baselines' DD-PPO: raw advantages. Normalised ones
            // blew the −0.01 slack of a stop up to ±1 and the policy
            // collapsed onto stopping at once within 10 k steps.
            normalize_advantage: false,
            teacher_coef: 0.0,
            teacher_steps: 0,
        }
    }
}

/// Advantages and returns of one environment's rollout. `done[t]`: the
/// episode ended with step `t` (nothing is bootstrapped across it);
/// `next_value`: the critic on the observation after the last step.
pub fn gae(
    rewards: &[f32],
    values: &[f32],
    done: &[bool],
    next_value: f32,
    gamma: f32,
    lambda: f32,
) -> (Vec<f32>, Vec<f32>) {
    let n = rewards.len();
    let mut adv = vec![0.0f32; n];
    let mut next_adv = 0.0f32;
    let mut next_v = next_value;
    for t in (0..n).rev() {
        let keep = if done[t] { 0.0 } else { 1.0 };
        let delta = rewards[t] + gamma * next_v * keep - values[t];
        next_adv = delta + gamma * lambda * keep * next_adv;
        adv[t] = next_adv;
        next_v = values[t];
    }
    let returns = adv.iter().zip(values).map(|(a, v)| a + v).collect();
    (adv, returns)
}

/// What one mini-batch's loss is computed against (all `[rows]`).
pub struct LossTargets {
    pub actions: Tensor<2, Int>,
    pub old_log_probs: Tensor<1>,
    pub old_values: Tensor<1>,
    pub advantages: Tensor<1>,
    pub returns: Tensor<1>,
    /// The teacher's actions (`[rows, 1]`) and the term's weight.
    pub teacher: Option<(Tensor<2, Int>, f32)>,
}

pub struct Loss {
    pub total: Tensor<1>,
    pub action: Tensor<1>,
    pub value: Tensor<1>,
    pub entropy: Tensor<1>,
    /// mean −log π(a_teacher), unweighted (0 without a teacher).
    pub teacher: Tensor<1>,
}

/// PPO's loss (habitat-baselines' form): −mean(min(r·A, clip(r)·A)) +
/// c_v · ½ mean(max((v − R)², (v_clip − R)²)) − c_e · mean entropy, with
/// `v_clip` the old value moved by at most `clip`.
pub fn ppo_loss(logits: Tensor<2>, values: Tensor<1>, t: &LossTargets, p: &PpoParams) -> Loss {
    let rows = values.dims()[0];
    let log_p = log_softmax(logits, 1);
    let taken = log_p.clone().gather(1, t.actions.clone()).reshape([rows]);
    let ratio = (taken - t.old_log_probs.clone()).exp();
    let surr1 = ratio.clone() * t.advantages.clone();
    let surr2 = ratio.clamp(1.0 - p.clip, 1.0 + p.clip) * t.advantages.clone();
    let action = surr1.min_pair(surr2).mean().neg();
    let clipped =
        t.old_values.clone() + (values.clone() - t.old_values.clone()).clamp(-p.clip, p.clip);
    let err = (values - t.returns.clone()).square();
    let err_clipped = (clipped - t.returns.clone()).square();
    let value = err.max_pair(err_clipped).mean().mul_scalar(0.5);
    let entropy = (log_p.clone().exp() * log_p.clone())
        .sum_dim(1)
        .mean()
        .neg();
    let mut total = action.clone() + value.clone().mul_scalar(p.value_coef)
        - entropy.clone().mul_scalar(p.entropy_coef);
    let teacher = match &t.teacher {
        Some((labels, weight)) => {
            let nll = log_p.gather(1, labels.clone()).reshape([rows]).mean().neg();
            total = total + nll.clone().mul_scalar(*weight);
            nll
        }
        None => Tensor::zeros([1], &action.device()),
    };
    Loss {
        total,
        action,
        value,
        entropy,
        teacher,
    }
}

/// Scales `grads` so their global L2 norm is at most `max_norm`
/// (PyTorch's `clip_grad_norm_`); returns the norm before clipping.
pub fn clip_global_norm(grads: &mut [f32], max_norm: f32) -> f32 {
    let norm = grads
        .iter()
        .map(|&g| g as f64 * g as f64)
        .sum::<f64>()
        .sqrt() as f32;
    let scale = max_norm / (norm + 1e-6);
    if scale < 1.0 {
        for g in grads.iter_mut() {
            *g *= scale;
        }
    }
    norm
}

/// AdamW (PyTorch's formulation, decoupled weight decay) over a flat
/// parameter vector.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdamW {
    pub beta1: f32,
    pub beta2: f32,
    pub eps: f32,
    pub weight_decay: f32,
    pub step: u64,
    pub m: Vec<f32>,
    pub v: Vec<f32>,
}

impl AdamW {
    pub fn new(params: usize, eps: f32, weight_decay: f32) -> AdamW {
        AdamW {
            beta1: 0.9,
            beta2: 0.999,
            eps,
            weight_decay,
            step: 0,
            m: vec![0.0; params],
            v: vec![0.0; params],
        }
    }

    pub fn update(&mut self, params: &mut [f32], grads: &[f32], lr: f32) {
        self.step += 1;
        let bc1 = 1.0 - self.beta1.powi(self.step as i32);
        let bc2 = 1.0 - self.beta2.powi(self.step as i32);
        let step_size = lr / bc1;
        let bc2_sqrt = bc2.sqrt();
        let decay = 1.0 - lr * self.weight_decay;
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(self.m.iter_mut())
            .zip(self.v.iter_mut())
        {
            *p *= decay;
            *m = self.beta1 * *m + (1.0 - self.beta1) * g;
            *v = self.beta2 * *v + (1.0 - self.beta2) * g * g;
            let denom = v.sqrt() / bc2_sqrt + self.eps;
            *p -= step_size * *m / denom;
        }
    }

    /// Little-endian bytes: step, then m and v.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(8 + 8 * self.m.len());
        out.extend_from_slice(&self.step.to_le_bytes());
        out.extend(crate::flat::to_le_bytes(&self.m));
        out.extend(crate::flat::to_le_bytes(&self.v));
        out
    }

    pub fn load_bytes(&mut self, bytes: &[u8]) -> Result<(), String> {
        let n = self.m.len();
        if bytes.len() != 8 + 8 * n {
            return Err(format!(
                "optimiser state has {} bytes, the model needs {}",
                bytes.len(),
                8 + 8 * n
            ));
        }
        self.step = u64::from_le_bytes(bytes[..8].try_into().unwrap());
        let floats = crate::flat::from_le_bytes(&bytes[8..]);
        self.m.copy_from_slice(&floats[..n]);
        self.v.copy_from_slice(&floats[n..]);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::tensor::{Device, TensorData};

    #[test]
    fn gae_matches_a_hand_computation() {
        // γ 0.9, λ 0.8; the episode ends with step 1.
        // t2: δ = 2 + 0.9·0.2 − 0.3 = 1.88, A = 1.88
        // t1: δ = 0 − 0.4 = −0.4 (no bootstrap), A = −0.4
        // t0: δ = 1 + 0.9·0.4 − 0.5 = 0.86, A = 0.86 + 0.72·(−0.4) = 0.572
        let (adv, ret) = gae(
            &[1.0, 0.0, 2.0],
            &[0.5, 0.4, 0.3],
            &[false, true, false],
            0.2,
            0.9,
            0.8,
        );
        for (a, b) in adv.iter().zip([0.572, -0.4, 1.88]) {
            assert!((a - b).abs() < 1e-6, "{adv:?}");
        }
        for (a, b) in ret.iter().zip([1.072, 0.0, 2.18]) {
            assert!((a - b).abs() < 1e-6, "{ret:?}");
        }
    }

    #[test]
    fn ppo_loss_matches_a_hand_computation() {
        let device = Device::flex();
        // Two rows, three actions. Row 0: logits (0, ln 2, 0) → p = (¼, ½, ¼),
        // action 1, old log-prob ln ¼ → ratio 2, clipped to 1.2; A = 1 →
        // min(2, 1.2) = 1.2. Row 1: logits 0 → p = ⅓ each, action 0, old
        // log-prob ln ⅓ + ln 2 → ratio ½, clipped 0.8; A = −2 → min(−1,
        // −1.6) = −1.6. Action loss = −(1.2 − 1.6)/2 = 0.2.
        let ln2 = std::f32::consts::LN_2;
        let logits = Tensor::<2>::from_data(
            TensorData::new(vec![0.0, ln2, 0.0, 0.0, 0.0, 0.0], [2, 3]),
            &device,
        );
        // Values 1.0 and 0.0; old values 0.5 and 0.5; returns 2 and 0.
        // Row 0: (1 − 2)² = 1; clipped v = 0.5 + clamp(0.5) = 0.7 → (0.7 −
        // 2)² = 1.69 → 1.69. Row 1: (0 − 0)² = 0; clipped 0.5 − 0.2 = 0.3
        // → 0.09. Value loss = ½ · (1.69 + 0.09)/2 = 0.445.
        let values = Tensor::<1>::from_data(TensorData::new(vec![1.0f32, 0.0], [2]), &device);
        let t = LossTargets {
            actions: Tensor::<2, Int>::from_data(TensorData::new(vec![1i64, 0], [2, 1]), &device),
            old_log_probs: Tensor::from_data(
                TensorData::new(vec![0.25f32.ln(), (1.0f32 / 3.0).ln() + ln2], [2]),
                &device,
            ),
            old_values: Tensor::from_data(TensorData::new(vec![0.5f32, 0.5], [2]), &device),
            advantages: Tensor::from_data(TensorData::new(vec![1.0f32, -2.0], [2]), &device),
            returns: Tensor::from_data(TensorData::new(vec![2.0f32, 0.0], [2]), &device),
            teacher: None,
        };
        let p = PpoParams::default();
        let loss = ppo_loss(logits.clone(), values.clone(), &t, &p);
        let scalar = |x: Tensor<1>| x.into_scalar::<f32>();
        // Entropy: row 0 −(¼ ln ¼ · 2 + ½ ln ½) = 1.5 ln 2; row 1 ln 3.
        let entropy = (1.5 * ln2 + 3f32.ln()) / 2.0;
        assert!((scalar(loss.action.clone()) - 0.2).abs() < 1e-5);
        assert!((scalar(loss.value.clone()) - 0.445).abs() < 1e-5);
        assert!((scalar(loss.entropy.clone()) - entropy).abs() < 1e-5);
        let total = 0.2 + 0.5 * 0.445 - 0.01 * entropy;
        assert!((scalar(loss.total) - total).abs() < 1e-5);
        assert_eq!(scalar(loss.teacher), 0.0);
        // The teacher says actions 2 and 0: −(ln ¼ + ln ⅓)/2, weighted 0.5.
        let with_teacher = LossTargets {
            teacher: Some((
                Tensor::<2, Int>::from_data(TensorData::new(vec![2i64, 0], [2, 1]), &device),
                0.5,
            )),
            ..t
        };
        let loss = ppo_loss(logits, values, &with_teacher, &p);
        let nll = -(0.25f32.ln() + (1.0f32 / 3.0).ln()) / 2.0;
        assert!((scalar(loss.teacher) - nll).abs() < 1e-5);
        assert!((scalar(loss.total) - (total + 0.5 * nll)).abs() < 1e-5);
    }

    #[test]
    fn the_teacher_weight_falls_linearly_to_zero() {
        let p = PpoParams {
            teacher_coef: 2.0,
            teacher_steps: 1000,
            ..PpoParams::default()
        };
        assert_eq!(p.teacher_weight(0), 2.0);
        assert!((p.teacher_weight(250) - 1.5).abs() < 1e-6);
        assert_eq!(p.teacher_weight(1000), 0.0);
        assert_eq!(p.teacher_weight(5000), 0.0);
        assert_eq!(PpoParams::default().teacher_weight(0), 0.0);
    }

    #[test]
    fn adamw_and_the_global_clip_match_pytorchs_formulas_by_hand() {
        // Clip (3, 4) (norm 5) to norm 1: (0.6, 0.8).
        let mut g = vec![3.0f32, 4.0];
        assert!((clip_global_norm(&mut g, 1.0) - 5.0).abs() < 1e-6);
        assert!((g[0] - 0.6).abs() < 1e-5 && (g[1] - 0.8).abs() < 1e-5);
        // One AdamW step, lr 0.1, decay 0.01: p = 1·(1 − 0.001) = 0.999;
        // m̂ = 0.5, v̂ = 0.25 → p −= 0.1 · 0.5 / (0.5 + ε) → 0.899.
        let mut opt = AdamW::new(1, 1e-8, 0.01);
        let mut p = vec![1.0f32];
        opt.update(&mut p, &[0.5], 0.1);
        assert!((p[0] - 0.899).abs() < 1e-6, "{}", p[0]);
        let mut again = AdamW::new(1, 1e-8, 0.01);
        again.load_bytes(&opt.to_bytes()).unwrap();
        assert_eq!(again, opt);
        assert!(again.load_bytes(&[0u8; 3]).is_err());
    }
}
