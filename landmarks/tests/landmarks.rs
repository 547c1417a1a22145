//! `mklandmarks auto` on virtual buildings against their truth rooms, the
//! command line (merge of hand edits, picture, determinism), levels, and
//! bad input.

mod common;

use landmarks::auto::{self, AutoParams};
use landmarks::body::Body;
use landmarks::file::{Landmarks, Source};

/// The quality bar of issue 5 on truth meshes of eight buildings; types
/// from a statistic over sixty other buildings.
#[test]
fn rooms_match_the_truth_of_virtual_buildings() {
    let stats = common::truth_stats(1000..1060);
    let (mut p, mut r, mut within, mut typed, mut rooms) = (0.0, 0.0, 0, 0, 0);
    let seeds = 1..=8u64;
    let k = seeds.clone().count() as f64;
    for seed in seeds {
        let (q, _) = common::truth_quality(seed, 6 + (seed as usize % 5), &stats);
        eprintln!(
            "seed {seed}: {} segments / {} rooms, P {:.3} R {:.3}, centres {}/{}, types {}/{}",
            q.segments,
            q.truth_rooms,
            q.precision,
            q.recall,
            q.centres_within_half_metre,
            q.truth_rooms,
            q.types_correct,
            q.truth_rooms
        );
        p += q.precision / k;
        r += q.recall / k;
        within += q.centres_within_half_metre;
        typed += q.types_correct;
        rooms += q.truth_rooms;
    }
    assert!(p >= 0.9, "mean precision {p:.3}");
    assert!(r >= 0.9, "mean recall {r:.3}");
    assert!(
        within as f64 >= 0.95 * rooms as f64,
        "centres within 0.5 m: {within} of {rooms}"
    );
    assert!(
        typed as f64 >= 0.9 * rooms as f64,
        "types right: {typed} of {rooms}"
    );
}

/// Two copies of a building, one 3 m above the other: two levels, each
/// with the building's rooms; the roof between them is no floor.
#[test]
fn stacked_storeys_are_two_levels() {
    let t = scans::truth_scene(5, 6);
    let mut mesh = t.mesh.clone();
    let n = mesh.positions.len() as u32;
    mesh.positions
        .extend(t.mesh.positions.iter().map(|p| [p[0], p[1] + 3.0, p[2]]));
    mesh.triangles
        .extend(t.mesh.triangles.iter().map(|tr| tr.map(|i| i + n)));
    mesh.triangle_material
        .extend(t.mesh.triangle_material.clone());
    let r = auto::run(&mesh, &Body::default(), &[], None, &AutoParams::default()).unwrap();
    let heights: Vec<f64> = r.levels.iter().map(|l| l.height).collect();
    assert_eq!(heights, vec![0.0, 3.0]);
    let per_level = |l: usize| r.rooms.iter().filter(|x| x.level == l).count();
    assert_eq!((per_level(0), per_level(1)), (6, 6));
    let upper = r.rooms.iter().find(|x| x.level == 1).unwrap();
    assert!((upper.center[1] - 3.0).abs() < 0.01, "{:?}", upper.center);
}

mod cli;
use cli::mklandmarks;

#[test]
fn auto_keeps_hand_edits_and_reruns_byte_identically() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::scene_folder(dir.path(), 2, 6);
    let s = scene.to_str().unwrap();
    let o = mklandmarks(&["auto", s, "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["rooms"].as_array().unwrap().len(), 6);
    let first = std::fs::read(scene.join("landmarks.json")).unwrap();
    let png = image::open(scene.join("landmarks.png")).unwrap().to_rgb8();
    assert!(png.width() > 300 && png.height() > 200);
    // Red centre dots, one blob per room at least.
    let red = png.pixels().filter(|p| p.0 == [200, 20, 20]).count();
    assert!(red >= 6 * 40, "{red} centre pixels");

    assert!(mklandmarks(&["auto", s]).status.success());
    assert_eq!(
        std::fs::read(scene.join("landmarks.json")).unwrap(),
        first,
        "rerun changes nothing"
    );

    let l = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    assert!(l
        .rooms
        .iter()
        .all(|r| r.source == Source::Auto && r.room_type == "unknown"));
    assert!(mklandmarks(&["set", s, "--room", "1", "--type", "kitchen"])
        .status
        .success());
    assert!(mklandmarks(&["remove", s, "--room", "2"]).status.success());
    assert!(mklandmarks(&["auto", s]).status.success());
    let l = Landmarks::read(&scene.join("landmarks.json")).unwrap();
    let kitchen = l.rooms.iter().find(|r| r.id == 1).unwrap();
    assert_eq!(
        (kitchen.room_type.as_str(), kitchen.source),
        ("kitchen", Source::Manual)
    );
    assert_eq!(l.rooms.len(), 5, "room 2 stays removed");
    assert!(l.rooms.iter().all(|r| r.id != 2));
}

#[test]
fn bad_scenes_give_clear_errors_and_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let o = mklandmarks(args);
        assert!(!o.status.success(), "{args:?} succeeded");
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let missing = dir.path().join("nowhere");
    assert!(run(&["auto", missing.to_str().unwrap()]).contains("not a scene folder"));
    // A lone wall: no floor.
    let wall = dir.path().join("wall");
    std::fs::create_dir_all(&wall).unwrap();
    let m = scene::Mesh {
        positions: vec![
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [4.0, 2.5, 0.0],
            [0.0, 2.5, 0.0],
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3]],
        up: Some(scene::UpAxis::Y),
        ..Default::default()
    };
    scene::glb::write_glb(&wall.join("wall.glb"), &m).unwrap();
    let e = run(&["auto", wall.to_str().unwrap()]);
    assert!(e.contains("wall.glb") && e.contains("no floor"), "{e}");
    assert!(!wall.join("landmarks.json").exists() && !wall.join("landmarks.png").exists());
    // A broken landmarks.json is reported, not replaced.
    let scene = common::scene_folder(dir.path(), 3, 6);
    std::fs::write(scene.join("landmarks.json"), b"{\"rooms\": [").unwrap();
    let e = run(&["auto", scene.to_str().unwrap()]);
    assert!(
        e.contains("landmarks.json") && e.contains("not a landmarks file"),
        "{e}"
    );
    assert_eq!(
        std::fs::read(scene.join("landmarks.json")).unwrap(),
        b"{\"rooms\": ["
    );
    std::fs::remove_file(scene.join("landmarks.json")).unwrap();
    // Bad statistic and objects files name themselves.
    let stats = dir.path().join("room_stats.json");
    std::fs::write(&stats, br#"{"room_types":["spaceship"],"categories":["bed"],"counts":[[1]],"p_category_given_room":[[1]],"p_room_given_category":[[1]],"scenes":1}"#).unwrap();
    let e = run(&[
        "auto",
        scene.to_str().unwrap(),
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert!(
        e.contains("room_stats.json") && e.contains("spaceship"),
        "{e}"
    );
    std::fs::write(
        scene.join("objects.json"),
        br#"{"objects":[{"id":1,"category":"bed"}]}"#,
    )
    .unwrap();
    let e = run(&["auto", scene.to_str().unwrap()]);
    assert!(
        e.contains("objects.json") && e.contains("object 1: no `obb.center`"),
        "{e}"
    );
    assert!(!scene.join("landmarks.json").exists());
    let e = run(&["agent", "--urdf", missing.to_str().unwrap()]);
    assert!(e.contains("nowhere"), "{e}");
}

#[test]
fn agent_command_prints_the_model() {
    let o = mklandmarks(&["agent", "--json"]);
    assert!(o.status.success());
    let a: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (
            a["radius"].as_f64(),
            a["height"].as_f64(),
            a["hfov_deg"].as_f64()
        ),
        (Some(0.18), Some(0.88), Some(79.0))
    );
    let husky = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/husky.urdf");
    let o = mklandmarks(&[
        "agent",
        "--urdf",
        husky,
        "--camera-link",
        "imu_link",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!((a["radius"].as_f64().unwrap() - 0.5790).abs() < 1e-3);
}
