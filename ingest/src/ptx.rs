//! Leica PTX: one or more gridded scans per file.
//!
//! Each scan: `columns`, `rows`, scanner position (3 numbers), scanner axes
//! (3 lines of 3), a 4×4 in row-vector form (translation on its 4th line),
//! then `columns × rows` point lines in column-major order, `x y z i` or
//! `x y z i r g b`. The 4×4 is the only transform applied: the position and
//! axes lines describe the same pose and are not applied again. `0 0 0`
//! (written `0 0 0 0.5 [0 0 0]`) is a missing return.

use crate::error::{Error, Result};
use crate::lines::LineBlocks;
use crate::source::Source;
use crate::text::{count_tokens, parse_numbers, parse_u64, trim};
use crate::textscan::{Columns, IntensityScale, LineRun};
use scene::Pose;

const FORMAT: &str = "PTX";

#[derive(Clone, Debug)]
pub struct PtxScan {
    pub columns: u64,
    pub rows: u64,
    /// Scanner position from the header (informational; the 4×4 carries the pose).
    pub scanner_position: [f64; 3],
    pub run: LineRun,
}

enum State {
    /// Collecting the 10 header lines of scan `n`.
    Header {
        lines: Vec<Vec<u8>>,
        start_line: u64,
    },
    /// Skipping point lines.
    Points { remaining: u64, first: bool },
}

/// Find every scan and the byte range of its points, checking headers.
pub fn index(src: &Source) -> Result<(Vec<PtxScan>, Vec<String>)> {
    let path = src.path();
    if src.is_empty()? {
        return Err(Error::new(path, crate::ErrorKind::Empty));
    }
    let mut blocks = LineBlocks::new(src.open()?, 0, Some(src.len()?), 8 << 20)
        .map_err(|e| Error::io(path, e))?;
    let mut scans: Vec<PtxScan> = Vec::new();
    let mut warnings = Vec::new();
    let mut state = State::Header {
        lines: Vec::new(),
        start_line: 1,
    };
    let mut line_no = 0u64;
    let mut offset = 0u64;
    while let Some(block) = blocks.next_block().map_err(|e| Error::io(path, e))? {
        let mut pos = 0usize;
        while pos < block.len() {
            // Fast path: skip whole runs of point lines with memchr.
            if let State::Points { remaining, first } = &mut state {
                if *first {
                    let end =
                        memchr::memchr(b'\n', &block[pos..]).map_or(block.len(), |e| pos + e + 1);
                    let line = &block[pos..end];
                    let scan = scans.last_mut().expect("points follow a header");
                    let n = count_tokens(line);
                    scan.run.columns = match n {
                        4 => Columns::XyzI,
                        7 => Columns::XyzIRgb,
                        _ => {
                            return Err(Error::malformed(
                                path,
                                FORMAT,
                                format!("line {}: a point has {n} values; PTX points have 4 (x y z i) or 7 (x y z i r g b)", line_no + 1),
                            ))
                        }
                    };
                    scan.run.start = offset + pos as u64;
                    *first = false;
                }
                let mut it = memchr::memchr_iter(b'\n', &block[pos..]);
                let base = pos;
                while *remaining > 0 {
                    match it.next() {
                        Some(nl) => {
                            *remaining -= 1;
                            line_no += 1;
                            pos = base + nl + 1;
                        }
                        None => {
                            // Blocks end on a newline except at the end of the
                            // file, where a last unterminated line counts too.
                            if !trim(&block[pos..]).is_empty() {
                                *remaining -= 1;
                                line_no += 1;
                            }
                            pos = block.len();
                            break;
                        }
                    }
                }
                if *remaining == 0 {
                    let scan = scans.last_mut().expect("points follow a header");
                    scan.run.len = (offset + pos as u64) - scan.run.start;
                    state = State::Header {
                        lines: Vec::new(),
                        start_line: line_no + 1,
                    };
                }
                continue;
            }
            let end = memchr::memchr(b'\n', &block[pos..]).map_or(block.len(), |e| pos + e + 1);
            let line = trim(&block[pos..end]);
            line_no += 1;
            pos = end;
            if let State::Header {
                lines: hl,
                start_line,
            } = &mut state
            {
                if line.is_empty() && hl.is_empty() {
                    *start_line = line_no + 1;
                    continue;
                }
                hl.push(line.to_vec());
                if hl.len() == 10 {
                    let scan = parse_header(src, hl, *start_line, scans.len(), &mut warnings)?;
                    let total = scan.run.lines;
                    scans.push(scan);
                    state = if total == 0 {
                        State::Header {
                            lines: Vec::new(),
                            start_line: line_no + 1,
                        }
                    } else {
                        State::Points {
                            remaining: total,
                            first: true,
                        }
                    };
                }
            }
        }
        offset += block.len() as u64;
    }
    match state {
        State::Header { lines, start_line } if !lines.is_empty() => {
            return Err(Error::malformed(
                path,
                FORMAT,
                format!(
                    "header starting at line {start_line} ends after {} of its 10 lines",
                    lines.len()
                ),
            ))
        }
        State::Points { remaining, .. } => {
            let scan = scans.last().expect("points follow a header");
            return Err(Error::malformed(
                path,
                FORMAT,
                format!(
                    "truncated: {} declares {} × {} points but the file ends {} points short",
                    scan.run.what, scan.columns, scan.rows, remaining
                ),
            ));
        }
        _ => {}
    }
    if scans.is_empty() {
        return Err(Error::malformed(path, FORMAT, "no scan header found"));
    }
    Ok((scans, warnings))
}

fn parse_header(
    src: &Source,
    hl: &[Vec<u8>],
    start_line: u64,
    index: usize,
    warnings: &mut Vec<String>,
) -> Result<PtxScan> {
    let path = src.path();
    let bad = |k: usize, what: &str| {
        Error::malformed(
            path,
            FORMAT,
            format!(
                "line {}: expected {what}, found {:?}",
                start_line + k as u64,
                String::from_utf8_lossy(&hl[k])
            ),
        )
    };
    let columns = parse_u64(&hl[0]).ok_or_else(|| bad(0, "the column count"))?;
    let rows = parse_u64(&hl[1]).ok_or_else(|| bad(1, "the row count"))?;
    let total = columns.checked_mul(rows).ok_or_else(|| {
        Error::malformed(
            path,
            FORMAT,
            format!("line {start_line}: {columns} × {rows} points overflow"),
        )
    })?;
    let mut pos = [0f64; 3];
    for (k, line) in hl.iter().enumerate().take(6).skip(2) {
        let mut v = [0f64; 3];
        match parse_numbers(line, &mut v) {
            Ok(3) if v.iter().all(|x| x.is_finite()) => {}
            _ => return Err(bad(k, "3 finite numbers (scanner position or axis)")),
        }
        if k == 2 {
            pos = v;
        }
    }
    let mut m = [[0f64; 4]; 4];
    for r in 0..4 {
        match parse_numbers(&hl[6 + r], &mut m[r]) {
            Ok(4) if m[r].iter().all(|x| x.is_finite()) => {}
            _ => return Err(bad(6 + r, "4 finite numbers (a row of the 4×4)")),
        }
    }
    let pose = Pose::from_row_vector_rows(m);
    let what = format!("scan {}", index + 1);
    if !pose.is_rigid(1e-4) {
        let msg = format!(
            "{}: {what}: the 4×4 transform is not rigid (scale or shear); it is applied as written",
            path.display()
        );
        tracing::warn!("{msg}");
        warnings.push(msg);
    }
    Ok(PtxScan {
        columns,
        rows,
        scanner_position: pos,
        run: LineRun {
            format: FORMAT,
            start: 0,
            len: 0,
            lines: total,
            columns: Columns::XyzI,
            intensity: IntensityScale::Unit,
            pose,
            grid_rows: Some(rows.max(1)),
            what,
        },
    })
}
