//! A column-wise decoder for E57 compressed-vector sections.
//!
//! Why: the `e57` crate decodes value by value through per-field queues and
//! builds a `Point` per record, which kept us near libE57's speed. This
//! decoder takes the crate's parsed metadata (prototype, section offset,
//! limits) and unpacks each packet's bytestreams in tight per-field loops.
//! Its results are checked against the crate's reader on every fixture and
//! on generated files (`tests/e57_fast.rs`), so the crate stays the
//! reference for the semantics:
//!
//! - cartesian/spherical invalid state: the field's value, else 0 when the
//!   coordinates exist, else 2; spherical coordinates replace cartesian ones
//!   that are not valid;
//! - intensity and colour normalised by the file's limits, falling back to
//!   the field type's range; flagged-invalid values become absent.

use crate::error::{Error, ErrorKind, Result};
use crate::source::{ReadSeek, Source};
use crate::{SetupStats, Sink};
use e57::{RecordDataType, RecordName, RecordValue};
use scene::{Bounds, DropCounts, PointChunk, SetupInfo};
use std::io::{Read, Seek, SeekFrom};

const FORMAT: &str = "E57";

/// Logical (CRC-stripped) view of an E57 file's pages, CRC-checked as read.
struct Pages {
    r: Box<dyn ReadSeek>,
    page: u64,
    data: u64,
    pages: u64,
    loaded: Option<u64>,
    buf: Vec<u8>,
    pos: u64,
}

impl Pages {
    fn new(mut r: Box<dyn ReadSeek>, page: u64) -> std::io::Result<Self> {
        let len = r.seek(SeekFrom::End(0))?;
        Ok(Self {
            r,
            page,
            data: page - 4,
            pages: len / page,
            loaded: None,
            buf: vec![0; page as usize],
            pos: 0,
        })
    }

    fn seek_physical(&mut self, phys: u64) {
        self.pos = phys - (phys / self.page) * 4;
    }

    fn load(&mut self, p: u64) -> std::result::Result<(), String> {
        if p >= self.pages {
            return Err("truncated: data runs past the end of the file".into());
        }
        self.r
            .seek(SeekFrom::Start(p * self.page))
            .map_err(|e| e.to_string())?;
        self.r
            .read_exact(&mut self.buf)
            .map_err(|e| e.to_string())?;
        let d = self.data as usize;
        let crc = crc32c::crc32c(&self.buf[..d]).to_be_bytes();
        if crc != self.buf[d..] {
            return Err(format!("page {p} fails its checksum"));
        }
        self.loaded = Some(p);
        Ok(())
    }

    fn read_exact(&mut self, out: &mut [u8]) -> std::result::Result<(), String> {
        let mut done = 0;
        while done < out.len() {
            let p = self.pos / self.data;
            if self.loaded != Some(p) {
                self.load(p)?;
            }
            let off = (self.pos % self.data) as usize;
            let k = (self.data as usize - off).min(out.len() - done);
            out[done..done + k].copy_from_slice(&self.buf[off..off + k]);
            done += k;
            self.pos += k as u64;
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug)]
enum Kind {
    /// Bit-packed `value - min`; `scale`/`offset` are 1/0 for plain integers.
    Packed {
        min: i64,
        bits: u32,
        scale: f64,
        offset: f64,
        scaled: bool,
    },
    F32,
    F64,
}

impl Kind {
    fn of(dt: &RecordDataType) -> Self {
        let bits = |min: i64, max: i64| {
            let range = max as i128 - min as i128;
            if range > 0 {
                range.ilog2() + 1
            } else {
                0
            }
        };
        match *dt {
            RecordDataType::Single { .. } => Kind::F32,
            RecordDataType::Double { .. } => Kind::F64,
            RecordDataType::Integer { min, max } => Kind::Packed {
                min,
                bits: bits(min, max),
                scale: 1.0,
                offset: 0.0,
                scaled: false,
            },
            RecordDataType::ScaledInteger {
                min,
                max,
                scale,
                offset,
            } => Kind::Packed {
                min,
                bits: bits(min, max),
                scale,
                offset,
                scaled: true,
            },
        }
    }
    fn bits(self) -> u32 {
        match self {
            Kind::Packed { bits, .. } => bits,
            Kind::F32 => 32,
            Kind::F64 => 64,
        }
    }
}

/// One field's bytestream: pending bytes, a bit cursor, decoded values.
struct Stream {
    kind: Kind,
    bytes: Vec<u8>,
    bit: usize,
    out: Vec<f64>,
}

impl Stream {
    fn available(&self) -> Option<usize> {
        let b = self.kind.bits() as usize;
        (b > 0).then(|| (self.bytes.len() * 8 - self.bit) / b)
    }

    fn append(&mut self, data: &[u8]) {
        let consumed = self.bit / 8;
        self.bytes.drain(..consumed);
        self.bit -= consumed * 8;
        self.bytes.extend_from_slice(data);
    }

    /// Decode `n` values into `out` (which is cleared).
    fn decode(&mut self, n: usize) {
        self.out.clear();
        self.out.reserve(n);
        match self.kind {
            Kind::Packed {
                min,
                bits: 0,
                scale,
                offset,
                scaled,
            } => {
                let v = if scaled {
                    min as f64 * scale + offset
                } else {
                    min as f64
                };
                self.out.resize(n, v);
            }
            Kind::Packed {
                min,
                bits,
                scale,
                offset,
                scaled,
            } => {
                let len = self.bytes.len();
                // Eight bytes of slack let every value be read as one u64 (or u128).
                self.bytes.extend_from_slice(&[0u8; 16]);
                let b = &self.bytes;
                let mut bit = self.bit;
                let value = |raw: u64| {
                    let v = (raw as i128 + min as i128) as i64;
                    if scaled {
                        v as f64 * scale + offset
                    } else {
                        v as f64
                    }
                };
                if bits <= 56 {
                    let mask = (1u64 << bits) - 1;
                    for _ in 0..n {
                        let at = bit / 8;
                        let word = u64::from_le_bytes(b[at..at + 8].try_into().expect("slack"));
                        self.out.push(value((word >> (bit % 8)) & mask));
                        bit += bits as usize;
                    }
                } else {
                    let mask = if bits >= 64 {
                        u64::MAX
                    } else {
                        (1u64 << bits) - 1
                    };
                    for _ in 0..n {
                        let at = bit / 8;
                        let word = u128::from_le_bytes(b[at..at + 16].try_into().expect("slack"));
                        self.out.push(value(((word >> (bit % 8)) as u64) & mask));
                        bit += bits as usize;
                    }
                }
                self.bit = bit;
                self.bytes.truncate(len);
            }
            Kind::F32 => {
                debug_assert!(self.bit.is_multiple_of(8));
                let at = self.bit / 8;
                for c in self.bytes[at..at + 4 * n].chunks_exact(4) {
                    self.out
                        .push(f32::from_le_bytes(c.try_into().expect("4 bytes")) as f64);
                }
                self.bit += 32 * n;
            }
            Kind::F64 => {
                let at = self.bit / 8;
                for c in self.bytes[at..at + 8 * n].chunks_exact(8) {
                    self.out
                        .push(f64::from_le_bytes(c.try_into().expect("8 bytes")));
                }
                self.bit += 64 * n;
            }
        }
    }
}

/// Normalisation range: limits, else the field type's range (as the crate).
fn range(
    limits: Option<(&Option<RecordValue>, &Option<RecordValue>)>,
    dt: Option<&RecordDataType>,
) -> Option<(f64, f64)> {
    let lim = limits.and_then(|(lo, hi)| match (lo, hi) {
        (Some(RecordValue::Double(a)), Some(RecordValue::Double(b))) => Some((*a, *b)),
        (Some(RecordValue::Single(a)), Some(RecordValue::Single(b))) => {
            Some((*a as f64, *b as f64))
        }
        (Some(RecordValue::Integer(a)), Some(RecordValue::Integer(b))) => {
            Some((*a as f64, *b as f64))
        }
        _ => None,
    });
    lim.or_else(|| {
        dt.map(|dt| match *dt {
            RecordDataType::Single { min, max } => (
                min.unwrap_or(f32::MIN) as f64,
                max.unwrap_or(f32::MAX) as f64,
            ),
            RecordDataType::Double { min, max } => {
                (min.unwrap_or(f64::MIN), max.unwrap_or(f64::MAX))
            }
            RecordDataType::ScaledInteger {
                min,
                max,
                scale,
                offset,
            } => (min as f64 * scale + offset, max as f64 * scale + offset),
            RecordDataType::Integer { min, max } => (min as f64, max as f64),
        })
    })
}

#[inline]
fn normalize(v: f64, (lo, hi): (f64, f64)) -> f32 {
    // NaN for an empty range, as the crate; callers map NaN to 0.
    ((v.clamp(lo, hi) - lo) * (1.0 / (hi - lo))) as f32
}

pub fn stream(
    src: &Source,
    pc: &e57::PointCloud,
    page_size: u64,
    info: &SetupInfo,
    setup: u32,
    chunk_size: usize,
    sink: &mut Sink<'_>,
) -> Result<SetupStats> {
    let (pose, fields) = (&info.pose, info.fields);
    let path = src.path();
    let bad = |d: String| Error::malformed(path, FORMAT, d);
    let corrupt = |d: String| {
        if d.contains("checksum") {
            Error::new(path, ErrorKind::Corrupt(d))
        } else {
            bad(d)
        }
    };
    if page_size <= 4 || page_size > 1 << 20 {
        return Err(bad(format!("page size {page_size} is invalid")));
    }
    let mut pages = Pages::new(src.open()?, page_size).map_err(|e| Error::io(path, e))?;
    let proto = &pc.prototype;
    let find = |n: RecordName| proto.iter().position(|r| r.name == n);
    // A coordinate or colour triple is usable only when all three fields exist.
    let triple = |a, b, c| match (find(a), find(b), find(c)) {
        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
        _ => None,
    };
    let xyz = triple(
        RecordName::CartesianX,
        RecordName::CartesianY,
        RecordName::CartesianZ,
    );
    let sph = triple(
        RecordName::SphericalRange,
        RecordName::SphericalAzimuth,
        RecordName::SphericalElevation,
    );
    let rgb = triple(
        RecordName::ColorRed,
        RecordName::ColorGreen,
        RecordName::ColorBlue,
    );
    let cart_state = find(RecordName::CartesianInvalidState);
    let sph_state = find(RecordName::SphericalInvalidState);
    let inten = find(RecordName::Intensity);
    let inten_bad = find(RecordName::IsIntensityInvalid);
    let color_bad = find(RecordName::IsColorInvalid);
    let (row_k, column_k) = (find(RecordName::RowIndex), find(RecordName::ColumnIndex));
    let il = pc
        .intensity_limits
        .as_ref()
        .map(|l| (&l.intensity_min, &l.intensity_max));
    let inten_range = inten.and_then(|k| range(il, Some(&proto[k].data_type)));
    let cl = pc.color_limits.as_ref();
    let color_range = rgb.map(|c| {
        [
            range(
                cl.map(|l| (&l.red_min, &l.red_max)),
                Some(&proto[c[0]].data_type),
            )
            .unwrap_or((0.0, 1.0)),
            range(
                cl.map(|l| (&l.green_min, &l.green_max)),
                Some(&proto[c[1]].data_type),
            )
            .unwrap_or((0.0, 1.0)),
            range(
                cl.map(|l| (&l.blue_min, &l.blue_max)),
                Some(&proto[c[2]].data_type),
            )
            .unwrap_or((0.0, 1.0)),
        ]
    });
    for r in [inten_range]
        .into_iter()
        .flatten()
        .chain(color_range.into_iter().flatten())
    {
        if r.1 - r.0 < 0.0 {
            return Err(bad(format!("invalid range: min={}, max={}", r.0, r.1)));
        }
    }

    let mut streams: Vec<Stream> = proto
        .iter()
        .map(|r| Stream {
            kind: Kind::of(&r.data_type),
            bytes: Vec::new(),
            bit: 0,
            out: Vec::new(),
        })
        .collect();
    // Section header: id 1, then length, data offset, index offset.
    pages.seek_physical(pc.file_offset);
    let mut head = [0u8; 32];
    pages.read_exact(&mut head).map_err(corrupt)?;
    if head[0] != 1 {
        return Err(bad("compressed vector section id is not 1".into()));
    }
    let data_offset = u64::from_le_bytes(head[16..24].try_into().expect("8 bytes"));
    pages.seek_physical(data_offset);

    let mut stats = SetupStats::default();
    let mut dropped = DropCounts::default();
    let mut bounds = Bounds::EMPTY;
    let chunk_size = chunk_size.max(1);
    let mut chunk = PointChunk::with_capacity(setup, fields, chunk_size);
    let mut remaining = pc.records;
    let mut sizes = Vec::new();
    let mut buf = Vec::new();
    while remaining > 0 {
        let start = pages.pos;
        let mut h = [0u8; 4];
        pages.read_exact(&mut h).map_err(corrupt)?;
        let packet_len = u16::from_le_bytes([h[2], h[3]]) as u64 + 1;
        if !packet_len.is_multiple_of(4) {
            return Err(bad(format!(
                "packet length {packet_len} is not a multiple of 4"
            )));
        }
        match h[0] {
            0 | 2 => {
                pages.pos = start + packet_len;
                continue;
            }
            1 => {}
            t => return Err(bad(format!("unknown packet type {t}"))),
        }
        let mut c = [0u8; 2];
        pages.read_exact(&mut c).map_err(corrupt)?;
        let count = u16::from_le_bytes(c) as usize;
        if count != streams.len() {
            return Err(bad(format!(
                "a data packet has {count} bytestreams, the prototype {}",
                streams.len()
            )));
        }
        sizes.resize(count * 2, 0);
        pages.read_exact(&mut sizes).map_err(corrupt)?;
        for (k, s) in streams.iter_mut().enumerate() {
            let n = u16::from_le_bytes([sizes[2 * k], sizes[2 * k + 1]]) as usize;
            buf.resize(n, 0);
            pages.read_exact(&mut buf).map_err(corrupt)?;
            s.append(&buf);
        }
        if pages.pos - start > packet_len {
            return Err(bad(format!(
                "a data packet's bytestreams overrun its length of {packet_len} bytes"
            )));
        }
        pages.pos = start + packet_len;
        let n = streams
            .iter()
            .filter_map(Stream::available)
            .min()
            .map_or(remaining, |a| (a as u64).min(remaining)) as usize;
        if n == 0 {
            continue;
        }
        for s in &mut streams {
            s.decode(n);
        }
        remaining -= n as u64;
        let col = |k: usize, i: usize| streams[k].out[i];
        for i in 0..n {
            let state = |k: Option<usize>, present: bool| -> Result<i64> {
                let v = match k {
                    Some(k) => col(k, i) as i64,
                    None if present => 0,
                    None => 2,
                };
                if (0..=2).contains(&v) {
                    Ok(v)
                } else {
                    Err(bad(format!("invalid state value {v}")))
                }
            };
            let cs = state(cart_state, xyz.is_some())?;
            let p = match (xyz, cs) {
                (Some(k), 0) => Some([col(k[0], i), col(k[1], i), col(k[2], i)]),
                _ => None,
            };
            let p = match p {
                Some(p) => p,
                None => {
                    let ss = state(sph_state, sph.is_some())?;
                    match (sph, ss) {
                        (Some(k), 0) => {
                            let (r, az, el) = (col(k[0], i), col(k[1], i), col(k[2], i));
                            let ce = el.cos();
                            [r * ce * az.cos(), r * ce * az.sin(), r * el.sin()]
                        }
                        _ => {
                            if (xyz.is_some() && cs == 1) || (sph.is_some() && ss == 1) {
                                dropped.direction_only += 1;
                            } else {
                                dropped.flagged_invalid += 1;
                            }
                            continue;
                        }
                    }
                }
            };
            if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
                dropped.non_finite += 1;
                continue;
            }
            if p == [0.0; 3] {
                dropped.missing_return += 1;
                continue;
            }
            let q = pose.apply(p);
            bounds.include(q);
            chunk.positions.push(q);
            if fields.intensity {
                let flag = inten_bad.map_or(0, |k| col(k, i) as i64);
                let v = match (inten, flag) {
                    (Some(k), 0) => inten_range.map_or(0.0, |r| normalize(col(k, i), r)),
                    (_, 0 | 1) => 0.0,
                    (_, f) => return Err(bad(format!("intensity invalid state value {f}"))),
                };
                chunk.intensity.push(crate::unit(v));
            }
            if fields.color {
                let flag = color_bad.map_or(0, |k| col(k, i) as i64);
                let c = match (rgb, color_range, flag) {
                    (Some(c), Some(r), 0) => {
                        [0, 1, 2].map(|j| (normalize(col(c[j], i), r[j]) * 255.0 + 0.5) as u8)
                    }
                    (_, _, 0 | 1) => [0, 0, 0],
                    (_, _, f) => return Err(bad(format!("colour invalid state value {f}"))),
                };
                chunk.color.push(c);
            }
            if fields.row_column {
                let rc = |k: Option<usize>| {
                    k.map_or(0, |k| (col(k, i) as i64).clamp(0, u32::MAX as i64) as u32)
                };
                chunk.row_column.push([rc(row_k), rc(column_k)]);
            }
            if chunk.len() >= chunk_size {
                stats.deliver(path, &chunk, sink)?;
                chunk.clear();
            }
        }
    }
    stats.deliver(path, &chunk, sink)?;
    stats.dropped = dropped;
    stats.bounds = bounds;
    Ok(stats)
}
