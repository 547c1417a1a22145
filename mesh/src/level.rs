//! Floor levelling for scans that were not levelled (no dual-axis
//! compensator, or one switched off).
//!
//! In a building, floors, ceilings and table tops are parallel, so the up
//! direction is the mean of the near-vertical surface normals: PCA normals
//! on a subsample, those within 20° of the current up estimate (flipped to
//! point up) averaged, then refined twice within 5°. The rotation is the
//! smallest one taking that direction to +Z (rotation about Z, the heading,
//! is left as the scans have it).

use crate::neighbours::Neighbours;
use nalgebra::{Rotation3, Unit, Vector3};

#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct Levelling {
    /// The estimated up direction in the input frame.
    pub up: [f64; 3],
    /// Its angle from +Z, degrees.
    pub tilt_deg: f64,
    /// Normals that supported the estimate.
    pub support: usize,
    /// Row-major rotation taking `up` to +Z (applied about the offset origin).
    pub rotation: [[f64; 3]; 3],
}

/// The up direction of a cloud of horizontal and vertical surfaces (Z-up
/// within 20°); `None` with too few horizontal surfaces to tell.
pub fn estimate(points: &[[f32; 3]], radius: f32) -> Option<Levelling> {
    // About 200k points suffice for a direction and keep this stage cheap.
    let step = (points.len() / 200_000).max(1);
    let sub: Vec<[f32; 3]> = points.iter().step_by(step).copied().collect();
    if sub.len() < 100 {
        return None;
    }
    let index = Neighbours::new(points);
    let mut normals = Vec::with_capacity(sub.len());
    let mut buf = Vec::new();
    for p in &sub {
        index.nearest_within(p, 30, radius, &mut buf);
        if buf.len() < 8 {
            continue;
        }
        let pts: Vec<Vector3<f64>> = buf
            .iter()
            .map(|&(j, _)| {
                let q = points[j as usize];
                Vector3::new(q[0] as f64, q[1] as f64, q[2] as f64)
            })
            .collect();
        let mean = pts.iter().sum::<Vector3<f64>>() / pts.len() as f64;
        let c = pts
            .iter()
            .map(|q| (q - mean) * (q - mean).transpose())
            .sum::<nalgebra::Matrix3<f64>>();
        let eig = nalgebra::SymmetricEigen::new(c);
        let mut ev: Vec<(f64, usize)> = eig.eigenvalues.iter().copied().zip(0..3).collect();
        ev.sort_by(|a, b| a.0.total_cmp(&b.0));
        // Planar neighbourhoods only: smallest eigenvalue well below the middle one.
        if ev[0].0 > 0.05 * ev[1].0 {
            continue;
        }
        normals.push(eig.eigenvectors.column(ev[0].1).into_owned());
    }
    let mut up = Vector3::z();
    let mut support = 0;
    for cone_deg in [20.0f64, 5.0, 5.0] {
        let cos = cone_deg.to_radians().cos();
        let mut sum = Vector3::zeros();
        support = 0;
        for n in &normals {
            let d = n.dot(&up);
            if d.abs() >= cos {
                sum += if d < 0.0 { -n } else { *n };
                support += 1;
            }
        }
        if support < 50 {
            return None;
        }
        up = sum.normalize();
    }
    let rotation = Rotation3::rotation_between(&up, &Vector3::z())
        .unwrap_or_else(|| Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::x()), 0.0));
    let m = rotation.matrix();
    Some(Levelling {
        up: [up.x, up.y, up.z],
        tilt_deg: up.z.clamp(-1.0, 1.0).acos().to_degrees(),
        support,
        rotation: [0, 1, 2].map(|r| [0, 1, 2].map(|c| m[(r, c)])),
    })
}

impl Levelling {
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rotation;
        [0, 1, 2].map(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2])
    }

    pub fn apply_f32(&self, p: [f32; 3]) -> [f32; 3] {
        self.apply(p.map(|v| v as f64)).map(|v| v as f32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 6 × 4 × 2.5 m room (floor, ceiling, four walls, a table top) at
    /// 2 cm spacing, tilted by `tilt` (rotation vector, radians).
    fn room(tilt: Vector3<f64>) -> Vec<[f32; 3]> {
        let r = Rotation3::new(tilt);
        let mut pts = Vec::new();
        let s = 0.02;
        let mut push = |x: f64, y: f64, z: f64| {
            let q = r * Vector3::new(x, y, z);
            pts.push([q.x as f32, q.y as f32, q.z as f32]);
        };
        for i in 0..300 {
            for j in 0..200 {
                let (x, y) = (i as f64 * s, j as f64 * s);
                push(x, y, 0.0);
                push(x, y, 2.5);
            }
        }
        for i in 0..300 {
            for k in 0..125 {
                push(i as f64 * s, 0.0, k as f64 * s);
                push(i as f64 * s, 4.0, k as f64 * s);
            }
        }
        for j in 0..200 {
            for k in 0..125 {
                push(0.0, j as f64 * s, k as f64 * s);
                push(6.0, j as f64 * s, k as f64 * s);
            }
        }
        for i in 0..50 {
            for j in 0..40 {
                push(2.0 + i as f64 * s, 1.0 + j as f64 * s, 0.75);
            }
        }
        pts
    }

    #[test]
    fn a_tilted_room_is_levelled_to_two_hundredths_of_a_degree() {
        let tilt = Vector3::new(0.03, -0.05, 0.4); // 3.3° of tilt, some heading
        let pts = room(tilt);
        let l = estimate(&pts, 0.06).unwrap();
        let want = Rotation3::new(tilt) * Vector3::z();
        let got = Vector3::from(l.up);
        assert!(
            got.angle(&want).to_degrees() < 0.02,
            "{}",
            got.angle(&want).to_degrees()
        );
        assert!((l.tilt_deg - want.z.acos().to_degrees()).abs() < 0.02);
        // Levelled, the floor is flat: its corners agree in height.
        let levelled: Vec<[f64; 3]> = pts.iter().map(|p| l.apply(p.map(|v| v as f64))).collect();
        let floor = [
            levelled[0][2],
            levelled[2 * 199][2],
            levelled[2 * 200 * 299][2],
        ];
        assert!(
            (floor[0] - floor[1]).abs() < 1e-3 && (floor[0] - floor[2]).abs() < 1e-3,
            "{floor:?}"
        );
    }

    #[test]
    fn a_level_room_stays_level() {
        // Normals near the room's edges lean a little: 0.012° here, far
        // below the 0.2° at which the build applies levelling.
        let l = estimate(&room(Vector3::zeros()), 0.06).unwrap();
        assert!(l.tilt_deg < 0.02, "{}", l.tilt_deg);
    }
}
