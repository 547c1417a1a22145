//! Dataset figures: histograms of episodes' geodesic distances (like the
//! paper's supplementary Fig. 1) and of their goal categories (Fig. 2).

use image::{Rgb, RgbImage};
use scene::font;

/// Vertical bars with labels under them and counts above.
pub fn bars(title: &str, labels: &[String], counts: &[usize]) -> RgbImage {
    let (bw, gap, plot_h) = (26u32, 6u32, 220u32);
    let longest = labels.iter().map(|l| l.len()).max().unwrap_or(1) as u32;
    let (left, top) = (10u32, 30u32);
    let w = left * 2 + (bw + gap) * labels.len().max(1) as u32;
    let h = top + plot_h + 12 + longest * 9 + 8;
    let mut img = RgbImage::from_pixel(w.max(200), h, Rgb([255, 255, 255]));
    font::draw(&mut img, 6, 6, title, 2, [0, 0, 0]);
    let max = counts.iter().copied().max().unwrap_or(0).max(1);
    for (k, (&n, label)) in counts.iter().zip(labels).enumerate() {
        let x0 = left + k as u32 * (bw + gap);
        let bh = (n as f64 / max as f64 * (plot_h - 12) as f64).round() as u32;
        for y in top + plot_h - bh..top + plot_h {
            for x in x0..x0 + bw {
                img.put_pixel(x, y, Rgb([70, 110, 180]));
            }
        }
        font::draw(
            &mut img,
            x0 as i64,
            (top + plot_h - bh - 9) as i64,
            &n.to_string(),
            1,
            [0, 0, 0],
        );
        for (j, ch) in label.chars().enumerate() {
            font::draw(
                &mut img,
                (x0 + 10) as i64,
                (top + plot_h + 6 + j as u32 * 9) as i64,
                &ch.to_string(),
                1,
                [0, 0, 0],
            );
        }
    }
    img
}

/// Geodesic distances in 1 m bins from 0 to the largest.
pub fn geodesic_histogram(distances: &[f64]) -> RgbImage {
    let top = distances
        .iter()
        .cloned()
        .fold(0.0, f64::max)
        .ceil()
        .max(1.0) as usize;
    let mut counts = vec![0usize; top];
    for &d in distances {
        counts[(d.floor() as usize).min(top - 1)] += 1;
    }
    let labels: Vec<String> = (0..top).map(|k| k.to_string()).collect();
    bars("GEODESIC DISTANCE M", &labels, &counts)
}

pub fn category_histogram(categories: &[String]) -> RgbImage {
    let mut n = std::collections::BTreeMap::<&str, usize>::new();
    for c in categories {
        *n.entry(c.as_str()).or_default() += 1;
    }
    let labels: Vec<String> = n.keys().map(|k| k.replace('_', " ")).collect();
    let counts: Vec<usize> = n.values().copied().collect();
    bars("GOAL CATEGORIES", &labels, &counts)
}
