//! PLY, ASCII and binary (both endiannesses), read by our own streaming
//! parser: point clouds (x y z, optional intensity, colour, `label`,
//! `instance`) and meshes (faces with `vertex_indices`, vertex colours and
//! UVs, MeshLab's `comment TextureFile`).
//!
//! Header counts are checked against the bytes left in the file before any
//! buffer is sized by them.

use crate::error::{Error, ErrorKind, Result};
use crate::lines::LineBlocks;
use crate::source::{ReadSeek, Source};
use crate::text::parse_numbers;
use crate::{SetupStats, Sink};
use scene::{Bounds, DropCounts, Fields, Material, Mesh, PointChunk, Pose, SetupInfo};
use std::io::{Read, Seek, SeekFrom};

const FORMAT: &str = "PLY";
/// Longest header we accept; real ones are a few hundred bytes.
const MAX_HEADER: usize = 1 << 20;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Ascii,
    BinaryLe,
    BinaryBe,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    F32,
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }
    pub fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::F64 => 8,
        }
    }
    fn is_float(self) -> bool {
        matches!(self, Scalar::F32 | Scalar::F64)
    }
    #[inline]
    fn decode(self, b: &[u8], enc: Encoding) -> f64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let a: [u8; $n] = b[..$n]
                    .try_into()
                    .expect("record slice sized by the layout");
                (if enc == Encoding::BinaryBe {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => rd!(i16, 2),
            Scalar::U16 => rd!(u16, 2),
            Scalar::I32 => rd!(i32, 4),
            Scalar::U32 => rd!(u32, 4),
            Scalar::F32 => rd!(f32, 4),
            Scalar::F64 => rd!(f64, 8),
        }
    }
    /// Largest value of an integer type (for normalising).
    fn int_max(self) -> f64 {
        match self {
            Scalar::I8 => 127.0,
            Scalar::U8 => 255.0,
            Scalar::I16 => 32767.0,
            Scalar::U16 => 65535.0,
            Scalar::I32 => i32::MAX as f64,
            Scalar::U32 => u32::MAX as f64,
            Scalar::F32 | Scalar::F64 => 1.0,
        }
    }
}

#[derive(Clone, Debug)]
pub enum PropKind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Clone, Debug)]
pub struct Property {
    pub name: String,
    pub kind: PropKind,
}

#[derive(Clone, Debug)]
pub struct Element {
    pub name: String,
    pub count: u64,
    pub props: Vec<Property>,
}

impl Element {
    /// Byte size of one record when every property is scalar.
    fn fixed_stride(&self) -> Option<usize> {
        self.props
            .iter()
            .map(|p| {
                if let PropKind::Scalar(s) = p.kind {
                    Some(s.size())
                } else {
                    None
                }
            })
            .sum()
    }
    fn min_record_bytes(&self, enc: Encoding) -> u64 {
        if enc == Encoding::Ascii {
            // At least one digit and a separator per value.
            return 2 * self.props.len().max(1) as u64;
        }
        self.props
            .iter()
            .map(|p| match p.kind {
                PropKind::Scalar(s) => s.size() as u64,
                PropKind::List { count, .. } => count.size() as u64,
            })
            .sum::<u64>()
            .max(1)
    }
    fn find(&self, names: &[&str]) -> Option<usize> {
        names
            .iter()
            .find_map(|n| self.props.iter().position(|p| p.name == *n))
    }
}

#[derive(Clone, Debug)]
pub struct Header {
    pub encoding: Encoding,
    pub elements: Vec<Element>,
    pub comments: Vec<String>,
    /// Bytes up to and including `end_header\n`.
    pub len: u64,
}

impl Header {
    pub fn element(&self, name: &str) -> Option<(usize, &Element)> {
        self.elements
            .iter()
            .enumerate()
            .find(|(_, e)| e.name == name)
    }
    pub fn is_mesh(&self) -> bool {
        self.element("face").is_some_and(|(_, e)| e.count > 0)
    }
}

fn bad(src: &Source, detail: impl Into<String>) -> Error {
    Error::malformed(src.path(), FORMAT, detail)
}

pub fn read_header(src: &Source) -> Result<Header> {
    if src.is_empty()? {
        return Err(Error::new(src.path(), ErrorKind::Empty));
    }
    let head = src.head(MAX_HEADER)?;
    if !head.starts_with(b"ply\n") && !head.starts_with(b"ply\r\n") {
        return Err(bad(src, "missing the 'ply' magic line"));
    }
    let end = find_sub(&head, b"end_header")
        .ok_or_else(|| bad(src, "no end_header within the first 1 MiB"))?;
    let nl = memchr::memchr(b'\n', &head[end..])
        .ok_or_else(|| bad(src, "end_header line is not terminated"))?;
    let len = (end + nl + 1) as u64;
    let text = std::str::from_utf8(&head[..end]).map_err(|_| bad(src, "header is not text"))?;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    let mut comments = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let t: Vec<&str> = line.split_whitespace().collect();
        let at = |m: &str| bad(src, format!("header line {}: {m}: {line:?}", i + 1));
        match t.first().copied() {
            None => {}
            Some("format") => {
                encoding = Some(match t.get(1).copied() {
                    Some("ascii") => Encoding::Ascii,
                    Some("binary_little_endian") => Encoding::BinaryLe,
                    Some("binary_big_endian") => Encoding::BinaryBe,
                    _ => return Err(at("unknown format")),
                })
            }
            Some("comment") | Some("obj_info") => {
                comments.push(line.split_once(' ').map_or("", |x| x.1).trim().to_string())
            }
            Some("element") => {
                if t.len() != 3 {
                    return Err(at("expected 'element NAME COUNT'"));
                }
                let count = t[2]
                    .parse::<u64>()
                    .map_err(|_| at("element count is not a number"))?;
                elements.push(Element {
                    name: t[1].to_string(),
                    count,
                    props: Vec::new(),
                });
            }
            Some("property") => {
                let el = elements
                    .last_mut()
                    .ok_or_else(|| at("property before any element"))?;
                let prop = if t.get(1) == Some(&"list") {
                    if t.len() != 5 {
                        return Err(at("expected 'property list COUNT_TYPE ITEM_TYPE NAME'"));
                    }
                    let count = Scalar::parse(t[2])
                        .ok_or_else(|| at(&format!("unknown property type '{}'", t[2])))?;
                    let item = Scalar::parse(t[3])
                        .ok_or_else(|| at(&format!("unknown property type '{}'", t[3])))?;
                    if count.is_float() {
                        return Err(at("a list count must be an integer type"));
                    }
                    Property {
                        name: t[4].to_string(),
                        kind: PropKind::List { count, item },
                    }
                } else {
                    if t.len() != 3 {
                        return Err(at("expected 'property TYPE NAME'"));
                    }
                    let s = Scalar::parse(t[1])
                        .ok_or_else(|| at(&format!("unknown property type '{}'", t[1])))?;
                    Property {
                        name: t[2].to_string(),
                        kind: PropKind::Scalar(s),
                    }
                };
                el.props.push(prop);
            }
            Some(other) => return Err(at(&format!("unknown header keyword '{other}'"))),
        }
    }
    let encoding = encoding.ok_or_else(|| bad(src, "no format line"))?;
    // No count may claim more records than the bytes after the header can hold.
    let body = src.len()?.saturating_sub(len);
    let mut need = 0u64;
    for e in &elements {
        let n = e
            .count
            .checked_mul(e.min_record_bytes(encoding))
            .ok_or_else(|| {
                bad(
                    src,
                    format!("element '{}' count {} overflows", e.name, e.count),
                )
            })?;
        need = need.saturating_add(n);
        if need > body {
            return Err(bad(
                src,
                format!("header claims {} '{}' records, more than the {body} bytes after the header can hold", e.count, e.name),
            ));
        }
    }
    Ok(Header {
        encoding,
        elements,
        comments,
        len,
    })
}

fn find_sub(h: &[u8], n: &[u8]) -> Option<usize> {
    h.windows(n.len()).position(|w| w == n)
}

/// Where each vertex attribute lives in a record.
struct VertexLayout {
    xyz: [usize; 3],
    intensity: Option<usize>,
    rgb: Option<[usize; 3]>,
    label: Option<usize>,
    instance: Option<usize>,
    ignored: Vec<String>,
}

fn vertex_layout(src: &Source, el: &Element) -> Result<VertexLayout> {
    let need = |n: &str| {
        el.find(&[n])
            .ok_or_else(|| bad(src, format!("vertex element has no '{n}' property")))
    };
    let xyz = [need("x")?, need("y")?, need("z")?];
    let intensity = el.find(&[
        "intensity",
        "scalar_intensity",
        "scalar_Intensity",
        "reflectance",
    ]);
    let rgb = match (
        el.find(&["red", "r", "diffuse_red"]),
        el.find(&["green", "g", "diffuse_green"]),
        el.find(&["blue", "b", "diffuse_blue"]),
    ) {
        (Some(r), Some(g), Some(b)) => Some([r, g, b]),
        _ => None,
    };
    let label = el.find(&["label", "scalar_label", "semantic"]);
    let instance = el.find(&["instance", "scalar_instance", "instance_id", "object_id"]);
    let mut used: Vec<usize> = xyz.to_vec();
    used.extend(intensity);
    used.extend(rgb.into_iter().flatten());
    used.extend(label);
    used.extend(instance);
    for &k in &used {
        if let PropKind::List { .. } = el.props[k].kind {
            return Err(bad(
                src,
                format!(
                    "vertex property '{}' is a list; a scalar is required",
                    el.props[k].name
                ),
            ));
        }
    }
    // Normals and our own `setup` column are expected in point PLYs: not worth a warning.
    const QUIET: [&str; 4] = ["nx", "ny", "nz", "setup"];
    let ignored = (0..el.props.len())
        .filter(|k| !used.contains(k) && !QUIET.contains(&el.props[*k].name.as_str()))
        .map(|k| el.props[k].name.clone())
        .collect();
    Ok(VertexLayout {
        xyz,
        intensity,
        rgb,
        label,
        instance,
        ignored,
    })
}

fn scalar(el: &Element, k: usize) -> Scalar {
    match el.props[k].kind {
        PropKind::Scalar(s) => s,
        PropKind::List { item, .. } => item,
    }
}

pub struct PlyIndex {
    pub header: Header,
    pub setup: SetupInfo,
    pub warnings: Vec<String>,
}

pub fn index(src: &Source) -> Result<PlyIndex> {
    let header = read_header(src)?;
    let (_, el) = header
        .element("vertex")
        .ok_or_else(|| bad(src, "no vertex element"))?;
    let layout = vertex_layout(src, el)?;
    let mut warnings = Vec::new();
    if !layout.ignored.is_empty() {
        warnings.push(format!(
            "{}: PLY vertex properties not used: {}",
            src.path().display(),
            layout.ignored.join(", ")
        ));
    }
    let setup = SetupInfo {
        name: src
            .path()
            .file_stem()
            .map_or("cloud".into(), |s| s.to_string_lossy().into_owned()),
        pose: Pose::default(),
        fields: Fields {
            intensity: layout.intensity.is_some(),
            color: layout.rgb.is_some(),
            row_column: false,
            label: layout.label.is_some(),
            instance: layout.instance.is_some(),
        },
        records: Some(el.count),
        guid: None,
    };
    Ok(PlyIndex {
        header,
        setup,
        warnings,
    })
}

/// A cursor over element records that yields each record's values as f64.
struct RecordReader {
    enc: Encoding,
    reader: Box<dyn ReadSeek>,
    /// ASCII: the pending block of lines and where we are in it.
    ascii: Option<(LineBlocks, Vec<u8>, usize)>,
    buf: Vec<u8>,
}

impl RecordReader {
    fn new(src: &Source, h: &Header) -> Result<Self> {
        let mut reader = src.open()?;
        reader
            .seek(SeekFrom::Start(h.len))
            .map_err(|e| Error::io(src.path(), e))?;
        let ascii = if h.encoding == Encoding::Ascii {
            Some((
                LineBlocks::new(
                    src.open()?,
                    h.len,
                    Some(src.len()?.saturating_sub(h.len)),
                    4 << 20,
                )
                .map_err(|e| Error::io(src.path(), e))?,
                Vec::new(),
                0,
            ))
        } else {
            None
        };
        Ok(Self {
            enc: h.encoding,
            reader,
            ascii,
            buf: Vec::new(),
        })
    }

    /// Next ASCII line (non-empty).
    fn ascii_line(&mut self, src: &Source) -> Result<Vec<u8>> {
        let (blocks, block, pos) = self.ascii.as_mut().expect("ascii reader");
        loop {
            if *pos >= block.len() {
                match blocks.next_block().map_err(|e| Error::io(src.path(), e))? {
                    Some(b) => {
                        *block = b;
                        *pos = 0;
                    }
                    None => return Err(bad(src, "unexpected end of file in the body")),
                }
            }
            let end = memchr::memchr(b'\n', &block[*pos..]).map_or(block.len(), |e| *pos + e + 1);
            let line = crate::text::trim(&block[*pos..end]).to_vec();
            *pos = end;
            if !line.is_empty() {
                return Ok(line);
            }
        }
    }

    /// Read one record: scalar values and list contents, flattened per property.
    fn record(&mut self, src: &Source, el: &Element, out: &mut Vec<Vec<f64>>) -> Result<()> {
        out.resize_with(el.props.len(), Vec::new);
        if self.enc == Encoding::Ascii {
            let line = self.ascii_line(src)?;
            let mut vals = vec![0f64; crate::text::count_tokens(&line)];
            parse_numbers(&line, &mut vals).map_err(|t| {
                bad(
                    src,
                    format!("'{}' record: value {} is not a number", el.name, t + 1),
                )
            })?;
            let mut it = vals.into_iter();
            for (k, p) in el.props.iter().enumerate() {
                out[k].clear();
                let short = || bad(src, format!("'{}' record has too few values", el.name));
                match p.kind {
                    PropKind::Scalar(_) => out[k].push(it.next().ok_or_else(short)?),
                    PropKind::List { .. } => {
                        let n = it.next().ok_or_else(short)?;
                        if !(0.0..=1e6).contains(&n) || n.fract() != 0.0 {
                            return Err(bad(
                                src,
                                format!("'{}' list length {n} is invalid", p.name),
                            ));
                        }
                        for _ in 0..n as usize {
                            out[k].push(it.next().ok_or_else(short)?);
                        }
                    }
                }
            }
            return Ok(());
        }
        for (k, p) in el.props.iter().enumerate() {
            out[k].clear();
            match p.kind {
                PropKind::Scalar(s) => {
                    self.fill(src, s.size())?;
                    out[k].push(s.decode(&self.buf, self.enc));
                }
                PropKind::List { count, item } => {
                    self.fill(src, count.size())?;
                    let n = count.decode(&self.buf, self.enc);
                    if !(0.0..=1e6).contains(&n) {
                        return Err(bad(src, format!("'{}' list length {n} is invalid", p.name)));
                    }
                    let n = n as usize;
                    self.fill(src, n * item.size())?;
                    for i in 0..n {
                        out[k].push(item.decode(&self.buf[i * item.size()..], self.enc));
                    }
                }
            }
        }
        Ok(())
    }

    fn fill(&mut self, src: &Source, n: usize) -> Result<()> {
        self.buf.resize(n, 0);
        self.reader.read_exact(&mut self.buf).map_err(|e| {
            if e.kind() == std::io::ErrorKind::UnexpectedEof {
                bad(src, "truncated: the body ends before the header's counts")
            } else {
                Error::io(src.path(), e)
            }
        })
    }

    fn skip_element(&mut self, src: &Source, el: &Element) -> Result<()> {
        if self.enc != Encoding::Ascii {
            if let Some(stride) = el.fixed_stride() {
                let n = el.count.saturating_mul(stride as u64) as i64;
                self.reader
                    .seek(SeekFrom::Current(n))
                    .map_err(|e| Error::io(src.path(), e))?;
                return Ok(());
            }
        }
        let mut tmp = Vec::new();
        for _ in 0..el.count {
            self.record(src, el, &mut tmp)?;
        }
        Ok(())
    }
}

/// Decides how intensity values become [0, 1], from the type or, for floats,
/// from the first chunk (unit floats, Leica 12-bit, or 16-bit).
fn intensity_mapper(s: Scalar, first: &[f64]) -> impl Fn(f64) -> f32 {
    let (lo, hi) = if s.is_float() {
        let max = first.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let min = first.iter().cloned().fold(f64::INFINITY, f64::min);
        if min >= 0.0 && max <= 1.0 {
            (0.0, 1.0)
        } else if min >= -2048.0 && max <= 2047.0 && min < 0.0 {
            (-2048.0, 2047.0)
        } else if max <= 255.0 {
            (0.0, 255.0)
        } else {
            (0.0, 65535.0)
        }
    } else if s == Scalar::I16 && first.iter().all(|v| (-2048.0..=2047.0).contains(v)) {
        (-2048.0, 2047.0)
    } else {
        (0.0, s.int_max())
    };
    move |v| (((v - lo) / (hi - lo)).clamp(0.0, 1.0)) as f32
}

pub fn stream(
    src: &Source,
    idx: &PlyIndex,
    setup_id: u32,
    chunk_size: usize,
    sink: &mut Sink<'_>,
) -> Result<SetupStats> {
    let h = &idx.header;
    let (vi, el) = h
        .element("vertex")
        .ok_or_else(|| bad(src, "no vertex element"))?;
    let layout = vertex_layout(src, el)?;
    let mut rr = RecordReader::new(src, h)?;
    for e in &h.elements[..vi] {
        rr.skip_element(src, e)?;
    }
    let fields = idx.setup.fields;
    let chunk_size = chunk_size.max(1);
    let mut stats = SetupStats::default();
    let mut dropped = DropCounts::default();
    let mut bounds = Bounds::EMPTY;
    let stride = el.fixed_stride().filter(|_| h.encoding != Encoding::Ascii);
    let mut offsets = vec![0usize; el.props.len()];
    if stride.is_some() {
        let mut o = 0;
        for (k, p) in el.props.iter().enumerate() {
            offsets[k] = o;
            o += match p.kind {
                PropKind::Scalar(s) => s.size(),
                PropKind::List { .. } => 0,
            };
        }
    }
    let mut rec: Vec<Vec<f64>> = Vec::new();
    let mut vals = vec![0f64; el.props.len()];
    let mut remaining = el.count;
    let mut mapper: Option<Box<dyn Fn(f64) -> f32>> = None;
    let mut raw_block = Vec::new();
    while remaining > 0 {
        let n = remaining.min(chunk_size as u64) as usize;
        remaining -= n as u64;
        // Gather this chunk's raw values: rows of `vals`.
        let mut rows: Vec<f64> = Vec::with_capacity(n * el.props.len());
        if let Some(stride) = stride {
            raw_block.resize(n * stride, 0);
            rr.reader.read_exact(&mut raw_block).map_err(|e| {
                if e.kind() == std::io::ErrorKind::UnexpectedEof {
                    bad(
                        src,
                        "truncated: the body ends before the header's vertex count",
                    )
                } else {
                    Error::io(src.path(), e)
                }
            })?;
            for r in raw_block.chunks_exact(stride) {
                for (k, &o) in offsets.iter().enumerate() {
                    rows.push(scalar(el, k).decode(&r[o..], h.encoding));
                }
            }
        } else {
            for _ in 0..n {
                rr.record(src, el, &mut rec)?;
                for (k, v) in rec.iter().enumerate() {
                    vals[k] = v.first().copied().unwrap_or(0.0);
                }
                rows.extend_from_slice(&vals);
            }
        }
        let np = el.props.len();
        if mapper.is_none() {
            if let Some(ik) = layout.intensity {
                let first: Vec<f64> = rows.chunks_exact(np).map(|r| r[ik]).collect();
                mapper = Some(Box::new(intensity_mapper(scalar(el, ik), &first)));
            }
        }
        let color_scale = layout.rgb.map(|c| {
            let s = scalar(el, c[0]);
            if s.is_float() {
                255.0
            } else {
                255.0 / s.int_max()
            }
        });
        let mut chunk = PointChunk::with_capacity(setup_id, fields, n);
        for r in rows.chunks_exact(np) {
            let p = [r[layout.xyz[0]], r[layout.xyz[1]], r[layout.xyz[2]]];
            if !p.iter().all(|v| v.is_finite()) {
                dropped.non_finite += 1;
                continue;
            }
            bounds.include(p);
            chunk.positions.push(p);
            if let (Some(k), Some(m)) = (layout.intensity, &mapper) {
                chunk.intensity.push(m(r[k]));
            }
            if let (Some(c), Some(s)) = (layout.rgb, color_scale) {
                chunk
                    .color
                    .push(c.map(|k| (r[k] * s).round().clamp(0.0, 255.0) as u8));
            }
            if let Some(k) = layout.label {
                chunk.label.push(r[k] as i32);
            }
            if let Some(k) = layout.instance {
                chunk.instance.push(r[k] as i32);
            }
        }
        stats.deliver(src.path(), &chunk, sink)?;
    }
    stats.dropped = dropped;
    stats.bounds = bounds;
    Ok(stats)
}

/// Read a PLY mesh: vertices (with optional normals, colours, UVs) and faces
/// (polygons fanned into triangles). `texture` resolves `comment TextureFile`.
pub fn read_mesh(
    src: &Source,
    texture: &dyn Fn(&str) -> Result<scene::Texture>,
) -> Result<(Mesh, Vec<String>)> {
    let h = read_header(src)?;
    let mut rr = RecordReader::new(src, &h)?;
    let mut mesh = Mesh::default();
    let mut warnings = Vec::new();
    let mut rec = Vec::new();
    let mut n_vertices = 0u64;
    for el in &h.elements {
        match el.name.as_str() {
            "vertex" => {
                let layout = vertex_layout(src, el)?;
                let nrm = match (el.find(&["nx"]), el.find(&["ny"]), el.find(&["nz"])) {
                    (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                    _ => None,
                };
                let uv = match (
                    el.find(&["s", "u", "texture_u", "texture_s"]),
                    el.find(&["t", "v", "texture_v", "texture_t"]),
                ) {
                    (Some(a), Some(b)) => Some([a, b]),
                    _ => None,
                };
                let alpha = el.find(&["alpha"]);
                let cscale = layout.rgb.map(|c| {
                    if scalar(el, c[0]).is_float() {
                        255.0
                    } else {
                        255.0 / scalar(el, c[0]).int_max()
                    }
                });
                n_vertices = el.count;
                // Capacity is safe: the count was checked against the file size.
                mesh.positions.reserve(el.count as usize);
                for _ in 0..el.count {
                    rr.record(src, el, &mut rec)?;
                    let g = |k: usize| rec[k].first().copied().unwrap_or(0.0);
                    let p = [g(layout.xyz[0]), g(layout.xyz[1]), g(layout.xyz[2])];
                    if !p.iter().all(|v| v.is_finite()) {
                        return Err(bad(
                            src,
                            format!(
                                "vertex {} has a non-finite coordinate",
                                mesh.positions.len()
                            ),
                        ));
                    }
                    mesh.positions.push(p.map(|v| v as f32));
                    if let Some(k) = nrm {
                        mesh.normals.push(k.map(|k| g(k) as f32));
                    }
                    if let Some(k) = uv {
                        mesh.uvs.push(k.map(|k| g(k) as f32));
                    }
                    if let (Some(c), Some(s)) = (layout.rgb, cscale) {
                        let a = alpha.map_or(255.0, |k| (g(k) * s).clamp(0.0, 255.0));
                        let [r, gg, b] = c.map(|k| (g(k) * s).round().clamp(0.0, 255.0) as u8);
                        mesh.colors.push([r, gg, b, a as u8]);
                    }
                }
            }
            "face" => {
                let k = el
                    .find(&["vertex_indices", "vertex_index"])
                    .ok_or_else(|| bad(src, "face element has no 'vertex_indices' list"))?;
                for f in 0..el.count {
                    rr.record(src, el, &mut rec)?;
                    let idx = &rec[k];
                    if idx
                        .iter()
                        .any(|&i| i < 0.0 || i >= n_vertices as f64 || i.fract() != 0.0)
                    {
                        return Err(bad(
                            src,
                            format!("face {f} refers to a vertex outside 0..{n_vertices}"),
                        ));
                    }
                    for j in 2..idx.len() {
                        mesh.triangles
                            .push([idx[0] as u32, idx[j - 1] as u32, idx[j] as u32]);
                    }
                }
            }
            other => {
                warnings.push(format!(
                    "{}: PLY element '{other}' ignored",
                    src.path().display()
                ));
                rr.skip_element(src, el)?;
            }
        }
    }
    let tex_name = h
        .comments
        .iter()
        .find_map(|c| c.strip_prefix("TextureFile ").map(|s| s.trim().to_string()));
    let mut material = Material::default();
    if let Some(name) = tex_name {
        material.name = name.clone();
        material.texture = Some(texture(&name)?);
    }
    mesh.materials.push(material);
    mesh.validate().map_err(|e| bad(src, e))?;
    Ok((mesh, warnings))
}

/// Peek: is this PLY a mesh (has faces)?
pub fn is_mesh(src: &Source) -> Result<bool> {
    Ok(read_header(src)?.is_mesh())
}
