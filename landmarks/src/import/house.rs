//! Matterport3D `house_segmentations/*.house` (ASCII 1.1): regions (`R`,
//! outlines from their first surface's `S` + `V` lines), levels (`L`),
//! categories (`C`) and objects (`O`). The file is Z-up: house (x, y, z) →
//! scene (x, z, −y).
//!
//! Lines (Matterport's `data_organization.md`):
//! `L level_index #regions label px py pz xlo ylo zlo xhi yhi zhi …`,
//! `R region_index level_index 0 0 label px py pz xlo ylo zlo xhi yhi zhi height …`,
//! `S surface_index region_index 0 label px py pz nx ny nz …`,
//! `V vertex_index surface_index label px py pz nx ny nz …`,
//! `C category_index mapping_index mapping_name mpcat40_index mpcat40_name …`,
//! `O object_index region_index category_index px py pz a0x a0y a0z a1x a1y a1z r0 r1 r2 …`;
//! `H`, `P`, `I`, `E` lines are read past.

use super::{ccw_from_above, inside_centre, quaternion, read_text, ImportError, Imported};
use crate::auto::round_mm;
use crate::file::{LevelInfo, Room, Source};
use scene::vocab;
use serde_json::json;
use std::collections::BTreeMap;
use std::path::Path;

pub fn read(path: &Path) -> Result<Imported, ImportError> {
    let text = read_text(path)?;
    parse(&text).map_err(|message| ImportError {
        path: path.to_owned(),
        message,
    })
}

fn house_to_scene(p: [f64; 3]) -> [f64; 3] {
    [p[0], p[2], -p[1]]
}

struct Line<'a> {
    number: usize,
    fields: Vec<&'a str>,
}

impl Line<'_> {
    fn need(&self, n: usize) -> Result<(), String> {
        if self.fields.len() < n {
            return Err(format!(
                "line {}: `{}` line has {} fields, needs {n}",
                self.number,
                self.fields[0],
                self.fields.len()
            ));
        }
        Ok(())
    }
    fn int(&self, k: usize) -> Result<usize, String> {
        self.fields[k].parse().map_err(|_| {
            format!(
                "line {}: field {} `{}` is not an index",
                self.number,
                k + 1,
                self.fields[k]
            )
        })
    }
    fn num(&self, k: usize) -> Result<f64, String> {
        self.fields[k]
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| {
                format!(
                    "line {}: field {} `{}` is not a number",
                    self.number,
                    k + 1,
                    self.fields[k]
                )
            })
    }
    fn point(&self, k: usize) -> Result<[f64; 3], String> {
        Ok([self.num(k)?, self.num(k + 1)?, self.num(k + 2)?])
    }
}

pub fn parse(text: &str) -> Result<Imported, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| Line {
            number: k + 1,
            fields: l.split_whitespace().collect(),
        })
        .filter(|l| !l.fields.is_empty());
    match lines.next() {
        Some(l) if l.fields == ["ASCII", "1.1"] => {}
        Some(l) => {
            return Err(format!(
                "line {}: expected the header `ASCII 1.1`, got `{}`",
                l.number,
                l.fields.join(" ")
            ))
        }
        None => return Err("empty file".into()),
    }
    struct Region {
        level: usize,
        label: char,
        position: [f64; 3],
        zlo: f64,
    }
    let mut levels: BTreeMap<usize, f64> = BTreeMap::new();
    let mut regions: BTreeMap<usize, Region> = BTreeMap::new();
    let mut first_surface: BTreeMap<usize, usize> = BTreeMap::new(); // region → surface
    let mut vertices: BTreeMap<usize, Vec<[f64; 3]>> = BTreeMap::new(); // surface → vertices
    let mut categories: BTreeMap<usize, (String, String, i64)> = BTreeMap::new();
    let mut objects = Vec::new();
    let mut saw_h = false;
    for l in lines {
        match l.fields[0] {
            "H" => saw_h = true,
            "L" => {
                l.need(13)?;
                // Floor height: the bottom of the level's box.
                levels.insert(l.int(1)?, l.num(9)?);
            }
            "R" => {
                l.need(15)?;
                let label = l.fields[5];
                let mut chars = label.chars();
                let (Some(c), None) = (chars.next(), chars.next()) else {
                    return Err(format!(
                        "line {}: region label `{label}` is not one character",
                        l.number
                    ));
                };
                if vocab::house_code(c).is_none() {
                    return Err(format!("line {}: unknown region label `{c}`", l.number));
                }
                let id = l.int(1)?;
                let r = Region {
                    level: l.int(2)?,
                    label: c,
                    position: l.point(6)?,
                    zlo: l.num(11)?,
                };
                if regions.insert(id, r).is_some() {
                    return Err(format!("line {}: region {id} defined twice", l.number));
                }
            }
            "S" => {
                l.need(10)?;
                let (s, r) = (l.int(1)?, l.int(2)?);
                first_surface.entry(r).or_insert(s);
            }
            "V" => {
                l.need(7)?;
                vertices.entry(l.int(2)?).or_default().push(l.point(4)?);
            }
            "C" => {
                l.need(6)?;
                let mpcat40: i64 = l.fields[4].parse().map_err(|_| {
                    format!(
                        "line {}: mpcat40 index `{}` is not a number",
                        l.number, l.fields[4]
                    )
                })?;
                categories.insert(
                    l.int(1)?,
                    (
                        l.fields[3].replace('#', " "),
                        l.fields[5].to_string(),
                        mpcat40,
                    ),
                );
            }
            "O" => {
                l.need(16)?;
                objects.push((
                    l.number,
                    l.int(1)?,
                    l.fields[2].parse::<i64>().map_err(|_| {
                        format!(
                            "line {}: region `{}` is not an index",
                            l.number, l.fields[2]
                        )
                    })?,
                    l.int(3)?,
                    l.point(4)?,
                    l.point(7)?,
                    l.point(10)?,
                    l.point(13)?,
                ));
            }
            "P" | "I" | "E" => {}
            other => return Err(format!("line {}: unknown line type `{other}`", l.number)),
        }
    }
    if !saw_h {
        return Err("no `H` (house) line: not a .house file".into());
    }
    if regions.is_empty() {
        return Err("no `R` (region) lines".into());
    }
    let mut rooms = Vec::new();
    for (&id, r) in &regions {
        let polygon: Vec<[f64; 2]> = first_surface
            .get(&id)
            .and_then(|s| vertices.get(s))
            .map(|vs| {
                vs.iter()
                    .map(|v| {
                        let p = house_to_scene(*v);
                        [p[0], p[2]]
                    })
                    .collect()
            })
            .unwrap_or_default();
        let (polygon, area) = ccw_from_above(polygon);
        let p = house_to_scene(r.position);
        // The representative position's plan point when inside the outline.
        let plan = if polygon.len() >= 3 && !crate::file::contains(&polygon, [p[0], p[2]]) {
            inside_centre(&polygon)
        } else {
            [p[0], p[2]]
        };
        rooms.push(Room {
            id: id as u32,
            room_type: vocab::house_code(r.label).expect("checked").to_string(),
            center: [round_mm(plan[0]), round_mm(r.zlo), round_mm(plan[1])],
            navigable_center: None,
            polygon: polygon.iter().map(|q| q.map(round_mm)).collect(),
            level: r.level,
            area_m2: round_mm(area),
            source: Source::Import,
            navigable: None,
            objects: Vec::new(),
            type_probability: None,
        });
    }
    let mut out_objects = Vec::new();
    for (line, id, region, cat, c, a0, a1, radii) in objects {
        let (raw, mpcat40, mpcat40_index) = categories.get(&cat).cloned().ok_or(format!(
            "line {line}: object {id} has category {cat}, which no `C` line defines"
        ))?;
        if region >= 0 {
            let room = rooms
                .iter_mut()
                .find(|r| r.id as i64 == region)
                .ok_or(format!(
                    "line {line}: object {id} is in region {region}, which no `R` line defines"
                ))?;
            room.objects.push(id as u32);
        }
        // Box axes a0, a1 (a2 = a0 × a1) as matrix columns, into the scene.
        let a2 = [
            a0[1] * a1[2] - a0[2] * a1[1],
            a0[2] * a1[0] - a0[0] * a1[2],
            a0[0] * a1[1] - a0[1] * a1[0],
        ];
        let axes = [a0, a1, a2].map(house_to_scene);
        let m = [0, 1, 2].map(|row| [axes[0][row], axes[1][row], axes[2][row]]);
        out_objects.push(json!({
            "id": id,
            "category": mpcat40,
            "mpcat40": mpcat40_index,
            "raw_category": raw,
            "room": region,
            "obb": {
                "center": house_to_scene(c).map(round_mm),
                "half_extents": radii.map(round_mm),
                "rotation_xyzw": quaternion(m),
            },
        }));
    }
    let level_info = if levels.is_empty() {
        vec![LevelInfo {
            index: 0,
            height: 0.0,
            navigable_m2: 0.0,
            islands_m2: vec![],
        }]
    } else {
        levels
            .iter()
            .map(|(&index, &height)| LevelInfo {
                index,
                height: round_mm(height),
                navigable_m2: 0.0,
                islands_m2: vec![],
            })
            .collect()
    };
    let object_count = out_objects.len();
    Ok(Imported {
        rooms,
        levels: level_info,
        objects: json!({"frame": "scene, Y-up, metres", "objects": out_objects}),
        object_count,
        made_with: json!({"import": "matterport3d-house", "tool": concat!("mklandmarks ", env!("CARGO_PKG_VERSION"))}),
    })
}
