//! `roomstats`: the object-to-room statistic over scene folders →
//! room_stats.json, room_stats.png (heat map), room_stats.csv.

use anyhow::{bail, Context, Result};
use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "roomstats",
    version,
    about = "P(category | room type) and P(room type | category) over scene folders"
)]
struct Cli {
    /// Scene folders, each with landmarks.json and objects.json.
    #[arg(required_unless_present = "behavior")]
    scenes: Vec<PathBuf>,
    /// BEHAVIOR-1K room/object lists (`combined_room_object_list.json` of
    /// the bddl package) counted with the scenes, mapped onto the same
    /// vocabulary (docs/roomstats.md has the tables). Repeatable.
    #[arg(long, value_name = "FILE")]
    behavior: Vec<PathBuf>,
    /// room_stats.json to write (the .png and .csv go beside it).
    #[arg(long)]
    out: PathBuf,
    /// Laplace smoothing.
    #[arg(long, default_value_t = 1.0)]
    alpha: f64,
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    if cli.out.extension().and_then(|e| e.to_str()) != Some("json") {
        bail!("{}: --out must name a .json file", cli.out.display());
    }
    let collected = stats::collect(&cli.scenes, &cli.behavior, cli.alpha)?;
    let counted: usize = collected.per_scene.iter().map(|s| s.objects_counted).sum();
    if counted == 0 {
        bail!(
            "no objects of the 21 ObjectNav categories in any typed room of {} input(s): an empty statistic is no statistic",
            cli.scenes.len() + cli.behavior.len()
        );
    }
    for s in &collected.per_scene {
        if s.missing_objects > 0 {
            eprintln!(
                "warning: {}: {} object ids in landmarks.json are not in objects.json",
                s.scene, s.missing_objects
            );
        }
    }
    let unmapped: usize = collected.unmapped_room_types.values().sum();
    if unmapped > 0 {
        eprintln!(
            "note: {unmapped} rooms of the room lists have a type no region maps to and are counted apart (`unmapped_room_types`)"
        );
    }
    if collected.unknown_rooms > 0 {
        eprintln!(
            "warning: {} rooms typed `unknown` are counted apart (`unknown_counts`)",
            collected.unknown_rooms
        );
    }
    let png = cli.out.with_extension("png");
    let csv = cli.out.with_extension("csv");
    scene::output::write_json(&cli.out, &stats::to_json(&collected))
        .with_context(|| format!("{}", cli.out.display()))?;
    let bytes = scene::draw::png_bytes(&stats::heat_map(&collected.stats));
    scene::output::write_atomic(&png, &bytes).with_context(|| format!("{}", png.display()))?;
    scene::output::write_atomic(&csv, stats::to_csv(&collected.stats).as_bytes())
        .with_context(|| format!("{}", csv.display()))?;
    let rooms: usize = collected.per_scene.iter().map(|s| s.rooms).sum();
    if cli.json {
        let summary = serde_json::json!({
            "out": cli.out, "png": png, "csv": csv, "scenes": collected.per_scene,
            "rooms": rooms, "objects_counted": counted, "unknown_rooms": collected.unknown_rooms,
            "other_categories": collected.other_categories,
            "unmapped_room_types": collected.unmapped_room_types,
        });
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{} inputs, {rooms} rooms, {counted} objects → {}, {}, {}",
            cli.scenes.len() + cli.behavior.len(),
            cli.out.display(),
            png.display(),
            csv.display()
        );
    }
    Ok(())
}
