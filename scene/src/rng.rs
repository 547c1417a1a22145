//! The workspace's one seeded generator (SplitMix64) and its stateless
//! keyed hashing, so every random choice is reproducible from a seed alone
//! whatever the thread schedule. Checkpoints store a generator's state
//! (`state` / `from_state`), so its arithmetic is part of our file formats:
//! never change it.

const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;
const KEY_MULTIPLIER: u64 = 0x1000_0000_01b3;

#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed (the virtual buildings' and scanner's).
    pub fn seeded(seed: u64) -> Self {
        SplitMix64(seed ^ GOLDEN)
    }

    /// A generator keyed by a seed and a name (a scene, a worker, a split):
    /// the name's bytes folded into the seed by xor-multiply. The
    /// multiplier 0x1000_0000_01b3 is not FNV's prime (0x100_0000_01b3),
    /// but episode datasets and training checkpoints depend on it: keep it.
    pub fn keyed(seed: u64, name: &str) -> Self {
        let mut h = seed ^ GOLDEN;
        for b in name.bytes() {
            h = (h ^ b as u64).wrapping_mul(KEY_MULTIPLIER);
        }
        SplitMix64(h)
    }

    /// A generator from a state its caller derived or saved.
    pub fn from_state(state: u64) -> Self {
        SplitMix64(state)
    }

    /// The state to save (a checkpoint) and restore with `from_state`.
    pub fn state(&self) -> u64 {
        self.0
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(GOLDEN);
        mix(self.0)
    }

    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f64()
    }

    pub fn chance(&mut self, p: f64) -> bool {
        self.f64() < p
    }

    /// An index below `n` from a scaled uniform (the episode, training and
    /// agent draws; 0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.f64() * n as f64) as usize % n.max(1)
    }

    /// 0..n in an order drawn by Fisher–Yates from the last index down
    /// (`below(i + 1)` for i = n − 1 … 1): scene splits, PPO's mini-batches
    /// and the segmenter's epochs are shuffled by it.
    pub fn permutation(&mut self, n: usize) -> Vec<usize> {
        let mut order: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            order.swap(i, self.below(i + 1));
        }
        order
    }

    /// An index below `n` by the remainder of the next draw (the virtual
    /// buildings' draws; their files depend on it; 0 when `n` is 0).
    pub fn below_modulo(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }

    /// A derived, independent generator.
    pub fn fork(&mut self, tag: u64) -> SplitMix64 {
        SplitMix64(mix(
            self.next_u64() ^ tag.wrapping_mul(0xD1B5_4A32_D192_ED03)
        ))
    }
}

/// SplitMix64's finaliser.
#[inline]
pub fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Uniform [0, 1) from a key: the same key, the same value.
#[inline]
pub fn hash01(key: u64) -> f64 {
    (mix(key) >> 11) as f64 / (1u64 << 53) as f64
}

/// Standard normal from a key (Box–Muller on two hashed uniforms).
#[inline]
pub fn hash_normal(key: u64) -> f64 {
    let u1 = hash01(key).max(1e-300);
    let u2 = hash01(key ^ 0x5851_F42D_4C95_7F2D);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// A key from several parts.
#[inline]
pub fn key(parts: &[u64]) -> u64 {
    parts.iter().fold(0x243F_6A88_85A3_08D3, |h, &p| mix(h ^ p))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_reference_values_and_moments() {
        // SplitMix64 from state 0 (Vigna's reference: 0xe220a8397b1dcdaf,
        // 0x6e789e6aa1b965f4, 0x06c45d188009454f).
        let mut r = SplitMix64::from_state(0);
        assert_eq!(
            [r.next_u64(), r.next_u64(), r.next_u64()],
            [0xe220a8397b1dcdaf, 0x6e789e6aa1b965f4, 0x06c45d188009454f]
        );
        let n = 200_000;
        let (mut s, mut s2) = (0.0, 0.0);
        for i in 0..n {
            let z = hash_normal(key(&[7, i]));
            s += z;
            s2 += z * z;
        }
        let mean = s / n as f64;
        let var = s2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((var - 1.0).abs() < 0.02, "{var}");
        let mut r = SplitMix64::seeded(1);
        let m: f64 = (0..n).map(|_| r.f64()).sum::<f64>() / n as f64;
        assert!((m - 0.5).abs() < 0.005);
        // `keyed` as the datasets were made with it (a hand fold of "ab").
        let h = ((0x9E37_79B9_7F4A_7C15u64 ^ 5 ^ b'a' as u64).wrapping_mul(0x1000_0000_01b3)
            ^ b'b' as u64)
            .wrapping_mul(0x1000_0000_01b3);
        assert_eq!(SplitMix64::keyed(5, "ab").state(), h);
        // The two index rules are different draws of the same stream.
        let (mut a, mut b) = (SplitMix64::seeded(3), SplitMix64::seeded(3));
        let (x, y) = (a.next_u64(), b.below_modulo(1000));
        assert_eq!(y as u64, x % 1000);
        assert!((0..1000).all(|_| a.below(7) < 7 && a.below(0) == 0));
    }
}
