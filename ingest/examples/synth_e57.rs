//! Writes a synthetic multi-setup E57 for the read benchmark:
//! `synth_e57 OUT.e57 TOTAL_POINTS SETUPS`. Each setup is a scanner inside a
//! 10 × 8 × 3 m box seen on a regular grid, with ScaledInteger XYZ (0.1 mm),
//! intensity, RGB, row/column and a pose.

use ingest::e57_write::{write_e57, RawPoint, SetupSpec};
use std::path::PathBuf;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        eprintln!("usage: synth_e57 OUT.e57 TOTAL_POINTS SETUPS");
        std::process::exit(2);
    }
    let out = PathBuf::from(&args[1]);
    let total: u64 = args[2].parse().expect("TOTAL_POINTS");
    let setups: u64 = args[3].parse().expect("SETUPS");
    let per = total / setups;
    let cols = ((per as f64).sqrt() * 2.0).ceil() as u64;
    let rows = per.div_ceil(cols);
    let specs = (0..setups).map(move |s| {
        let mut spec = SetupSpec::new(format!("Setup {}", s + 1));
        let yaw = s as f64 * 0.4;
        spec.rotation_wxyz = [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()];
        spec.translation = [2.0 + 1.5 * s as f64, 3.0, 1.2];
        spec.max_row = rows as u32;
        spec.max_column = cols as u32;
        let pts = (0..per).map(move |i| {
            let (c, r) = (i / rows, i % rows);
            let az = c as f64 / cols as f64 * std::f64::consts::TAU;
            let el = (r as f64 / rows as f64 - 0.5) * 2.6;
            let range = 2.0 + 3.0 * ((az * 3.0).sin() * 0.5 + 0.5) + 0.2 * (el * 5.0).cos();
            let d = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
            RawPoint {
                xyz: d.map(|v| v * range),
                invalid_state: 0,
                intensity: (0.3 + 0.5 * (az * 7.0).sin().abs()) as f32,
                color: [(c % 256) as u8, (r % 256) as u8, ((c + r) % 256) as u8],
                row: r as u32,
                column: c as u32,
            }
        });
        (spec, Box::new(pts) as Box<dyn Iterator<Item = RawPoint>>)
    });
    write_e57(&out, specs).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
}
