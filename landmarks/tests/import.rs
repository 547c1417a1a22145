//! Imports: a hand-written Matterport3D `.house` (no real one is public)
//! and AI2-THOR's `train_4.json` (tests/fixtures, Apache-2.0, see
//! ai2thor/LICENSE), against values computed by hand / by Python from the
//! same JSON.

use landmarks::file::{Landmarks, Source};
use landmarks::import::{ai2thor, house};
use std::path::Path;

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Rotate v by quaternion [x, y, z, w].
fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let (u, w) = ([q[0], q[1], q[2]], q[3]);
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    [0, 1, 2].map(|k| v[k] + w * t[k] + ut[k])
}

fn close(a: [f64; 3], b: [f64; 3]) -> bool {
    (0..3).all(|k| (a[k] - b[k]).abs() < 1e-3)
}

#[test]
fn hand_written_house() {
    let h = house::read(&fixture("hand.house")).unwrap();
    let types: Vec<&str> = h.rooms.iter().map(|r| r.room_type.as_str()).collect();
    assert_eq!(types, ["bathroom", "hallway", "bedroom", "unknown"]);
    // House (x, y, z) → scene (x, z, −y).
    let bath = &h.rooms[0];
    assert_eq!(bath.center, [1.0, 0.0, -1.0]);
    assert_eq!(
        bath.polygon,
        vec![[0.0, 0.0], [2.0, 0.0], [2.0, -2.0], [0.0, -2.0]]
    );
    assert_eq!(bath.area_m2, 4.0);
    assert_eq!(bath.source, Source::Import);
    assert_eq!(bath.objects, vec![0]);
    // The L-shaped bedroom: 6 × 3.5 minus the 2 × 0.5 notch under it.
    let bed = &h.rooms[2];
    assert_eq!(bed.area_m2, 6.0 * 3.5 - 2.0 * 0.5);
    assert_eq!(bed.polygon.len(), 6);
    assert_eq!(bed.objects, vec![1]);
    assert_eq!(h.object_count, 3);
    let objects = h.objects["objects"].as_array().unwrap();
    assert_eq!(objects[0]["category"], "toilet");
    assert_eq!(objects[0]["mpcat40"], 18);
    let c: Vec<f64> = objects[0]["obb"]["center"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(c, vec![0.4, 0.4, -0.5]);
    // The bed's box: a0 = house +y → scene −z, a1 = house −x → scene −x,
    // a2 = a0 × a1 = house +z → scene +y.
    let q: Vec<f64> = objects[1]["obb"]["rotation_xyzw"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let q = [q[0], q[1], q[2], q[3]];
    assert!(close(rotate(q, [1.0, 0.0, 0.0]), [0.0, 0.0, -1.0]));
    assert!(close(rotate(q, [0.0, 1.0, 0.0]), [-1.0, 0.0, 0.0]));
    assert!(close(rotate(q, [0.0, 0.0, 1.0]), [0.0, 1.0, 0.0]));
    assert_eq!(objects[2]["room"], -1);
}

#[test]
fn house_errors_name_the_line() {
    let text = std::fs::read_to_string(fixture("hand.house")).unwrap();
    let cases = [
        (
            text.replace("R 1 0 0 0 h", "R 1 0 0 0 q"),
            "line 5: unknown region label `q`",
        ),
        (
            text.replace("O 1 2 1 ", "O 1 2 7 "),
            "which no `C` line defines",
        ),
        (
            text.replace("O 1 2 1 ", "O 1 9 1 "),
            "region 9, which no `R` line defines",
        ),
        (
            text.replace("V 5 1 -  6 0 0", "V 5 1 -  six 0 0"),
            "line 19: field 5 `six` is not a number",
        ),
        (
            text.replace("ASCII 1.1", "ASCII 2.0"),
            "line 1: expected the header `ASCII 1.1`",
        ),
        (
            text.replace(
                "R 2 0 0 0 b  4 3.5 1.3  0 1.5 0 6 5 2.6  2.6  0 0 0 0",
                "R 2 0 0 0 b 4",
            ),
            "line 6: `R` line has 7 fields, needs 15",
        ),
        (text.replace("C 0 1", "X 0 1"), "unknown line type `X`"),
        (String::new(), "empty file"),
        // Found by the `house` fuzz target: a V line one field short of its point.
        (
            text.replace("V 5 1 -  6 0 0  0 0 1  0 0 0", "V 5 1 -  6 0"),
            "line 19: `V` line has 6 fields, needs 7",
        ),
    ];
    for (t, want) in cases {
        let e = house::parse(&t)
            .err()
            .unwrap_or_else(|| panic!("accepted; wanted {want}"));
        assert!(e.contains(want), "{e} (wanted {want})");
    }
    let e = house::read(Path::new("/nonexistent/x.house"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("/nonexistent/x.house"), "{e}");
}

#[test]
fn ai2thor_train_4() {
    let h = ai2thor::read(&fixture("ai2thor/train_4.json")).unwrap();
    let types: Vec<&str> = h.rooms.iter().map(|r| r.room_type.as_str()).collect();
    assert_eq!(types, ["bedroom", "bathroom", "kitchen", "living room"]);
    // Shoelace areas of the fixture's floorPolygon, computed in Python.
    let want = [39.599751, 13.202714, 26.407526, 35.200245];
    for (r, a) in h.rooms.iter().zip(want) {
        assert!((r.area_m2 - a).abs() < 1e-3, "{} vs {a}", r.area_m2);
        assert!(
            landmarks::file::contains(&r.polygon, [r.center[0], r.center[2]]),
            "centre inside room {}",
            r.id
        );
    }
    // 97 objects with their children (Python walk of `children`).
    assert_eq!(h.object_count, 97);
    let objects = h.objects["objects"].as_array().unwrap();
    let bed = objects
        .iter()
        .find(|o| o["ai2thor_id"] == "Bed|4|0|0")
        .unwrap();
    assert_eq!(bed["category"], "bed");
    // Unity (x, y, z) → scene (x, y, −z); room|4 (index 0) holds it.
    assert_eq!(bed["obb"]["center"][2].as_f64().unwrap(), -5.062);
    assert_eq!(bed["room"], 0);
}

#[test]
fn ai2thor_errors() {
    let text = std::fs::read_to_string(fixture("ai2thor/train_4.json")).unwrap();
    for (t, want) in [
        (
            text.replacen("\"Bedroom\"", "\"Spaceship\"", 1),
            "unknown room type `Spaceship`",
        ),
        ("{}".to_string(), "no `rooms` list"),
        ("[1,".to_string(), "not JSON"),
    ] {
        let e = ai2thor::parse(&t).err().unwrap();
        assert!(e.contains(want), "{e}");
    }
}

#[test]
fn import_cli_writes_a_scene_folder_and_edits_work() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("house");
    let bin = env!("CARGO_BIN_EXE_mklandmarks");
    let run = |args: &[&str]| std::process::Command::new(bin).args(args).output().unwrap();
    let o = run(&[
        "import-house",
        fixture("hand.house").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let l = Landmarks::read(&out.join("landmarks.json")).unwrap();
    assert_eq!(l.rooms.len(), 4);
    assert!(out.join("objects.json").exists());
    let scene = out.to_str().unwrap();
    assert!(run(&["set", scene, "--room", "3", "--type", "closet"])
        .status
        .success());
    assert!(run(&["move", scene, "--room", "0", "--to", "1.2,0,-0.8"])
        .status
        .success());
    assert!(
        run(&["add", scene, "--type", "toilet", "--at", "6.5,0,-0.5"])
            .status
            .success()
    );
    assert!(run(&["remove", scene, "--room", "1"]).status.success());
    let l = Landmarks::read(&out.join("landmarks.json")).unwrap();
    let ids: Vec<(u32, &str)> = l
        .rooms
        .iter()
        .map(|r| (r.id, r.room_type.as_str()))
        .collect();
    assert_eq!(
        ids,
        [
            (0, "bathroom"),
            (2, "bedroom"),
            (3, "closet"),
            (4, "toilet")
        ]
    );
    assert_eq!(l.rooms[0].center, [1.2, 0.0, -0.8]);
    assert_eq!(l.removed.len(), 1);
    // Bad edits: clear message, non-zero exit, file untouched.
    let before = std::fs::read(out.join("landmarks.json")).unwrap();
    for (args, want) in [
        (
            vec!["set", scene, "--room", "42", "--type", "kitchen"],
            "no room 42",
        ),
        (
            vec!["set", scene, "--room", "0", "--type", "spaceship"],
            "unknown room type `spaceship`",
        ),
        (
            vec!["move", scene, "--room", "0", "--to", "1,2"],
            "expected x,y,z",
        ),
        (
            vec!["remove", dir.path().to_str().unwrap(), "--room", "0"],
            "no landmarks yet",
        ),
    ] {
        let o = run(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(want), "{args:?}: {err}");
    }
    assert_eq!(std::fs::read(out.join("landmarks.json")).unwrap(), before);
}
