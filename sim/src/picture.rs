//! A top-down picture of one episode, like the paper's Fig. 1: the
//! navigable map, landmarks with their types, the goal objects and their
//! view points, the path, the start (green) and where the agent stopped
//! (blue: success, red: failure).

use crate::env::{Env, EpisodeResult};
use image::{Rgb, RgbImage};
use scene::draw::{disc, line, put};
use scene::font;

const SCALE: i64 = 3;

pub fn render(env: &Env, result: &EpisodeResult) -> RgbImage {
    let scene = &env.scene;
    let nav = &scene.nav;
    let level = &nav.levels[env.goal.level];
    let caption = 2 * font::HEIGHT as i64 * 2 + 14;
    let (w, h) = (nav.width as i64 * SCALE, nav.height as i64 * SCALE);
    let mut img = RgbImage::from_pixel(w as u32, (h + caption) as u32, Rgb([255, 255, 255]));
    let to_px = |p: [f64; 3]| -> (i64, i64) {
        let q = nav.to_local([p[0], p[2]]);
        (
            (q[0] / nav.cell * SCALE as f64) as i64,
            caption + (q[1] / nav.cell * SCALE as f64) as i64,
        )
    };
    for i in 0..nav.width * nav.height {
        let (cx, cz) = ((i % nav.width) as i64, (i / nav.width) as i64);
        let c = if level.wall[i] {
            [70, 70, 70]
        } else if level.navigable[i] {
            [200, 200, 200]
        } else if level.room_space[i] {
            [235, 235, 235]
        } else {
            continue;
        };
        for sy in 0..SCALE {
            for sx in 0..SCALE {
                put(&mut img, cx * SCALE + sx, caption + cz * SCALE + sy, c);
            }
        }
    }
    for v in &env.goal.view_points {
        let (x, y) = to_px(*v);
        put(&mut img, x, y, [120, 210, 120]);
    }
    for inst in scene.instances_of(&env.episode.object_category) {
        let o = &scene.objects[&inst];
        let (x, y) = to_px(o.center);
        let (hx, hz) = (
            (o.half[0] / nav.cell * SCALE as f64) as i64,
            (o.half[2] / nav.cell * SCALE as f64) as i64,
        );
        for dy in -hz..=hz {
            for dx in -hx..=hx {
                if dx.abs() == hx || dy.abs() == hz {
                    put(&mut img, x + dx, y + dy, [0, 140, 40]);
                }
            }
        }
    }
    if let Some(lm) = &scene.landmarks {
        for r in lm.rooms.iter().filter(|r| r.level == env.goal.level) {
            let (x, y) = to_px(r.center);
            disc(&mut img, x, y, 5, [200, 20, 20]);
            font::draw(
                &mut img,
                x - 10,
                y + 8,
                &format!("{} {}", r.id, r.room_type),
                1,
                [0, 0, 0],
            );
        }
    }
    let pts: Vec<(i64, i64)> = env.trajectory.iter().map(|p| to_px(*p)).collect();
    for pair in pts.windows(2) {
        line(&mut img, pair[0], pair[1], [240, 140, 0]);
    }
    if let (Some(&s), Some(&e)) = (pts.first(), pts.last()) {
        disc(&mut img, s.0, s.1, 5, [0, 170, 0]);
        let end = if result.success > 0.0 {
            [20, 60, 220]
        } else {
            [220, 0, 0]
        };
        disc(&mut img, e.0, e.1, 5, end);
    }
    font::draw(
        &mut img,
        4,
        4,
        &format!(
            "EPISODE {} FIND {}",
            result.episode_id,
            result.category.to_uppercase()
        ),
        2,
        [0, 0, 0],
    );
    font::draw(
        &mut img,
        4,
        4 + 2 * font::HEIGHT as i64 + 6,
        &format!(
            "SUCCESS {} SPL {:.2} SOFT {:.2} STEPS {} D0 {:.1} M",
            result.success, result.spl, result.soft_spl, result.steps, result.start_distance
        ),
        2,
        [0, 0, 0],
    );
    img
}
