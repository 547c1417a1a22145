//! The segmenter's forward pass as plain loops over `f32` planes, for
//! inference one frame at a time: `hlpo eval --semantic learned` calls it
//! at every step of every episode, where burn's batch-1 convolutions
//! (im2col, copies for the concatenations and the permutes) cost several
//! milliseconds a frame. Same network as `segmenter::SegNet` (tested
//! against its forward); every output value is summed in one fixed order
//! without FMA, so the vectorised and the scalar paths give the same bits
//! on every machine.

/// A convolution with padding `k / 2`, its weights `[cout][cin][k][k]`.
#[derive(Clone, Debug)]
pub struct PlainConv {
    pub cin: usize,
    pub cout: usize,
    pub k: usize,
    pub stride: usize,
    pub weight: Vec<f32>,
    /// Zeros where the layer has none.
    pub bias: Vec<f32>,
}

/// Group norm's affine parameters and settings.
#[derive(Clone, Debug)]
pub struct PlainNorm {
    pub groups: usize,
    pub epsilon: f64,
    pub gamma: Vec<f32>,
    pub beta: Vec<f32>,
}

/// Channel-major planes of `h × w`.
#[derive(Clone, Debug)]
pub struct Planes {
    pub c: usize,
    pub h: usize,
    pub w: usize,
    pub v: Vec<f32>,
}

impl PlainConv {
    fn out_size(&self, n: usize) -> usize {
        let p = self.k / 2;
        (n + 2 * p - self.k) / self.stride + 1
    }

    pub fn forward(&self, x: &Planes) -> Planes {
        assert_eq!(x.c, self.cin, "input channels");
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the CPU has AVX2 (checked just above).
                return unsafe { self.forward_avx2(x) };
            }
        }
        self.forward_lanes(x)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn forward_avx2(&self, x: &Planes) -> Planes {
        self.forward_lanes(x)
    }

    /// The input zero-padded and split into stride × stride phase planes
    /// (phase (a, b) holds padded rows a, a + s, … and columns b, b + s,
    /// …), so that output (oy, ox) reads phase (ky % s, kx % s) at
    /// (oy + ky / s, ox + kx / s): a shift. Each phase plane is then one
    /// long row, and for each (input channel, ky, kx), in that order, a
    /// whole output plane adds the weight times its shifted phase plane
    /// in one loop (rows `qw` wide; the columns past `ow` are computed and
    /// dropped).
    #[inline(always)]
    fn forward_lanes(&self, x: &Planes) -> Planes {
        let (k, p, s) = (self.k, self.k / 2, self.stride);
        let (pw, ph) = (x.w + 2 * p, x.h + 2 * p);
        let (qw, qh) = (pw.div_ceil(s), ph.div_ceil(s));
        let (oh, ow) = (self.out_size(x.h), self.out_size(x.w));
        // Room for the last shift's overrun past the plane.
        let per = qh * qw + (k - 1) / s + 1;
        let phases = s * s;
        SCRATCH.with_borrow_mut(|q| {
            q.clear();
            q.resize(self.cin * phases * per, 0.0);
            self.convolve(x, q, [qw, per, oh, ow])
        })
    }

    /// `forward_lanes` with the phase planes in `q` (a thread's scratch).
    #[inline(always)]
    fn convolve(&self, x: &Planes, q: &mut [f32], [qw, per, oh, ow]: [usize; 4]) -> Planes {
        let (k, p, s) = (self.k, self.k / 2, self.stride);
        let phases = s * s;
        for ci in 0..self.cin {
            for y in 0..x.h {
                let (py, row) = (y + p, &x.v[ci * x.h * x.w + y * x.w..][..x.w]);
                for b in 0..s {
                    // Columns i with (i + p) % s == b, from the first.
                    let first = (b + s - p % s) % s;
                    if first >= x.w {
                        continue;
                    }
                    let phase = (py % s) * s + b;
                    let at = (ci * phases + phase) * per + (py / s) * qw + (first + p) / s;
                    for (d, &v) in q[at..].iter_mut().zip(row[first..].iter().step_by(s)) {
                        *d = v;
                    }
                }
            }
        }
        let n = oh * qw;
        let mut acc = vec![0.0f32; n];
        let mut out = vec![0.0f32; self.cout * oh * ow];
        // Where each tap (input channel, ky, kx) reads q, in order.
        let mut taps = Vec::with_capacity(self.cin * k * k);
        for ci in 0..self.cin {
            for ky in 0..k {
                for kx in 0..k {
                    let phase = (ky % s) * s + kx % s;
                    taps.push((ci * phases + phase) * per + (ky / s) * qw + kx / s);
                }
            }
        }
        for co in 0..self.cout {
            acc.fill(self.bias[co]);
            let weights = &self.weight[co * taps.len()..(co + 1) * taps.len()];
            let mut chunks = taps.chunks_exact(TAPS);
            let mut t = 0;
            for chunk in &mut chunks {
                let w: [f32; TAPS] = std::array::from_fn(|j| weights[t + j]);
                let src: [&[f32]; TAPS] = std::array::from_fn(|j| &q[chunk[j]..chunk[j] + n]);
                accumulate(&mut acc, &w, &src);
                t += TAPS;
            }
            for &off in chunks.remainder() {
                accumulate(&mut acc, &[weights[t]], &[&q[off..off + n]]);
                t += 1;
            }
            for oy in 0..oh {
                out[(co * oh + oy) * ow..][..ow].copy_from_slice(&acc[oy * qw..][..ow]);
            }
        }
        Planes {
            c: self.cout,
            h: oh,
            w: ow,
            v: out,
        }
    }
}

thread_local! {
    /// The phase planes of the convolution running on this thread: reused,
    /// so a frame does not allocate (and fault in) them afresh per layer.
    static SCRATCH: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Taps summed per pass over an output plane (one load and store of it
/// per `TAPS` multiply-adds).
const TAPS: usize = 9;

/// `acc[i] += w[0]·src[0][i]`, then `+= w[1]·src[1][i]`, …: the same
/// order of additions as one tap at a time.
#[inline(always)]
fn accumulate<const T: usize>(acc: &mut [f32], w: &[f32; T], src: &[&[f32]; T]) {
    let n = acc.len();
    for s in src {
        assert!(s.len() >= n, "tap shorter than the plane");
    }
    for (i, a) in acc.iter_mut().enumerate() {
        let mut v = *a;
        for t in 0..T {
            v += w[t] * src[t][i];
        }
        *a = v;
    }
}

impl PlainNorm {
    /// Group norm (burn's: mean and biased variance over each group's
    /// values, (x − mean) / sqrt(var + ε) · γ + β), then ReLU.
    pub fn forward_relu(&self, x: &mut Planes) {
        let per = x.c / self.groups * x.h * x.w;
        let plane = x.h * x.w;
        for g in 0..self.groups {
            let vals = &mut x.v[g * per..(g + 1) * per];
            let mean = lane_sum(vals, |v| v as f64) / per as f64;
            let var = lane_sum(vals, |v| {
                let d = v as f64 - mean;
                d * d
            }) / per as f64;
            let (mean, inv) = (mean as f32, (1.0 / (var + self.epsilon).sqrt()) as f32);
            for (j, chan) in vals.chunks_mut(plane).enumerate() {
                let c = g * (per / plane) + j;
                let (gamma, beta) = (self.gamma[c], self.beta[c]);
                for v in chan.iter_mut() {
                    *v = ((*v - mean) * inv * gamma + beta).max(0.0);
                }
            }
        }
    }
}

/// The sum of `f` over `vals` in 8 interleaved lanes (then the lanes in
/// order): a fixed order the compiler can vectorise.
#[inline(always)]
fn lane_sum(vals: &[f32], f: impl Fn(f32) -> f64) -> f64 {
    let mut lanes = [0.0f64; 8];
    let chunks = vals.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (l, &v) in lanes.iter_mut().zip(c) {
            *l += f(v);
        }
    }
    lanes.iter().sum::<f64>() + rest.iter().map(|&v| f(v)).sum::<f64>()
}

/// A convolution, its group norm and ReLU.
#[derive(Clone, Debug)]
pub struct PlainLevel {
    pub conv: PlainConv,
    pub norm: PlainNorm,
}

impl PlainLevel {
    fn forward(&self, x: &Planes) -> Planes {
        let mut y = self.conv.forward(x);
        self.norm.forward_relu(&mut y);
        y
    }
}

/// Nearest upsampling by 2 of `a`, then `b`'s channels after it.
fn up2_cat(a: &Planes, b: &Planes) -> Planes {
    let (h, w) = (2 * a.h, 2 * a.w);
    assert_eq!((h, w), (b.h, b.w), "skip connection sizes");
    let mut v = Vec::with_capacity((a.c + b.c) * h * w);
    for c in 0..a.c {
        for y in 0..h {
            let row = &a.v[c * a.h * a.w + (y / 2) * a.w..][..a.w];
            for &x in row {
                v.push(x);
                v.push(x);
            }
        }
    }
    v.extend_from_slice(&b.v);
    Planes {
        c: a.c + b.c,
        h,
        w,
        v,
    }
}

/// `segmenter::SegNet` as plain layers.
#[derive(Clone, Debug)]
pub struct PlainUNet {
    pub enc1: PlainLevel,
    pub enc2: PlainLevel,
    pub enc3: PlainLevel,
    pub middle: PlainLevel,
    pub dec2: PlainLevel,
    pub dec1: PlainLevel,
    pub head: PlainConv,
}

impl PlainUNet {
    /// Normalised `[3][h][w]` input → `[classes][h][w]` logits.
    pub fn logits(&self, x: Planes) -> Planes {
        let e1 = self.enc1.forward(&x);
        let e2 = self.enc2.forward(&e1);
        let e3 = self.enc3.forward(&e2);
        let m = self.middle.forward(&e3);
        let d2 = self.dec2.forward(&up2_cat(&m, &e2));
        let d1 = self.dec1.forward(&up2_cat(&d2, &e1));
        self.head.forward(&d1)
    }

    /// The class of each pixel: the first of the largest logits.
    pub fn classes(&self, x: Planes) -> Vec<u8> {
        first_max(&self.logits(x))
    }

    /// `classes`, but a pixel whose class is not background (0) and
    /// whose softmax probability is below `min_p` is background: a goal
    /// only where the network is that sure (`min_p` ≤ 0: `classes`).
    pub fn confident_classes(&self, x: Planes, min_p: f32) -> Vec<u8> {
        confident_first_max(&self.logits(x), min_p)
    }
}

/// `first_max` of logits `l`, background (0) where the class is another
/// and its softmax probability is below `min_p`.
fn confident_first_max(l: &Planes, min_p: f32) -> Vec<u8> {
    let mut best = first_max(l);
    if min_p <= 0.0 {
        return best;
    }
    let px = l.h * l.w;
    for (k, b) in best.iter_mut().enumerate() {
        if *b == 0 {
            continue;
        }
        let top = l.v[*b as usize * px + k];
        // p(top) = 1 / Σ_c exp(l_c − l_top), in f64 (no overflow: every
        // exponent is ≤ 0).
        let sum: f64 = (0..l.c)
            .map(|c| ((l.v[c * px + k] - top) as f64).exp())
            .sum();
        if 1.0 / sum < min_p as f64 {
            *b = 0;
        }
    }
    best
}

/// Each pixel's first largest channel of `l`.
fn first_max(l: &Planes) -> Vec<u8> {
    let px = l.h * l.w;
    let mut best = vec![0u8; px];
    let mut top = l.v[..px].to_vec();
    for c in 1..l.c {
        for ((b, t), &v) in best
            .iter_mut()
            .zip(top.iter_mut())
            .zip(&l.v[c * px..(c + 1) * px])
        {
            if v > *t {
                *t = v;
                *b = c as u8;
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_goal_class_below_the_confidence_is_background() {
        // Three pixels, three classes (background first). Pixel 0:
        // logits (0, ln 3, 0) → class 1 at p 3 / 5 = 0.6. Pixel 1:
        // (0, 0, ln 9) → class 2 at 9 / 11 ≈ 0.818. Pixel 2: background
        // wins (2, 0, 0) and stays whatever the threshold.
        let (l3, l9) = (3.0f32.ln(), 9.0f32.ln());
        let l = Planes {
            c: 3,
            h: 1,
            w: 3,
            v: vec![0.0, 0.0, 2.0, l3, 0.0, 0.0, 0.0, l9, 0.0],
        };
        assert_eq!(first_max(&l), vec![1, 2, 0]);
        assert_eq!(confident_first_max(&l, 0.0), vec![1, 2, 0]);
        assert_eq!(confident_first_max(&l, 0.59), vec![1, 2, 0]);
        assert_eq!(confident_first_max(&l, 0.61), vec![0, 2, 0]);
        assert_eq!(confident_first_max(&l, 0.82), vec![0, 0, 0]);
    }
}
