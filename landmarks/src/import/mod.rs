//! Rooms and objects from other datasets' annotations, into a scene folder's
//! `landmarks.json` (source `import`) and `objects.json`.

pub mod ai2thor;
pub mod house;

use crate::file::{LevelInfo, Room};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ImportError {
    pub path: PathBuf,
    pub message: String,
}

pub struct Imported {
    pub rooms: Vec<Room>,
    pub levels: Vec<LevelInfo>,
    /// objects.json as written.
    pub objects: serde_json::Value,
    pub object_count: usize,
    pub made_with: serde_json::Value,
}

fn read_text(path: &Path) -> Result<String, ImportError> {
    let bytes = std::fs::read(path).map_err(|e| ImportError {
        path: path.to_owned(),
        message: format!("cannot read: {e}"),
    })?;
    String::from_utf8(bytes).map_err(|_| ImportError {
        path: path.to_owned(),
        message: "not UTF-8 text".into(),
    })
}

/// Signed shoelace area in (x, z); negative is counter-clockwise from above.
pub(crate) fn signed_area(poly: &[[f64; 2]]) -> f64 {
    (0..poly.len())
        .map(|k| {
            let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        / 2.0
}

/// The polygon counter-clockwise from above, and its area.
pub(crate) fn ccw_from_above(mut poly: Vec<[f64; 2]>) -> (Vec<[f64; 2]>, f64) {
    let a = signed_area(&poly);
    if a > 0.0 {
        poly.reverse();
    }
    (poly, a.abs())
}

/// The area centroid if it lies inside, else the middle of the widest
/// inside run of the horizontal line through it (L-shaped rooms).
pub(crate) fn inside_centre(poly: &[[f64; 2]]) -> [f64; 2] {
    let a = signed_area(poly);
    let mut c = [0.0, 0.0];
    if a.abs() > 1e-12 {
        for k in 0..poly.len() {
            let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
            let cross = p[0] * q[1] - q[0] * p[1];
            c[0] += (p[0] + q[0]) * cross / (6.0 * a);
            c[1] += (p[1] + q[1]) * cross / (6.0 * a);
        }
    } else if !poly.is_empty() {
        c = poly[0];
    }
    if poly.len() < 3 || crate::file::contains(poly, c) {
        return c;
    }
    let mut xs: Vec<f64> = Vec::new();
    for k in 0..poly.len() {
        let (p, q) = (poly[k], poly[(k + 1) % poly.len()]);
        if (p[1] > c[1]) != (q[1] > c[1]) {
            xs.push(p[0] + (c[1] - p[1]) / (q[1] - p[1]) * (q[0] - p[0]));
        }
    }
    xs.sort_by(f64::total_cmp);
    xs.chunks(2)
        .filter(|s| s.len() == 2)
        .max_by(|s, t| (s[1] - s[0]).total_cmp(&(t[1] - t[0])))
        .map(|s| [(s[0] + s[1]) / 2.0, c[1]])
        .unwrap_or(c)
}

/// Quaternion [x, y, z, w] of a rotation matrix (columns are the axes).
pub(crate) fn quaternion(m: [[f64; 3]; 3]) -> [f64; 4] {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
            s / 4.0,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [
            s / 4.0,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[2][1] - m[1][2]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [
            (m[0][1] + m[1][0]) / s,
            s / 4.0,
            (m[1][2] + m[2][1]) / s,
            (m[0][2] - m[2][0]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            s / 4.0,
            (m[1][0] - m[0][1]) / s,
        ]
    };
    // One sign for the same rotation: w ≥ 0.
    let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
    q.map(|v| crate::auto::round_mm(v * sign * 1000.0) / 1000.0)
}
