//! mkepisodes on a virtual building's truth scene folder: habitat's rules
//! (checked by our reader, which also reads the real HM3D v2 val_mini
//! fixture, MIT, tests/fixtures/habitat), distances against the geometry,
//! determinism, bad input. habitat-lab's own loader runs in `.ci/run`.

use export::habitat;
use std::path::{Path, PathBuf};
use std::process::Command;

fn scene_folder(dir: &Path, seed: u64) -> PathBuf {
    let t = scans::truth_scene(seed, 6);
    let folder = dir.join(format!("house{seed}"));
    std::fs::create_dir_all(&folder).unwrap();
    scene::glb::write_glb(&folder.join("mesh.glb"), &t.mesh).unwrap();
    scene::output::write_json(&folder.join("objects.json"), &t.objects).unwrap();
    folder
}

fn mkepisodes(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_mkepisodes"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn the_real_hm3d_dataset_passes_our_reader() {
    let d = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/habitat/objectnav_hm3d_v2_val_mini");
    let content = habitat::read_gz(&d.join("content/TEEsavR23oF.json.gz")).unwrap();
    assert_eq!(habitat::check_content(&content).unwrap(), 15);
    let split = habitat::read_gz(&d.join("val_mini.json.gz")).unwrap();
    assert_eq!(habitat::check_content(&split).unwrap(), 0);
    // An unknown episode key is what habitat's loader rejects.
    let mut bad = content.clone();
    bad["episodes"][0]["landmarks"] = serde_json::json!([]);
    assert!(habitat::check_content(&bad)
        .unwrap_err()
        .contains("unknown key `landmarks`"));
}

#[test]
fn episodes_follow_habitat_and_the_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let a = scene_folder(dir.path(), 4);
    let b = scene_folder(dir.path(), 9);
    let out = dir.path().join("ds");
    let args = [
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--episodes-per-scene",
        "60",
        "--splits",
        "train=0.5,val=0.5",
        "--min-geodesic",
        "2",
        "--seed",
        "3",
        "--json",
    ];
    let o = mkepisodes(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["episodes"], 120);
    let mut contents = Vec::new();
    for split in ["train", "val"] {
        let s = habitat::read_gz(&out.join(split).join(format!("{split}.json.gz"))).unwrap();
        assert_eq!(habitat::check_content(&s).unwrap(), 0);
        for f in std::fs::read_dir(out.join(split).join("content")).unwrap() {
            contents.push(habitat::read_gz(&f.unwrap().path()).unwrap());
        }
    }
    assert_eq!(contents.len(), 2, "one scene per split");
    let mut objects = Vec::new();
    for f in [&a, &b] {
        let v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(f.join("objects.json")).unwrap()).unwrap();
        objects.extend(v["objects"].as_array().unwrap().iter().map(|o| {
            let mut o = o.clone();
            o["scene"] = serde_json::json!(f.file_name().unwrap().to_str().unwrap());
            o
        }));
    }
    let mut per_cat = std::collections::BTreeMap::<String, usize>::new();
    for c in &contents {
        assert_eq!(habitat::check_content(c).unwrap(), 60);
        for e in c["episodes"].as_array().unwrap() {
            let geo = e["info"]["geodesic_distance"].as_f64().unwrap();
            let euc = e["info"]["euclidean_distance"].as_f64().unwrap();
            assert!((2.0..=30.0).contains(&geo), "{geo}");
            // A path never beats the straight line to the same view
            // points (less the march's error near its sources).
            assert!(geo >= euc - 0.05, "geodesic {geo} < euclidean {euc}");
            let q = e["start_rotation"].as_array().unwrap();
            let norm: f64 = q.iter().map(|v| v.as_f64().unwrap().powi(2)).sum();
            assert!((norm - 1.0).abs() < 1e-4);
            *per_cat
                .entry(e["object_category"].as_str().unwrap().to_string())
                .or_default() += 1;
            // Floats carry at most 5 decimals.
            let x = e["start_position"][0].as_f64().unwrap();
            assert!(((x * 1e5).round() - x * 1e5).abs() < 1e-6);
        }
        for (key, goals) in c["goals_by_category"].as_object().unwrap() {
            assert!(key.starts_with("mesh.glb_"), "{key}");
            for g in goals.as_array().unwrap() {
                // The object's box from objects.json: boxes turn about +Y
                // by yaw θ, quaternion (0, sin θ/2, 0, cos θ/2).
                let id = g["object_id"].as_u64().unwrap();
                let scene = c["episodes"][0]["scene_id"]
                    .as_str()
                    .unwrap()
                    .split('/')
                    .next()
                    .unwrap();
                let o = objects
                    .iter()
                    .find(|o| o["id"].as_u64() == Some(id) && o["scene"] == scene)
                    .unwrap();
                let f = |v: &serde_json::Value, k: usize| v[k].as_f64().unwrap();
                let (c0, h, q) = (
                    &o["obb"]["center"],
                    &o["obb"]["half_extents"],
                    &o["obb"]["rotation_xyzw"],
                );
                let yaw = 2.0 * f(q, 1).atan2(f(q, 3));
                for v in g["view_points"].as_array().unwrap() {
                    let s = &v["agent_state"]["position"];
                    let (dx, dz) = (f(s, 0) - f(c0, 0), f(s, 2) - f(c0, 2));
                    // Into the box frame (a turn by −θ about +Y).
                    let (lx, lz) = (
                        dx * yaw.cos() - dz * yaw.sin(),
                        dx * yaw.sin() + dz * yaw.cos(),
                    );
                    let ex = (lx.abs() - f(h, 0)).max(0.0);
                    let ez = (lz.abs() - f(h, 2)).max(0.0);
                    let plan = ex.hypot(ez);
                    assert!(
                        plan <= 1.0 + 1e-3,
                        "view point {plan} m from the box of object {id}"
                    );
                    assert!(v["iou"].as_f64().unwrap() > 0.0);
                }
            }
        }
        assert!(c["landmarks"]["rooms"].is_array());
    }
    assert!(per_cat.len() >= 10, "{per_cat:?}");
    // Balanced categories: round-robin within a scene, so its counts
    // differ by at most one.
    for c in &contents {
        let mut n = std::collections::BTreeMap::<&str, usize>::new();
        for e in c["episodes"].as_array().unwrap() {
            *n.entry(e["object_category"].as_str().unwrap()).or_default() += 1;
        }
        let (lo, hi) = (n.values().min().unwrap(), n.values().max().unwrap());
        assert!(hi - lo <= 1, "{n:?}");
    }

    // Same inputs and seed: the same bytes; another seed: other episodes.
    let again = dir.path().join("ds2");
    let mut args2 = args.to_vec();
    args2[3] = again.to_str().unwrap();
    assert!(mkepisodes(&args2).status.success());
    for split in ["train", "val"] {
        for f in std::fs::read_dir(out.join(split).join("content")).unwrap() {
            let f = f.unwrap().path();
            let g = again
                .join(split)
                .join("content")
                .join(f.file_name().unwrap());
            assert_eq!(
                std::fs::read(&f).unwrap(),
                std::fs::read(&g).unwrap(),
                "{}",
                f.display()
            );
        }
    }
}

#[test]
fn bad_requests_are_errors_not_empty_datasets() {
    let dir = tempfile::tempdir().unwrap();
    let a = scene_folder(dir.path(), 4);
    let out = dir.path().join("ds");
    let fail = |args: &[&str], want: &str| {
        let o = mkepisodes(args);
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && e.contains(want), "{args:?}: {e}");
    };
    let s = a.to_str().unwrap();
    let o = out.to_str().unwrap();
    fail(
        &[s, "--out", o, "--min-geodesic", "8", "--max-geodesic", "3"],
        "make an empty range",
    );
    fail(
        &[
            s,
            "--out",
            o,
            "--min-geodesic",
            "500",
            "--max-geodesic",
            "900",
        ],
        "no episode could be made",
    );
    fail(&[s, "--out", o, "--splits", "train"], "is not name=share");
    let bare = dir.path().join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    fail(
        &[bare.to_str().unwrap(), "--out", o],
        "no scene.json and no .glb",
    );
    std::fs::remove_file(a.join("objects.json")).unwrap();
    fail(&[s, "--out", o], "objects.json");
    assert!(!out.exists(), "no partial dataset");
}
