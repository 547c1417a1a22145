//! A walled test grid for comparing our fast marching with scikit-fmm
//! (`landmarks/tests/skfmm_check.py`, `bench/fmm_vs_skfmm.py`):
//! `fmm_grid OUT_DIR [SIZE] [RUNS]` writes `phi.f64` (signed distance to a
//! 0.3 m disc source), `free.u8` (1 free, 0 wall), `ours.f64` (our order-2
//! distance, positive side) and prints {"size", "cell", "median_ms"}.
//!
//! The grid is SIZE × SIZE cells of 5 cm with walls every 160 cells (two
//! cells thick) and a 1 m door in every wall segment, like a floor of rooms.

use landmarks::fmm::{distance_from_level_set, Grid, Order};
use std::io::Write;
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let out = std::path::PathBuf::from(args.next().expect("usage: fmm_grid OUT_DIR [SIZE] [RUNS]"));
    let size: usize = args
        .next()
        .map_or(800, |s| s.parse().expect("SIZE is a number"));
    let runs: usize = args
        .next()
        .map_or(5, |s| s.parse().expect("RUNS is a number"));
    let grid = Grid {
        width: size,
        height: size,
        cell: 0.05,
    };
    let mut free = vec![true; grid.len()];
    for y in 0..size {
        for x in 0..size {
            let wall_x = x % 160 >= 158;
            let wall_y = y % 160 >= 158;
            // Doors: 20 cells (1 m) in the middle of every segment.
            let door_x = wall_x && (y % 160).abs_diff(80) < 10;
            let door_y = wall_y && (x % 160).abs_diff(80) < 10;
            if (wall_x && !door_x) || (wall_y && !door_y) {
                free[y * size + x] = false;
            }
        }
    }
    let src = [4.0, 4.0];
    let phi: Vec<f64> = (0..grid.len())
        .map(|i| {
            let c = grid.centre(i);
            ((c[0] - src[0]).powi(2) + (c[1] - src[1]).powi(2)).sqrt() - 0.3
        })
        .collect();
    let mut times = Vec::new();
    let mut ours = Vec::new();
    for _ in 0..runs.max(1) {
        let t = Instant::now();
        ours = distance_from_level_set(grid, &free, &phi, Order::Second);
        times.push(t.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(f64::total_cmp);
    std::fs::create_dir_all(&out).expect("output folder");
    let write = |name: &str, bytes: Vec<u8>| {
        let mut f = std::fs::File::create(out.join(name)).expect("output file");
        f.write_all(&bytes).expect("write");
    };
    write(
        "phi.f64",
        phi.iter().flat_map(|v| v.to_le_bytes()).collect(),
    );
    write("free.u8", free.iter().map(|&f| f as u8).collect());
    write(
        "ours.f64",
        ours.iter().flat_map(|v| v.to_le_bytes()).collect(),
    );
    println!(
        "{{\"size\": {size}, \"cell\": {}, \"median_ms\": {:.3}}}",
        grid.cell,
        times[times.len() / 2]
    );
}
