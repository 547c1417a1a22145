//! Landmarks against truth rooms (the virtual scanner's `rooms.json`):
//! segmentation precision and recall, centre distances, type accuracy.
//!
//! On the grid's room space (floor without walls, where both can say
//! anything), less the cells touching walls: for every segment, its best-overlapping truth room's share of
//! the segment (precision) and of the truth room (recall), averaged over
//! segments; also the recall averaged over truth rooms, which a missed room
//! pulls down. Each truth room is matched to the segment overlapping it
//! most (by IoU) for the centre and type checks.

use crate::auto::AutoResult;
use crate::file::{contains, Room};
use serde::Serialize;

#[derive(Clone, Debug)]
pub struct TruthRoom {
    pub id: u32,
    pub room_type: String,
    pub centre: [f64; 3],
    pub polygon: Vec<[f64; 2]>,
}

/// Rooms of a virtual scanner `rooms.json` value.
pub fn truth_rooms(v: &serde_json::Value) -> Result<Vec<TruthRoom>, String> {
    let rooms = v["rooms"].as_array().ok_or("no `rooms` list")?;
    rooms
        .iter()
        .map(|r| {
            let id = r["id"].as_u64().ok_or("room without `id`")? as u32;
            let p3 = |p: &serde_json::Value| [0, 1, 2].map(|k| p[k].as_f64().unwrap_or(f64::NAN));
            let polygon = r["floor_polygon"]
                .as_array()
                .ok_or(format!("room {id}: no `floor_polygon`"))?
                .iter()
                .map(|p| {
                    let q = p3(p);
                    [q[0], q[2]]
                })
                .collect();
            Ok(TruthRoom {
                id,
                room_type: r["type"].as_str().unwrap_or("unknown").to_string(),
                centre: p3(&r["centre"]),
                polygon,
            })
        })
        .collect()
}

#[derive(Clone, Debug, Serialize)]
pub struct Match {
    pub truth: u32,
    pub truth_type: String,
    pub room: Option<u32>,
    pub room_type: Option<String>,
    pub iou: f64,
    /// Plan distance (m) from the landmark's centre to the truth centre.
    pub centre_error: Option<f64>,
    /// Plan distance (m) from the landmark's navigable centre to the truth
    /// centre (furniture on the centroid pushes it away).
    pub navigable_centre_error: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Quality {
    pub segments: usize,
    pub truth_rooms: usize,
    pub precision: f64,
    pub recall: f64,
    pub recall_over_truth: f64,
    pub centres_within_half_metre: usize,
    pub types_correct: usize,
    pub matches: Vec<Match>,
}

/// Level 0 only (the virtual buildings have one floor).
pub fn evaluate(result: &AutoResult, rooms: &[Room], truth: &[TruthRoom]) -> Quality {
    let nav = &result.nav;
    let level = &nav.levels[0];
    let label = &result.labels[0];
    let n = nav.width * nav.height;
    // Cells touching a wall cell are left out: the truth polygons run along
    // wall centre lines, and a wall's inside (between its faces) reads as
    // room space in a truth mesh whose floor runs under the walls.
    let touches_wall = |i: usize| {
        let (x, y) = ((i % nav.width) as isize, (i / nav.width) as isize);
        (-1..=1).any(|dy| {
            (-1..=1).any(|dx| {
                let (u, v) = (x + dx, y + dy);
                u >= 0
                    && v >= 0
                    && (u as usize) < nav.width
                    && (v as usize) < nav.height
                    && level.wall[v as usize * nav.width + u as usize]
            })
        })
    };
    let near_wall: Vec<bool> = (0..n).map(touches_wall).collect();
    let truth_label: Vec<Option<usize>> = (0..n)
        .map(|i| {
            if !level.room_space[i] || near_wall[i] {
                return None;
            }
            let c = nav.centre(i);
            truth.iter().position(|t| contains(&t.polygon, c))
        })
        .collect();
    let segs = result.rooms.iter().filter(|r| r.level == 0).count();
    let first = result.rooms.iter().position(|r| r.level == 0).unwrap_or(0) as u32;
    // overlap[s][t], segment sizes, truth sizes (in room space).
    let mut overlap = vec![vec![0usize; truth.len()]; segs];
    let mut seg_size = vec![0usize; segs];
    let mut truth_size = vec![0usize; truth.len()];
    for i in 0..n {
        if let Some(t) = truth_label[i] {
            truth_size[t] += 1;
        }
        if label[i] == u32::MAX || near_wall[i] {
            continue;
        }
        let s = (label[i] - first) as usize;
        seg_size[s] += 1;
        if let Some(t) = truth_label[i] {
            overlap[s][t] += 1;
        }
    }
    let (mut p_sum, mut r_sum) = (0.0, 0.0);
    for s in 0..segs {
        let (t, &o) = overlap[s]
            .iter()
            .enumerate()
            .max_by_key(|(_, &o)| o)
            .unwrap_or((0, &0));
        if seg_size[s] > 0 {
            p_sum += o as f64 / seg_size[s] as f64;
        }
        if truth_size.get(t).copied().unwrap_or(0) > 0 {
            r_sum += o as f64 / truth_size[t] as f64;
        }
    }
    let mut matches = Vec::new();
    let mut rt_sum = 0.0;
    for (t, tr) in truth.iter().enumerate() {
        let best = (0..segs).max_by(|&a, &b| {
            let iou = |s: usize| {
                overlap[s][t] as f64 / (seg_size[s] + truth_size[t] - overlap[s][t]).max(1) as f64
            };
            iou(a).total_cmp(&iou(b))
        });
        let iou = best
            .map(|s| {
                overlap[s][t] as f64 / (seg_size[s] + truth_size[t] - overlap[s][t]).max(1) as f64
            })
            .unwrap_or(0.0);
        if truth_size[t] > 0 {
            rt_sum += best.map(|s| overlap[s][t]).unwrap_or(0) as f64 / truth_size[t] as f64;
        }
        let room = best.filter(|_| iou > 0.0).map(|s| first + s as u32);
        let landmark = room.and_then(|id| rooms.iter().find(|r| r.id == id));
        let plan =
            |p: [f64; 3]| ((p[0] - tr.centre[0]).powi(2) + (p[2] - tr.centre[2]).powi(2)).sqrt();
        matches.push(Match {
            truth: tr.id,
            truth_type: tr.room_type.clone(),
            room,
            room_type: landmark.map(|r| r.room_type.clone()),
            iou,
            centre_error: landmark.map(|r| plan(r.center)),
            navigable_centre_error: landmark.and_then(|r| r.navigable_center).map(plan),
        });
    }
    Quality {
        segments: segs,
        truth_rooms: truth.len(),
        precision: if segs > 0 { p_sum / segs as f64 } else { 0.0 },
        recall: if segs > 0 { r_sum / segs as f64 } else { 0.0 },
        recall_over_truth: if truth.is_empty() {
            0.0
        } else {
            rt_sum / truth.len() as f64
        },
        centres_within_half_metre: matches
            .iter()
            .filter(|m| m.centre_error.is_some_and(|e| e <= 0.5))
            .count(),
        types_correct: matches
            .iter()
            .filter(|m| m.room_type.as_deref() == Some(m.truth_type.as_str()))
            .count(),
        matches,
    }
}
