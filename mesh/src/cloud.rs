//! `scan2scene cloud`: every setup of every input merged into one cloud in
//! the Y-up scene frame, relative to a global offset, written as PLY or LAZ.
//!
//! Setups are read in parallel. Without down-sampling each setup spills its
//! records to a temporary file and the spills are joined in setup order; with
//! down-sampling each setup fills its own voxel grid and the grids merge in
//! setup order. Either way the output does not depend on thread scheduling.

use crate::voxel::VoxelGrid;
use ingest::{all_setups, for_each_setup_parallel, ReadOptions, ScanSet};
use scene::output::AtomicFile;
use scene::{scan_to_scene, Fields, PointChunk};
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum CloudError {
    #[error(transparent)]
    Ingest(#[from] ingest::Error),
    #[error("{}: {message}", path.display())]
    Write { path: PathBuf, message: String },
    #[error("{0}")]
    Usage(String),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutFormat {
    Ply,
    Laz,
}

impl OutFormat {
    pub fn from_path(p: &Path) -> Option<Self> {
        match p
            .extension()?
            .to_string_lossy()
            .to_ascii_lowercase()
            .as_str()
        {
            "ply" => Some(OutFormat::Ply),
            "laz" => Some(OutFormat::Laz),
            _ => None,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct CloudSummary {
    pub points_in: u64,
    pub dropped: u64,
    pub points_out: u64,
    pub setups: usize,
    /// Subtracted from file coordinates (Z-up) before `scan_to_scene`.
    pub offset_file: [f64; 3],
    /// The same offset in the scene frame; PLY positions are relative to it.
    pub offset_scene: [f64; 3],
    pub fields: Vec<&'static str>,
}

/// One spilled record, also the PLY body layout: x y z float, intensity
/// float, red green blue uchar, setup uint, label int, instance int.
const RECORD: usize = 12 + 4 + 3 + 4 + 4 + 4;

pub use scene::ply::PlyPoint as CloudPoint;

/// The spill encoding (the full record, whatever the output fields).
trait Spill: Sized {
    fn encode(&self, out: &mut Vec<u8>);
    fn decode(r: &[u8]) -> Self;
}

impl Spill for CloudPoint {
    fn encode(&self, out: &mut Vec<u8>) {
        for v in self.position {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&self.intensity.to_le_bytes());
        out.extend_from_slice(&self.color);
        out.extend_from_slice(&self.setup.to_le_bytes());
        out.extend_from_slice(&self.label.to_le_bytes());
        out.extend_from_slice(&self.instance.to_le_bytes());
    }

    fn decode(r: &[u8]) -> Self {
        let w = |o: usize| -> [u8; 4] { r[o..o + 4].try_into().expect("record layout") };
        CloudPoint {
            position: [
                f32::from_le_bytes(w(0)),
                f32::from_le_bytes(w(4)),
                f32::from_le_bytes(w(8)),
            ],
            intensity: f32::from_le_bytes(w(12)),
            color: [r[16], r[17], r[18]],
            setup: u32::from_le_bytes(w(19)),
            label: i32::from_le_bytes(w(23)),
            instance: i32::from_le_bytes(w(27)),
        }
    }
}

/// What one setup's reader produced.
enum Product {
    Spill(PathBuf, u64),
    Grid(VoxelGrid),
}

struct Frame {
    offset_file: [f64; 3],
}

impl Frame {
    #[inline]
    fn to_scene(&self, p: [f64; 3]) -> [f64; 3] {
        let o = self.offset_file;
        scan_to_scene([p[0] - o[0], p[1] - o[1], p[2] - o[2]])
    }
}

/// Run the whole command. `progress` is told how many points each chunk had.
pub fn build_cloud(
    inputs: &[PathBuf],
    out: &Path,
    voxel: Option<f64>,
    opts: &ReadOptions,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<CloudSummary, CloudError> {
    let format = OutFormat::from_path(out).ok_or_else(|| {
        CloudError::Usage(format!(
            "{}: the output must end in .ply or .laz",
            out.display()
        ))
    })?;
    if let Some(v) = voxel {
        if !(v.is_finite() && v > 0.0) {
            return Err(CloudError::Usage(format!(
                "--voxel must be a positive length in metres, got {v}"
            )));
        }
    }
    let set = open_inputs(inputs, opts)?;
    let files = &set.files;
    if files.iter().all(|f| f.setups.is_empty()) {
        return Err(CloudError::Usage(format!(
            "{}: no scan setups in the inputs",
            inputs
                .first()
                .map_or(String::new(), |p| p.display().to_string())
        )));
    }
    let frame = Frame {
        offset_file: set.offset,
    };
    let fields = files
        .iter()
        .flat_map(|f| f.setups.iter().map(|s| s.fields))
        .fold(Fields::default(), Fields::union);
    let setups = all_setups(files);
    let write_err = |e: std::io::Error| CloudError::Write {
        path: out.to_path_buf(),
        message: e.to_string(),
    };
    let out_dir = scene::output::folder_of(out);
    let spill_dir = tempfile::Builder::new()
        .prefix(".scan2scene-")
        .tempdir_in(out_dir)
        .map_err(write_err)?;

    let results = for_each_setup_parallel(files, &setups, |file, r| {
        let mut product = match voxel {
            Some(size) => Product::Grid(VoxelGrid::centred(size)),
            None => Product::Spill(spill_dir.path().join(format!("{}.bin", r.id)), 0),
        };
        let mut spill = match &product {
            Product::Spill(p, _) => Some(BufWriter::with_capacity(
                1 << 20,
                std::fs::File::create(p).map_err(|e| ingest::Error::io(p, e))?,
            )),
            Product::Grid(_) => None,
        };
        let mut buf = Vec::new();
        let mut written = 0u64;
        let mut sink = |c: &PointChunk| -> Result<(), String> {
            progress(c.len() as u64);
            match (&mut product, spill.as_mut()) {
                (Product::Grid(grid), _) => {
                    for i in 0..c.len() {
                        let p = frame.to_scene(c.positions[i]);
                        grid.add(
                            p,
                            c.intensity.get(i).copied().unwrap_or(0.0),
                            c.color.get(i).copied().unwrap_or([0; 3]),
                            c.setup,
                        );
                    }
                    Ok(())
                }
                (Product::Spill(..), Some(w)) => {
                    buf.clear();
                    for i in 0..c.len() {
                        CloudPoint {
                            position: frame.to_scene(c.positions[i]).map(|v| v as f32),
                            intensity: c.intensity.get(i).copied().unwrap_or(0.0),
                            color: c.color.get(i).copied().unwrap_or([0; 3]),
                            setup: c.setup,
                            label: c.label.get(i).copied().unwrap_or(0),
                            instance: c.instance.get(i).copied().unwrap_or(0),
                        }
                        .encode(&mut buf);
                    }
                    written += c.len() as u64;
                    w.write_all(&buf).map_err(|e| format!("spill file: {e}"))
                }
                (Product::Spill(..), None) => unreachable!("a spill product always has its writer"),
            }
        };
        let stats = file.read_setup(r.setup, r.id, opts, &mut sink)?;
        if let Product::Grid(grid) = &mut product {
            // Its 0.5 GB of batch buffers go now, not when all setups merge.
            grid.finish();
        }
        if let Some(mut w) = spill {
            w.flush().map_err(|e| ingest::Error::io(file.path(), e))?;
        }
        if let Product::Spill(_, n) = &mut product {
            *n = written;
        }
        Ok((stats, product))
    });

    let mut points_in = 0;
    let mut dropped = 0;
    let mut products = Vec::new();
    for r in results {
        let (s, p) = r?;
        points_in += s.valid;
        dropped += s.dropped.total();
        products.push(p);
    }
    // Row/column belong to one scanner's grid; a merged cloud has none. Labels
    // do not average, so down-sampling drops them.
    let fields_out = Fields {
        row_column: false,
        label: fields.label && voxel.is_none(),
        instance: fields.instance && voxel.is_none(),
        ..fields
    };
    let offset_scene = scan_to_scene(frame.offset_file);
    let (count, points): (u64, Box<dyn Iterator<Item = std::io::Result<CloudPoint>>>) = match voxel
    {
        Some(size) => {
            let mut merged = VoxelGrid::centred(size);
            for p in products {
                if let Product::Grid(g) = p {
                    merged.merge(g);
                }
            }
            let pts: Vec<CloudPoint> = merged
                .centroids()
                .into_iter()
                .map(|(p, i, c, s)| CloudPoint {
                    position: p.map(|v| v as f32),
                    intensity: i,
                    color: c,
                    setup: s,
                    label: 0,
                    instance: 0,
                })
                .collect();
            (pts.len() as u64, Box::new(pts.into_iter().map(Ok)))
        }
        None => {
            let mut n = 0;
            let mut paths = Vec::new();
            for p in products {
                if let Product::Spill(path, k) = p {
                    n += k;
                    paths.push(path);
                }
            }
            (n, Box::new(SpillReader::new(paths.into_iter())))
        }
    };
    match format {
        OutFormat::Ply => write_ply(out, fields_out, offset_scene, count, points),
        OutFormat::Laz => write_laz(out, fields_out, offset_scene, points),
    }
    .map_err(|message| CloudError::Write {
        path: out.to_path_buf(),
        message,
    })?;
    Ok(CloudSummary {
        points_in,
        dropped,
        points_out: count,
        setups: setups.len(),
        offset_file: frame.offset_file,
        offset_scene,
        fields: fields_out.names(),
    })
}

/// Binary little-endian PLY; positions relative to `offset` (recorded in a
/// `comment offset` line), setup index always present.
fn write_ply(
    out: &Path,
    fields: Fields,
    offset: [f64; 3],
    count: u64,
    points: impl Iterator<Item = std::io::Result<CloudPoint>>,
) -> Result<(), String> {
    let comments = [
        "generated by scan2scene".to_string(),
        "frame scene y_up".to_string(),
        format!("offset {} {} {}", offset[0], offset[1], offset[2]),
    ];
    scene::ply::write_points(out, fields, true, &comments, count, points)
}

/// LAZ (LAS 1.2, point format 2 with colour or 0 without), 0.1 mm scale,
/// the header offset set to the scene-frame offset; setup index in
/// `point_source_id`.
pub fn write_laz(
    out: &Path,
    fields: Fields,
    offset: [f64; 3],
    points: impl Iterator<Item = std::io::Result<CloudPoint>>,
) -> Result<(), String> {
    let f = AtomicFile::create(out).map_err(|e| e.to_string())?;
    let mut b = las::Builder::from((1, 2));
    b.point_format =
        las::point::Format::new(if fields.color { 2 } else { 0 }).map_err(|e| e.to_string())?;
    b.point_format.is_compressed = true;
    b.generating_software = "scan2scene".into();
    let t = |o: f64| las::Transform {
        scale: 1e-4,
        offset: o,
    };
    b.transforms = las::Vector {
        x: t(offset[0]),
        y: t(offset[1]),
        z: t(offset[2]),
    };
    let header = b.into_header().map_err(|e| e.to_string())?;
    let mut w = las::Writer::new(f, header).map_err(|e| e.to_string())?;
    for p in points {
        let p = p.map_err(|e| format!("reading a spill file: {e}"))?;
        let q = p.position;
        let pt = las::Point {
            x: q[0] as f64 + offset[0],
            y: q[1] as f64 + offset[1],
            z: q[2] as f64 + offset[2],
            intensity: (p.intensity.clamp(0.0, 1.0) * 65535.0).round() as u16,
            point_source_id: p.setup.min(u16::MAX as u32) as u16,
            color: fields.color.then(|| {
                las::Color::new(
                    p.color[0] as u16 * 257,
                    p.color[1] as u16 * 257,
                    p.color[2] as u16 * 257,
                )
            }),
            ..Default::default()
        };
        w.write_point(pt).map_err(|e| e.to_string())?;
    }
    w.close().map_err(|e| e.to_string())?;
    let f = w.into_inner().map_err(|e| e.to_string())?;
    f.commit().map_err(|e| e.to_string())
}

fn open_inputs(inputs: &[PathBuf], opts: &ReadOptions) -> Result<ScanSet, CloudError> {
    let set = ScanSet::open(inputs, opts)?;
    for f in &set.files {
        if f.setups.is_empty() && f.format.is_mesh_only() {
            return Err(CloudError::Usage(format!(
                "{}: a mesh, not a scan; `scan2scene cloud` reads point clouds",
                f.path().display()
            )));
        }
        for w in &f.warnings {
            tracing::warn!("{w}");
        }
    }
    Ok(set)
}

/// Spilled records, setup by setup.
struct SpillReader {
    paths: std::vec::IntoIter<PathBuf>,
    current: Option<BufReader<std::fs::File>>,
}

impl SpillReader {
    fn new(paths: impl Iterator<Item = PathBuf>) -> Self {
        Self {
            paths: paths.collect::<Vec<_>>().into_iter(),
            current: None,
        }
    }
}

impl Iterator for SpillReader {
    type Item = std::io::Result<CloudPoint>;
    fn next(&mut self) -> Option<Self::Item> {
        let mut rec = [0u8; RECORD];
        loop {
            if self.current.is_none() {
                let p = self.paths.next()?;
                match std::fs::File::open(&p) {
                    Ok(f) => self.current = Some(BufReader::with_capacity(1 << 20, f)),
                    Err(e) => return Some(Err(e)),
                }
            }
            let r = self.current.as_mut().expect("opened above");
            match r.read_exact(&mut rec) {
                Ok(()) => return Some(Ok(CloudPoint::decode(&rec))),
                Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => self.current = None,
                Err(e) => return Some(Err(e)),
            }
        }
    }
}
