//! The robot body is chosen once: `mklandmarks auto --urdf husky.urdf`
//! records it, `mkepisodes` makes episodes for it (no start or view point
//! where only a gap narrower than the Husky leads), and `hlpo eval` with
//! another body, or on a grid derived again since, is refused, naming both.

mod common;

use landmarks::auto::{self, BodyChoice, FolderOptions};
use landmarks::body::Body;
use std::path::Path;
use std::process::Command;

const HUSKY: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../landmarks/tests/fixtures/husky.urdf"
);

/// The wall between rooms B and C (x 8–8.1): C lies beyond it.
const WALL_BC: f64 = 8.0;

fn derive(folder: &Path, body: BodyChoice) -> landmarks::file::Landmarks {
    auto::auto_folder(
        folder,
        &FolderOptions {
            body,
            cell: None,
            stats: None,
            objects: None,
            tool: "test",
        },
    )
    .unwrap()
    .marks
}

fn episode_params() -> export::EpisodeParams {
    export::EpisodeParams {
        episodes_per_scene: 60,
        min_geodesic: 1.0,
        max_geodesic: 30.0,
        seed: 2,
    }
}

/// The x of every episode start and every goal view point of a content file.
fn starts_and_view_points(content: &serde_json::Value) -> (Vec<f64>, Vec<f64>) {
    let starts = content["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["start_position"][0].as_f64().unwrap())
        .collect();
    let views = content["goals_by_category"]
        .as_object()
        .unwrap()
        .values()
        .flat_map(|g| g.as_array().unwrap().iter())
        .flat_map(|g| g["view_points"].as_array().unwrap().iter())
        .map(|v| v["agent_state"]["position"][0].as_f64().unwrap())
        .collect();
    (starts, views)
}

#[test]
fn episodes_follow_the_recorded_body_and_eval_refuses_another() {
    let dir = tempfile::tempdir().unwrap();
    let husky = Body::from_urdf(Path::new(HUSKY), None).unwrap();
    assert!(husky.radius > 0.45 && 2.0 * husky.radius < 1.5, "{husky:?}");

    // Control: for Habitat's agent the 0.9 m gap is open, so room C holds
    // starts and view points (the test below can fail).
    let open = tempfile::tempdir().unwrap();
    let folder = common::two_gap_house(open.path());
    derive(&folder, BodyChoice::Recorded);
    let input = export::read_scene(&folder, None).unwrap();
    assert_eq!(input.body, Body::default());
    let (content, _) = export::scene_content(&input, &episode_params()).unwrap();
    let (starts, views) = starts_and_view_points(&content);
    assert!(
        starts.iter().chain(&views).any(|&x| x > WALL_BC),
        "Habitat's agent should reach room C: starts {starts:?}"
    );

    // The Husky: recorded by `auto`, kept by a rerun without --urdf.
    let folder = common::two_gap_house(dir.path());
    derive(&folder, BodyChoice::Derive(husky.clone()));
    let marks = derive(&folder, BodyChoice::Recorded);
    let recorded = marks.recorded_settings().unwrap().unwrap();
    assert!(recorded.body.same_body(&husky));
    assert_eq!(recorded.body.source, HUSKY);

    let input = export::read_scene(&folder, None).unwrap();
    assert!(input.body.same_body(&husky));
    let (content, report) = export::scene_content(&input, &episode_params()).unwrap();
    let (starts, views) = starts_and_view_points(&content);
    assert!(report.episodes > 10, "{report:?}");
    assert!(
        starts.iter().all(|&x| x < WALL_BC),
        "a start beyond the 0.9 m gap: {starts:?}"
    );
    assert!(
        views.iter().all(|&x| x < WALL_BC),
        "a view point beyond the 0.9 m gap: {views:?}"
    );
    assert!(content["goals_by_category"]
        .as_object()
        .unwrap()
        .keys()
        .all(|k| !k.ends_with("_bed")));
    // The episode file records the body and the grid.
    let body: Body = serde_json::from_value(content["body"].clone()).unwrap();
    assert!(body.same_body(&husky));
    assert_eq!(content["navigation"]["cell"], 0.05);

    // mkepisodes with another body: refused, naming both.
    let e = match export::read_scene(&folder, Some(&Body::default())) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a body other than the recorded one was accepted"),
    };
    assert!(
        e.contains("husky.urdf") && e.contains("habitat-objectnav") && e.contains("0.180 m"),
        "{e}"
    );

    // hlpo eval: the default body is refused before anything runs; the
    // Husky's URDF runs.
    let ds = dir.path().join("ds");
    export::habitat::write_gz(&ds.join("val/content/house.json.gz"), &content).unwrap();
    export::habitat::write_gz(&ds.join("val/val.json.gz"), &export::habitat::split_file()).unwrap();
    let eval = |extra: &[&str]| {
        let out = dir.path().join("eval");
        let mut args = vec![
            "eval",
            "--dataset",
            ds.to_str().unwrap(),
            "--split",
            "val",
            "--agent",
            "random",
            "--episodes",
            "2",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = Command::new(env!("CARGO_BIN_EXE_hlpo"))
            .args(&args)
            .output()
            .unwrap();
        (o, out)
    };
    let (o, out) = eval(&[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        stderr.contains("house.json.gz")
            && stderr.contains("episodes were made for the body")
            && stderr.contains("husky.urdf")
            && stderr.contains("habitat-objectnav")
            && stderr.contains("--urdf"),
        "{stderr}"
    );
    assert!(
        !out.exists(),
        "a refused evaluation wrote {}",
        out.display()
    );
    let (o, _) = eval(&["--urdf", HUSKY]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // The scene's grid derived again (a 10 cm cell) after the episodes were
    // made: they no longer fit it, and the evaluation says so.
    auto::auto_folder(
        &folder,
        &FolderOptions {
            body: BodyChoice::Recorded,
            cell: Some(0.1),
            stats: None,
            objects: None,
            tool: "test",
        },
    )
    .unwrap();
    let (o, _) = eval(&["--urdf", HUSKY]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && stderr.contains("\"cell\":0.05")
            && stderr.contains("\"cell\":0.1")
            && stderr.contains("make the episodes again"),
        "{stderr}"
    );
}
