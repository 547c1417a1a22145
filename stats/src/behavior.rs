//! BEHAVIOR-1K's room/object lists (`combined_room_object_list.json` from
//! the `bddl` package: per scene, per room instance such as `bathroom_0`,
//! the count of every object model such as `toilet-abcdef`) as typed rooms
//! of the statistic: room types mapped onto Matterport3D's region names,
//! object categories onto the 21 ObjectNav ones, by the tables below. What
//! a table does not map is counted apart, by name, never guessed.
//!
//! Two rules read the room's content, where Matterport3D's region
//! definitions (its README's labelling guide) cut differently from
//! BEHAVIOR's names: a `toilet` is "a small room with ONLY a toilet"
//! (a BEHAVIOR `bathroom` with toilets but no sink, bathtub or shower), and a
//! `laundry room` is where "people do laundry" (a BEHAVIOR utility or
//! storage room with a washer or a clothes dryer). Its `tv room` "must have
//! theater-style seating", so BEHAVIOR's `television_room` (a sofa and a
//! wall TV) is a `family room`. And BEHAVIOR's `shower_stall` model is also
//! the cubicle around each toilet of a public restroom (there, as many
//! stalls as toilets), so it counts as a shower only in a room with at
//! most one toilet.

use scene::vocab;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// BEHAVIOR room type → Matterport3D region (None: counted apart).
/// Rooms of public buildings Matterport3D has no word for (labs, shops, an
/// infirmary) are its catch-all `other room`.
pub const ROOM_TYPES: &[(&str, Option<&str>)] = &[
    ("bar", Some("bar")),
    ("bathroom", Some("bathroom")), // or `toilet`, by content (above)
    ("bedroom", Some("bedroom")),
    ("biology_lab", Some("other room")),
    ("break_room", Some("lounge")),
    ("chemistry_lab", Some("other room")),
    ("childs_room", Some("bedroom")),
    ("classroom", Some("classroom")),
    ("closet", Some("closet")),
    ("computer_lab", Some("other room")),
    ("conference_hall", Some("meeting room")),
    ("copy_room", Some("utility room")),
    ("corridor", Some("hallway")),
    ("dining_room", Some("dining room")),
    ("empty_room", None),
    ("entryway", Some("entryway")),
    ("exercise_room", Some("workout room")),
    ("garage", Some("garage")),
    ("garden", Some("outdoor")),
    ("grocery_store", Some("other room")),
    ("gym", Some("workout room")),
    ("hammam", Some("spa")),
    ("infirmary", Some("other room")),
    ("kitchen", Some("kitchen")),
    ("living_room", Some("living room")),
    ("lobby", Some("entryway")),
    ("locker_room", Some("workout room")),
    ("meeting_room", Some("meeting room")),
    ("pantry_room", Some("kitchen")),
    ("phone_room", Some("office")),
    ("playroom", Some("rec room")),
    ("private_office", Some("office")),
    ("sauna", Some("spa")),
    ("shared_office", Some("office")),
    ("spa", Some("spa")),
    ("staircase", Some("stairs")),
    ("storage_room", Some("utility room")), // or `laundry room`, by content
    ("television_room", Some("family room")),
    ("utility_room", Some("utility room")), // or `laundry room`, by content
];

/// BEHAVIOR object category (a model's name before its `-id`) → ObjectNav
/// category, after mpcat40's grouping (armchairs are chairs, pillows
/// cushions, nightstands chests of drawers, computer monitors tv_monitor,
/// urinals toilets, benches and ottomans seating). `shower_stall` is
/// decided per room (module note).
pub const CATEGORIES: &[(&str, &str)] = &[
    ("armchair", "chair"),
    ("bathtub", "bathtub"),
    ("bed", "bed"),
    ("bench", "seating"),
    ("bench_press_machine", "gym_equipment"),
    ("bottom_cabinet", "cabinet"),
    ("bottom_cabinet_no_top", "cabinet"),
    ("breakfast_table", "table"),
    ("cedar_chest", "chest_of_drawers"),
    ("coffee_table", "table"),
    ("commercial_kitchen_sink", "sink"),
    ("commercial_kitchen_table", "table"),
    ("conference_table", "table"),
    ("console_table", "table"),
    ("countertop", "counter"),
    ("crib", "bed"),
    ("desk", "table"),
    ("drop_in_sink", "sink"),
    ("eames_chair", "chair"),
    ("elliptical_machine", "gym_equipment"),
    ("exercise_bike", "gym_equipment"),
    ("flat_bench", "gym_equipment"),
    ("free_weight", "gym_equipment"),
    ("free_weight_rack", "gym_equipment"),
    ("furniture_sink", "sink"),
    ("garden_chair", "chair"),
    ("garden_coffee_table", "table"),
    ("gas_fireplace", "fireplace"),
    ("hand_towel", "towel"),
    ("hat", "clothes"),
    ("hanging_plant", "plant"),
    ("lab_table", "table"),
    ("metal_bottom_cabinet", "cabinet"),
    ("monitor", "tv_monitor"),
    ("multi_station_furniture_sink", "sink"),
    ("multi_station_tabletop_sink", "sink"),
    ("multi_station_wall_mounted_sink", "sink"),
    ("music_stool", "stool"),
    ("nightstand", "chest_of_drawers"),
    ("ottoman", "seating"),
    ("painting", "picture"),
    ("parallel_bars", "gym_equipment"),
    ("pedestal_sink", "sink"),
    ("pedestal_table", "table"),
    ("picture", "picture"),
    ("pillow", "cushion"),
    ("pommel_horse", "gym_equipment"),
    ("portrait", "picture"),
    ("pot_plant", "plant"),
    ("rocking_chair", "chair"),
    ("shower", "shower"),
    ("showerhead", "shower"),
    ("sofa", "sofa"),
    ("standing_tv", "tv_monitor"),
    ("straight_chair", "chair"),
    ("swivel_chair", "chair"),
    ("tabletop_sink", "sink"),
    ("taboret", "stool"),
    ("toilet", "toilet"),
    ("top_cabinet", "cabinet"),
    ("treadmill", "gym_equipment"),
    ("urinal", "toilet"),
    ("wall_mounted_sink", "sink"),
    ("wall_mounted_tv", "tv_monitor"),
    ("wardrobe", "cabinet"),
    ("weight_bar", "gym_equipment"),
    ("wood_fireplace", "fireplace"),
];

const SHOWER_STALL: &str = "shower_stall";
/// What makes a utility or storage room a laundry room.
const LAUNDRY_MACHINES: &[&str] = &["washer", "clothes_dryer"];

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct BehaviorError {
    pub path: PathBuf,
    pub message: String,
}

/// The rooms of a BEHAVIOR list, mapped.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RoomList {
    pub scenes: usize,
    /// (Matterport3D region, ObjectNav categories of its objects, one
    /// entry per instance).
    pub rooms: Vec<(String, Vec<String>)>,
    /// Rooms of types the table leaves out, by BEHAVIOR type.
    pub unmapped_rooms: BTreeMap<String, usize>,
    /// Instances (in mapped rooms) of categories outside the 21, by
    /// BEHAVIOR category.
    pub other_objects: BTreeMap<String, usize>,
}

pub fn read(path: &Path) -> Result<RoomList, BehaviorError> {
    let err = |message: String| BehaviorError {
        path: path.to_owned(),
        message,
    };
    let bytes = std::fs::read(path).map_err(|e| err(format!("cannot read: {e}")))?;
    parse(&bytes).map_err(err)
}

/// `bathroom_0` → `bathroom`; a name without an instance number is taken
/// whole.
fn room_type_of(instance: &str) -> &str {
    match instance.rsplit_once('_') {
        Some((t, n)) if !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) => t,
        _ => instance,
    }
}

/// `toilet-abcdef` → `toilet`: the model id follows the last `-` (a
/// category may hold one itself).
fn category_of(model: &str) -> &str {
    model.rsplit_once('-').map_or(model, |(c, _)| c)
}

pub fn parse(bytes: &[u8]) -> Result<RoomList, String> {
    let v: Value = serde_json::from_slice(bytes).map_err(|e| format!("not JSON: {e}"))?;
    let scenes = v
        .get("scenes")
        .and_then(Value::as_object)
        .ok_or("no `scenes` object: not a BEHAVIOR room/object list")?;
    if scenes.is_empty() {
        return Err("`scenes` is empty".into());
    }
    let mut out = RoomList {
        scenes: scenes.len(),
        ..Default::default()
    };
    for (scene, rooms) in scenes {
        let rooms = rooms
            .as_object()
            .ok_or(format!("scenes.{scene}: not an object of rooms"))?;
        for (instance, models) in rooms {
            let models = models.as_object().ok_or(format!(
                "scenes.{scene}.{instance}: not an object of model counts"
            ))?;
            let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
            for (model, n) in models {
                let n = n.as_u64().filter(|&n| n <= 1_000_000).ok_or(format!(
                    "scenes.{scene}.{instance}.{model}: count must be a whole number ≤ 1000000"
                ))?;
                *counts.entry(category_of(model)).or_default() += n as usize;
            }
            let kind = room_type_of(instance);
            // A type the table does not know (a newer list) is counted
            // apart like the ones it leaves out.
            let mapped = ROOM_TYPES.iter().find(|(k, _)| *k == kind);
            let Some(region) = mapped.and_then(|(_, m)| *m) else {
                *out.unmapped_rooms.entry(kind.to_string()).or_default() += 1;
                continue;
            };
            let toilets = counts.get("toilet").copied().unwrap_or(0);
            let mut inside = Vec::new();
            for (&cat, &n) in &counts {
                let objectnav = match CATEGORIES.iter().find(|(b, _)| *b == cat) {
                    Some((_, c)) => Some(*c),
                    None if cat == SHOWER_STALL && toilets <= 1 => Some("shower"),
                    None => None,
                };
                match objectnav {
                    Some(c) => inside.extend(std::iter::repeat_n(c.to_string(), n)),
                    None => *out.other_objects.entry(cat.to_string()).or_default() += n,
                }
            }
            inside.sort();
            // Of the bathroom fixtures, only toilets.
            let only_toilets = !inside
                .iter()
                .any(|c| c == "sink" || c == "bathtub" || c == "shower");
            let region = match region {
                "bathroom" if toilets > 0 && only_toilets => "toilet",
                "utility room" if LAUNDRY_MACHINES.iter().any(|m| counts.contains_key(m)) => {
                    "laundry room"
                }
                r => r,
            };
            debug_assert!(vocab::normalise(region) == Some(region));
            out.rooms.push((region.to_string(), inside));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_name_the_vocabulary() {
        for (b, m) in ROOM_TYPES {
            if let Some(m) = m {
                assert_eq!(vocab::normalise(m), Some(*m), "{b} → {m}");
            }
        }
        let cats: Vec<&str> = vocab::OBJECTNAV_CATEGORIES
            .iter()
            .map(|(c, _)| *c)
            .collect();
        for (b, c) in CATEGORIES {
            assert!(cats.contains(c), "{b} → {c}");
        }
    }

    #[test]
    fn rooms_by_hand() {
        let text = br#"{"scenes": {"s": {
            "bathroom_0": {"toilet-a": 1, "bathtub-b": 1, "pedestal_sink-c": 2, "mirror-d": 1},
            "bathroom_1": {"toilet-a": 5, "shower_stall-x": 5, "urinal-u": 2, "tabletop_sink-t": 3},
            "bathroom_2": {"toilet-a": 1, "shower_stall-x": 1},
            "bathroom_3": {"toilet-a": 1},
            "utility_room_0": {"washer-w": 1, "bottom_cabinet-c": 1},
            "storage_room_0": {},
            "private_office_3": {"desk-a": 1, "swivel_chair-b": 2, "monitor-m": 1},
            "empty_room_0": {"door-a": 1}
        }}}"#;
        let l = parse(text).unwrap();
        assert_eq!(l.scenes, 1);
        let v = |x: &[&str]| x.iter().map(|c| c.to_string()).collect::<Vec<_>>();
        let mut got = l.rooms.clone();
        got.sort();
        let mut want = vec![
            (
                "bathroom".to_string(),
                v(&["bathtub", "sink", "sink", "toilet"]),
            ),
            // Five stalls around five toilets are no showers; with sinks, a
            // bathroom still (Matterport3D's `toilet` has only a toilet).
            (
                "bathroom".into(),
                v(&[
                    "sink", "sink", "sink", "toilet", "toilet", "toilet", "toilet", "toilet",
                    "toilet", "toilet",
                ]),
            ),
            ("bathroom".into(), v(&["shower", "toilet"])),
            ("toilet".into(), v(&["toilet"])),
            ("laundry room".into(), v(&["cabinet"])),
            ("utility room".into(), v(&[])),
            (
                "office".into(),
                v(&["chair", "chair", "table", "tv_monitor"]),
            ),
        ];
        want.sort();
        assert_eq!(got, want);
        assert_eq!(l.unmapped_rooms.get("empty_room"), Some(&1));
        assert_eq!(l.other_objects.get("mirror"), Some(&1));
        assert_eq!(l.other_objects.get("shower_stall"), Some(&5));
        assert!(
            !l.other_objects.contains_key("door"),
            "unmapped rooms' objects are not counted"
        );
    }

    #[test]
    fn bad_lists_are_named_and_unknown_types_counted_apart() {
        assert!(parse(b"[1]").unwrap_err().contains("no `scenes`"));
        assert!(parse(br#"{"scenes": {}}"#).unwrap_err().contains("empty"));
        let l = parse(br#"{"scenes": {"s": {"spaceship_0": {"bed-a": 1}}}}"#).unwrap();
        assert_eq!(l.unmapped_rooms.get("spaceship"), Some(&1));
        assert!(l.rooms.is_empty());
        let e = parse(br#"{"scenes": {"s": {"bedroom_0": {"bed-a": -1}}}}"#).unwrap_err();
        assert!(e.contains("bed-a"), "{e}");
        assert!(parse(b"\xff").unwrap_err().contains("not JSON"));
    }
}
