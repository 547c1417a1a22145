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

impl Planes {
    /// Gives the values' buffer back to this thread's pool, for the next
    /// planes the forward makes.
    pub fn recycle(self) {
        recycle(self.v);
    }
}

impl PlainConv {
    fn out_size(&self, n: usize) -> usize {
        let p = self.k / 2;
        (n + 2 * p - self.k) / self.stride + 1
    }

    pub fn forward(&self, x: &Planes) -> Planes {
        assert_eq!(x.c, self.cin, "input channels");
        let (k, p, s) = (self.k, self.k / 2, self.stride);
        let (pw, ph) = (x.w + 2 * p, x.h + 2 * p);
        let (qw, qh) = (pw.div_ceil(s), ph.div_ceil(s));
        let (oh, ow) = (self.out_size(x.h), self.out_size(x.w));
        // Room for the last shift's overrun past the plane.
        let per = qh * qw + (k - 1) / s + 1;
        let phases = s * s;
        SCRATCH.with_borrow_mut(|q| {
            q.clear();
            // And for the last tile's lanes past the plane.
            q.resize(self.cin * phases * per + LANES, 0.0);
            let shape = [qw, per, oh, ow];
            // The dispatch inside the closure: a closure is its own
            // function, compiled without the caller's target features.
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the CPU has AVX2 (checked just above).
                    return unsafe { self.convolve_avx2(x, q, shape) };
                }
            }
            self.convolve(x, q, shape)
        })
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn convolve_avx2(&self, x: &Planes, q: &mut [f32], shape: [usize; 4]) -> Planes {
        self.convolve(x, q, shape)
    }

    /// The input zero-padded and split into stride × stride phase planes
    /// (phase (a, b) holds padded rows a, a + s, … and columns b, b + s,
    /// …), so that output (oy, ox) reads phase (ky % s, kx % s) at
    /// (oy + ky / s, ox + kx / s): a shift. Each phase plane is then one
    /// long row, and each output value adds the weight times its shifted
    /// phase plane for each (input channel, ky, kx), in that order (rows
    /// `qw` wide; the columns past `ow` are computed and dropped), a block
    /// of output channels at a time (`block`). `q` is a thread's scratch.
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
        let mut out = buffer(self.cout * oh * ow);
        let mut acc = buffer(n.next_multiple_of(LANES) * BLOCK);
        let mut co = 0;
        while co < self.cout {
            let left = self.cout - co;
            let done = match left {
                _ if left >= BLOCK => self.block::<BLOCK>(co, &taps, q, &mut acc, n),
                4..=7 => self.block::<4>(co, &taps, q, &mut acc, n),
                2 | 3 => self.block::<2>(co, &taps, q, &mut acc, n),
                _ => self.block::<1>(co, &taps, q, &mut acc, n),
            };
            for (j, plane) in acc.chunks(n.next_multiple_of(LANES)).take(done).enumerate() {
                for oy in 0..oh {
                    out[((co + j) * oh + oy) * ow..][..ow].copy_from_slice(&plane[oy * qw..][..ow]);
                }
            }
            co += done;
        }
        recycle(acc);
        Planes {
            c: self.cout,
            h: oh,
            w: ow,
            v: out,
        }
    }
}

/// Output positions computed together (one AVX2 register).
const LANES: usize = 8;
/// The most output channels computed together: each tap's input lanes
/// are loaded once for all of them, and their sums stay in registers
/// over every tap.
const BLOCK: usize = 8;

impl PlainConv {
    /// Output channels `co .. co + CB` into the first `CB` planes of `acc`
    /// (each `n` rounded up to `LANES` long): each position's value is the
    /// bias, then `+ w·x` tap after tap in `taps`' order, a multiply and
    /// an add each (no FMA): the order a channel at a time would sum in.
    /// Returns `CB`.
    #[inline(always)]
    fn block<const CB: usize>(
        &self,
        co: usize,
        taps: &[usize],
        q: &[f32],
        acc: &mut [f32],
        n: usize,
    ) -> usize {
        let plane = n.next_multiple_of(LANES);
        // Weights tap-major: the CB weights of one tap side by side.
        let mut w = vec![[0.0f32; CB]; taps.len()];
        for (t, wt) in w.iter_mut().enumerate() {
            for (c, v) in wt.iter_mut().enumerate() {
                *v = self.weight[(co + c) * taps.len() + t];
            }
        }
        let bias: [f32; CB] = std::array::from_fn(|c| self.bias[co + c]);
        // Every tile's lanes lie inside q (the scratch's tail covers the
        // last tile): checked once here, not at each of the taps' loads.
        let last = taps.iter().max().map_or(0, |&off| off + plane);
        assert!(last <= q.len(), "the scratch holds every tap's lanes");
        for i0 in (0..plane).step_by(LANES) {
            let mut sums = [[0.0f32; LANES]; CB];
            for (c, s) in sums.iter_mut().enumerate() {
                *s = [bias[c]; LANES];
            }
            for (&off, wt) in taps.iter().zip(&w) {
                // The last tile may read past the plane (into the
                // scratch's tail): those positions are dropped.
                // SAFETY: off + i0 + LANES ≤ off + plane ≤ q.len() (asserted above).
                let x: [f32; LANES] = unsafe { *(q.as_ptr().add(off + i0) as *const [f32; LANES]) };
                for (s, &wc) in sums.iter_mut().zip(wt) {
                    for (v, &xv) in s.iter_mut().zip(&x) {
                        *v += wc * xv;
                    }
                }
            }
            for (c, s) in sums.iter().enumerate() {
                acc[c * plane + i0..][..LANES].copy_from_slice(s);
            }
        }
        CB
    }
}

thread_local! {
    /// The phase planes of the convolution running on this thread: reused,
    /// so a frame does not allocate (and fault in) them afresh per layer.
    static SCRATCH: std::cell::RefCell<Vec<f32>> = const { std::cell::RefCell::new(Vec::new()) };
    /// Planes a frame is done with, for the next layers and frames. A
    /// frame's planes are 0.1–0.3 MB each: allocated afresh, the
    /// allocator maps and faults in new pages every frame (a third of the
    /// forward's time at 64 × 48).
    static POOL: std::cell::RefCell<Vec<Vec<f32>>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// `len` zeros, in a buffer from this thread's pool when it has one.
fn buffer(len: usize) -> Vec<f32> {
    let mut v = POOL.with_borrow_mut(|p| p.pop()).unwrap_or_default();
    v.clear();
    v.resize(len, 0.0);
    v
}

/// Gives `v` back to this thread's pool (a frame uses about ten).
fn recycle(v: Vec<f32>) {
    POOL.with_borrow_mut(|p| {
        if p.len() < 16 {
            p.push(v);
        }
    });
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
    let mut v = buffer(0);
    v.reserve((a.c + b.c) * h * w);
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
    /// Each plane goes back to the thread's pool once no later layer
    /// reads it (`recycle`); so does the output when the caller is done
    /// with it (`Planes::recycle`).
    pub fn logits(&self, x: Planes) -> Planes {
        let e1 = self.enc1.forward(&x);
        x.recycle();
        let e2 = self.enc2.forward(&e1);
        let e3 = self.enc3.forward(&e2);
        let m = self.middle.forward(&e3);
        e3.recycle();
        let c2 = up2_cat(&m, &e2);
        m.recycle();
        e2.recycle();
        let d2 = self.dec2.forward(&c2);
        c2.recycle();
        let c1 = up2_cat(&d2, &e1);
        d2.recycle();
        e1.recycle();
        let d1 = self.dec1.forward(&c1);
        c1.recycle();
        let l = self.head.forward(&d1);
        d1.recycle();
        l
    }

    /// The class of each pixel: the first of the largest logits.
    pub fn classes(&self, x: Planes) -> Vec<u8> {
        let l = self.logits(x);
        let c = first_max(&l);
        l.recycle();
        c
    }

    /// `classes`, but a pixel whose class is not background (0) and
    /// whose softmax probability is below `min_p` is background: a goal
    /// only where the network is that sure (`min_p` ≤ 0: `classes`).
    pub fn confident_classes(&self, x: Planes, min_p: f32) -> Vec<u8> {
        let l = self.logits(x);
        let c = confident_first_max(&l, min_p);
        l.recycle();
        c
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

    /// The convolution by its definition, one output value at a time:
    /// the bias, then each (input channel, ky, kx) tap's weight times the
    /// zero-padded input, in that order, multiply then add.
    fn convolve_by_definition(c: &PlainConv, x: &Planes) -> Planes {
        let (k, p, s) = (c.k as isize, (c.k / 2) as isize, c.stride as isize);
        let (oh, ow) = (c.out_size(x.h), c.out_size(x.w));
        let mut v = Vec::with_capacity(c.cout * oh * ow);
        for co in 0..c.cout {
            for oy in 0..oh as isize {
                for ox in 0..ow as isize {
                    let mut sum = c.bias[co];
                    for ci in 0..c.cin {
                        for ky in 0..k {
                            for kx in 0..k {
                                let (y, xx) = (oy * s + ky - p, ox * s + kx - p);
                                let inside = (0..x.h as isize).contains(&y)
                                    && (0..x.w as isize).contains(&xx);
                                let input = if inside {
                                    x.v[(ci * x.h + y as usize) * x.w + xx as usize]
                                } else {
                                    0.0
                                };
                                let w = c.weight
                                    [((co * c.cin + ci) * c.k + ky as usize) * c.k + kx as usize];
                                sum += w * input;
                            }
                        }
                    }
                    v.push(sum);
                }
            }
        }
        Planes {
            c: c.cout,
            h: oh,
            w: ow,
            v,
        }
    }

    #[test]
    fn the_blocked_convolution_gives_the_bits_of_the_definition() {
        // Odd sizes, strides 1 and 2, 1 × 1 and 3 × 3 kernels, and output
        // channel counts that use every block size (22 = 8 + 8 + 4 + 2,
        // 7 = 4 + 2 + 1).
        let mut rng = scene::rng::SplitMix64::seeded(7);
        let mut draw =
            |n: usize| -> Vec<f32> { (0..n).map(|_| (rng.f64() * 2.0 - 1.0) as f32).collect() };
        for (cin, cout, k, stride, h, w) in [
            (3, 8, 3, 1, 13, 17),
            (8, 16, 3, 2, 12, 16),
            (16, 22, 1, 1, 6, 8),
            (5, 7, 3, 2, 9, 11),
            (2, 1, 3, 1, 4, 3),
        ] {
            let conv = PlainConv {
                cin,
                cout,
                k,
                stride,
                weight: draw(cout * cin * k * k),
                bias: draw(cout),
            };
            let x = Planes {
                c: cin,
                h,
                w,
                v: draw(cin * h * w),
            };
            let (got, want) = (conv.forward(&x), convolve_by_definition(&conv, &x));
            assert_eq!((got.c, got.h, got.w), (want.c, want.h, want.w));
            let bits = |p: &Planes| p.v.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&got),
                bits(&want),
                "{cin}→{cout}, k {k}, stride {stride}"
            );
        }
    }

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
