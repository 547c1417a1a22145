//! `preview.png`: a top-down picture of a Y-up scene mesh, ceiling cut away
//! (triangles more than `cut` above the floor, taken as the 2nd percentile
//! of vertex heights, are skipped), flat-shaded by each face's colour and
//! slope so walls read as outlines.

use scene::vec3::{cross, norm, sub};
use scene::Mesh;

/// Render at `metres_per_pixel`, the longer side at most `max_side` pixels.
pub fn render_top(
    m: &Mesh,
    metres_per_pixel: f64,
    max_side: u32,
    cut: f32,
) -> Option<image::RgbImage> {
    if m.positions.is_empty() || m.triangles.is_empty() {
        return None;
    }
    let mut ys: Vec<f32> = m.positions.iter().map(|p| p[1]).collect();
    ys.sort_by(f32::total_cmp);
    let floor = ys[ys.len() / 50];
    let (mut x0, mut z0, mut x1, mut z1) = (
        f32::INFINITY,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NEG_INFINITY,
    );
    for p in &m.positions {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        z0 = z0.min(p[2]);
        z1 = z1.max(p[2]);
    }
    let span = (x1 - x0).max(z1 - z0) as f64;
    let mpp = metres_per_pixel.max(span / max_side as f64).max(1e-6);
    let (w, h) = (
        ((x1 - x0) as f64 / mpp).ceil() as u32 + 1,
        ((z1 - z0) as f64 / mpp).ceil() as u32 + 1,
    );
    let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
    let mut depth = vec![f32::NEG_INFINITY; (w * h) as usize];
    let px = |p: [f32; 3]| {
        (
            ((p[0] - x0) as f64 / mpp) as f32,
            ((p[2] - z0) as f64 / mpp) as f32,
        )
    };
    for t in &m.triangles {
        let v = t.map(|i| m.positions[i as usize]);
        let top = v.iter().map(|p| p[1]).fold(f32::NEG_INFINITY, f32::max);
        if top > floor + cut {
            continue;
        }
        let n = cross(sub(v[1], v[0]), sub(v[2], v[0]));
        let len = norm(n).max(1e-12);
        let shade = 0.45 + 0.55 * (n[1] / len).abs();
        let c = if m.colors.is_empty() {
            [200.0, 200.0, 200.0]
        } else {
            let s = t.iter().fold([0f32; 3], |a, &i| {
                let c = m.colors[i as usize];
                [a[0] + c[0] as f32, a[1] + c[1] as f32, a[2] + c[2] as f32]
            });
            s.map(|x| x / 3.0)
        };
        let rgb = image::Rgb(c.map(|x| (x * shade).clamp(0.0, 255.0) as u8));
        let q = v.map(px);
        // Pixel bounds of the triangle along one image axis.
        let bounds = |axis: fn(&(f32, f32)) -> f32, last: u32| {
            let lo = q
                .iter()
                .map(axis)
                .fold(f32::INFINITY, f32::min)
                .floor()
                .max(0.0) as u32;
            let hi = q
                .iter()
                .map(axis)
                .fold(f32::NEG_INFINITY, f32::max)
                .ceil()
                .min(last as f32) as u32;
            (lo, hi)
        };
        let (bx0, bx1) = bounds(|a| a.0, w - 1);
        let (by0, by1) = bounds(|a| a.1, h - 1);
        let area = (q[1].0 - q[0].0) * (q[2].1 - q[0].1) - (q[2].0 - q[0].0) * (q[1].1 - q[0].1);
        for y in by0..=by1 {
            for x in bx0..=bx1 {
                let (sx, sy) = (x as f32 + 0.5, y as f32 + 0.5);
                let inside = if area.abs() < 1e-6 {
                    // Seen edge-on (a wall): draw its outline.
                    q.iter()
                        .any(|a| (a.0 - sx).abs() < 0.75 && (a.1 - sy).abs() < 0.75)
                } else {
                    let e = |a: (f32, f32), b: (f32, f32)| {
                        (b.0 - a.0) * (sy - a.1) - (b.1 - a.1) * (sx - a.0)
                    };
                    let (w0, w1, w2) = (e(q[1], q[2]), e(q[2], q[0]), e(q[0], q[1]));
                    (w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0) || (w0 <= 0.0 && w1 <= 0.0 && w2 <= 0.0)
                };
                let k = (y * w + x) as usize;
                if inside && top > depth[k] {
                    depth[k] = top;
                    img.put_pixel(x, y, rgb);
                }
            }
        }
    }
    Some(img)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_red_floor_under_a_white_ceiling_renders_red() {
        let m = Mesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 0.0, 1.0],
                [0.0, 0.0, 1.0],
                [0.0, 2.6, 0.0],
                [1.0, 2.6, 0.0],
                [1.0, 2.6, 1.0],
                [0.0, 2.6, 1.0],
            ],
            colors: vec![[200, 0, 0, 255]; 4]
                .into_iter()
                .chain(vec![[255, 255, 255, 255]; 4])
                .collect(),
            triangles: vec![[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7]],
            ..Default::default()
        };
        let img = render_top(&m, 0.01, 512, 1.8).unwrap();
        assert_eq!(img.dimensions(), (101, 101));
        assert_eq!(img.get_pixel(50, 50).0, [200, 0, 0]);
    }
}
