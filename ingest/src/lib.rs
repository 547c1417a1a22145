//! Streaming readers for terrestrial-laser-scanner exports and meshes.
//!
//! [`ScanFile::open`] reads a file's headers (setups, poses, fields, images);
//! [`ScanFile::read_setup`] streams one setup's points in bounded
//! [`PointChunk`]s to a consumer; [`read_setups_parallel`] streams many
//! setups at once, one reader per rayon thread. Nothing collects a whole
//! setup. Meshes are small by comparison and read whole by [`read_mesh`].
//!
//! Positions come out in the file's registered frame (pose applied, axes as
//! written, f64); conversion to the Y-up scene frame is `scene::frame`'s job.

pub mod e57;
pub mod e57_fast;
pub mod e57_write;
pub mod error;
pub mod fuzzing;
pub mod gltf;
pub mod las;
mod lines;
pub mod obj;
pub mod ply;
pub mod pts;
pub mod ptx;
pub mod resolve;
pub mod source;
pub mod text;
pub mod textscan;

pub use error::{Error, ErrorKind, Result};
pub use source::Source;

use rayon::prelude::*;
use scene::{Bounds, DropCounts, ImageInfo, Mesh, PointChunk, SetupInfo};
use std::path::Path;

/// A value clamped to [0, 1], NaN (e.g. from an empty normalisation range) as 0.
#[inline]
pub(crate) fn unit(v: f32) -> f32 {
    if v.is_nan() {
        0.0
    } else {
        v.clamp(0.0, 1.0)
    }
}

/// Consumer of a point stream; an `Err` stops the read.
pub type Sink<'a> = dyn FnMut(&PointChunk) -> std::result::Result<(), String> + 'a;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Format {
    E57,
    Ptx,
    Pts,
    Las,
    Laz,
    Ply,
    Obj,
    Gltf,
    Glb,
}

impl Format {
    pub fn name(self) -> &'static str {
        match self {
            Format::E57 => "e57",
            Format::Ptx => "ptx",
            Format::Pts => "pts",
            Format::Las => "las",
            Format::Laz => "laz",
            Format::Ply => "ply",
            Format::Obj => "obj",
            Format::Gltf => "gltf",
            Format::Glb => "glb",
        }
    }

    pub fn is_mesh_only(self) -> bool {
        matches!(self, Format::Obj | Format::Gltf | Format::Glb)
    }

    /// From magic bytes where the format has them, else from the extension;
    /// a known extension with the wrong magic is an error.
    pub fn detect(src: &Source) -> Result<Format> {
        let path = src.path();
        let head = src.head(16)?;
        if head.is_empty() {
            return Err(Error::new(path, ErrorKind::Empty));
        }
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        let by_magic = if head.starts_with(b"ASTM-E57") {
            Some(Format::E57)
        } else if head.starts_with(b"LASF") {
            Some(if ext == "laz" {
                Format::Laz
            } else {
                Format::Las
            })
        } else if head.starts_with(b"ply\n") || head.starts_with(b"ply\r\n") {
            Some(Format::Ply)
        } else if head.starts_with(b"glTF") {
            Some(Format::Glb)
        } else {
            None
        };
        let magic_of = |f: Format| match f {
            Format::E57 => Some("ASTM-E57"),
            Format::Las | Format::Laz => Some("LASF"),
            Format::Ply => Some("ply"),
            Format::Glb => Some("glTF"),
            _ => None,
        };
        let by_ext = match ext.as_str() {
            "e57" => Some(Format::E57),
            "ptx" => Some(Format::Ptx),
            "pts" => Some(Format::Pts),
            "las" => Some(Format::Las),
            "laz" => Some(Format::Laz),
            "ply" => Some(Format::Ply),
            "obj" => Some(Format::Obj),
            "gltf" => Some(Format::Gltf),
            "glb" => Some(Format::Glb),
            _ => None,
        };
        match (by_magic, by_ext) {
            (Some(m), _) => Ok(m),
            (None, Some(e)) => match magic_of(e) {
                Some(magic) => Err(Error::malformed(
                    path,
                    e.name_upper(),
                    format!(
                        "wrong magic: expected {magic:?}, found {:?}",
                        String::from_utf8_lossy(&head[..head.len().min(8)])
                    ),
                )),
                None => Ok(e),
            },
            (None, None) => Err(Error::new(
                path,
                ErrorKind::Unsupported(format!(
                    "unknown format (extension {ext:?}, no known magic)"
                )),
            )),
        }
    }

    fn name_upper(self) -> &'static str {
        match self {
            Format::E57 => "E57",
            Format::Ptx => "PTX",
            Format::Pts => "PTS",
            Format::Las => "LAS",
            Format::Laz => "LAZ",
            Format::Ply => "PLY",
            Format::Obj => "OBJ",
            Format::Gltf | Format::Glb => "glTF",
        }
    }
}

#[derive(Clone, Copy, Debug)]
pub struct ReadOptions {
    /// Points per chunk handed to the consumer (formats parsed in large
    /// blocks, PTX and PTS, hand over one block at a time).
    pub chunk_size: usize,
    /// Verify every E57 page checksum before reading.
    pub check_crc: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            chunk_size: 64 * 1024,
            check_crc: false,
        }
    }
}

/// What streaming one setup found.
#[derive(Clone, Debug, Default)]
pub struct SetupStats {
    pub valid: u64,
    pub dropped: DropCounts,
    /// Of the kept points, in the file's registered frame.
    pub bounds: Bounds,
}

impl SetupStats {
    /// Hand a chunk to the consumer and count it; empty chunks are not sent.
    pub(crate) fn deliver(
        &mut self,
        path: &Path,
        chunk: &PointChunk,
        sink: &mut Sink<'_>,
    ) -> Result<()> {
        if chunk.is_empty() {
            return Ok(());
        }
        self.valid += chunk.len() as u64;
        sink(chunk).map_err(|e| Error::new(path, ErrorKind::Consumer(e)))
    }
}

enum Inner {
    E57(e57::E57Index),
    Text(Vec<textscan::LineRun>),
    Las,
    Ply(Box<ply::PlyIndex>),
    /// A mesh file: `read_setup` streams its vertices.
    Mesh,
}

/// A scan file opened for streaming: headers read, points not yet.
pub struct ScanFile {
    pub source: Source,
    pub format: Format,
    pub setups: Vec<SetupInfo>,
    pub images: Vec<ImageInfo>,
    pub warnings: Vec<String>,
    /// Mesh files (OBJ, glTF, PLY with faces) have no setups of their own.
    pub is_mesh: bool,
    inner: Inner,
}

impl ScanFile {
    pub fn open(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<Self> {
        Self::from_source(Source::file(path), opts)
    }

    pub fn from_source(source: Source, opts: &ReadOptions) -> Result<Self> {
        let format = Format::detect(&source)?;
        let mut warnings = Vec::new();
        let mut images = Vec::new();
        let mut is_mesh = false;
        let (setups, inner) = match format {
            Format::E57 => {
                let idx = e57::index(&source, opts.check_crc)?;
                images = idx.images.clone();
                (idx.setups.clone(), Inner::E57(idx))
            }
            Format::Ptx => {
                let (scans, w) = ptx::index(&source)?;
                warnings = w;
                let setups = scans
                    .iter()
                    .map(|s| SetupInfo {
                        name: s.run.what.clone(),
                        pose: s.run.pose.clone(),
                        fields: s.run.fields(),
                        records: Some(s.run.lines),
                        guid: None,
                    })
                    .collect();
                (
                    setups,
                    Inner::Text(scans.into_iter().map(|s| s.run).collect()),
                )
            }
            Format::Pts => {
                let (runs, w) = pts::index(&source)?;
                warnings = w;
                let setups = runs
                    .iter()
                    .map(|r| SetupInfo {
                        name: r.what.clone(),
                        pose: r.pose.clone(),
                        fields: r.fields(),
                        records: Some(r.lines),
                        guid: None,
                    })
                    .collect();
                (setups, Inner::Text(runs))
            }
            Format::Las | Format::Laz => (vec![las::index(&source)?], Inner::Las),
            Format::Ply => {
                let idx = ply::index(&source)?;
                is_mesh = idx.header.is_mesh();
                warnings.clone_from(&idx.warnings);
                (vec![idx.setup.clone()], Inner::Ply(Box::new(idx)))
            }
            Format::Obj | Format::Gltf | Format::Glb => {
                is_mesh = true;
                (Vec::new(), Inner::Mesh)
            }
        };
        Ok(Self {
            source,
            format,
            setups,
            images,
            warnings,
            is_mesh,
            inner,
        })
    }

    pub fn path(&self) -> &Path {
        self.source.path()
    }

    /// Stream setup `index`'s points to `sink`; chunks carry `setup_id`.
    pub fn read_setup(
        &self,
        index: usize,
        setup_id: u32,
        opts: &ReadOptions,
        sink: &mut Sink<'_>,
    ) -> Result<SetupStats> {
        let src = &self.source;
        match &self.inner {
            Inner::E57(idx) => e57::stream(src, idx, index, setup_id, opts.chunk_size, sink),
            Inner::Text(runs) => textscan::stream(src, &runs[index], setup_id, sink),
            Inner::Las => las::stream(src, &self.setups[0], setup_id, opts.chunk_size, sink),
            Inner::Ply(idx) => ply::stream(src, idx, setup_id, opts.chunk_size, sink),
            Inner::Mesh => Err(Error::new(
                self.path(),
                ErrorKind::Unsupported("a mesh file has no scan setups".into()),
            )),
        }
    }
}

/// The files of one registered scan set, with the global offset that scene
/// products subtract before storing f32 (file frame, Z-up).
pub struct ScanSet {
    pub files: Vec<ScanFile>,
    pub offset: [f64; 3],
}

impl ScanSet {
    pub fn open(paths: &[impl AsRef<Path>], opts: &ReadOptions) -> Result<Self> {
        let files = paths
            .iter()
            .map(|p| ScanFile::open(p, opts))
            .collect::<Result<Vec<_>>>()?;
        let offset = choose_offset(&files, opts)?;
        Ok(Self { files, offset })
    }
}

/// Below this absolute coordinate f32 stays exact enough (≈ 1 mm at 10 km);
/// above it a global offset is taken.
const OFFSET_THRESHOLD: f64 = 10_000.0;

/// The scan set's global offset: the first point of the first setup, rounded
/// to 100 m, when coordinates are large; zero otherwise.
pub fn choose_offset(files: &[ScanFile], opts: &ReadOptions) -> Result<[f64; 3]> {
    let mut first = None;
    for f in files.iter().filter(|f| !f.setups.is_empty()) {
        let mut sink = |c: &PointChunk| -> std::result::Result<(), String> {
            first = c.positions.first().copied();
            Err("enough".into())
        };
        match f.read_setup(
            0,
            0,
            &ReadOptions {
                chunk_size: 1,
                ..*opts
            },
            &mut sink,
        ) {
            Ok(_)
            | Err(Error {
                kind: ErrorKind::Consumer(_),
                ..
            }) => {}
            Err(e) => return Err(e),
        }
        if first.is_some() {
            break;
        }
    }
    Ok(match first {
        Some(p) if p.iter().any(|v| v.abs() >= OFFSET_THRESHOLD) => {
            p.map(|v| (v / 100.0).round() * 100.0)
        }
        _ => [0.0; 3],
    })
}

/// One setup of one file, as scheduled by [`read_setups_parallel`].
#[derive(Clone, Copy, Debug)]
pub struct SetupRef {
    pub file: usize,
    pub setup: usize,
    /// Global setup index carried by the chunks.
    pub id: u32,
}

/// Every setup of every file, numbered in file order.
pub fn all_setups(files: &[ScanFile]) -> Vec<SetupRef> {
    let mut out = Vec::new();
    for (f, file) in files.iter().enumerate() {
        for s in 0..file.setups.len() {
            out.push(SetupRef {
                file: f,
                setup: s,
                id: out.len() as u32,
            });
        }
    }
    out
}

/// Run `f` on many setups in parallel, one reader per rayon thread; results
/// come back in the order of `setups`. `f` usually calls
/// [`ScanFile::read_setup`] with a consumer of its own.
pub fn for_each_setup_parallel<T, F>(
    files: &[ScanFile],
    setups: &[SetupRef],
    f: F,
) -> Vec<Result<T>>
where
    T: Send,
    F: Fn(&ScanFile, SetupRef) -> Result<T> + Sync,
{
    setups.par_iter().map(|r| f(&files[r.file], *r)).collect()
}

/// Read a mesh file: OBJ (+MTL, textures), PLY with faces, glTF or glb.
pub fn read_mesh(path: impl AsRef<Path>) -> Result<(Mesh, Vec<String>)> {
    let path = path.as_ref();
    let resolver = resolve::FolderResolver::for_file(path);
    read_mesh_from(&Source::file(path), &resolver)
}

/// [`read_mesh`] over any source, with files it names resolved by `resolver`.
pub fn read_mesh_from(
    src: &Source,
    resolver: &dyn resolve::Resolver,
) -> Result<(Mesh, Vec<String>)> {
    match Format::detect(src)? {
        Format::Obj => obj::read_mesh(src, resolver),
        Format::Gltf | Format::Glb => gltf::read_mesh(src, resolver),
        Format::Ply => {
            let (mut mesh, w) = ply::read_mesh(src, &|uri| obj::load_texture(resolver, uri))?;
            // PLY texture coordinates have a bottom-left origin, like OBJ.
            for uv in &mut mesh.uvs {
                uv[1] = 1.0 - uv[1];
            }
            Ok((mesh, w))
        }
        other => Err(Error::new(
            src.path(),
            ErrorKind::Unsupported(format!("{} is a point format, not a mesh", other.name())),
        )),
    }
}
