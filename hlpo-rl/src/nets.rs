//! The skills' networks (the paper's supplementary table): a ResNet9 over
//! the image, embeddings of the vector input, the previous action and the
//! goal category, a recurrent core (LSTM or GRU, its state zeroed where an
//! episode starts), an actor (one FC layer to the action logits) and a
//! critic (one FC layer).
//!
//! The recurrent cells are written here rather than taken from `burn::nn`:
//! PPO replays whole 32-step sequences in which episodes end and start,
//! and the state must be masked between steps, which burn's sequence-level
//! `Lstm`/`Gru` cannot do.

use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{
    Embedding, EmbeddingConfig, GroupNorm, GroupNormConfig, Initializer, Linear, LinearConfig,
    PaddingConfig2d,
};
use burn::tensor::activation::{relu, sigmoid, tanh};
use burn::tensor::{Device, Int, Tensor};

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RnnKind {
    Lstm,
    Gru,
}

/// The shape of one skill's network.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NetConfig {
    /// Image channels (RGBD 4, depth + goal mask 2, …), width, height.
    pub channels: usize,
    pub width: usize,
    pub height: usize,
    /// ResNet9's stem width; the four blocks have 1, 2, 4, 8 times it.
    pub base_channels: usize,
    /// Channels of the 1 × 1 compression before the flattening FC.
    pub compress_channels: usize,
    pub visual_features: usize,
    /// Length of the vector input (point goal, GPS, compass, …) and its
    /// embedding.
    pub vector_inputs: usize,
    pub vector_features: usize,
    pub action_features: usize,
    /// Goal categories embedded (0: none).
    pub categories: usize,
    pub category_features: usize,
    pub rnn: RnnKind,
    pub rnn_layers: usize,
    pub hidden: usize,
    pub actions: usize,
    /// The actor's initial bias on `stop` (action 0): at −2 a first
    /// policy stops with p ≈ 0.05 instead of ¼, so its episodes last long
    /// enough to find the progress reward before stopping at once (the
    /// −0.01 slack's optimum) takes over.
    pub stop_bias: f32,
}

impl NetConfig {
    /// Floats of recurrent state per environment.
    pub fn state_size(&self) -> usize {
        let per_layer = match self.rnn {
            RnnKind::Lstm => 2 * self.hidden,
            RnnKind::Gru => self.hidden,
        };
        per_layer * self.rnn_layers
    }

    pub fn frame_size(&self) -> usize {
        self.channels * self.width * self.height
    }

    /// Spatial size after the stem and three stride-2 blocks (3 × 3
    /// convolutions with padding 1 halve rounding up).
    fn feature_map(&self) -> (usize, usize) {
        let mut w = self.width;
        let mut h = self.height;
        for _ in 0..4 {
            w = w.div_ceil(2);
            h = h.div_ceil(2);
        }
        (w, h)
    }

    pub fn init(&self, device: &Device) -> Policy {
        let b = self.base_channels;
        let groups = (b / 2).max(1);
        let conv = |cin: usize, cout: usize, k: usize, stride: usize| {
            Conv2dConfig::new([cin, cout], [k, k])
                .with_stride([stride, stride])
                .with_padding(PaddingConfig2d::Explicit(k / 2, k / 2, k / 2, k / 2))
                .with_bias(false)
                .init(device)
        };
        let norm = |c: usize| GroupNormConfig::new(groups, c).init(device);
        let block = |cin: usize, cout: usize, stride: usize| BasicBlock {
            conv1: conv(cin, cout, 3, stride),
            norm1: norm(cout),
            conv2: conv(cout, cout, 3, 1),
            norm2: norm(cout),
            shortcut: (cin != cout || stride != 1).then(|| conv(cin, cout, 1, stride)),
            shortcut_norm: (cin != cout || stride != 1).then(|| norm(cout)),
        };
        let (fw, fh) = self.feature_map();
        let rnn_input = self.visual_features
            + self.vector_features
            + self.action_features
            + if self.categories > 0 {
                self.category_features
            } else {
                0
            };
        let layers = (0..self.rnn_layers)
            .map(|l| {
                let input = if l == 0 { rnn_input } else { self.hidden };
                let gates = match self.rnn {
                    RnnKind::Lstm => 4,
                    RnnKind::Gru => 3,
                };
                RnnLayer {
                    input: LinearConfig::new(input, gates * self.hidden).init(device),
                    state: LinearConfig::new(self.hidden, gates * self.hidden).init(device),
                }
            })
            .collect();
        Policy {
            stem: conv(self.channels, b, 3, 2),
            stem_norm: norm(b),
            blocks: vec![
                block(b, b, 1),
                block(b, 2 * b, 2),
                block(2 * b, 4 * b, 2),
                block(4 * b, 8 * b, 2),
            ],
            compress: conv(8 * b, self.compress_channels, 1, 1),
            visual: LinearConfig::new(self.compress_channels * fw * fh, self.visual_features)
                .init(device),
            vector: LinearConfig::new(self.vector_inputs.max(1), self.vector_features).init(device),
            // 0: no previous action (episode start), 1 + action id.
            action: EmbeddingConfig::new(self.actions + 1, self.action_features).init(device),
            category: (self.categories > 0).then(|| {
                EmbeddingConfig::new(self.categories, self.category_features).init(device)
            }),
            rnn: layers,
            // A near-uniform first policy, as habitat's orthogonal init with
            // gain 0.01 gives.
            actor: {
                let mut actor = LinearConfig::new(self.hidden, self.actions)
                    .with_initializer(Initializer::KaimingUniform {
                        gain: 0.01,
                        fan_out_only: false,
                    })
                    .init(device);
                let mut bias = vec![0.0f32; self.actions];
                bias[0] = self.stop_bias;
                actor.bias = Some(burn::module::Param::from_tensor(Tensor::from_data(
                    burn::tensor::TensorData::new(bias, [self.actions]),
                    device,
                )));
                actor
            },
            critic: LinearConfig::new(self.hidden, 1).init(device),
            lstm: self.rnn == RnnKind::Lstm,
            hidden: self.hidden,
        }
    }
}

#[derive(Module, Debug)]
pub struct BasicBlock {
    conv1: Conv2d,
    norm1: GroupNorm,
    conv2: Conv2d,
    norm2: GroupNorm,
    shortcut: Option<Conv2d>,
    shortcut_norm: Option<GroupNorm>,
}

impl BasicBlock {
    fn forward(&self, x: Tensor<4>) -> Tensor<4> {
        let y = relu(self.norm1.forward(self.conv1.forward(x.clone())));
        let y = self.norm2.forward(self.conv2.forward(y));
        let skip = match (&self.shortcut, &self.shortcut_norm) {
            (Some(c), Some(n)) => n.forward(c.forward(x)),
            _ => x,
        };
        relu(y + skip)
    }
}

/// One recurrent layer: gates from the input and from the state.
#[derive(Module, Debug)]
pub struct RnnLayer {
    input: Linear,
    state: Linear,
}

#[derive(Module, Debug)]
pub struct Policy {
    stem: Conv2d,
    stem_norm: GroupNorm,
    blocks: Vec<BasicBlock>,
    compress: Conv2d,
    visual: Linear,
    vector: Linear,
    action: Embedding,
    category: Option<Embedding>,
    rnn: Vec<RnnLayer>,
    actor: Linear,
    critic: Linear,
    lstm: bool,
    hidden: usize,
}

/// One batch of inputs: `steps` × `envs` frames, time-major (row
/// `t * envs + e`).
pub struct Inputs {
    pub frames: Tensor<4>,
    pub vectors: Tensor<2>,
    /// 0 at an episode's first step, else 1 + the previous action.
    pub prev_actions: Tensor<2, Int>,
    pub categories: Option<Tensor<2, Int>>,
    /// 0 where an episode starts (the state is zeroed before the step).
    pub masks: Tensor<2>,
    pub steps: usize,
    pub envs: usize,
}

impl Inputs {
    /// A batch from host vectors, time-major (`steps * envs` rows).
    #[allow(clippy::too_many_arguments)]
    pub fn from_host(
        net: &NetConfig,
        device: &Device,
        frames: Vec<f32>,
        vectors: Vec<f32>,
        prev_actions: Vec<i64>,
        categories: Vec<i64>,
        masks: Vec<f32>,
        steps: usize,
        envs: usize,
    ) -> Inputs {
        use burn::tensor::TensorData;
        let rows = steps * envs;
        let ints = |v: Vec<i64>| Tensor::<2, Int>::from_data(TensorData::new(v, [rows, 1]), device);
        Inputs {
            frames: Tensor::from_data(
                TensorData::new(frames, [rows, net.channels, net.height, net.width]),
                device,
            ),
            vectors: Tensor::from_data(TensorData::new(vectors, [rows, net.vector_inputs]), device),
            prev_actions: ints(prev_actions),
            categories: (net.categories > 0).then(|| ints(categories)),
            masks: Tensor::from_data(TensorData::new(masks, [steps, envs]), device),
            steps,
            envs,
        }
    }
}

pub struct Outputs {
    /// `[steps * envs, actions]`
    pub logits: Tensor<2>,
    /// `[steps * envs]`
    pub values: Tensor<1>,
    /// `[envs, state_size]` after the last step.
    pub state: Tensor<2>,
}

impl Policy {
    fn encode(&self, frames: Tensor<4>) -> Tensor<2> {
        let mut x = relu(self.stem_norm.forward(self.stem.forward(frames)));
        for b in &self.blocks {
            x = b.forward(x);
        }
        let x = relu(self.compress.forward(x));
        let [n, c, h, w] = x.dims();
        relu(self.visual.forward(x.reshape([n, c * h * w])))
    }

    /// Runs `inputs` through the network from recurrent `state`
    /// (`[envs, state_size]`).
    pub fn forward(&self, inputs: Inputs, state: Tensor<2>) -> Outputs {
        let (t_len, n) = (inputs.steps, inputs.envs);
        let visual = self.encode(inputs.frames);
        let vector = relu(self.vector.forward(inputs.vectors));
        let rows = t_len * n;
        let action = self.action.forward(inputs.prev_actions);
        let d = action.dims()[2];
        let mut parts = vec![visual, vector, action.reshape([rows, d])];
        if let (Some(emb), Some(c)) = (&self.category, inputs.categories) {
            let e = emb.forward(c);
            let d = e.dims()[2];
            parts.push(e.reshape([rows, d]));
        }
        let x = Tensor::cat(parts, 1);
        let h = self.hidden;
        let per_layer = if self.lstm { 2 * h } else { h };
        let mut layer_state: Vec<Tensor<2>> = (0..self.rnn.len())
            .map(|l| state.clone().narrow(1, l * per_layer, per_layer))
            .collect();
        let mut outs = Vec::with_capacity(t_len);
        for t in 0..t_len {
            let mask = inputs.masks.clone().narrow(0, t, 1).reshape([n, 1]);
            let mut input = x.clone().narrow(0, t * n, n);
            for (l, layer) in self.rnn.iter().enumerate() {
                let s = layer_state[l].clone() * mask.clone();
                let (out, next) = if self.lstm {
                    let hx = s.clone().narrow(1, 0, h);
                    let cx = s.narrow(1, h, h);
                    let g = layer.input.forward(input) + layer.state.forward(hx);
                    let i = sigmoid(g.clone().narrow(1, 0, h));
                    let f = sigmoid(g.clone().narrow(1, h, h));
                    let c_new = tanh(g.clone().narrow(1, 2 * h, h));
                    let o = sigmoid(g.narrow(1, 3 * h, h));
                    let c = f * cx + i * c_new;
                    let hy = o * tanh(c.clone());
                    (hy.clone(), Tensor::cat(vec![hy, c], 1))
                } else {
                    let gi = layer.input.forward(input);
                    let gh = layer.state.forward(s.clone());
                    let r = sigmoid(gi.clone().narrow(1, 0, h) + gh.clone().narrow(1, 0, h));
                    let z = sigmoid(gi.clone().narrow(1, h, h) + gh.clone().narrow(1, h, h));
                    let cand = tanh(gi.narrow(1, 2 * h, h) + r * gh.narrow(1, 2 * h, h));
                    let hy = z.clone().neg().add_scalar(1.0) * cand + z * s;
                    (hy.clone(), hy)
                };
                layer_state[l] = next;
                input = out;
            }
            outs.push(input);
        }
        let core = Tensor::cat(outs, 0);
        let logits = self.actor.forward(core.clone());
        let values = self.critic.forward(core).reshape([rows]);
        Outputs {
            logits,
            values,
            state: Tensor::cat(layer_state, 1),
        }
    }
}
