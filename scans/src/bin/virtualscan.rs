//! `virtualscan`: a virtual building scanned by a virtual RTC360, with truth.

use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "virtualscan",
    version,
    about = "Virtual buildings scanned like a Leica RTC360 export, with ground truth"
)]
struct Cli {
    /// Output folder: scans.e57, scans.ptx, truth/.
    #[arg(long)]
    out: PathBuf,
    /// The embedded sample (seed 7, 6 rooms, 40 mm): other options then change it.
    #[arg(long)]
    sample: bool,
    #[arg(long)]
    seed: Option<u64>,
    /// Number of rooms, 4–12.
    #[arg(long)]
    rooms: Option<usize>,
    /// Number of setups (default: one per room).
    #[arg(long)]
    setups: Option<usize>,
    /// Point spacing at 10 m in mm (RTC360 high/medium/low: 3/6/12).
    #[arg(long)]
    resolution: Option<f64>,
    /// People standing in each setup.
    #[arg(long)]
    people: Option<usize>,
    /// Truth points per m² on visible surfaces (10000 = 1 per cm²).
    #[arg(long)]
    truth_density: Option<f64>,
    /// Skip scans.ptx.
    #[arg(long)]
    no_ptx: bool,
    /// A JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let mut cfg = if cli.sample {
        scans::Config::sample()
    } else {
        scans::Config {
            seed: 1,
            rooms: 6,
            setups: None,
            resolution_mm: 12.0,
            people: 2,
            ptx: true,
            truth_density: 10_000.0,
        }
    };
    if let Some(v) = cli.seed {
        cfg.seed = v;
    }
    if let Some(v) = cli.rooms {
        cfg.rooms = v;
    }
    if cli.setups.is_some() {
        cfg.setups = cli.setups;
    }
    if let Some(v) = cli.resolution {
        cfg.resolution_mm = v;
    }
    if let Some(v) = cli.people {
        cfg.people = v;
    }
    if let Some(v) = cli.truth_density {
        cfg.truth_density = v;
    }
    cfg.ptx = !cli.no_ptx;
    let pb = if std::io::stderr().is_terminal() {
        ProgressBar::new(0)
    } else {
        ProgressBar::hidden()
    };
    pb.set_style(
        ProgressStyle::with_template("{spinner} {bar:40} {pos}/{len} columns  eta {eta}")
            .expect("static template"),
    );
    let result = scans::run(&cfg, &cli.out, &|n| pb.set_length(n), &|n| pb.inc(n));
    pb.finish_and_clear();
    match result {
        Ok(s) => {
            if cli.json {
                println!("{}", serde_json::to_string_pretty(&s).expect("plain data"));
            } else {
                eprintln!(
                    "{}: {} rooms, {} objects, {} setups, {} records ({} points, {} on people), {} truth points",
                    s.out.display(),
                    s.rooms,
                    s.objects,
                    s.setups,
                    s.records,
                    s.valid,
                    s.people_points,
                    s.visible_points
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
