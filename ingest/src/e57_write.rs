//! Writing E57 files of several setups through the `e57` crate, laid out as
//! Cyclone REGISTER 360 exports them: ScaledInteger XYZ in scan coordinates,
//! a pose per setup, 11-bit intensity with its limits, 8-bit RGB, row/column
//! and `cartesianInvalidState`. Used by the virtual scanner, the benchmarks
//! and the tests.

use crate::error::{Error, ErrorKind, Result};
use e57::{
    ColorLimits, E57Writer, IntensityLimits, Quaternion, Record, RecordDataType, RecordName,
    RecordValue, Transform, Translation,
};
use std::path::Path;

#[derive(Clone, Debug)]
pub struct SetupSpec {
    pub name: String,
    /// Scan → file rotation, w x y z (E57 order).
    pub rotation_wxyz: [f64; 4],
    pub translation: [f64; 3],
    pub intensity: bool,
    pub color: bool,
    pub row_column: bool,
    /// ScaledInteger resolution in metres (RTC360 exports use 0.1 mm);
    /// `None` writes doubles.
    pub xyz_resolution: Option<f64>,
    /// Largest |coordinate| in scan space the ScaledInteger range must hold.
    pub xyz_limit: f64,
    /// Largest row and column index (grid size − 1).
    pub max_row: u32,
    pub max_column: u32,
}

impl SetupSpec {
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            rotation_wxyz: [1.0, 0.0, 0.0, 0.0],
            translation: [0.0; 3],
            intensity: true,
            color: true,
            row_column: true,
            xyz_resolution: Some(1e-4),
            xyz_limit: 1000.0,
            max_row: 65535,
            max_column: 65535,
        }
    }
}

/// One record as written.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RawPoint {
    /// Scan coordinates.
    pub xyz: [f64; 3],
    /// `cartesianInvalidState`: 0 valid, 1 direction only, 2 invalid.
    pub invalid_state: u8,
    /// In [0, 1]; stored as 0..2047.
    pub intensity: f32,
    pub color: [u8; 3],
    pub row: u32,
    pub column: u32,
}

pub const INTENSITY_MAX: i64 = 2047;

fn prototype(s: &SetupSpec) -> Vec<Record> {
    let coord = |name| Record {
        name,
        data_type: match s.xyz_resolution {
            Some(r) => {
                let m = (s.xyz_limit / r).ceil() as i64;
                RecordDataType::ScaledInteger {
                    min: -m,
                    max: m,
                    scale: r,
                    offset: 0.0,
                }
            }
            None => RecordDataType::F64,
        },
    };
    let int = |name, max: i64| Record {
        name,
        data_type: RecordDataType::Integer { min: 0, max },
    };
    let mut p = vec![
        coord(RecordName::CartesianX),
        coord(RecordName::CartesianY),
        coord(RecordName::CartesianZ),
        int(RecordName::CartesianInvalidState, 2),
    ];
    if s.intensity {
        p.push(int(RecordName::Intensity, INTENSITY_MAX));
    }
    if s.color {
        p.push(int(RecordName::ColorRed, 255));
        p.push(int(RecordName::ColorGreen, 255));
        p.push(int(RecordName::ColorBlue, 255));
    }
    if s.row_column {
        p.push(int(RecordName::RowIndex, s.max_row as i64));
        p.push(int(RecordName::ColumnIndex, s.max_column as i64));
    }
    p
}

/// Write `setups` (spec + point stream) to `path` atomically.
pub fn write_e57<'a>(
    path: &Path,
    setups: impl IntoIterator<Item = (SetupSpec, Box<dyn Iterator<Item = RawPoint> + 'a>)>,
) -> Result<()> {
    let dir = scene::output::folder_of(path);
    let tmp = tempfile::Builder::new()
        .prefix(".e57-")
        .suffix(".partial")
        .permissions(scene::output::output_permissions())
        .tempfile_in(dir)
        .map_err(|e| Error::io(path, e))?;
    let fail = |e: e57::Error| Error::new(path, ErrorKind::Consumer(format!("writing E57: {e}")));
    {
        let mut w = E57Writer::from_file(tmp.path(), &guid(path, 0)).map_err(fail)?;
        for (i, (spec, points)) in setups.into_iter().enumerate() {
            let proto = prototype(&spec);
            let mut pc = w.add_pointcloud(&guid(path, i + 1), proto).map_err(fail)?;
            pc.set_name(Some(spec.name.clone()));
            let q = spec.rotation_wxyz;
            let t = spec.translation;
            pc.set_transform(Some(Transform {
                rotation: Quaternion {
                    w: q[0],
                    x: q[1],
                    y: q[2],
                    z: q[3],
                },
                translation: Translation {
                    x: t[0],
                    y: t[1],
                    z: t[2],
                },
            }));
            if spec.intensity {
                pc.set_intensity_limits(Some(IntensityLimits {
                    intensity_min: Some(RecordValue::Integer(0)),
                    intensity_max: Some(RecordValue::Integer(INTENSITY_MAX)),
                }));
            }
            if spec.color {
                let l = |v| Some(RecordValue::Integer(v));
                pc.set_color_limits(Some(ColorLimits {
                    red_min: l(0),
                    red_max: l(255),
                    green_min: l(0),
                    green_max: l(255),
                    blue_min: l(0),
                    blue_max: l(255),
                }));
            }
            let res = spec.xyz_resolution;
            let mut vals = Vec::with_capacity(12);
            for p in points {
                vals.clear();
                for c in p.xyz {
                    vals.push(match res {
                        Some(r) => RecordValue::ScaledInteger((c / r).round() as i64),
                        None => RecordValue::Double(c),
                    });
                }
                vals.push(RecordValue::Integer(p.invalid_state as i64));
                if spec.intensity {
                    vals.push(RecordValue::Integer(
                        (p.intensity.clamp(0.0, 1.0) as f64 * INTENSITY_MAX as f64).round() as i64,
                    ));
                }
                if spec.color {
                    vals.extend(p.color.map(|c| RecordValue::Integer(c as i64)));
                }
                if spec.row_column {
                    vals.push(RecordValue::Integer(p.row as i64));
                    vals.push(RecordValue::Integer(p.column as i64));
                }
                pc.add_point(vals.clone()).map_err(fail)?;
            }
            pc.finalize().map_err(fail)?;
        }
        w.finalize().map_err(fail)?;
    }
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Stable guids, so the same input writes the same bytes.
fn guid(path: &Path, i: usize) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let h = scene::hash::fnv1a64(name.as_bytes());
    format!(
        "{{{:08x}-{:04x}-4{:03x}-8000-{:012x}}}",
        (h >> 32) as u32,
        (h >> 16) as u16,
        i & 0xfff,
        h & 0xffff_ffff_ffff
    )
}
