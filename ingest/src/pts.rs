//! Leica PTS: a point count line, then `x y z [i [r g b]]` lines. Intensity is
//! Leica's 12-bit −2048..2047, mapped to [0, 1]. Cyclone may concatenate
//! several count-prefixed blocks; each becomes a setup. A file shorter than
//! its count is read with a warning (as Cyclone's partial exports are).

use crate::error::{Error, Result};
use crate::lines::LineBlocks;
use crate::source::Source;
use crate::text::{count_tokens, parse_u64, trim};
use crate::textscan::{Columns, IntensityScale, LineRun};
use scene::Pose;

const FORMAT: &str = "PTS";

enum State {
    /// Between blocks: the next non-blank line is a count (or, first of all, a point).
    Between {
        extra: u64,
    },
    Points {
        remaining: u64,
        first: bool,
    },
}

pub fn index(src: &Source) -> Result<(Vec<LineRun>, Vec<String>)> {
    let path = src.path();
    if src.is_empty()? {
        return Err(Error::new(path, crate::ErrorKind::Empty));
    }
    let mut blocks = LineBlocks::new(src.open()?, 0, Some(src.len()?), 8 << 20)
        .map_err(|e| Error::io(path, e))?;
    let mut runs: Vec<LineRun> = Vec::new();
    let mut declared: Vec<Option<u64>> = Vec::new();
    let mut warnings = Vec::new();
    let mut state = State::Between { extra: 0 };
    let mut offset = 0u64;
    let mut line_no = 0u64;
    let new_run = |n: usize| LineRun {
        format: FORMAT,
        start: 0,
        len: 0,
        lines: 0,
        columns: Columns::Xyz,
        intensity: IntensityScale::Leica12Bit,
        pose: Pose::default(),
        grid_rows: None,
        what: format!("block {}", n + 1),
    };
    while let Some(block) = blocks.next_block().map_err(|e| Error::io(path, e))? {
        let mut pos = 0usize;
        while pos < block.len() {
            let end = memchr::memchr(b'\n', &block[pos..]).map_or(block.len(), |e| pos + e + 1);
            let line_pos = pos;
            let line_start = offset + pos as u64;
            let line = trim(&block[pos..end]);
            match &mut state {
                State::Between { extra } => {
                    line_no += 1;
                    pos = end;
                    if line.is_empty() {
                        continue;
                    }
                    let tokens = count_tokens(line);
                    if tokens == 1 {
                        let n = parse_u64(line).ok_or_else(|| {
                            Error::malformed(
                                path,
                                FORMAT,
                                format!(
                                    "line {line_no}: expected a point count, found {:?}",
                                    String::from_utf8_lossy(line)
                                ),
                            )
                        })?;
                        if *extra > 0 {
                            warnings.push(format!(
                                "{}: {extra} lines after {} ignored",
                                path.display(),
                                runs.last()
                                    .map_or("the header".into(), |r: &LineRun| r.what.clone())
                            ));
                        }
                        runs.push(new_run(runs.len()));
                        declared.push(Some(n));
                        state = State::Points {
                            remaining: n,
                            first: true,
                        };
                        if n == 0 {
                            state = State::Between { extra: 0 };
                        }
                    } else if runs.is_empty() {
                        // No count line: the whole file is one block.
                        warnings.push(format!(
                            "{}: no point count line; reading to the end of the file",
                            path.display()
                        ));
                        runs.push(new_run(0));
                        declared.push(None);
                        state = State::Points {
                            remaining: u64::MAX,
                            first: true,
                        };
                        // Re-read this line as the first point.
                        pos = line_pos;
                        line_no -= 1;
                    } else {
                        *extra += 1;
                    }
                }
                State::Points { remaining, first } => {
                    let run = runs.last_mut().expect("a block is open");
                    if *first {
                        let n = count_tokens(line);
                        run.columns = Columns::from_count(n).ok_or_else(|| {
                            Error::malformed(
                                path,
                                FORMAT,
                                format!(
                                    "line {}: a point has {n} values; PTS points have 3, 4, 6 or 7",
                                    line_no + 1
                                ),
                            )
                        })?;
                        run.start = line_start;
                        *first = false;
                    }
                    // Skip point lines quickly.
                    let base = pos;
                    let mut it = memchr::memchr_iter(b'\n', &block[base..]);
                    while *remaining > 0 {
                        match it.next() {
                            Some(nl) => {
                                *remaining -= 1;
                                run.lines += 1;
                                line_no += 1;
                                pos = base + nl + 1;
                            }
                            None => {
                                if !trim(&block[pos..]).is_empty() {
                                    *remaining -= 1;
                                    run.lines += 1;
                                    line_no += 1;
                                }
                                pos = block.len();
                                break;
                            }
                        }
                    }
                    run.len = offset + pos as u64 - run.start;
                    if *remaining == 0 {
                        state = State::Between { extra: 0 };
                    }
                }
            }
        }
        offset += block.len() as u64;
    }
    if let State::Between { extra } = state {
        if extra > 0 {
            warnings.push(format!(
                "{}: {extra} lines after the declared points ignored",
                path.display()
            ));
        }
    }
    for (run, decl) in runs.iter().zip(&declared) {
        if let Some(n) = decl {
            if run.lines < *n {
                let msg = format!(
                    "{}: {} declares {n} points but the file holds {} (short file)",
                    path.display(),
                    run.what,
                    run.lines
                );
                tracing::warn!("{msg}");
                warnings.push(msg);
            }
        }
    }
    runs.retain(|r| r.lines > 0);
    if runs.is_empty() {
        return Err(Error::malformed(path, FORMAT, "no points"));
    }
    Ok((runs, warnings))
}
