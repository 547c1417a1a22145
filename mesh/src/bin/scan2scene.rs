//! `scan2scene`: from Leica exports (or meshes) to scene products.
//!
//! `inspect` streams every point of every setup and reports what is there;
//! `cloud` writes the merged, registered cloud in the scene frame.

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use ingest::{all_setups, for_each_setup_parallel, ReadOptions, ScanFile, SetupStats};
use serde_json::{json, Value};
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
            json,
        } => {
            for (what, v) in [
                ("--voxel", voxel),
                ("--tsdf-voxel", tsdf_voxel),
                ("--truncation", truncation),
            ] {
                anyhow::ensure!(
                    v.is_finite() && v > 0.0,
                    "{what} must be a positive length in metres, got {v}"
                );
            }
            let params = mesh::build::BuildParams {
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
                mesh_up: mesh_up.map(|u| {
                    if u == "z" {
                        scene::UpAxis::Z
                    } else {
                        scene::UpAxis::Y
                    }
                }),
                ..Default::default()
            };
            let report = mesh::build::build(&files, &out, &params)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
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

fn bounds_json(b: &scene::Bounds) -> Value {
    if b.is_empty() {
        Value::Null
    } else {
        json!({"min": b.min, "max": b.max})
    }
}

fn image_json(im: &scene::ImageInfo) -> Value {
    let mut v = serde_json::to_value(im).expect("plain data");
    v["pose"] =
        json!({"translation": im.pose.translation(), "rotation_xyzw": im.pose.rotation_xyzw()});
    v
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
    let setups = all_setups(&files);
    let total: u64 = files
        .iter()
        .flat_map(|f| f.setups.iter().filter_map(|s| s.records))
        .sum();
    let pb = progress_bar(total);
    let stats: Vec<SetupStats> = for_each_setup_parallel(&files, &setups, |file, r| {
        file.read_setup(r.setup, r.id, &opts, &mut |c| {
            pb.inc(c.len() as u64);
            Ok(())
        })
    })
    .into_iter()
    .collect::<ingest::Result<_>>()?;
    pb.finish_and_clear();

    let mut out_files = Vec::new();
    let mut k = 0;
    for f in &files {
        let mut setups_json = Vec::new();
        for (i, s) in f.setups.iter().enumerate() {
            let st = &stats[k];
            k += 1;
            let d = st.dropped;
            setups_json.push(json!({
                "name": s.name,
                "points": st.valid,
                "invalid": {
                    "total": d.total(),
                    "flagged_invalid": d.flagged_invalid,
                    "direction_only": d.direction_only,
                    "missing_return": d.missing_return,
                    "non_finite": d.non_finite,
                },
                "fields": s.fields.names(),
                "bounds": bounds_json(&st.bounds),
                "pose": {"translation": s.pose.translation(), "rotation_xyzw": s.pose.rotation_xyzw()},
                "images": f.images.iter().filter(|im| im.setup == Some(i)).count(),
            }));
        }
        let mut entry = json!({
            "path": f.path().display().to_string(),
            "format": f.format.name(),
            "setups": setups_json,
            "images": f.images.iter().map(image_json).collect::<Vec<_>>(),
            "warnings": f.warnings,
        });
        if f.is_mesh {
            let (m, warnings) = ingest::read_mesh(f.path())?;
            let mut b = scene::Bounds::EMPTY;
            for p in &m.positions {
                b.include(p.map(|v| v as f64));
            }
            entry["mesh"] = json!({
                "vertices": m.positions.len(),
                "triangles": m.triangles.len(),
                "materials": m.materials.len(),
                "textures": m.materials.iter().filter(|x| x.texture.is_some()).count(),
                "normals": !m.normals.is_empty(),
                "uvs": !m.uvs.is_empty(),
                "vertex_colors": !m.colors.is_empty(),
                "bounds": bounds_json(&b),
            });
            entry["warnings"]
                .as_array_mut()
                .expect("array")
                .extend(warnings.into_iter().map(Value::String));
        }
        out_files.push(entry);
    }
    let doc = json!({ "files": out_files });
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
