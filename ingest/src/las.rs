//! ASPRS LAS and LAZ through the `las` crate (with `laz`): one setup.
//!
//! Intensity (u16) maps to [0, 1] by /65535. Colour is 16-bit by the
//! standard, but many writers store 8-bit values: when the first chunk's
//! colours are all ≤ 255 they are taken as 8-bit (CloudCompare does the same
//! over the whole file; one chunk keeps reading streaming and deterministic).

use crate::error::{Error, ErrorKind, Result};
use crate::source::Source;
use crate::{SetupStats, Sink};
use scene::{Bounds, DropCounts, Fields, PointChunk, Pose, SetupInfo};

const FORMAT: &str = "LAS";

fn map_err(src: &Source, e: las::Error) -> Error {
    match e {
        las::Error::Io(io) => Error::io(src.path(), io),
        other => Error::malformed(src.path(), FORMAT, other.to_string()),
    }
}

/// Walk the header's (extended) variable-length records and check that each
/// fits in the file, before the `las` crate allocates by their lengths (an
/// EVLR length is a u64: found by fuzzing).
fn check_records(src: &Source) -> Result<()> {
    let len = src.len()?;
    let bad = |d: String| Error::malformed(src.path(), FORMAT, d);
    let head = src.head(375)?;
    if head.len() < 227 {
        return Err(bad(format!(
            "header is {} bytes, at least 227 expected",
            head.len()
        )));
    }
    let u16_at = |b: &[u8], o: usize| u16::from_le_bytes([b[o], b[o + 1]]) as u64;
    let u32_at =
        |b: &[u8], o: usize| u32::from_le_bytes(b[o..o + 4].try_into().expect("4 bytes")) as u64;
    let u64_at = |b: &[u8], o: usize| u64::from_le_bytes(b[o..o + 8].try_into().expect("8 bytes"));
    let header_size = u16_at(&head, 94);
    let n_vlrs = u32_at(&head, 100);
    let mut r = src.open()?;
    let mut read_at = |pos: u64, buf: &mut [u8]| -> Result<()> {
        use std::io::{Read, Seek, SeekFrom};
        r.seek(SeekFrom::Start(pos))
            .map_err(|e| Error::io(src.path(), e))?;
        r.read_exact(buf).map_err(|_| {
            bad(format!(
                "record header at byte {pos} runs past the end of the file"
            ))
        })
    };
    let mut pos = header_size;
    for i in 0..n_vlrs {
        let mut h = [0u8; 54];
        if pos + 54 > len {
            return Err(bad(format!(
                "header claims {n_vlrs} VLRs, VLR {i} starts past the end of the file"
            )));
        }
        read_at(pos, &mut h)?;
        pos += 54 + u16_at(&h, 52);
    }
    if pos > len {
        return Err(bad("the VLRs run past the end of the file".into()));
    }
    let (major, minor) = (head[24], head[25]);
    if (major, minor) >= (1, 4) && head.len() >= 247 {
        let mut pos = u64_at(&head, 235);
        let n = u32_at(&head, 243);
        for i in 0..n {
            let mut h = [0u8; 60];
            if pos.checked_add(60).is_none_or(|e| e > len) {
                return Err(bad(format!(
                    "header claims {n} EVLRs, EVLR {i} starts past the end of the file"
                )));
            }
            read_at(pos, &mut h)?;
            let l = u64_at(&h, 52);
            pos = match pos.checked_add(60).and_then(|p| p.checked_add(l)) {
                Some(p) if p <= len => p,
                _ => {
                    return Err(bad(format!(
                        "EVLR {i} claims {l} bytes, more than the file holds"
                    )))
                }
            };
        }
    }
    Ok(())
}

fn open(src: &Source) -> Result<las::Reader> {
    if src.is_empty()? {
        return Err(Error::new(src.path(), ErrorKind::Empty));
    }
    check_records(src)?;
    let reader = las::Reader::new(src.open()?).map_err(|e| map_err(src, e))?;
    let h = reader.header();
    let fmt = h.point_format();
    if !fmt.is_compressed {
        // A header's count is checked against the file before anything is sized by it.
        let raw_len = fmt.len() as u64;
        let need = (h.number_of_points()).checked_mul(raw_len);
        let have = src.len()?;
        if need.is_none_or(|n| n > have) {
            return Err(Error::malformed(
                src.path(),
                FORMAT,
                format!(
                    "header claims {} points of {raw_len} bytes but the file has {have} bytes",
                    h.number_of_points()
                ),
            ));
        }
    }
    Ok(reader)
}

pub fn index(src: &Source) -> Result<SetupInfo> {
    let reader = open(src)?;
    let h = reader.header();
    Ok(SetupInfo {
        name: src
            .path()
            .file_stem()
            .map_or("cloud".into(), |s| s.to_string_lossy().into_owned()),
        pose: Pose::default(),
        fields: Fields {
            intensity: true,
            color: h.point_format().has_color,
            ..Default::default()
        },
        records: Some(h.number_of_points()),
        guid: None,
    })
}

pub fn stream(
    src: &Source,
    info: &SetupInfo,
    setup_id: u32,
    chunk_size: usize,
    sink: &mut Sink<'_>,
) -> Result<SetupStats> {
    let mut reader = open(src)?;
    let total = reader.header().number_of_points();
    let mut pd = las::PointDataBuilder::new()
        .for_header(reader.header())
        .build();
    let fields = info.fields;
    let chunk_size = chunk_size.max(1);
    let mut stats = SetupStats::default();
    let mut dropped = DropCounts::default();
    let mut bounds = Bounds::EMPTY;
    let mut color_shift: Option<u32> = None;
    let mut read = 0u64;
    while read < total {
        let want = (total - read).min(chunk_size as u64);
        let got = reader
            .fill_points(want, &mut pd)
            .map_err(|e| map_err(src, e))?;
        if got == 0 {
            return Err(Error::malformed(
                src.path(),
                FORMAT,
                format!("truncated: header claims {total} points, read {read}"),
            ));
        }
        read += got;
        let mut chunk = PointChunk::with_capacity(setup_id, fields, got as usize);
        let shift = *color_shift.get_or_insert_with(|| {
            let max = pd.rgb().map_or(0, |it| {
                it.map(|(r, g, b)| r.max(g).max(b)).max().unwrap_or(0)
            });
            if max <= 255 {
                0
            } else {
                8
            }
        });
        for p in pd.points() {
            let p = p.map_err(|e| map_err(src, e))?;
            let q = [p.x, p.y, p.z];
            if !q.iter().all(|v| v.is_finite()) {
                dropped.non_finite += 1;
                continue;
            }
            bounds.include(q);
            chunk.positions.push(q);
            chunk.intensity.push(p.intensity as f32 / 65535.0);
            if fields.color {
                let c = p.color.unwrap_or_default();
                chunk
                    .color
                    .push([c.red, c.green, c.blue].map(|v| ((v as u32) >> shift).min(255) as u8));
            }
        }
        stats.deliver(src.path(), &chunk, sink)?;
    }
    stats.dropped = dropped;
    stats.bounds = bounds;
    Ok(stats)
}
