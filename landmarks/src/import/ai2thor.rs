//! AI2-THOR / ProcTHOR house JSON: `rooms[]` (`id`, `roomType`,
//! `floorPolygon`) and `objects[]` with their `children` (`id` like
//! `Bed|4|0|0`, `position`, `rotation` in degrees). Unity's frame is
//! left-handed Y-up; the scene frame is right-handed, so z flips (as glTF
//! exporters from Unity do): Unity (x, y, z) → scene (x, y, −z), and a turn
//! of θ about +y becomes −θ. Box sizes are not in house files (they live
//! in AI2-THOR's asset database), so objects carry centre and rotation only.

use super::{ccw_from_above, inside_centre, read_text, ImportError, Imported};
use crate::auto::round_mm;
use crate::file::{LevelInfo, Room, Source};
use scene::vocab;
use serde_json::{json, Value};
use std::path::Path;

pub fn read(path: &Path) -> Result<Imported, ImportError> {
    let text = read_text(path)?;
    parse(&text).map_err(|message| ImportError {
        path: path.to_owned(),
        message,
    })
}

/// AI2-THOR object types → ObjectNav categories (the 21 of HM3D/MP3D);
/// other types keep their own name in lower case.
fn objectnav_category(kind: &str) -> String {
    match kind {
        "Chair" | "ArmChair" | "OfficeChair" => "chair",
        "DiningTable" | "CoffeeTable" | "SideTable" | "Desk" => "table",
        "Painting" | "Poster" => "picture",
        "Cabinet" => "cabinet",
        "Pillow" => "cushion",
        "Sofa" => "sofa",
        "Bed" => "bed",
        "Dresser" => "chest_of_drawers",
        "HousePlant" => "plant",
        "Sink" | "SinkBasin" => "sink",
        "Toilet" => "toilet",
        "Stool" => "stool",
        "Towel" | "HandTowel" => "towel",
        "Television" => "tv_monitor",
        "ShowerHead" | "ShowerDoor" | "ShowerCurtain" => "shower",
        "Bathtub" | "BathtubBasin" => "bathtub",
        "CounterTop" => "counter",
        "Ottoman" => "seating",
        _ => return kind.to_lowercase(),
    }
    .to_string()
}

fn xyz(v: &Value, what: &str) -> Result<[f64; 3], String> {
    let get = |k: &str| v[k].as_f64().filter(|x| x.is_finite());
    match (get("x"), get("y"), get("z")) {
        (Some(x), Some(y), Some(z)) => Ok([x, y, z]),
        _ => Err(format!("{what}: needs finite `x`, `y`, `z`")),
    }
}

pub fn parse(text: &str) -> Result<Imported, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let rooms_in = v["rooms"]
        .as_array()
        .ok_or("no `rooms` list: not an AI2-THOR house")?;
    let mut rooms = Vec::new();
    let mut names = Vec::new();
    for (k, r) in rooms_in.iter().enumerate() {
        let name = r["id"]
            .as_str()
            .map(str::to_string)
            .unwrap_or_else(|| format!("room {k}"));
        let kind = r["roomType"]
            .as_str()
            .ok_or(format!("rooms[{k}] ({name}): no `roomType`"))?;
        let room_type = vocab::normalise(kind)
            .ok_or(format!("rooms[{k}] ({name}): unknown room type `{kind}`"))?;
        let points = r["floorPolygon"]
            .as_array()
            .ok_or(format!("rooms[{k}] ({name}): no `floorPolygon`"))?;
        if points.len() < 3 {
            return Err(format!(
                "rooms[{k}] ({name}): floorPolygon has {} points, needs 3",
                points.len()
            ));
        }
        let mut floor_y = 0.0;
        let polygon = points
            .iter()
            .enumerate()
            .map(|(j, p)| {
                let q = xyz(p, &format!("rooms[{k}].floorPolygon[{j}]"))?;
                floor_y = q[1];
                Ok([q[0], -q[2]])
            })
            .collect::<Result<Vec<_>, String>>()?;
        let (polygon, area) = ccw_from_above(polygon);
        let c = inside_centre(&polygon);
        rooms.push(Room {
            id: k as u32,
            room_type: room_type.to_string(),
            center: [round_mm(c[0]), round_mm(floor_y), round_mm(c[1])],
            navigable_center: None,
            polygon: polygon.iter().map(|q| q.map(round_mm)).collect(),
            level: 0,
            area_m2: round_mm(area),
            source: Source::Import,
            navigable: None,
            objects: Vec::new(),
            type_probability: None,
        });
        names.push(name);
    }
    let mut flat = Vec::new();
    fn walk<'a>(list: &'a [Value], out: &mut Vec<&'a Value>) {
        for o in list {
            out.push(o);
            if let Some(children) = o["children"].as_array() {
                walk(children, out);
            }
        }
    }
    walk(
        v["objects"].as_array().map(Vec::as_slice).unwrap_or(&[]),
        &mut flat,
    );
    let mut objects = Vec::new();
    for (k, o) in flat.iter().enumerate() {
        let thor_id = o["id"].as_str().ok_or(format!("object {k}: no `id`"))?;
        let kind = thor_id.split('|').next().unwrap_or(thor_id);
        let p = xyz(&o["position"], &format!("object `{thor_id}` position"))?;
        let yaw_deg = o["rotation"]["y"].as_f64().unwrap_or(0.0);
        let center = [p[0], p[1], -p[2]];
        let room = rooms
            .iter_mut()
            .find(|r| crate::file::contains(&r.polygon, [center[0], center[2]]));
        let room_id = room.map(|r| {
            r.objects.push(k as u32);
            r.id as i64
        });
        let half = (-yaw_deg).to_radians() / 2.0;
        objects.push(json!({
            "id": k,
            "category": objectnav_category(kind),
            "ai2thor_id": thor_id,
            "room": room_id.unwrap_or(-1),
            "obb": {
                "center": center.map(round_mm),
                "rotation_xyzw": [0.0, round_mm(half.sin() * 1000.0) / 1000.0, 0.0, round_mm(half.cos() * 1000.0) / 1000.0],
            },
        }));
    }
    let object_count = objects.len();
    Ok(Imported {
        rooms,
        levels: vec![LevelInfo {
            index: 0,
            height: 0.0,
            navigable_m2: 0.0,
            islands_m2: vec![],
        }],
        objects: json!({"frame": "scene, Y-up, metres", "objects": objects, "room_names": names}),
        object_count,
        made_with: json!({"import": "ai2thor", "tool": concat!("mklandmarks ", env!("CARGO_PKG_VERSION"))}),
    })
}
