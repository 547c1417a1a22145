//! `mkepisodes`: Habitat ObjectNav-v1 episode datasets (with landmarks)
//! from scene folders.

use anyhow::{bail, Context, Result};
use clap::Parser;
use export::habitat;
use export::EpisodeParams;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "mkepisodes",
    version,
    about = "Habitat ObjectNav-v1 datasets from scene folders"
)]
struct Cli {
    #[arg(required = true)]
    scenes: Vec<PathBuf>,
    #[arg(long)]
    out: PathBuf,
    /// Scene shares per split, e.g. train=0.8,val=0.1,test=0.1.
    #[arg(long, default_value = "train=0.8,val=0.1,test=0.1")]
    splits: String,
    #[arg(long, default_value_t = 100)]
    episodes_per_scene: usize,
    #[arg(long, default_value_t = 5.0)]
    min_geodesic: f64,
    #[arg(long, default_value_t = 30.0)]
    max_geodesic: f64,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The robot body: the one each scene's landmarks.json records (from
    /// `mklandmarks auto --urdf …`); a --urdf here must be that body, and
    /// is used only for scenes that record none.
    #[command(flatten)]
    body: landmarks::body::BodyArgs,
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
    let splits = export::splits::parse(&cli.splits).map_err(anyhow::Error::msg)?;
    if !(cli.min_geodesic.is_finite()
        && cli.max_geodesic.is_finite()
        && cli.min_geodesic >= 0.0
        && cli.max_geodesic > cli.min_geodesic)
    {
        bail!(
            "--min-geodesic {} and --max-geodesic {} make an empty range",
            cli.min_geodesic,
            cli.max_geodesic
        );
    }
    let params = EpisodeParams {
        episodes_per_scene: cli.episodes_per_scene,
        min_geodesic: cli.min_geodesic,
        max_geodesic: cli.max_geodesic,
        seed: cli.seed,
    };
    let given = cli.body.given()?;
    let split_of = export::splits::assign(cli.scenes.len(), &splits, cli.seed);
    let bar = if std::io::stderr().is_terminal() {
        ProgressBar::new(cli.scenes.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} scenes {msg}").expect("template"),
    );
    // Everything is made in memory first: a bad scene leaves no dataset.
    let mut contents = Vec::new();
    let mut reports = Vec::new();
    let mut names = std::collections::BTreeSet::new();
    // One body per dataset: the evaluator checks episodes against one.
    let mut first_body: Option<(PathBuf, landmarks::body::Body)> = None;
    for (k, folder) in cli.scenes.iter().enumerate() {
        let input = export::read_scene(folder, given.as_ref())?;
        match &first_body {
            Some((first, body)) if !body.same_body(&input.body) => bail!(
                "{}: the scene's body {} is not {}'s {}: one dataset is for one body",
                folder.display(),
                input.body.describe(),
                first.display(),
                body.describe()
            ),
            Some(_) => {}
            None => first_body = Some((folder.clone(), input.body.clone())),
        }
        if !names.insert(input.name.clone()) {
            bail!(
                "{}: two scenes are named `{}`",
                folder.display(),
                input.name
            );
        }
        if input.landmarks.is_none() {
            eprintln!("warning: {}: no landmarks.json (run `mklandmarks auto`): the content file's landmarks and the rooms of goals and starts stay empty", folder.display());
        }
        bar.set_message(input.name.clone());
        let (content, report) = export::scene_content(&input, &params)?;
        habitat::check_content(&content)
            .map_err(|e| anyhow::anyhow!("{}: internal check: {e}", folder.display()))?;
        contents.push((split_of[k], input.name.clone(), content));
        reports.push(report);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let total: usize = reports.iter().map(|r| r.episodes).sum();
    if total == 0 {
        bail!(
            "no episode could be made ({} scenes; goals {}, objects without view points {}): check the geodesic range and the objects",
            reports.len(),
            reports.iter().map(|r| r.goals).sum::<usize>(),
            reports.iter().map(|r| r.dropped_objects).sum::<usize>()
        );
    }
    for r in &reports {
        if r.unfilled > 0
            || r.dropped_objects > 0
            || r.skipped.other_categories > 0
            || r.skipped.without_box > 0
        {
            eprintln!(
                "warning: {}: {} episodes not made; objects: {} without view points, {} of other categories, {} without box sizes",
                r.scene, r.unfilled, r.dropped_objects, r.skipped.other_categories, r.skipped.without_box
            );
        }
    }
    std::fs::create_dir_all(&cli.out)
        .with_context(|| format!("{}: cannot create", cli.out.display()))?;
    for (k, (name, _)) in splits.iter().enumerate() {
        habitat::write_gz(
            &cli.out.join(name).join(format!("{name}.json.gz")),
            &habitat::split_file(),
        )
        .with_context(|| format!("{}", cli.out.display()))?;
        for (s, scene, content) in &contents {
            if *s == k {
                let path = cli
                    .out
                    .join(name)
                    .join("content")
                    .join(format!("{scene}.json.gz"));
                habitat::write_gz(&path, content).with_context(|| format!("{}", path.display()))?;
            }
        }
    }
    scene::output::write_json(
        &cli.out.join(habitat::SCENE_DATASET_CONFIG),
        &habitat::scene_dataset_config(),
    )?;
    let episodes = contents
        .iter()
        .flat_map(|c| c.2["episodes"].as_array().into_iter().flatten());
    let (mut geodesic, mut categories) = (Vec::new(), Vec::new());
    for e in episodes {
        geodesic.push(e["info"]["geodesic_distance"].as_f64().unwrap_or(0.0));
        categories.push(e["object_category"].as_str().unwrap_or("").to_string());
    }
    for (name, img) in [
        (
            "geodesic_distances.png",
            export::figures::geodesic_histogram(&geodesic),
        ),
        (
            "goal_categories.png",
            export::figures::category_histogram(&categories),
        ),
    ] {
        let path = cli.out.join(name);
        scene::output::write_atomic(&path, &scene::draw::png_bytes(&img))
            .with_context(|| format!("{}", path.display()))?;
    }
    let summary = serde_json::json!({
        "out": cli.out,
        "episodes": total,
        "scenes": reports,
        "splits": splits.iter().enumerate().map(|(k, (n, _))| serde_json::json!({"name": n, "scenes": contents.iter().filter(|c| c.0 == k).map(|c| c.1.clone()).collect::<Vec<_>>()})).collect::<Vec<_>>(),
    });
    if cli.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        println!(
            "{total} episodes from {} scenes → {}",
            reports.len(),
            cli.out.display()
        );
    }
    Ok(())
}
