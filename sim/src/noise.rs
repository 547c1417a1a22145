//! A "learned semantic" stand-in: noise on the goal mask the agent sees,
//! so the evaluator can report the paper's second column (every method
//! with a segmenter instead of ground truth). Per frame and seeded by
//! (seed, episode, step): each goal instance in view is missed with
//! probability `miss`; what remains is eroded by `erode_px` (segmenters
//! lose boundaries); with probability `false_positive` a blob of
//! `blob_px` radius is labelled the goal on another object in view; and,
//! as segmenters err systematically, each other object is, with
//! probability `confusion` for the whole episode, taken for the goal
//! whenever it is in view (missed per frame like a real goal).
//!
//! The default rates are chosen, not calibrated against a segmenter we
//! ran: a per-frame miss rate of 0.3, a false blob every 10 frames, and
//! 3 % of the other objects confused with the goal.

use crate::world::SimScene;

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SemanticNoise {
    pub miss: f64,
    pub false_positive: f64,
    pub blob_px: usize,
    pub erode_px: usize,
    #[serde(default)]
    pub confusion: f64,
}

impl Default for SemanticNoise {
    fn default() -> Self {
        SemanticNoise {
            miss: 0.3,
            false_positive: 0.1,
            blob_px: 3,
            erode_px: 1,
            confusion: 0.03,
        }
    }
}

use scene::rng::SplitMix64;

/// The generator of one frame's noise, keyed by (seed, episode, step).
pub fn frame_rng(seed: u64, key: &str, step: u64) -> SplitMix64 {
    let mut h = seed ^ 0xA076_1D64_78BD_642F ^ step.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    for b in key.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0100_0000_01B3);
    }
    SplitMix64::from_state(h)
}

impl SemanticNoise {
    /// The noisy goal mask for a `w`-wide semantic frame; `episode` and
    /// `seed` fix which objects are confused for the whole episode.
    #[allow(clippy::too_many_arguments)]
    pub fn apply(
        &self,
        scene: &SimScene,
        semantic: &[u32],
        mask: &[bool],
        w: usize,
        category: &str,
        episode: &str,
        seed: u64,
        rng: &mut SplitMix64,
    ) -> Vec<bool> {
        let h = semantic.len() / w.max(1);
        let mut in_view: Vec<u32> = semantic.iter().copied().filter(|&s| s != 0).collect();
        in_view.sort_unstable();
        in_view.dedup();
        let confused: Vec<u32> = in_view
            .iter()
            .copied()
            .filter(|s| {
                self.confusion > 0.0
                    && scene.objects.get(s).is_some_and(|o| o.category != category)
                    && frame_rng(seed, &format!("{episode}/confused/{s}"), 0).f64() < self.confusion
            })
            .collect();
        let mut goal_ids: Vec<u32> = semantic
            .iter()
            .zip(mask)
            .filter(|(_, &m)| m)
            .map(|(&s, _)| s)
            .collect();
        goal_ids.extend(&confused);
        goal_ids.sort_unstable();
        goal_ids.dedup();
        let kept: Vec<u32> = goal_ids
            .into_iter()
            .filter(|_| rng.f64() >= self.miss)
            .collect();
        let mut out: Vec<bool> = semantic
            .iter()
            .zip(mask)
            .map(|(s, &m)| (m || confused.contains(s)) && kept.contains(s))
            .collect();
        if self.erode_px > 0 {
            let r = self.erode_px as i64;
            let src = out.clone();
            for j in 0..h {
                for i in 0..w {
                    if !src[j * w + i] {
                        continue;
                    }
                    let inside = (-r..=r).all(|dy| {
                        (-r..=r).all(|dx| {
                            let (x, y) = (i as i64 + dx, j as i64 + dy);
                            x >= 0
                                && y >= 0
                                && (x as usize) < w
                                && (y as usize) < h
                                && src[y as usize * w + x as usize]
                        })
                    });
                    out[j * w + i] = inside;
                }
            }
        }
        if rng.f64() < self.false_positive {
            // On another object in view: pick one of its pixels.
            let others: Vec<usize> = (0..semantic.len())
                .filter(|&k| {
                    semantic[k] != 0
                        && scene
                            .objects
                            .get(&semantic[k])
                            .is_some_and(|o| o.category != category)
                })
                .collect();
            if !others.is_empty() {
                let at = others[(rng.next_u64() % others.len() as u64) as usize];
                let inst = semantic[at];
                let (ci, cj) = ((at % w) as i64, (at / w) as i64);
                let r = self.blob_px as i64;
                for dy in -r..=r {
                    for dx in -r..=r {
                        let (x, y) = (ci + dx, cj + dy);
                        if dx * dx + dy * dy <= r * r
                            && x >= 0
                            && y >= 0
                            && (x as usize) < w
                            && (y as usize) < h
                            && semantic[y as usize * w + x as usize] == inst
                        {
                            out[y as usize * w + x as usize] = true;
                        }
                    }
                }
            }
        }
        out
    }
}
