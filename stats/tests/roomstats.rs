//! `roomstats` against counts made by hand (two small scene folders) and
//! by an independent Python count over AI2-THOR's houses
//! (landmarks/tests/fixtures/ai2thor, Apache-2.0): point-in-polygon of
//! every object (children included) in the rooms' floor polygons.

use landmarks::file::{Landmarks, Room, Source};
use std::path::{Path, PathBuf};
use std::process::Command;

fn room(id: u32, t: &str, objects: &[u32]) -> Room {
    Room {
        id,
        room_type: t.into(),
        center: [0.0; 3],
        navigable_center: None,
        polygon: vec![],
        level: 0,
        area_m2: 10.0,
        source: Source::Manual,
        navigable: None,
        objects: objects.to_vec(),
        type_probability: None,
    }
}

fn folder(dir: &Path, name: &str, rooms: Vec<Room>, objects: &[(u32, &str)]) -> PathBuf {
    let f = dir.join(name);
    std::fs::create_dir_all(&f).unwrap();
    let l = Landmarks {
        rooms,
        ..Default::default()
    };
    l.write(&f.join("landmarks.json")).unwrap();
    let objs: Vec<_> = objects
        .iter()
        .map(|(id, c)| serde_json::json!({"id": id, "category": c, "obb": {"center": [0.0, 0.0, 0.0]}}))
        .collect();
    scene::output::write_json(
        &f.join("objects.json"),
        &serde_json::json!({"objects": objs}),
    )
    .unwrap();
    f
}

fn two_scenes(dir: &Path) -> Vec<PathBuf> {
    vec![
        folder(
            dir,
            "a",
            vec![room(0, "bathroom", &[1, 2]), room(1, "bedroom", &[3, 4, 5])],
            &[
                (1, "toilet"),
                (2, "sink"),
                (3, "bed"),
                (4, "chair"),
                (5, "chair"),
            ],
        ),
        folder(
            dir,
            "b",
            vec![
                room(0, "bathroom", &[1, 2, 9]),
                room(1, "kitchen", &[3, 4]),
                room(2, "unknown", &[5]),
            ],
            &[
                (1, "sink"),
                (2, "towel"),
                (3, "sink"),
                (4, "oven"),
                (5, "chair"),
            ],
        ),
    ]
}

#[test]
fn counts_and_probabilities_by_hand() {
    let dir = tempfile::tempdir().unwrap();
    let c = stats::collect(&two_scenes(dir.path()), &[], 1.0).unwrap();
    let s = &c.stats;
    let t = |name: &str| s.room_types.iter().position(|x| x == name).unwrap();
    let k = |name: &str| s.categories.iter().position(|x| x == name).unwrap();
    assert_eq!(s.categories.len(), 21);
    assert_eq!(s.counts[t("bathroom")][k("sink")], 2.0);
    assert_eq!(s.counts[t("bathroom")][k("toilet")], 1.0);
    assert_eq!(s.counts[t("bedroom")][k("chair")], 2.0);
    assert_eq!(
        s.presence[t("bedroom")][k("chair")],
        1.0,
        "one bedroom holds the two chairs"
    );
    assert_eq!(s.rooms[t("bathroom")], 2.0);
    // Bathrooms hold 4 instances of the 21: P(sink | bathroom) = (2+1)/(4+21).
    assert!((s.p_category_given_room[t("bathroom")][k("sink")] - 3.0 / 25.0).abs() < 1e-12);
    // Sinks: 2 in bathrooms, 1 in a kitchen, over 30 room types:
    // P(bathroom | sink) = (2+1)/(3+30).
    assert_eq!(s.room_types.len(), 30);
    assert!((s.p_room_given_category[t("bathroom")][k("sink")] - 3.0 / 33.0).abs() < 1e-12);
    // Kept apart: the unknown room's chair, the oven, the missing id 9.
    assert_eq!(c.unknown_rooms, 1);
    assert_eq!(c.unknown_counts[k("chair")], 1.0);
    assert_eq!(c.other_categories.get("oven"), Some(&1));
    assert_eq!(c.per_scene[1].missing_objects, 1);
    // α = 0: plain frequencies.
    let c0 = stats::collect(&two_scenes(dir.path()), &[], 0.0).unwrap();
    assert!((c0.stats.p_category_given_room[t("bathroom")][k("sink")] - 0.5).abs() < 1e-12);
}

#[test]
fn ai2thor_houses_match_an_independent_count() {
    let dir = tempfile::tempdir().unwrap();
    let fixtures =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../landmarks/tests/fixtures/ai2thor");
    let mut scenes = Vec::new();
    for name in ["1310", "143", "746", "house_3703", "train_4"] {
        let out = dir.path().join(name);
        // What `mklandmarks import-ai2thor` writes.
        let imported =
            landmarks::import::ai2thor::read(&fixtures.join(format!("{name}.json"))).unwrap();
        std::fs::create_dir_all(&out).unwrap();
        scene::output::write_json(&out.join("objects.json"), &imported.objects).unwrap();
        let l = Landmarks {
            rooms: imported.rooms,
            levels: imported.levels,
            ..Default::default()
        };
        l.write(&out.join("landmarks.json")).unwrap();
        scenes.push(out);
    }
    let c = stats::collect(&scenes, &[], 1.0).unwrap();
    let s = &c.stats;
    let n = |t: &str, k: &str| {
        s.counts[s.room_types.iter().position(|x| x == t).unwrap()]
            [s.categories.iter().position(|x| x == k).unwrap()]
    };
    // Python over the same JSON (Chair + ArmChair + OfficeChair → chair,
    // Television → tv_monitor, Pillow → cushion, HousePlant → plant,
    // Painting + Poster → picture).
    assert_eq!(n("kitchen", "chair"), 1.0);
    assert_eq!(n("living room", "chair"), 7.0);
    assert_eq!(n("bedroom", "chair"), 4.0);
    assert_eq!(n("living room", "tv_monitor"), 2.0);
    assert_eq!(n("bedroom", "tv_monitor"), 1.0);
    assert_eq!(n("bedroom", "bed"), 1.0);
    assert_eq!(n("bathroom", "toilet"), 1.0);
    assert_eq!(n("living room", "sofa"), 1.0);
    assert_eq!(n("kitchen", "plant"), 2.0);
    assert_eq!(n("kitchen", "picture"), 6.0);
    assert_eq!(n("living room", "picture"), 5.0);
    let rooms = |t: &str| s.rooms[s.room_types.iter().position(|x| x == t).unwrap()];
    assert_eq!(
        (
            rooms("bedroom"),
            rooms("bathroom"),
            rooms("kitchen"),
            rooms("living room")
        ),
        (4.0, 4.0, 5.0, 5.0)
    );
    assert_eq!(s.scenes, 5);
}

#[test]
fn behavior_lists_match_an_independent_count() {
    let list =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/behavior/combined_room_object_list.json");
    let c = stats::collect(&[], &[list], 1.0).unwrap();
    let s = &c.stats;
    let t = |x: &str| s.room_types.iter().position(|y| y == x).unwrap();
    let n = |x: &str, k: &str| s.counts[t(x)][s.categories.iter().position(|y| y == k).unwrap()];
    // Python's json over the same file, with the rules as docs/roomstats.md
    // states them: 374 rooms of 51 scenes, 6 of them `empty_room`.
    assert_eq!(s.scenes, 51);
    assert_eq!(s.rooms.iter().sum::<f64>(), 368.0);
    assert_eq!(c.unmapped_room_types.get("empty_room"), Some(&6));
    assert_eq!(s.rooms[t("bathroom")], 57.0);
    assert_eq!(s.rooms[t("toilet")], 0.0);
    assert_eq!(s.rooms[t("laundry room")], 8.0);
    assert_eq!(s.rooms[t("utility room")], 34.0);
    assert_eq!(
        s.rooms[t("bedroom")],
        34.0,
        "26 bedrooms and 8 children's rooms"
    );
    assert_eq!(n("bathroom", "sink"), 115.0);
    assert_eq!(n("bathroom", "toilet"), 213.0, "145 toilets and 68 urinals");
    assert_eq!(
        n("bathroom", "shower"),
        26.0,
        "stalls around toilets are no showers"
    );
    assert_eq!(n("living room", "chair"), 42.0);
    assert_eq!(n("living room", "cushion"), 28.0);
    assert_eq!(n("dining room", "chair"), 282.0);
    assert_eq!(n("laundry room", "sink"), 6.0);
    assert_eq!(c.other_categories.get("apple"), Some(&1742));
}

#[test]
fn cli_writes_json_png_csv_and_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let scenes = two_scenes(dir.path());
    let out = dir.path().join("room_stats.json");
    let bin = env!("CARGO_BIN_EXE_roomstats");
    let o = Command::new(bin)
        .args([
            scenes[0].to_str().unwrap(),
            scenes[1].to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let back = scene::room_stats::RoomStats::parse(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(back.scenes, 2);
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    assert_eq!(v["mpcat40"][0], 3);
    // Both bathrooms hold a sink; one of two holds a toilet.
    let t = back
        .room_types
        .iter()
        .position(|x| x == "bathroom")
        .unwrap();
    assert_eq!(
        v["presence_share"][t][back.categories.iter().position(|x| x == "sink").unwrap()],
        1.0
    );
    assert_eq!(
        v["presence_share"][t][back.categories.iter().position(|x| x == "toilet").unwrap()],
        0.5
    );
    let png = image::open(out.with_extension("png")).unwrap();
    assert!(png.width() > 600);
    let csv = std::fs::read_to_string(out.with_extension("csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 30 * 21);
    assert!(
        csv.contains("bathroom,sink,2,2,0.120000,0.090909"),
        "{}",
        &csv[..400]
    );
    // Same input, same bytes.
    let first = std::fs::read(&out).unwrap();
    assert!(Command::new(bin)
        .args([
            scenes[0].to_str().unwrap(),
            scenes[1].to_str().unwrap(),
            "--out",
            out.to_str().unwrap()
        ])
        .status()
        .unwrap()
        .success());
    assert_eq!(std::fs::read(&out).unwrap(), first);

    let fail = |args: &[&str], want: &str| {
        let o = Command::new(bin).args(args).output().unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && e.contains(want), "{args:?}: {e}");
    };
    let bare = dir.path().join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    let other = dir.path().join("other.json");
    fail(
        &[bare.to_str().unwrap(), "--out", other.to_str().unwrap()],
        "landmarks.json: no landmarks",
    );
    fail(
        &[
            scenes[0].to_str().unwrap(),
            "--out",
            dir.path().join("x.txt").to_str().unwrap(),
        ],
        "must name a .json file",
    );
    fail(
        &[
            scenes[0].to_str().unwrap(),
            "--out",
            other.to_str().unwrap(),
            "--alpha=-1",
        ],
        "alpha must be",
    );
    let empty = folder(dir.path(), "empty", vec![room(0, "bedroom", &[])], &[]);
    fail(
        &[empty.to_str().unwrap(), "--out", other.to_str().unwrap()],
        "an empty statistic is no statistic",
    );
    assert!(!other.exists());
}
