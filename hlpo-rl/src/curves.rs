//! Training curves as the paper's Figs 5–7 show them: a metric against
//! environment steps (PointNav SPL, GoalReacher distance to goal, Explore
//! area), one PNG per run.

use crate::presets::Skill;
use image::{Rgb, RgbImage};
use scene::draw::plot_line;
use scene::font;

/// One row of `metrics.jsonl`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    pub update: usize,
    pub env_steps: u64,
    pub episodes: usize,
    /// Means over the last `window` finished episodes.
    pub reward: f64,
    pub success: f64,
    pub spl: f64,
    pub soft_spl: f64,
    pub distance_to_goal: f64,
    pub area_m2: f64,
    pub episode_steps: f64,
    pub collisions: f64,
    pub action_loss: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub grad_norm: f64,
    /// mean −log π(teacher's action); 0 once the teacher term is off.
    /// Absent from older runs' metrics, which read as 0.
    #[serde(default)]
    pub teacher_loss: f64,
    /// Timings vary run to run; `metrics.jsonl` without them is
    /// reproducible (`--resume` included).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub env_steps_per_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub update_samples_per_s: Option<f64>,
    /// Shares of the rollout's wall time in the policy's forward passes
    /// and in rendering (timings too).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollout_forward_share: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rollout_render_share: Option<f64>,
}

/// One curve of a figure: (label, value, colour).
type Series = (&'static str, fn(&Metrics) -> f64, [u8; 3]);

/// The metrics a skill's figure shows.
fn series(skill: Skill) -> Vec<Series> {
    match skill {
        Skill::PointNav | Skill::E2e => vec![
            ("SPL", |m| m.spl, [200, 40, 40]),
            ("SUCCESS", |m| m.success, [40, 90, 200]),
        ],
        Skill::Reacher => vec![
            (
                "DISTANCE TO GOAL (M)",
                |m| m.distance_to_goal,
                [200, 40, 40],
            ),
            ("SUCCESS", |m| m.success, [40, 90, 200]),
        ],
        Skill::Explore => vec![("AREA SEEN (M2)", |m| m.area_m2, [200, 40, 40])],
    }
}

/// One panel per series, stacked, against environment steps.
pub fn render(skill: Skill, rows: &[Metrics]) -> RgbImage {
    let x: Vec<u64> = rows.iter().map(|m| m.env_steps).collect();
    let panels: Vec<(&str, Vec<f64>, [u8; 3])> = series(skill)
        .into_iter()
        .map(|(label, f, colour)| (label, rows.iter().map(f).collect(), colour))
        .collect();
    render_series(&x, "ENVIRONMENT STEPS", &panels)
}

/// One panel per (label, values, colour), stacked, against `x` (a count:
/// steps, frames), whose axis is labelled `x_label`.
pub fn render_series(x: &[u64], x_label: &str, panels: &[(&str, Vec<f64>, [u8; 3])]) -> RgbImage {
    let (w, ph) = (720u32, 260u32);
    let mut img = RgbImage::from_pixel(w, ph * panels.len() as u32, Rgb([255, 255, 255]));
    let max_x = x.last().copied().unwrap_or(1).max(1) as f64;
    for (k, (label, values, colour)) in panels.iter().enumerate() {
        let top = k as f64 * ph as f64;
        let (x0, x1, y0, y1) = (70.0, w as f64 - 20.0, top + 30.0, top + ph as f64 - 40.0);
        let hi = values.iter().copied().fold(0.0f64, f64::max);
        let hi = if hi <= 1.0 { 1.0 } else { hi.ceil() };
        let axis = [90, 90, 90];
        plot_line(&mut img, (x0, y1), (x1, y1), axis);
        plot_line(&mut img, (x0, y0), (x0, y1), axis);
        for q in 0..=4 {
            let v = hi * q as f64 / 4.0;
            let y = y1 - (y1 - y0) * q as f64 / 4.0;
            plot_line(&mut img, (x0 - 5.0, y), (x0, y), axis);
            font::draw(&mut img, 8, y as i64 - 3, &format!("{v:.2}"), 1, axis);
        }
        for q in 0..=4 {
            let xq = x0 + (x1 - x0) * q as f64 / 4.0;
            plot_line(&mut img, (xq, y1), (xq, y1 + 5.0), axis);
            let steps = max_x * q as f64 / 4.0;
            let text = if steps >= 1e6 {
                format!("{:.1}M", steps / 1e6)
            } else {
                format!("{:.0}K", steps / 1e3)
            };
            font::draw(&mut img, xq as i64 - 10, (y1 + 10.0) as i64, &text, 1, axis);
        }
        font::draw(&mut img, x0 as i64, top as i64 + 10, label, 2, *colour);
        font::draw(
            &mut img,
            (x1 - 160.0) as i64,
            (y1 + 22.0) as i64,
            x_label,
            1,
            axis,
        );
        let to_px = |at: u64, v: f64| {
            (
                x0 + (x1 - x0) * at as f64 / max_x,
                y1 - (y1 - y0) * (v / hi).clamp(0.0, 1.0),
            )
        };
        for (xs, vs) in x.windows(2).zip(values.windows(2)) {
            plot_line(&mut img, to_px(xs[0], vs[0]), to_px(xs[1], vs[1]), *colour);
        }
    }
    img
}
