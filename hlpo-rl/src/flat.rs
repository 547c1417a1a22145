//! A model's parameters and gradients as one flat `f32` vector, in the
//! module's visiting order (the same on every replica: DD-PPO's
//! all-reduce and our AdamW work on it).

use burn::module::{Module, ModuleMapper, ModuleVisitor, Param};
use burn::tensor::{Gradients, Tensor, TensorData};

/// A flat vector as little-endian bytes (checkpoints, MPI messages).
pub fn to_le_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// `to_le_bytes` read back (a trailing partial value is ignored).
pub fn from_le_bytes(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// A tensor's f32 values (parameters, gradients, network outputs).
pub fn floats(data: TensorData) -> Vec<f32> {
    data.as_slice::<f32>()
        .expect("the networks are f32")
        .to_vec()
}

struct Collect<'a> {
    out: Vec<f32>,
    grads: Option<&'a Gradients>,
}

impl ModuleVisitor for Collect<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val();
        let n = t.shape().num_elements();
        match self.grads {
            None => self.out.extend(floats(t.into_data())),
            Some(g) => match t.grad(g) {
                Some(grad) => self.out.extend(floats(grad.into_data())),
                // A parameter the loss does not reach (an unused
                // embedding row is still reached; a whole unused layer is
                // not) gets a zero gradient.
                None => self.out.extend(std::iter::repeat_n(0.0, n)),
            },
        }
    }
}

pub fn params<M: Module>(model: &M) -> Vec<f32> {
    let mut c = Collect {
        out: Vec::new(),
        grads: None,
    };
    model.visit(&mut c);
    c.out
}

pub fn grads<M: Module>(model: &M, grads: &Gradients) -> Vec<f32> {
    let mut c = Collect {
        out: Vec::new(),
        grads: Some(grads),
    };
    model.visit(&mut c);
    c.out
}

struct Load<'a> {
    values: &'a [f32],
    at: usize,
}

impl ModuleMapper for Load<'_> {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let values = self.values;
        let at = &mut self.at;
        param.map(|t| {
            let shape = t.shape();
            let n = shape.num_elements();
            let device = t.device();
            let data = TensorData::new(values[*at..*at + n].to_vec(), shape);
            *at += n;
            let fresh = Tensor::from_data(data, &device);
            if t.is_require_grad() {
                fresh.require_grad()
            } else {
                fresh
            }
        })
    }
}

/// `model` with its parameters replaced by `values` (ids kept).
pub fn load<M: Module>(model: M, values: &[f32]) -> M {
    let mut l = Load { values, at: 0 };
    let m = model.map(&mut l);
    assert_eq!(l.at, values.len(), "parameter vector length");
    m
}

struct Renumber(u64);

impl ModuleMapper for Renumber {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let (_, value, mapper) = param.consume();
        self.0 += 1;
        Param::from_mapped_value(burn::module::ParamId::from(self.0), value, mapper)
    }
}

/// `model` with its parameter ids numbered 1, 2, … in visiting order:
/// burn draws them at random and writes them into records, so two
/// identical models would otherwise save different bytes.
pub fn renumber<M: Module>(model: M) -> M {
    model.map(&mut Renumber(0))
}
