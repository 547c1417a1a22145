//! Writes a synthetic PTX for the parsing benchmark:
//! `synth_ptx OUT.ptx POINTS SCANS`. Gridded scans of a box room, colour
//! and intensity, 6-decimal coordinates as Cyclone writes them, with a
//! share of `0 0 0 0.5 0 0 0` missing returns.

use std::io::{BufWriter, Write};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        eprintln!("usage: synth_ptx OUT.ptx POINTS SCANS");
        std::process::exit(2);
    }
    let total: u64 = args[2].parse().expect("POINTS");
    let scans: u64 = args[3].parse().expect("SCANS");
    let per = total / scans;
    let rows = ((per as f64).sqrt() / 2.0).ceil() as u64;
    let cols = per.div_ceil(rows);
    let mut w = BufWriter::with_capacity(
        1 << 22,
        std::fs::File::create(&args[1]).expect("create output"),
    );
    for s in 0..scans {
        let t = [1.0 + s as f64 * 2.5, 2.0, 1.3];
        writeln!(
            w,
            "{cols}\n{rows}\n{:.6} {:.6} {:.6}\n1 0 0\n0 1 0\n0 0 1",
            t[0], t[1], t[2]
        )
        .unwrap();
        writeln!(
            w,
            "1 0 0 0\n0 1 0 0\n0 0 1 0\n{:.6} {:.6} {:.6} 1",
            t[0], t[1], t[2]
        )
        .unwrap();
        for i in 0..cols * rows {
            let (c, r) = (i / rows, i % rows);
            if (c * 31 + r * 17) % 23 == 0 {
                writeln!(w, "0 0 0 0.500000 0 0 0").unwrap();
                continue;
            }
            let az = c as f64 / cols as f64 * std::f64::consts::TAU;
            let el = (r as f64 / rows as f64 - 0.5) * 2.6;
            let range = 2.0 + 3.0 * ((az * 3.0).sin() * 0.5 + 0.5);
            let (x, y, z) = (
                range * el.cos() * az.cos(),
                range * el.cos() * az.sin(),
                range * el.sin(),
            );
            let inten = 0.3 + 0.5 * (az * 7.0).sin().abs();
            writeln!(
                w,
                "{x:.6} {y:.6} {z:.6} {inten:.6} {} {} {}",
                c % 256,
                r % 256,
                (c + r) % 256
            )
            .unwrap();
        }
    }
    w.flush().unwrap();
}
