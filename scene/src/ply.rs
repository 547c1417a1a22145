//! Binary little-endian PLY point clouds, as the pipeline writes them.

use crate::output::AtomicFile;
use crate::points::Fields;
use std::io::Write;
use std::path::Path;

/// One point as written: position (f32, relative to whatever offset the
/// writer records in a comment), intensity, colour, setup, label, instance.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlyPoint {
    pub position: [f32; 3],
    pub intensity: f32,
    pub color: [u8; 3],
    pub setup: u32,
    pub label: i32,
    pub instance: i32,
}

/// Write `count` points atomically. Properties: `x y z` float, then
/// `intensity` float, `red green blue` uchar, `setup` uint (when `setup`),
/// `label` int and `instance` int, each when `fields` has it.
pub fn write_points(
    out: &Path,
    fields: Fields,
    setup: bool,
    comments: &[String],
    count: u64,
    points: impl Iterator<Item = std::io::Result<PlyPoint>>,
) -> Result<(), String> {
    let mut f = AtomicFile::create(out).map_err(|e| e.to_string())?;
    let mut h = String::from("ply\nformat binary_little_endian 1.0\n");
    for c in comments {
        h += &format!("comment {c}\n");
    }
    h += &format!("element vertex {count}\nproperty float x\nproperty float y\nproperty float z\n");
    if fields.intensity {
        h += "property float intensity\n";
    }
    if fields.color {
        h += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
    }
    if setup {
        h += "property uint setup\n";
    }
    if fields.label {
        h += "property int label\n";
    }
    if fields.instance {
        h += "property int instance\n";
    }
    h += "end_header\n";
    f.write_all(h.as_bytes()).map_err(|e| e.to_string())?;
    let mut rec = Vec::with_capacity(32);
    let mut n = 0u64;
    for p in points {
        let p = p.map_err(|e| format!("reading points: {e}"))?;
        rec.clear();
        for v in p.position {
            rec.extend_from_slice(&v.to_le_bytes());
        }
        if fields.intensity {
            rec.extend_from_slice(&p.intensity.to_le_bytes());
        }
        if fields.color {
            rec.extend_from_slice(&p.color);
        }
        if setup {
            rec.extend_from_slice(&p.setup.to_le_bytes());
        }
        if fields.label {
            rec.extend_from_slice(&p.label.to_le_bytes());
        }
        if fields.instance {
            rec.extend_from_slice(&p.instance.to_le_bytes());
        }
        f.write_all(&rec).map_err(|e| e.to_string())?;
        n += 1;
    }
    if n != count {
        return Err(format!("wrote {n} points, expected {count}"));
    }
    f.commit().map_err(|e| e.to_string())
}
