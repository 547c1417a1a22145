//! `scan2scene`: from Leica exports (or meshes) to scene products.
//!
//! `inspect` streams every point of every setup and reports what is there;
//! `cloud` writes the merged, registered cloud in the scene frame.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use ingest::{ReadOptions, ScanFile};
use serde_json::Value;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "scan2scene",
    version,
    about = "Terrestrial laser scans and meshes to Habitat-ready scenes"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per run: the size of the largest variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Report format, setups, point counts, fields, bounds, poses and images.
    Inspect {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// One JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Verify E57 page checksums first.
        #[arg(long)]
        check_crc: bool,
    },
    /// Rewrite a built scene folder's semantic files (`<name>.semantic.glb`,
    /// `.semantic.txt`) from its objects.json, without rebuilding the mesh.
    Semantic {
        scene: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Reconstruct a glb scene folder from scans, or re-orient and simplify a
    /// textured mesh export (OBJ, PLY, glTF).
    Build {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Scene folder to write.
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value = "scene")]
        name: String,
        /// Down-sampling voxel in metres.
        #[arg(long, default_value_t = 0.01)]
        voxel: f64,
        /// TSDF grid spacing in metres.
        #[arg(long, default_value_t = 0.02)]
        tsdf_voxel: f64,
        /// TSDF truncation in metres.
        #[arg(long, default_value_t = 0.06)]
        truncation: f64,
        /// Skip free-space carving of moving things.
        #[arg(long)]
        no_carve: bool,
        /// Oriented object boxes to label faces with (objects.json).
        #[arg(long)]
        objects: Option<PathBuf>,
        /// Up axis of a mesh input: y or z (default: OBJ/glTF y, PLY z).
        #[arg(long, value_parser = ["y", "z"])]
        mesh_up: Option<String>,
        /// Also drop statistical outliers per setup (k 20, σ 2; Open3D's definition).
        #[arg(long)]
        statistical_outliers: bool,
        /// Triangle budget of the simplified mesh.
        #[arg(long, default_value_t = 1_000_000)]
        max_triangles: usize,
        /// Largest deviation simplification may introduce, metres.
        #[arg(long, default_value_t = 0.005)]
        max_error: f32,
        /// Connected pieces with less area (m²) are dropped as debris.
        #[arg(long, default_value_t = 0.0004)]
        min_piece_area: f64,
        /// Close horizontal holes (tripod blind cones) with at most this
        /// boundary length, metres; 0 keeps every hole.
        #[arg(long, default_value_t = 8.0)]
        max_hole_perimeter: f64,
        /// Cap the unseen floor disc under each scanner when its radius is
        /// at most this, metres; 0 leaves the discs open.
        #[arg(long, default_value_t = 1.5)]
        max_tripod_cap_radius: f64,
        /// Surface colour: baked texture pages (jpeg or png) on a UV atlas,
        /// or vertex colours only.
        #[arg(long, default_value = "jpeg", value_parser = ["jpeg", "png", "vertex"])]
        texture: String,
        /// Texel size of the baked texture, metres.
        #[arg(long, default_value_t = 0.01)]
        texel: f32,
        /// JPEG quality of the texture pages (1–100).
        #[arg(long, default_value_t = 90, value_parser = clap::value_parser!(u8).range(1..=100))]
        jpeg_quality: u8,
        /// Drop points nearer than this to their own scanner, metres (the
        /// tripod, the operator, spikes at the origin).
        #[arg(long, default_value_t = 0.3)]
        min_range: f64,
        /// Keep only points in this box, file coordinates (Z-up), metres:
        /// min_x,min_y,min_z,max_x,max_y,max_z.
        #[arg(long, value_delimiter = ',', num_args = 6)]
        crop: Option<Vec<f64>>,
        /// Level the scans by their floors: auto (when tilted ≥ 0.2°),
        /// always, or never.
        #[arg(long, default_value = "auto", value_parser = ["auto", "always", "never"])]
        level: String,
        /// Rebuild even when the scene folder is up to date.
        #[arg(long)]
        force: bool,
        /// A JSON summary on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Merge every setup into one registered cloud in the scene frame (Y-up).
    Cloud {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Output .ply (binary) or .laz.
        #[arg(long)]
        out: PathBuf,
        /// Voxel size in metres for down-sampling while streaming.
        #[arg(long)]
        voxel: Option<f64>,
        /// A JSON summary on stdout.
        #[arg(long)]
        json: bool,
        #[arg(long)]
        check_crc: bool,
    },
}

fn progress_bar(total: u64) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(total);
    pb.set_style(
        ProgressStyle::with_template(
            "{spinner} {bar:40} {human_pos}/{human_len} points  {per_sec}  eta {eta}",
        )
        .expect("static template"),
    );
    pb
}

/// One progress line per build stage on a terminal: a bar where the amount
/// of work is known, a spinner where not, and the stage's time once done.
struct StageBars {
    multi: indicatif::MultiProgress,
    current: std::sync::Mutex<Option<ProgressBar>>,
    shown: bool,
}

impl StageBars {
    fn new() -> Self {
        Self {
            multi: indicatif::MultiProgress::new(),
            current: std::sync::Mutex::new(None),
            shown: std::io::stderr().is_terminal(),
        }
    }
}

impl mesh::build::Progress for StageBars {
    fn begin(&self, stage: &str, total: u64) {
        if !self.shown {
            return;
        }
        let pb = if total > 0 {
            let pb = ProgressBar::new(total);
            pb.set_style(
                ProgressStyle::with_template(
                    "{prefix:>12} {bar:40} {percent:>3}%  {per_sec}  eta {eta}",
                )
                .expect("static template"),
            );
            pb
        } else {
            let pb = ProgressBar::new_spinner();
            pb.set_style(
                ProgressStyle::with_template("{prefix:>12} {spinner} {elapsed}")
                    .expect("static template"),
            );
            pb.enable_steady_tick(std::time::Duration::from_millis(120));
            pb
        };
        pb.set_prefix(stage.to_string());
        *self.current.lock().expect("not poisoned") = Some(self.multi.add(pb));
    }

    fn advance(&self, amount: u64) {
        if let Some(pb) = self.current.lock().expect("not poisoned").as_ref() {
            pb.inc(amount);
        }
    }

    fn end(&self, _stage: &str, seconds: f64) {
        if let Some(pb) = self.current.lock().expect("not poisoned").take() {
            pb.set_style(
                ProgressStyle::with_template("{prefix:>12} {msg}").expect("static template"),
            );
            pb.finish_with_message(format!("done in {seconds:.1} s"));
        }
    }
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .without_time()
        .with_target(false)
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Inspect {
            files,
            json,
            check_crc,
        } => inspect(&files, json, check_crc),
        Command::Build {
            files,
            out,
            name,
            voxel,
            tsdf_voxel,
            truncation,
            no_carve,
            objects,
            mesh_up,
            statistical_outliers,
            max_triangles,
            max_error,
            min_piece_area,
            max_hole_perimeter,
            max_tripod_cap_radius,
            texture,
            texel,
            jpeg_quality,
            min_range,
            crop,
            level,
            force,
            json,
        } => {
            for (what, v) in [
                ("--texel", texel as f64),
                ("--voxel", voxel),
                ("--tsdf-voxel", tsdf_voxel),
                ("--truncation", truncation),
            ] {
                anyhow::ensure!(
                    v.is_finite() && v > 0.0,
                    "{what} must be a positive length in metres, got {v}"
                );
            }
            anyhow::ensure!(
                min_range.is_finite() && min_range >= 0.0,
                "--min-range must be a length in metres ≥ 0, got {min_range}"
            );
            for (what, v) in [
                ("--min-piece-area", min_piece_area),
                ("--max-hole-perimeter", max_hole_perimeter),
                ("--max-tripod-cap-radius", max_tripod_cap_radius),
            ] {
                anyhow::ensure!(v.is_finite() && v >= 0.0, "{what} must be ≥ 0, got {v}");
            }
            anyhow::ensure!(
                max_tripod_cap_radius <= mesh::tripod::MAX_RADIUS,
                "--max-tripod-cap-radius must be at most {} m (a scanner's blind disc is about 1 m), got {max_tripod_cap_radius}",
                mesh::tripod::MAX_RADIUS
            );
            let crop = match crop {
                None => None,
                Some(c) => {
                    let b: [f64; 6] = c.try_into().expect("clap takes six values");
                    anyhow::ensure!(
                        b.iter().all(|v| v.is_finite()) && (0..3).all(|k| b[k] < b[k + 3]),
                        "--crop needs min_x,min_y,min_z,max_x,max_y,max_z with each min below its max, got {b:?}"
                    );
                    Some(b)
                }
            };
            let params = mesh::build::BuildParams {
                min_range,
                crop,
                level_min_tilt_deg: match level.as_str() {
                    "never" => None,
                    "always" => Some(0.0),
                    _ => Some(0.2),
                },
                force,
                name,
                voxel,
                tsdf_voxel,
                truncation,
                carve_bin_deg: if no_carve { None } else { Some(0.25) },
                simplify: mesh::simplify::SimplifyParams {
                    max_triangles,
                    max_error,
                },
                objects,
                outliers: statistical_outliers.then_some((20, 2.0)),
                cleanup: mesh::cleanup::CleanupParams {
                    min_piece_area,
                    max_hole_perimeter,
                    ..Default::default()
                },
                tripod_caps: mesh::tripod::CapParams {
                    max_radius: max_tripod_cap_radius,
                    ..Default::default()
                },
                texture: match texture.as_str() {
                    "vertex" => None,
                    format => Some(mesh::texture::TextureParams {
                        texel,
                        jpeg_quality: (format == "jpeg").then_some(jpeg_quality),
                        ..Default::default()
                    }),
                },
                mesh_up: mesh_up.map(|u| {
                    if u == "z" {
                        scene::UpAxis::Z
                    } else {
                        scene::UpAxis::Y
                    }
                }),
                ..Default::default()
            };
            let report =
                mesh::build::build_with_progress(&files, &out, &params, &StageBars::new())?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else if report.up_to_date {
                eprintln!(
                    "{}: up to date ({} triangles); --force rebuilds",
                    out.display(),
                    report.triangles
                );
            } else {
                eprintln!(
                    "{}: {} vertices, {} triangles from {} setups ({} points, {} carved)",
                    out.display(),
                    report.vertices,
                    report.triangles,
                    report.setups,
                    report.points_in,
                    report.carved
                );
            }
            Ok(())
        }
        Command::Semantic { scene, json } => {
            let files = mesh::build::rewrite_semantics(&scene)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&files)?);
            } else {
                println!(
                    "{}: {} objects, {} triangles labelled → {}, {}",
                    scene.display(),
                    files.objects,
                    files.labelled_triangles,
                    files.glb,
                    files.txt
                );
            }
            Ok(())
        }
        Command::Cloud {
            files,
            out,
            voxel,
            json,
            check_crc,
        } => {
            let opts = ReadOptions {
                check_crc,
                ..Default::default()
            };
            let pb = progress_bar(0);
            let summary = mesh::cloud::build_cloud(&files, &out, voxel, &opts, &|n| pb.inc(n))?;
            pb.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                eprintln!(
                    "{}: {} points from {} setups ({} read, {} dropped), offset {:?} (scene frame)",
                    out.display(),
                    summary.points_out,
                    summary.setups,
                    summary.points_in,
                    summary.dropped,
                    summary.offset_scene
                );
            }
            Ok(())
        }
    }
}

fn inspect(paths: &[PathBuf], as_json: bool, check_crc: bool) -> Result<()> {
    let opts = ReadOptions {
        check_crc,
        ..Default::default()
    };
    let mut files = Vec::new();
    for p in paths {
        files.push(ScanFile::open(p, &opts)?);
    }
    let total: u64 = files
        .iter()
        .flat_map(|f| f.setups.iter().filter_map(|s| s.records))
        .sum();
    let pb = progress_bar(total);
    let doc = mesh::inspect::report(&files, &opts, &|n| pb.inc(n))?;
    pb.finish_and_clear();
    if as_json {
        println!(
            "{}",
            serde_json::to_string_pretty(&doc).context("serialising the report")?
        );
    } else {
        print_human(&doc);
    }
    Ok(())
}

fn print_human(doc: &Value) {
    for f in doc["files"].as_array().into_iter().flatten() {
        println!(
            "{} ({})",
            f["path"].as_str().unwrap_or(""),
            f["format"].as_str().unwrap_or("")
        );
        for s in f["setups"].as_array().into_iter().flatten() {
            let fields: Vec<&str> = s["fields"]
                .as_array()
                .into_iter()
                .flatten()
                .filter_map(|v| v.as_str())
                .collect();
            println!(
                "  {:<24} {:>12} points  {:>10} invalid  [{}]",
                s["name"].as_str().unwrap_or(""),
                s["points"],
                s["invalid"]["total"],
                fields.join(" ")
            );
            if !s["bounds"].is_null() {
                println!(
                    "    bounds   {} .. {}",
                    s["bounds"]["min"], s["bounds"]["max"]
                );
            }
            println!(
                "    pose     t = {}  q(xyzw) = {}",
                s["pose"]["translation"], s["pose"]["rotation_xyzw"]
            );
        }
        if let Some(m) = f.get("mesh") {
            println!(
                "  mesh: {} vertices, {} triangles, {} materials ({} textured)",
                m["vertices"], m["triangles"], m["materials"], m["textures"]
            );
        }
        let n_img = f["images"].as_array().map_or(0, |a| a.len());
        if n_img > 0 {
            println!("  images: {n_img}");
        }
        for w in f["warnings"].as_array().into_iter().flatten() {
            println!("  warning: {}", w.as_str().unwrap_or(""));
        }
    }
}
