//! One MCAP file per episode with Foxglove's JSON schemas (the files in
//! `schemas/foxglove/`, MIT, embedded): the agent's pose
//! (`foxglove.PoseInFrame`, `foxglove.FrameTransform` world → agent), the
//! depth (`foxglove.RawImage`, 16UC1 in millimetres) and RGB
//! (`foxglove.CompressedImage`, PNG) frames, the navigability map
//! (`foxglove.Grid`), landmarks and goal objects (`foxglove.SceneUpdate`),
//! and actions and metrics (our own small JSON schemas). Time stamps are
//! simulated: step k at k × 0.1 s, so files are byte-identical per seed.

use crate::env::{Action, Env, EpisodeResult};
use crate::sensors::Observation;
use crate::world::SimScene;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;

const SCHEMAS: &[(&str, &str)] = &[
    (
        "foxglove.PoseInFrame",
        include_str!("../schemas/foxglove/PoseInFrame.json"),
    ),
    (
        "foxglove.FrameTransform",
        include_str!("../schemas/foxglove/FrameTransform.json"),
    ),
    (
        "foxglove.RawImage",
        include_str!("../schemas/foxglove/RawImage.json"),
    ),
    (
        "foxglove.CompressedImage",
        include_str!("../schemas/foxglove/CompressedImage.json"),
    ),
    (
        "foxglove.Grid",
        include_str!("../schemas/foxglove/Grid.json"),
    ),
    (
        "foxglove.SceneUpdate",
        include_str!("../schemas/foxglove/SceneUpdate.json"),
    ),
];

const ACTION_SCHEMA: &str = r#"{"title":"hlpo.Action","type":"object","properties":{"step":{"type":"integer"},"action":{"type":"string"},"action_id":{"type":"integer"},"collided":{"type":"boolean"}}}"#;
const DECISION_SCHEMA: &str = r#"{"title":"hlpo.Decision","type":"object","properties":{"step":{"type":"integer"},"text":{"type":"string"}}}"#;
const METRICS_SCHEMA: &str = r#"{"title":"hlpo.Metrics","type":"object","properties":{"step":{"type":"integer"},"distance_to_goal":{"type":"number"},"success":{"type":"number"},"spl":{"type":"number"},"soft_spl":{"type":"number"},"path_length":{"type":"number"},"collisions":{"type":"integer"},"gps":{"type":"array"},"compass":{"type":"number"}}}"#;

/// Topics, in channel order.
pub const TOPICS: &[(&str, &str)] = &[
    ("/agent/pose", "foxglove.PoseInFrame"),
    ("/tf", "foxglove.FrameTransform"),
    ("/camera/depth", "foxglove.RawImage"),
    ("/camera/rgb", "foxglove.CompressedImage"),
    ("/map", "foxglove.Grid"),
    ("/landmarks", "foxglove.SceneUpdate"),
    ("/action", "hlpo.Action"),
    ("/metrics", "hlpo.Metrics"),
    ("/decisions", "hlpo.Decision"),
];

pub struct Recorder {
    writer: mcap::Writer<Cursor<Vec<u8>>>,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
}

#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("{0}")]
    Mcap(#[from] mcap::McapError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

fn stamp(step: usize) -> Value {
    let ns = step as u64 * 100_000_000;
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn quat(q: [f64; 4]) -> Value {
    json!({"x": q[0], "y": q[1], "z": q[2], "w": q[3]})
}

fn vec3(p: [f64; 3]) -> Value {
    json!({"x": p[0], "y": p[1], "z": p[2]})
}

/// Standard base64 with padding (Foxglove's JSON encoding of bytes).
pub fn base64(bytes: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        out.push(A[(n >> 18) as usize & 63] as char);
        out.push(A[(n >> 12) as usize & 63] as char);
        out.push(if c.len() > 1 {
            A[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if c.len() > 2 {
            A[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

impl Recorder {
    pub fn new() -> Result<Recorder, RecordError> {
        // The summary's CRC is left out: `sorted_summary` reorders it.
        let opts = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library("hlpo")
            .calculate_summary_section_crc(false);
        let mut writer = opts.create(Cursor::new(Vec::new()))?;
        let mut schema_ids = BTreeMap::new();
        for (name, text) in SCHEMAS {
            schema_ids.insert(
                *name,
                writer.add_schema(name, "jsonschema", text.as_bytes())?,
            );
        }
        schema_ids.insert(
            "hlpo.Action",
            writer.add_schema("hlpo.Action", "jsonschema", ACTION_SCHEMA.as_bytes())?,
        );
        schema_ids.insert(
            "hlpo.Decision",
            writer.add_schema("hlpo.Decision", "jsonschema", DECISION_SCHEMA.as_bytes())?,
        );
        schema_ids.insert(
            "hlpo.Metrics",
            writer.add_schema("hlpo.Metrics", "jsonschema", METRICS_SCHEMA.as_bytes())?,
        );
        let mut channels = BTreeMap::new();
        for (topic, schema) in TOPICS {
            let id = writer.add_channel(schema_ids[schema], topic, "json", &BTreeMap::new())?;
            channels.insert(*topic, id);
        }
        Ok(Recorder {
            writer,
            channels,
            sequence: 0,
        })
    }

    fn put(&mut self, topic: &str, step: usize, v: &Value) -> Result<(), RecordError> {
        let ns = step as u64 * 100_000_000;
        let data = serde_json::to_vec(v).expect("JSON");
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: self.channels[topic],
                sequence: self.sequence,
                log_time: ns,
                publish_time: ns,
            },
            &data,
        )?;
        self.sequence += 1;
        Ok(())
    }

    /// The episode (metadata record `episode`), the map and the landmarks
    /// and goals, once at the start.
    pub fn start(&mut self, env: &Env) -> Result<(), RecordError> {
        let e = &env.episode;
        let text = |v: &Value| v.to_string();
        let metadata = [
            ("episode_id", e.episode_id.clone()),
            ("scene_id", e.scene_id.clone()),
            ("object_category", e.object_category.clone()),
            ("start_position", text(&json!(e.start_position))),
            ("start_rotation", text(&json!(e.start_rotation))),
            (
                "success_distance",
                text(&json!(env.config.success_distance)),
            ),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        self.writer.write_metadata(&mcap::records::Metadata {
            name: "episode".into(),
            metadata,
        })?;
        let scene = &env.scene;
        let nav = &scene.nav;
        let level = &nav.levels[env.goal.level];
        let cells: Vec<u8> = level
            .navigable
            .iter()
            .map(|&n| if n { 0 } else { 100 })
            .collect();
        // The grid lies in the x–z plane: its frame is the world's turned
        // +90° about x (grid y = scene z).
        let s = std::f64::consts::FRAC_1_SQRT_2;
        self.put(
            "/map",
            0,
            &json!({
                "timestamp": stamp(0), "frame_id": "world",
                "pose": {"position": vec3([nav.origin[0], level.height, nav.origin[1]]), "orientation": quat([s, 0.0, 0.0, s])},
                "column_count": nav.width, "cell_size": {"x": nav.cell, "y": nav.cell},
                "row_stride": nav.width, "cell_stride": 1,
                "fields": [{"name": "occupancy", "offset": 0, "type": 1}],
                "data": base64(&cells),
            }),
        )?;
        self.put("/landmarks", 0, &scene_update(env))?;
        Ok(())
    }

    /// One step: the pose after it, the frames seen, the action that led
    /// here (none at step 0) and the measures.
    pub fn step(
        &mut self,
        env: &Env,
        obs: &Observation,
        action: Option<Action>,
    ) -> Result<(), RecordError> {
        let k = env.steps;
        let ts = stamp(k);
        let pose = json!({"position": vec3(env.position), "orientation": quat(env.rotation())});
        self.put(
            "/agent/pose",
            k,
            &json!({"timestamp": ts, "frame_id": "world", "pose": pose}),
        )?;
        self.put(
            "/tf",
            k,
            &json!({"timestamp": ts, "parent_frame_id": "world", "child_frame_id": "agent",
                "translation": vec3(env.position), "rotation": quat(env.rotation())}),
        )?;
        let sensors = &env.config.sensors;
        if let (Some(d), Some(spec)) = (&obs.depth, &sensors.depth) {
            let (lo, hi) = (spec.min_depth as f32, spec.max_depth as f32);
            let mut bytes = Vec::with_capacity(d.len() * 2);
            for &v in d {
                let metres = if spec.normalize {
                    lo + v * (hi - lo)
                } else {
                    v
                };
                bytes.extend_from_slice(&((metres * 1000.0).round() as u16).to_le_bytes());
            }
            self.put(
                "/camera/depth",
                k,
                &json!({"timestamp": ts, "frame_id": "camera", "width": spec.camera.width,
                    "height": spec.camera.height, "encoding": "16UC1", "step": spec.camera.width * 2,
                    "data": base64(&bytes)}),
            )?;
        }
        if let (Some(rgb), Some(spec)) = (&obs.rgb, &sensors.rgb) {
            let img = image::RgbImage::from_fn(spec.width as u32, spec.height as u32, |x, y| {
                image::Rgb(rgb[y as usize * spec.width + x as usize])
            });
            self.put(
                "/camera/rgb",
                k,
                &json!({"timestamp": ts, "frame_id": "camera", "format": "png",
                    "data": base64(&scene::draw::png_bytes(&img))}),
            )?;
        }
        if let Some(a) = action {
            self.put(
                "/action",
                k,
                &json!({"step": k, "action": a.name(), "action_id": a as u8, "collided": env.last_collided}),
            )?;
        }
        let r = env.result();
        self.put(
            "/metrics",
            k,
            &json!({"step": k, "distance_to_goal": r.distance_to_goal, "success": r.success, "spl": r.spl,
                "soft_spl": r.soft_spl, "path_length": r.path_length, "collisions": r.collisions,
                "gps": obs.gps, "compass": obs.compass}),
        )?;
        Ok(())
    }

    /// The agent's decisions taken before step `step`.
    pub fn decisions(&mut self, step: usize, texts: &[String]) -> Result<(), RecordError> {
        for t in texts {
            self.put("/decisions", step, &json!({"step": step, "text": t}))?;
        }
        Ok(())
    }

    /// Finishes the file and writes it atomically.
    pub fn finish(mut self, path: &Path) -> Result<(), RecordError> {
        self.writer.finish()?;
        let mut bytes = self.writer.into_inner().into_inner();
        sorted_summary(&mut bytes);
        scene::output::write_atomic(path, &bytes).map_err(|source| RecordError::Io {
            path: path.display().to_string(),
            source,
        })
    }
}

/// The mcap crate writes the summary's copies of the schemas and channels
/// from a HashMap, in a different order every run. Sorting each group by
/// id in place keeps every offset and length (readers need the copies), so
/// files become byte-identical. Leaves anything unexpected as it is.
fn sorted_summary(bytes: &mut [u8]) {
    let n = bytes.len();
    // Footer record (opcode 0x02, length 20) before the closing magic.
    if n < 8 + 29 || bytes[n - 37] != 0x02 {
        return;
    }
    let u64_at = |b: &[u8], i: usize| u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"));
    let start = u64_at(bytes, n - 28) as usize;
    let end = u64_at(bytes, n - 20) as usize;
    if start == 0 || end > n || start > end {
        return;
    }
    // (opcode, record range) in order.
    let mut records = Vec::new();
    let mut at = start;
    while at + 9 <= end {
        let len = u64_at(bytes, at + 1) as usize;
        if at + 9 + len > end {
            return;
        }
        records.push((bytes[at], at, at + 9 + len));
        at += 9 + len;
    }
    let mut k = 0;
    while k < records.len() {
        let op = records[k].0;
        let mut j = k;
        while j < records.len() && records[j].0 == op {
            j += 1;
        }
        // Schema (0x03) and Channel (0x04) bodies start with their u16 id.
        if op == 0x03 || op == 0x04 {
            let (lo, hi) = (records[k].1, records[j - 1].2);
            let mut group: Vec<Vec<u8>> = records[k..j]
                .iter()
                .map(|r| bytes[r.1..r.2].to_vec())
                .collect();
            group.sort_by_key(|r| u16::from_le_bytes([r[9], r[10]]));
            let joined: Vec<u8> = group.concat();
            bytes[lo..hi].copy_from_slice(&joined);
        }
        k = j;
    }
}

/// Landmarks (spheres with their types) and the episode's goal objects
/// (cubes).
fn scene_update(env: &Env) -> Value {
    let scene: &SimScene = &env.scene;
    let mut entities = Vec::new();
    let none = json!({"sec": 0, "nsec": 0});
    let empty = || json!([]);
    if let Some(lm) = &scene.landmarks {
        for r in &lm.rooms {
            let pose =
                json!({"position": vec3(r.center), "orientation": quat([0.0, 0.0, 0.0, 1.0])});
            let mut text_at = r.center;
            text_at[1] += 0.5;
            entities.push(json!({
                "timestamp": stamp(0), "frame_id": "world", "id": format!("room-{}", r.id),
                "lifetime": none, "frame_locked": false,
                "metadata": [{"key": "type", "value": r.room_type}],
                "arrows": empty(), "cubes": empty(), "cylinders": empty(), "lines": empty(),
                "triangles": empty(), "models": empty(),
                "spheres": [{"pose": pose, "size": vec3([0.3, 0.3, 0.3]), "color": {"r": 0.8, "g": 0.1, "b": 0.1, "a": 1.0}}],
                "texts": [{"pose": {"position": vec3(text_at), "orientation": quat([0.0, 0.0, 0.0, 1.0])},
                    "billboard": true, "font_size": 14.0, "scale_invariant": true,
                    "color": {"r": 0.0, "g": 0.0, "b": 0.0, "a": 1.0}, "text": format!("{} {}", r.id, r.room_type)}],
            }));
        }
    }
    for inst in scene.instances_of(&env.episode.object_category) {
        let o = &scene.objects[&inst];
        entities.push(json!({
            "timestamp": stamp(0), "frame_id": "world", "id": format!("goal-{}", o.id),
            "lifetime": none, "frame_locked": false,
            "metadata": [{"key": "category", "value": o.category}],
            "arrows": empty(), "spheres": empty(), "cylinders": empty(), "lines": empty(),
            "triangles": empty(), "models": empty(), "texts": empty(),
            "cubes": [{"pose": {"position": vec3(o.center), "orientation": quat(o.rotation)},
                "size": vec3(o.half.map(|h| 2.0 * h)), "color": {"r": 0.1, "g": 0.7, "b": 0.2, "a": 0.6}}],
        }));
    }
    json!({"deletions": [], "entities": entities})
}

/// The file stem for an episode's recording and picture.
pub fn episode_file_name(result: &EpisodeResult) -> String {
    let safe: String = format!("{}_{}", result.scene, result.episode_id)
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("episode_{safe}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn base64_matches_rfc4648_vectors() {
        // RFC 4648 §10.
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (a, b) in cases {
            assert_eq!(super::base64(a.as_bytes()), b);
        }
    }
}
