//! The `cpu-small-map` presets' structured input: an egocentric crop of
//! the agent's own map (`agents::mapping::AgentMap`, what its depth camera
//! has seen — nothing privileged), the size of the network's image and
//! stacked after its camera channels, with the point goal drawn in.
//!
//! The crop is centred on the agent, facing up (row 0 is farthest ahead),
//! `CROP_PIXEL` m per pixel. Three planes: obstacle (some map cell under
//! the pixel is an obstacle), free (some is free), goal (PointNav: 1 at the
//! point goal's pixel, or where the line to it leaves the crop;
//! GoalReacher: 1 at each pixel holding the centre of a goal cell of the
//! map, the detections the controller confirmed; Explore: empty). Training reads
//! the map its environment keeps from the training camera
//! (`tasks::TaskEnv`), evaluation the controller's map; the same function
//! makes both.

use agents::mapping::{AgentMap, MapPose, FREE, OBSTACLE};

/// Metres per crop pixel: 40 × 30 pixels see 10 m × 7.5 m.
pub const CROP_PIXEL: f64 = 0.25;
/// Planes the crop adds to the image: obstacle, free, goal.
pub const MAP_CHANNELS: usize = 3;
/// Map samples per pixel side (5 × 5 samples of a 0.05 m map's cells).
const SUBSAMPLES: usize = 5;

/// What the crop's goal plane shows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CropGoal {
    /// PointNav's point goal (its vector input: ρ, cos φ, sin φ, φ
    /// positive left).
    Point([f32; 3]),
    /// The map's goal cells (`AgentMap::goal`): GoalReacher's.
    MappedCells,
    /// An empty goal plane: Explore's (its target is the frontier the
    /// obstacle and free planes already show).
    Nothing,
}

/// The crop of `map` around `pose` (start frame) with `goal` on its goal
/// plane, appended to `out` as `MAP_CHANNELS` planes of `width × height`.
pub fn map_crop(
    map: &AgentMap,
    pose: MapPose,
    goal: CropGoal,
    width: usize,
    height: usize,
    out: &mut Vec<f32>,
) {
    let n = width * height;
    let base = out.len();
    out.resize(base + MAP_CHANNELS * n, 0.0);
    let (fwd, right) = pose.axes();
    let at = pose.at();
    let (half_w, half_h) = (width as f64 / 2.0, height as f64 / 2.0);
    for j in 0..height {
        for i in 0..width {
            let (mut obstacle, mut free) = (false, false);
            for sj in 0..SUBSAMPLES {
                let ahead =
                    (half_h - j as f64 - (sj as f64 + 0.5) / SUBSAMPLES as f64) * CROP_PIXEL;
                for si in 0..SUBSAMPLES {
                    let side =
                        (i as f64 + (si as f64 + 0.5) / SUBSAMPLES as f64 - half_w) * CROP_PIXEL;
                    let p = [
                        at[0] + ahead * fwd[0] + side * right[0],
                        at[1] + ahead * fwd[1] + side * right[1],
                    ];
                    match map.cell_of(p).map(|c| map.state[c]) {
                        Some(OBSTACLE) => obstacle = true,
                        Some(FREE) => free = true,
                        _ => {}
                    }
                }
            }
            let k = j * width + i;
            out[base + k] = obstacle as u8 as f32;
            out[base + n + k] = free as u8 as f32;
        }
    }
    match goal {
        CropGoal::Point(goal) => {
            if let Some(k) = goal_pixel(goal, width, height) {
                out[base + 2 * n + k] = 1.0;
            }
        }
        CropGoal::Nothing => {}
        CropGoal::MappedCells => {
            for &c in &map.goal {
                let q = map.centre(c);
                let d = [q[0] - at[0], q[1] - at[1]];
                let ahead = d[0] * fwd[0] + d[1] * fwd[1];
                let side = d[0] * right[0] + d[1] * right[1];
                // The inverse of the sampling above: pixel (i, j) covers
                // side ∈ [i − w/2, i + 1 − w/2) and ahead ∈ (h/2 − j − 1,
                // h/2 − j], in pixels.
                let x = (side / CROP_PIXEL + half_w).floor();
                let y = (half_h - ahead / CROP_PIXEL).floor();
                if x >= 0.0 && y >= 0.0 && x < width as f64 && y < height as f64 {
                    out[base + 2 * n + y as usize * width + x as usize] = 1.0;
                }
            }
        }
    }
}

/// The goal plane's pixel: the point goal's, or where the line from the
/// agent to it leaves the crop. `None` for a non-finite goal.
pub fn goal_pixel(goal: [f32; 3], width: usize, height: usize) -> Option<usize> {
    let [rho, cos, sin] = goal.map(f64::from);
    let (ahead, side) = (rho * cos, -rho * sin);
    if !(ahead.is_finite() && side.is_finite()) {
        return None;
    }
    // Pixel coordinates (continuous) from the crop's centre.
    let (x, y) = (side / CROP_PIXEL, -ahead / CROP_PIXEL);
    let (lim_x, lim_y) = (width as f64 / 2.0 - 0.5, height as f64 / 2.0 - 0.5);
    let scale = [(x.abs(), lim_x), (y.abs(), lim_y)]
        .iter()
        .filter(|(v, _)| *v > 0.0)
        .map(|(v, lim)| lim / v)
        .fold(1.0f64, f64::min);
    let col = (x * scale + width as f64 / 2.0).floor();
    let row = (y * scale + height as f64 / 2.0).floor();
    let col = (col.max(0.0) as usize).min(width - 1);
    let row = (row.max(0.0) as usize).min(height - 1);
    Some(row * width + col)
}

#[cfg(test)]
mod tests {
    use super::*;
    use agents::mapping::MapParams;

    const FACING_B: MapPose = MapPose {
        a: 0.0,
        b: 0.0,
        theta: 0.0,
    };

    #[test]
    fn a_goal_inside_the_crop_lands_on_its_pixel() {
        // 40 × 30 at 0.25 m: centre between columns 19/20 and rows 14/15.
        // 1.1 m ahead, 0.6 m left: x = −2.4 px, y = −4.4 px from the
        // centre (away from pixel edges: the vector is f32).
        let (rho, phi) = (0.6f64.hypot(1.1), 0.6f64.atan2(1.1));
        let k = goal_pixel([rho as f32, phi.cos() as f32, phi.sin() as f32], 40, 30).unwrap();
        assert_eq!((k % 40, k / 40), (17, 10));
    }

    #[test]
    fn a_goal_beyond_the_crop_lands_on_its_edge_in_its_direction() {
        // 20 m straight behind: the bottom row, centre column.
        let k = goal_pixel([20.0, -1.0, 0.0], 40, 30).unwrap();
        assert_eq!((k % 40, k / 40), (20, 29));
        // 20 m to the right (φ = −90°): the last column, middle row.
        let k = goal_pixel([20.0, 0.0, -1.0], 40, 30).unwrap();
        assert_eq!((k % 40, k / 40), (39, 15));
        // Up-left at 45°, far: the top edge hit first (7.5 m vs 10 m tall
        // and wide), 14.5 px up and 14.5 px left of the centre.
        let s = std::f32::consts::FRAC_1_SQRT_2;
        let k = goal_pixel([50.0, s, s], 40, 30).unwrap();
        assert_eq!((k % 40, k / 40), (5, 0));
        assert_eq!(goal_pixel([f32::NAN, 1.0, 0.0], 40, 30), None);
    }

    #[test]
    fn the_crop_turns_with_the_agent() {
        let mut map = AgentMap::new(MapParams::default());
        // At θ = 0 (facing +b, +a to the right) pixel (column 20, row 6)
        // is centred 0.125 m right and 2.125 m ahead, pixel (24, 15)
        // 1.125 m right and 0.125 m behind: an obstacle cell and a free
        // cell there.
        let ob = map.cell_of([0.125, 2.125]).unwrap();
        map.state[ob] = OBSTACLE;
        let fr = map.cell_of([1.125, -0.125]).unwrap();
        map.state[fr] = FREE;
        let pixels = |pose: MapPose, ch: usize| -> Vec<(usize, usize)> {
            let mut out = Vec::new();
            map_crop(
                &map,
                pose,
                CropGoal::Point([0.0, 1.0, 0.0]),
                40,
                30,
                &mut out,
            );
            assert_eq!(out.len(), MAP_CHANNELS * 1200);
            (0..1200)
                .filter(|&k| out[ch * 1200 + k] > 0.0)
                .map(|k| (k % 40, k / 40))
                .collect()
        };
        assert_eq!(pixels(FACING_B, 0), [(20, 6)]);
        assert_eq!(pixels(FACING_B, 1), [(24, 15)]);
        // The goal at ρ = 0 sits on the centre pixel (20, 15).
        assert_eq!(pixels(FACING_B, 2), [(20, 15)]);
        // Turned 90° left: +b is to the right, +a behind.
        let left = MapPose {
            theta: std::f64::consts::FRAC_PI_2,
            ..FACING_B
        };
        assert_eq!(pixels(left, 0), [(28, 15)]);
        assert_eq!(pixels(left, 1), [(19, 19)]);
    }

    #[test]
    fn mapped_goal_cells_land_on_the_pixels_that_sample_them() {
        // The cells of the test above as goal cells, plus one 9 m ahead
        // (beyond the crop's 3.75 m): GoalReacher's goal plane marks the
        // pixels the obstacle and free planes sample them at, as the agent
        // turns, and nothing for the far one.
        let mut map = AgentMap::new(MapParams::default());
        let cells = [[0.125, 2.125], [1.125, -0.125], [0.0, 9.0]];
        map.goal = cells.iter().map(|&p| map.cell_of(p).unwrap()).collect();
        let goal_pixels = |pose: MapPose| -> Vec<(usize, usize)> {
            let mut out = Vec::new();
            map_crop(&map, pose, CropGoal::MappedCells, 40, 30, &mut out);
            (0..1200)
                .filter(|&k| out[2 * 1200 + k] > 0.0)
                .map(|k| (k % 40, k / 40))
                .collect()
        };
        assert_eq!(goal_pixels(FACING_B), [(20, 6), (24, 15)]);
        let left = MapPose {
            theta: std::f64::consts::FRAC_PI_2,
            ..FACING_B
        };
        let mut turned = goal_pixels(left);
        turned.sort_by_key(|&(x, y)| (y, x));
        assert_eq!(turned, [(28, 15), (19, 19)]);
        // A 32 × 24 crop (GoalReacher's image) is centred on its own middle:
        // the same cells 4 columns and 3 rows nearer its corner.
        let mut out = Vec::new();
        map_crop(&map, FACING_B, CropGoal::MappedCells, 32, 24, &mut out);
        let marked: Vec<(usize, usize)> = (0..768)
            .filter(|&k| out[2 * 768 + k] > 0.0)
            .map(|k| (k % 32, k / 32))
            .collect();
        assert_eq!(marked, [(16, 3), (20, 12)]);
        // Explore's crop: the same obstacle and free planes, its goal plane
        // empty even with goal cells on the map.
        let mut explore = Vec::new();
        map_crop(&map, FACING_B, CropGoal::Nothing, 32, 24, &mut explore);
        assert_eq!(explore[..2 * 768], out[..2 * 768]);
        assert!(explore[2 * 768..].iter().all(|&v| v == 0.0));
    }
}
