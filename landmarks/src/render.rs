//! `landmarks.png`: a top-down map per level with the navigable area, the
//! rooms in colours, walls, and each landmark's centre, id and type.

use crate::file::Room;
use crate::nav::NavGrid;
use image::{Rgb, RgbImage};
use scene::font;

/// Pixels per grid cell.
const SCALE: u32 = 3;

fn room_colour(k: usize) -> [u8; 3] {
    // Well-spread hues (golden angle), pastel.
    let h = (k as f64 * 137.508) % 360.0;
    let (s, v) = (0.45, 0.95);
    let c = v * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r, g, b].map(|u| ((u + m) * 255.0).round() as u8)
}

/// The picture of the grid `nav` with each level's room labels (`labels`:
/// per level, a room index per cell, `u32::MAX` outside): levels stacked
/// top to bottom. North (−z) is up, x right, as seen from above.
pub fn render(nav: &NavGrid, labels: &[Vec<u32>], rooms: &[Room]) -> RgbImage {
    let (w, h) = (nav.width as u32 * SCALE, nav.height as u32 * SCALE);
    let caption = font::HEIGHT * 2 + 10;
    let levels = nav.levels.len().max(1) as u32;
    let mut img = RgbImage::from_pixel(w, (h + caption) * levels, Rgb([255, 255, 255]));
    for (k, level) in nav.levels.iter().enumerate() {
        let top = k as u32 * (h + caption);
        font::draw(
            &mut img,
            4,
            top as i64 + 4,
            &format!("LEVEL {} Y {:.2} M", level.index, level.height),
            2,
            [0, 0, 0],
        );
        let y0 = top + caption;
        let label = &labels[k];
        for (i, &room) in label.iter().enumerate().take(nav.width * nav.height) {
            let (cx, cz) = ((i % nav.width) as u32, (i / nav.width) as u32);
            let colour = if level.wall[i] {
                [70, 70, 70]
            } else if room != u32::MAX {
                let c = room_colour(room as usize);
                if level.navigable[i] {
                    c.map(|v| (v as f32 * 0.78) as u8)
                } else {
                    c
                }
            } else if level.navigable[i] {
                [170, 170, 170]
            } else {
                continue;
            };
            for sy in 0..SCALE {
                for sx in 0..SCALE {
                    img.put_pixel(cx * SCALE + sx, y0 + cz * SCALE + sy, Rgb(colour));
                }
            }
        }
        for r in rooms.iter().filter(|r| r.level == level.index) {
            let Some(i) = nav.cell_of([r.center[0], r.center[2]]) else {
                continue;
            };
            let (px, py) = (
                ((i % nav.width) as u32 * SCALE + SCALE / 2) as i64,
                (y0 + (i / nav.width) as u32 * SCALE + SCALE / 2) as i64,
            );
            for dy in -6i64..=6 {
                for dx in -6i64..=6 {
                    let d2 = dx * dx + dy * dy;
                    let (x, y) = (px + dx, py + dy);
                    if d2 <= 36 && x >= 0 && y >= 0 && (x as u32) < w && (y as u32) < img.height() {
                        let c = if d2 <= 16 {
                            [200, 20, 20]
                        } else {
                            [255, 255, 255]
                        };
                        img.put_pixel(x as u32, y as u32, Rgb(c));
                    }
                }
            }
            let text = format!("{} {}", r.id, r.room_type);
            let tw = font::text_width(&text, 2) as i64;
            let (tx, ty) = (px - tw / 2, py + 9);
            for y in ty - 2..ty + 16 {
                for x in tx - 2..tx + tw + 2 {
                    if x >= 0 && y >= 0 && (x as u32) < w && (y as u32) < img.height() {
                        img.put_pixel(x as u32, y as u32, Rgb([255, 255, 255]));
                    }
                }
            }
            font::draw(&mut img, tx, ty, &text, 2, [0, 0, 0]);
        }
    }
    img
}
