//! Removal of people and other moving things across setups by free-space
//! carving: a point of one setup that lies in space another setup saw
//! through, along its own rays, was not there when that setup scanned, so it
//! is dynamic.
//!
//! Each setup's view is summarised as a spherical range image around its
//! scanner (the nearest return per angular bin). A point is carved when,
//! seen from another scanner, it lies clearly in front of everything that
//! scanner measured in the point's direction and the bins around it (the
//! 3 × 3 minimum keeps depth edges and mixed pixels from carving static
//! surfaces); bins without returns say nothing.

use rayon::prelude::*;

/// A setup's points (any common frame) and its scanner origin in that frame.
pub struct SetupCloud<'a> {
    pub origin: [f64; 3],
    pub points: &'a [[f32; 3]],
}

#[derive(Clone, Copy, Debug)]
pub struct CarveParams {
    /// Angular bin of the range images, radians (≥ 2 × the scan step).
    pub bin: f64,
    /// Free space must extend this far beyond the point: `margin + slope · range`.
    pub margin: f64,
    pub slope: f64,
}

impl Default for CarveParams {
    fn default() -> Self {
        Self {
            bin: 0.25f64.to_radians(),
            margin: 0.05,
            slope: 0.01,
        }
    }
}

struct RangeImage {
    origin: [f64; 3],
    n_az: usize,
    n_el: usize,
    bin: f64,
    /// Nearest range per bin; infinity where nothing returned.
    near: Vec<f32>,
}

impl RangeImage {
    fn index(&self, d: [f64; 3]) -> Option<(usize, usize, f64)> {
        let r = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if r < 1e-6 {
            return None;
        }
        let az = d[1].atan2(d[0]).rem_euclid(std::f64::consts::TAU);
        let el = (d[2] / r).clamp(-1.0, 1.0).asin() + std::f64::consts::FRAC_PI_2;
        let i = ((az / self.bin) as usize).min(self.n_az - 1);
        let j = ((el / self.bin) as usize).min(self.n_el - 1);
        Some((i, j, r))
    }

    fn build(s: &SetupCloud, bin: f64) -> Self {
        let n_az = (std::f64::consts::TAU / bin).ceil() as usize;
        let n_el = (std::f64::consts::PI / bin).ceil() as usize + 1;
        let mut img = RangeImage {
            origin: s.origin,
            n_az,
            n_el,
            bin,
            near: vec![f32::INFINITY; n_az * n_el],
        };
        for p in s.points {
            let d = [
                p[0] as f64 - s.origin[0],
                p[1] as f64 - s.origin[1],
                p[2] as f64 - s.origin[2],
            ];
            if let Some((i, j, r)) = img.index(d) {
                let c = &mut img.near[j * n_az + i];
                *c = c.min(r as f32);
            }
        }
        img
    }

    /// The nearest return over the 3 × 3 bins around `p`'s direction, and
    /// `p`'s range; `None` if any of those bins saw nothing.
    fn free_range(&self, p: [f32; 3]) -> Option<(f64, f64)> {
        let d = [
            p[0] as f64 - self.origin[0],
            p[1] as f64 - self.origin[1],
            p[2] as f64 - self.origin[2],
        ];
        let (i, j, r) = self.index(d)?;
        let mut near = f32::INFINITY;
        for dj in -1i64..=1 {
            let jj = j as i64 + dj;
            if jj < 0 || jj >= self.n_el as i64 {
                return None;
            }
            for di in -1i64..=1 {
                let ii = (i as i64 + di).rem_euclid(self.n_az as i64) as usize;
                let v = self.near[jj as usize * self.n_az + ii];
                if !v.is_finite() {
                    return None;
                }
                near = near.min(v);
            }
        }
        Some((near as f64, r))
    }
}

/// Per setup and point: whether it is kept, and whether another setup had
/// it in view at all (the only points carving can judge; a person seen by
/// one setup alone stays, as no scan contradicts it).
pub struct Carved {
    pub keep: Vec<Vec<bool>>,
    pub observed: Vec<Vec<bool>>,
}

/// How near in front of another scanner's returns a point may lie and still
/// count as in that scanner's view (not hidden behind what it measured).
const VIEW_SLACK: f64 = 0.3;

pub fn carve(setups: &[SetupCloud], params: &CarveParams) -> Carved {
    let images: Vec<RangeImage> = setups
        .par_iter()
        .map(|s| RangeImage::build(s, params.bin))
        .collect();
    let mut keep = Vec::with_capacity(setups.len());
    let mut observed = Vec::with_capacity(setups.len());
    for (a, s) in setups.iter().enumerate() {
        let (k, o): (Vec<bool>, Vec<bool>) = s
            .points
            .par_iter()
            .map(|&p| {
                let mut seen = false;
                for (b, img) in images.iter().enumerate() {
                    if b == a {
                        continue;
                    }
                    if let Some((near, r)) = img.free_range(p) {
                        if r < near - (params.margin + params.slope * r) {
                            return (false, true);
                        }
                        seen |= r < near + VIEW_SLACK;
                    }
                }
                (true, seen)
            })
            .unzip();
        keep.push(k);
        observed.push(o);
    }
    Carved { keep, observed }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scanner at `o` seeing a ring wall of radius `r` (z from -1 to 1).
    fn ring(o: [f64; 3], r: f64, step: f64) -> Vec<[f32; 3]> {
        let mut v = Vec::new();
        let n = (std::f64::consts::TAU / step) as usize;
        for i in 0..n {
            let a = i as f64 * step;
            // Dense enough that every 0.25° bin seen from 5 m holds returns.
            for k in -100..=100 {
                v.push([
                    (o[0] + r * a.cos()) as f32,
                    (o[1] + r * a.sin()) as f32,
                    (k as f64 * 0.01) as f32,
                ]);
            }
        }
        v
    }

    #[test]
    fn a_person_seen_by_one_setup_only_is_carved() {
        // Two scanners inside the same round room; setup A also sees a person
        // at (1, 0) that had left when B scanned.
        let (oa, ob) = ([0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]);
        let mut a = ring(oa, 4.0, 0.002);
        let person: Vec<[f32; 3]> = (-5..=5)
            .flat_map(|k| (-3..=3).map(move |j| [1.0, j as f32 * 0.03, k as f32 * 0.05]))
            .collect();
        a.extend(&person);
        // B sees the same wall from elsewhere.
        let b: Vec<[f32; 3]> = ring(oa, 4.0, 0.002);
        let keep = carve(
            &[
                SetupCloud {
                    origin: oa,
                    points: &a,
                },
                SetupCloud {
                    origin: ob,
                    points: &b,
                },
            ],
            &CarveParams::default(),
        )
        .keep;
        let n = a.len();
        let carved_person = keep[0][n - person.len()..].iter().filter(|&&k| !k).count();
        assert_eq!(
            carved_person,
            person.len(),
            "every person point lies in B's free space"
        );
        let wall_lost = keep[0][..n - person.len()].iter().filter(|&&k| !k).count()
            + keep[1].iter().filter(|&&k| !k).count();
        assert_eq!(wall_lost, 0, "the wall is where both saw it");
    }
}
