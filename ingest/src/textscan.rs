//! The shared point-line parser of PTX and PTS: blocks of lines parsed in
//! parallel, delivered to the consumer in file order.

use crate::error::{Error, Result};
use crate::lines::{lines, LineBlocks};
use crate::source::Source;
use crate::text::parse_numbers;
use crate::{SetupStats, Sink};
use rayon::prelude::*;
use scene::{Bounds, DropCounts, Fields, PointChunk, Pose};

/// How intensity is written in the file.
#[derive(Clone, Copy, Debug)]
pub enum IntensityScale {
    /// Already in [0, 1] (PTX).
    Unit,
    /// Leica integer −2048..2047 (PTS).
    Leica12Bit,
}

/// Layout of a point line.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Columns {
    Xyz,
    XyzI,
    XyzRgb,
    XyzIRgb,
}

impl Columns {
    pub fn from_count(n: usize) -> Option<Self> {
        match n {
            3 => Some(Columns::Xyz),
            4 => Some(Columns::XyzI),
            6 => Some(Columns::XyzRgb),
            7 => Some(Columns::XyzIRgb),
            _ => None,
        }
    }
    pub fn count(self) -> usize {
        match self {
            Columns::Xyz => 3,
            Columns::XyzI => 4,
            Columns::XyzRgb => 6,
            Columns::XyzIRgb => 7,
        }
    }
    pub fn has_intensity(self) -> bool {
        matches!(self, Columns::XyzI | Columns::XyzIRgb)
    }
    pub fn has_color(self) -> bool {
        matches!(self, Columns::XyzRgb | Columns::XyzIRgb)
    }
}

/// One run of point lines to stream as one setup.
#[derive(Clone, Debug)]
pub struct LineRun {
    pub format: &'static str,
    /// Byte range of the point lines.
    pub start: u64,
    pub len: u64,
    /// Point lines in the range.
    pub lines: u64,
    pub columns: Columns,
    pub intensity: IntensityScale,
    pub pose: Pose,
    /// PTX: `0 0 0` is a missing return and row/column come from the grid.
    pub grid_rows: Option<u64>,
    /// Label for messages ("scan 2").
    pub what: String,
}

impl LineRun {
    pub fn fields(&self) -> Fields {
        Fields {
            intensity: self.columns.has_intensity(),
            color: self.columns.has_color(),
            row_column: self.grid_rows.is_some(),
            ..Default::default()
        }
    }
}

const BLOCK_BYTES: usize = 4 << 20;

struct Parsed {
    chunk: PointChunk,
    /// Line index within the block of every kept point (for row/column).
    local: Vec<u32>,
    lines: u64,
    dropped: DropCounts,
    bounds: Bounds,
    /// First bad line: (line within block, message).
    error: Option<(u64, String)>,
}

fn parse_block(block: &[u8], run: &LineRun, setup: u32) -> Parsed {
    let fields = run.fields();
    let est = block.len() / 24 + 1;
    let mut chunk = PointChunk::with_capacity(
        setup,
        Fields {
            row_column: false,
            ..fields
        },
        est,
    );
    let mut local = Vec::with_capacity(if run.grid_rows.is_some() { est } else { 0 });
    let mut dropped = DropCounts::default();
    let mut bounds = Bounds::EMPTY;
    let want = run.columns.count();
    let mut v = [0f64; 7];
    let mut n_lines = 0u64;
    let mut error = None;
    for (i, line) in lines(block).enumerate() {
        n_lines += 1;
        match parse_numbers(line, &mut v) {
            Ok(n) if n == want => {}
            Ok(n) => {
                error = Some((i as u64, format!("expected {want} numbers, found {n}")));
                break;
            }
            Err(tok) => {
                error = Some((i as u64, format!("value {} is not a number", tok + 1)));
                break;
            }
        }
        let p = [v[0], v[1], v[2]];
        if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
            dropped.non_finite += 1;
            continue;
        }
        if run.grid_rows.is_some() && p == [0.0, 0.0, 0.0] {
            dropped.missing_return += 1;
            continue;
        }
        let q = run.pose.apply(p);
        bounds.include(q);
        chunk.positions.push(q);
        let mut k = 3;
        if run.columns.has_intensity() {
            let raw = v[3];
            let i = match run.intensity {
                IntensityScale::Unit => raw,
                IntensityScale::Leica12Bit => (raw + 2048.0) / 4095.0,
            };
            chunk.intensity.push(if i.is_finite() {
                i.clamp(0.0, 1.0) as f32
            } else {
                0.0
            });
            k = 4;
        }
        if run.columns.has_color() {
            chunk
                .color
                .push([v[k], v[k + 1], v[k + 2]].map(|c| c.clamp(0.0, 255.0).round() as u8));
        }
        if run.grid_rows.is_some() {
            local.push(i as u32);
        }
    }
    Parsed {
        chunk,
        local,
        lines: n_lines,
        dropped,
        bounds,
        error,
    }
}

/// Stream a run's points to `sink` in chunks, in file order.
pub fn stream(src: &Source, run: &LineRun, setup: u32, sink: &mut Sink<'_>) -> Result<SetupStats> {
    let path = src.path();
    let mut blocks = LineBlocks::new(src.open()?, run.start, Some(run.len), BLOCK_BYTES)
        .map_err(|e| Error::io(path, e))?;
    let batch = rayon::current_num_threads().max(1) * 2;
    let mut stats = SetupStats::default();
    let mut line_base = 0u64;
    loop {
        let mut raw = Vec::with_capacity(batch);
        while raw.len() < batch {
            match blocks.next_block().map_err(|e| Error::io(path, e))? {
                Some(b) => raw.push(b),
                None => break,
            }
        }
        if raw.is_empty() {
            break;
        }
        let parsed: Vec<Parsed> = raw.par_iter().map(|b| parse_block(b, run, setup)).collect();
        drop(raw);
        for mut p in parsed {
            if let Some((line, msg)) = p.error {
                return Err(Error::malformed(
                    path,
                    run.format,
                    format!("{}, point {}: {msg}", run.what, line_base + line + 1),
                ));
            }
            if let Some(rows) = run.grid_rows {
                p.chunk.row_column = p
                    .local
                    .iter()
                    .map(|&l| {
                        let g = line_base + l as u64;
                        // Column-major: the row index runs fastest.
                        [(g % rows) as u32, (g / rows) as u32]
                    })
                    .collect();
            }
            line_base += p.lines;
            stats.dropped.add(&p.dropped);
            stats.bounds.merge(&p.bounds);
            stats.deliver(path, &p.chunk, sink)?;
        }
    }
    if line_base != run.lines {
        return Err(Error::malformed(
            path,
            run.format,
            format!(
                "{}: expected {} point lines, read {line_base}",
                run.what, run.lines
            ),
        ));
    }
    Ok(stats)
}
