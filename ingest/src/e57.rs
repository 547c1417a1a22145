//! ASTM E57 through the `e57` crate: every Data3D is a setup.
//!
//! Points are taken in scan coordinates (the crate's pose application is
//! off), so unflagged (0, 0, 0) returns can be dropped before our pose puts
//! them on the scanner origin. Intensity and colour are normalised from the
//! file's limits (falling back to the field's type range, as libE57 does);
//! the crate's intensity-to-grey-colour substitution is off.

use crate::error::{Error, ErrorKind, Result};
use crate::source::Source;
use crate::{SetupStats, Sink};
use e57::{CartesianCoordinate, E57Reader, Projection};
use scene::{
    Bounds, DropCounts, Fields, ImageInfo, ImageProjection, PointChunk, Pose, SetupInfo, SetupMatch,
};

const FORMAT: &str = "E57";

pub(crate) fn map_err(src: &Source, e: e57::Error) -> Error {
    let path = src.path();
    match e {
        e57::Error::Read { desc, source } => {
            let detail = match source {
                Some(s) => format!("{desc}: {s}"),
                None => desc,
            };
            if detail.to_ascii_lowercase().contains("checksum")
                || detail.to_ascii_lowercase().contains("crc")
            {
                Error::new(path, ErrorKind::Corrupt(detail))
            } else {
                Error::malformed(path, FORMAT, detail)
            }
        }
        e57::Error::NotImplemented { desc } => Error::new(path, ErrorKind::Unsupported(desc)),
        other => {
            let detail = other.to_string();
            if detail.to_ascii_lowercase().contains("checksum")
                || detail.to_ascii_lowercase().contains("crc")
            {
                Error::new(path, ErrorKind::Corrupt(detail))
            } else {
                Error::malformed(path, FORMAT, detail)
            }
        }
    }
}

pub struct E57Index {
    pub setups: Vec<SetupInfo>,
    pub page_size: u64,
    pub images: Vec<ImageInfo>,
    pub(crate) pointclouds: Vec<e57::PointCloud>,
}

fn pose_of(t: &Option<e57::Transform>) -> Pose {
    match t {
        Some(t) => Pose::from_wxyz_translation(
            [t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z],
            [t.translation.x, t.translation.y, t.translation.z],
        ),
        None => Pose::default(),
    }
}

pub fn index(src: &Source, check_crc: bool) -> Result<E57Index> {
    if src.is_empty()? {
        return Err(Error::new(src.path(), ErrorKind::Empty));
    }
    if check_crc {
        E57Reader::validate_crc(src.open()?).map_err(|e| match map_err(src, e) {
            Error {
                path,
                kind: ErrorKind::Malformed { detail, .. },
            } => Error::new(path, ErrorKind::Corrupt(detail)),
            other => other,
        })?;
    }
    let reader = E57Reader::new(src.open()?).map_err(|e| map_err(src, e))?;
    let page_size = reader.header().page_size;
    let pointclouds = reader.pointclouds();
    let setups: Vec<SetupInfo> = pointclouds
        .iter()
        .enumerate()
        .map(|(i, pc)| SetupInfo {
            name: pc
                .name
                .clone()
                .filter(|n| !n.is_empty())
                .unwrap_or_else(|| format!("setup {}", i + 1)),
            pose: pose_of(&pc.transform),
            fields: Fields {
                intensity: pc.has_intensity(),
                color: pc.has_color(),
                row_column: pc.has_row_column(),
                ..Default::default()
            },
            records: Some(pc.records),
            guid: pc.guid.clone(),
        })
        .collect();
    let images = reader
        .images()
        .iter()
        .enumerate()
        .map(|(i, img)| image_info(i, img, &setups))
        .collect();
    Ok(E57Index {
        setups,
        page_size,
        images,
        pointclouds,
    })
}

fn image_info(i: usize, img: &e57::Image, setups: &[SetupInfo]) -> ImageInfo {
    let (projection, width, height) = match &img.projection {
        Some(Projection::Pinhole(p)) => {
            let q = &p.properties;
            (
                ImageProjection::Pinhole {
                    focal_length: q.focal_length,
                    pixel_width: q.pixel_width,
                    pixel_height: q.pixel_height,
                    principal_x: q.principal_x,
                    principal_y: q.principal_y,
                },
                q.width,
                q.height,
            )
        }
        Some(Projection::Spherical(s)) => {
            let q = &s.properties;
            (
                ImageProjection::Spherical {
                    pixel_width: q.pixel_width,
                    pixel_height: q.pixel_height,
                },
                q.width,
                q.height,
            )
        }
        Some(Projection::Cylindrical(c)) => {
            let q = &c.properties;
            (
                ImageProjection::Cylindrical {
                    radius: q.radius,
                    principal_y: q.principal_y,
                    pixel_width: q.pixel_width,
                    pixel_height: q.pixel_height,
                },
                q.width,
                q.height,
            )
        }
        None => {
            let (w, h) = img
                .visual_reference
                .as_ref()
                .map_or((0, 0), |v| (v.properties.width, v.properties.height));
            (ImageProjection::Visual, w, h)
        }
    };
    let pose = pose_of(&img.transform);
    let by_guid = img.pointcloud_guid.as_ref().and_then(|g| {
        setups
            .iter()
            .position(|s| s.guid.as_deref() == Some(g.as_str()))
    });
    let (setup, setup_match) = match by_guid {
        Some(s) => (Some(s), SetupMatch::Guid),
        None if setups.is_empty() => (None, SetupMatch::None),
        None => {
            let c = pose.origin();
            let nearest = setups
                .iter()
                .enumerate()
                .min_by(|a, b| {
                    let da = (a.1.pose.origin() - c).norm_squared();
                    let db = (b.1.pose.origin() - c).norm_squared();
                    da.total_cmp(&db)
                })
                .map(|(k, _)| k);
            (nearest, SetupMatch::Nearest)
        }
    };
    ImageInfo {
        name: img
            .name
            .clone()
            .filter(|n| !n.is_empty())
            .unwrap_or_else(|| format!("image {}", i + 1)),
        projection,
        width,
        height,
        pose,
        setup,
        setup_match,
    }
}

/// Stream one setup with our column-wise decoder (`e57_fast`).
pub fn stream(
    src: &Source,
    idx: &E57Index,
    setup: usize,
    setup_id: u32,
    chunk_size: usize,
    sink: &mut Sink<'_>,
) -> Result<SetupStats> {
    let info = &idx.setups[setup];
    crate::e57_fast::stream(
        src,
        &idx.pointclouds[setup],
        idx.page_size,
        info,
        setup_id,
        chunk_size,
        sink,
    )
}

/// Stream one setup through the `e57` crate's own point reader: the
/// reference `e57_fast` is tested against.
pub fn stream_reference(
    src: &Source,
    idx: &E57Index,
    setup: usize,
    setup_id: u32,
    chunk_size: usize,
    sink: &mut Sink<'_>,
) -> Result<SetupStats> {
    let pc = &idx.pointclouds[setup];
    let info = &idx.setups[setup];
    let fields = info.fields;
    let mut reader = E57Reader::new(src.open()?).map_err(|e| map_err(src, e))?;
    let mut iter = reader.pointcloud_simple(pc).map_err(|e| map_err(src, e))?;
    iter.apply_pose(false);
    iter.intensity_to_color(false);
    iter.spherical_to_cartesian(true);
    iter.normalize_intensity(true);
    iter.normalize_color(true);
    let mut stats = SetupStats::default();
    let mut dropped = DropCounts::default();
    let mut bounds = Bounds::EMPTY;
    let chunk_size = chunk_size.max(1);
    let mut chunk = PointChunk::with_capacity(setup_id, fields, chunk_size);
    for p in iter {
        let p = p.map_err(|e| map_err(src, e))?;
        let (x, y, z) = match p.cartesian {
            CartesianCoordinate::Valid { x, y, z } => (x, y, z),
            CartesianCoordinate::Direction { .. } => {
                dropped.direction_only += 1;
                continue;
            }
            CartesianCoordinate::Invalid => {
                dropped.flagged_invalid += 1;
                continue;
            }
        };
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            dropped.non_finite += 1;
            continue;
        }
        if x == 0.0 && y == 0.0 && z == 0.0 {
            dropped.missing_return += 1;
            continue;
        }
        let q = info.pose.apply([x, y, z]);
        bounds.include(q);
        chunk.positions.push(q);
        if fields.intensity {
            chunk.intensity.push(p.intensity.map_or(0.0, crate::unit));
        }
        if fields.color {
            // `as u8` saturates (and maps NaN to 0), so no clamp is needed.
            let c = p.color.map_or([0, 0, 0], |c| {
                [
                    (c.red * 255.0 + 0.5) as u8,
                    (c.green * 255.0 + 0.5) as u8,
                    (c.blue * 255.0 + 0.5) as u8,
                ]
            });
            chunk.color.push(c);
        }
        if fields.row_column {
            chunk.row_column.push([
                p.row.clamp(0, u32::MAX as i64) as u32,
                p.column.clamp(0, u32::MAX as i64) as u32,
            ]);
        }
        if chunk.len() >= chunk_size {
            stats.deliver(src.path(), &chunk, sink)?;
            chunk.clear();
        }
    }
    stats.deliver(src.path(), &chunk, sink)?;
    stats.dropped = dropped;
    stats.bounds = bounds;
    Ok(stats)
}
