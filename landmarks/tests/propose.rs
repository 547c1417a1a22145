//! `mklandmarks object propose` (issue 24) on virtual buildings against
//! their truth objects, and what it does to an objects.json that holds
//! labelled objects.

mod common;

use landmarks::body::Body;
use landmarks::nav::{self, NavParams};
use landmarks::propose::{self, ProposeParams};
use std::process::Command;

mod cli;
use cli::mklandmarks;

/// Issue 24's bar on truth meshes of four buildings: recall of the truth
/// objects with a plan footprint ≥ 0.25 m² at plan IoU ≥ 0.3 (the
/// reconstructed buildings' figure is `bench/proposals.sh`'s).
#[test]
fn proposals_find_the_truth_objects_of_virtual_buildings() {
    let (mut recalled, mut counted, mut matched, mut proposed) = (0, 0, 0, 0);
    for seed in [1u64, 4, 9, 14] {
        let t = scans::truth_scene(seed, 6 + (seed as usize % 5));
        let objects = scene::objects::parse(t.objects.to_string().as_bytes()).unwrap();
        let grid = nav::build(&t.mesh, &Body::default(), &NavParams::default()).unwrap();
        let p = propose::propose(&t.mesh, &grid, &ProposeParams::default());
        let q = propose::evaluate(&p, &objects, 0.25, 0.3);
        eprintln!(
            "seed {seed}: recall {}/{}, precision {}/{}",
            q.recalled, q.truth_counted, q.matched_proposals, q.proposals
        );
        (recalled, counted, matched, proposed) = (
            recalled + q.recalled,
            counted + q.truth_counted,
            matched + q.matched_proposals,
            proposed + q.proposals,
        );
        for x in &p {
            assert!(
                x.half_extents.iter().all(|h| h.is_finite() && *h > 0.0),
                "{x:?}"
            );
            assert!((0.0..=1.0).contains(&x.confidence), "{x:?}");
        }
    }
    assert!(counted >= 60, "{counted} truth objects");
    let recall = recalled as f64 / counted as f64;
    let precision = matched as f64 / proposed as f64;
    assert!(recall >= 0.9, "recall {recall:.3}");
    assert!(precision >= 0.7, "precision {precision:.3}");
}

#[test]
fn propose_keeps_labelled_objects_and_reruns_byte_identically() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::scene_folder(dir.path(), 2, 6);
    let s = scene.to_str().unwrap();
    let path = scene.join("objects.json");
    let truth: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let truth_objects = truth["objects"].as_array().unwrap().clone();

    // A folder without objects: proposals only.
    std::fs::remove_file(&path).unwrap();
    let o = mklandmarks(&["object", "propose", s, "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let done: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let first = std::fs::read(&path).unwrap();
    let proposals = scene::objects::parse(&first).unwrap();
    assert_eq!(done["proposed"].as_u64().unwrap() as usize, proposals.len());
    assert!(proposals.len() >= 15, "{} proposals", proposals.len());
    assert!(proposals.iter().all(|p| p.category == "unknown"));
    let truth_parsed = scene::objects::parse(&serde_json::to_vec(&truth).unwrap()).unwrap();
    let q = propose::evaluate(
        &proposals
            .iter()
            .map(|o| propose::Proposal {
                level: 0,
                center: o.center,
                half_extents: o.half_extents.unwrap(),
                yaw: 2.0 * o.rotation_xyzw[1].atan2(o.rotation_xyzw[3]),
                footprint_m2: 0.0,
                confidence: 0.0,
            })
            .collect::<Vec<_>>(),
        &truth_parsed,
        0.25,
        0.3,
    );
    assert!(
        q.recall() >= 0.8,
        "what the file holds finds the truth: {q:?}"
    );

    // A rerun replaces its own proposals with the same bytes.
    let o = mklandmarks(&["object", "propose", s, "--json"]);
    assert!(o.status.success());
    assert_eq!(std::fs::read(&path).unwrap(), first);

    // A person labelled one proposal and placed the truth objects: those
    // stay as they are, proposals over them are left out, the rest are
    // proposed again after the highest id.
    let mut file: serde_json::Value = serde_json::from_slice(&first).unwrap();
    let list = file["objects"].as_array_mut().unwrap();
    list[0]["category"] = "table".into();
    let labelled = list[0].clone();
    let base = 1000;
    for (k, o) in truth_objects.iter().enumerate() {
        let mut o = o.clone();
        o["id"] = (base + k).into();
        list.push(o);
    }
    let kept = list.len() - proposals.len() + 1;
    scene::output::write_json(&path, &file).unwrap();
    let o = mklandmarks(&["object", "propose", s, "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let done: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(done["kept"], kept);
    assert_eq!(
        done["replaced"].as_u64().unwrap() as usize,
        proposals.len() - 1
    );
    assert_eq!(
        done["first_id"].as_u64().unwrap() as usize,
        base + truth_objects.len()
    );
    let after: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    let after = after["objects"].as_array().unwrap();
    assert_eq!(
        after[0], labelled,
        "a labelled proposal is a person's object"
    );
    for (k, o) in truth_objects.iter().enumerate() {
        let kept = after.iter().find(|x| x["id"] == base + k).unwrap();
        assert_eq!(kept["obb"], o["obb"]);
        assert_eq!(kept["category"], o["category"]);
    }
    let new = after
        .iter()
        .filter(|x| x["source"] == "proposed" && x["category"] == "unknown")
        .count();
    assert!(
        new < proposals.len() / 3,
        "{new} proposals where most objects are placed"
    );
    assert!(done["covered"].as_u64().unwrap() as usize > proposals.len() / 2);
}

#[test]
fn propose_refuses_a_folder_without_a_mesh_and_a_broken_objects_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = mklandmarks(&["object", "propose", dir.path().to_str().unwrap()]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("no .glb scene mesh"),
        "{e}"
    );
    let scene = common::scene_folder(dir.path(), 2, 6);
    let path = scene.join("objects.json");
    std::fs::write(
        &path,
        br#"{"objects": [{"id": 1, "category": "bed", "obb": {"center": [0, "x", 0]}}]}"#,
    )
    .unwrap();
    let before = std::fs::read(&path).unwrap();
    let o = mklandmarks(&["object", "propose", scene.to_str().unwrap()]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && e.contains("objects.json") && e.contains("obb.center"),
        "{e}"
    );
    assert_eq!(std::fs::read(&path).unwrap(), before, "nothing written");
}

#[test]
fn object_edits_label_move_resize_remove_and_concurrent_adds_lose_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let scene = common::scene_folder(dir.path(), 3, 5);
    let s = scene.to_str().unwrap();
    let path = scene.join("objects.json");
    std::fs::remove_file(&path).unwrap();
    assert!(mklandmarks(&["auto", s]).status.success());
    assert!(mklandmarks(&["object", "propose", s]).status.success());
    let read =
        || -> serde_json::Value { serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap() };
    let get = |v: &serde_json::Value, id: u64| {
        v["objects"]
            .as_array()
            .unwrap()
            .iter()
            .find(|o| o["id"] == id)
            .cloned()
    };
    let before = read();
    let n = before["objects"].as_array().unwrap().len() as u64;

    // Label proposal 0 (mpcat40 index follows), resize and turn it.
    let ok = |args: &[&str]| {
        let o = mklandmarks(args);
        assert!(
            o.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    };
    ok(&[
        "object",
        "set",
        s,
        "--id",
        "0",
        "--category",
        "chest of drawers",
        "--size",
        "1,0.8,0.5",
        "--yaw",
        "90",
    ]);
    let o = get(&read(), 0).unwrap();
    assert_eq!(o["category"], "chest_of_drawers");
    assert_eq!(o["mpcat40"], 13);
    assert_eq!(o["source"], "annotated");
    assert_eq!(
        o["obb"]["half_extents"],
        serde_json::json!([0.5, 0.4, 0.25])
    );
    let q = &o["obb"]["rotation_xyzw"];
    assert!((q[1].as_f64().unwrap() - 0.5f64.sqrt()).abs() < 1e-9, "{q}");
    // Moved into another room: its room follows the landmarks.
    let marks: serde_json::Value =
        serde_json::from_slice(&std::fs::read(scene.join("landmarks.json")).unwrap()).unwrap();
    let room = &marks["rooms"][1];
    let c = &room["center"];
    let to = format!("{},{},{}", c[0], c[1].as_f64().unwrap() + 0.4, c[2]);
    ok(&["object", "move", s, "--id", "0", "--to", &to]);
    assert_eq!(get(&read(), 0).unwrap()["room"], room["id"]);
    // A labelled proposal survives a rerun of propose; a removed one is gone.
    ok(&["object", "remove", s, "--id", "1"]);
    assert!(get(&read(), 1).is_none());
    let open = |v: &serde_json::Value| -> Vec<serde_json::Value> {
        v["objects"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|o| o["source"] == "proposed")
            .cloned()
            .collect()
    };
    let open_before = open(&read());
    ok(&["object", "propose", s]);
    let again = read();
    assert_eq!(get(&again, 0).unwrap()["category"], "chest_of_drawers");
    assert!(get(&again, 1).is_none(), "a removed proposal stays removed");
    assert_eq!(again["rejected_proposals"][0]["id"], 1);
    assert_eq!(
        open(&again),
        open_before,
        "the other proposals keep their ids and boxes"
    );
    // Removing the labelled one too: its spot is not proposed again either.
    let proposed_at = get(&again, 0).unwrap()["proposed_obb"].clone();
    ok(&["object", "remove", s, "--id", "0"]);
    ok(&["object", "propose", s]);
    let third = read();
    assert_eq!(third["rejected_proposals"][1]["obb"], proposed_at);
    assert!(
        !third["objects"]
            .as_array()
            .unwrap()
            .iter()
            .any(|o| o["obb"] == proposed_at),
        "a removed labelled proposal does not come back"
    );

    // Eight adds at once, each its own process: all eight land.
    let before = read()["objects"].as_array().unwrap().len();
    let children: Vec<_> = (0..8)
        .map(|k| {
            Command::new(env!("CARGO_BIN_EXE_mklandmarks"))
                .args([
                    "object",
                    "add",
                    s,
                    "--category",
                    "plant",
                    "--center",
                    &format!("{k},0.5,-1"),
                    "--size",
                    "0.4,1,0.4",
                ])
                .stdout(std::process::Stdio::null())
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let after = read();
    let list = after["objects"].as_array().unwrap();
    assert_eq!(list.len(), before + 8);
    for k in 0..8 {
        let want = serde_json::json!([k as f64, 0.5, -1.0]);
        assert_eq!(
            list.iter().filter(|o| o["obb"]["center"] == want).count(),
            1,
            "add {k}"
        );
    }
    let mut ids: Vec<u64> = list.iter().map(|o| o["id"].as_u64().unwrap()).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), list.len(), "ids stay unique");
    assert!(n > 2);
}
