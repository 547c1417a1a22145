//! One pass over every setup writes `scans.e57` and `scans.ptx` together
//! (column blocks ray-cast in parallel, written in order), and gathers what
//! the truth file records about each setup.

use crate::scanner::{scan_column, Grid, Return, Scene, Setup};
use ingest::e57_write::{write_e57, RawPoint, SetupSpec};
use rayon::prelude::*;
use std::cell::RefCell;
use std::io::Write;
use std::path::Path;

/// Per-setup counts and which records hit people.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct SetupTruth {
    pub records: u64,
    pub valid: u64,
    pub no_return: u64,
    pub flagged_invalid: u64,
    pub mixed: u64,
    pub people_points: u64,
    /// Record indices (column-major: `column * rows + row`) hitting people,
    /// as `[start, length]` runs.
    pub people_runs: Vec<[u64; 2]>,
}

impl SetupTruth {
    fn add(&mut self, idx: u64, kind: Return) {
        self.records += 1;
        match kind {
            Return::NoReturn => self.no_return += 1,
            Return::FlaggedInvalid => self.flagged_invalid += 1,
            Return::Surface => self.valid += 1,
            Return::Mixed => {
                self.valid += 1;
                self.mixed += 1;
            }
            Return::Person => {
                self.valid += 1;
                self.people_points += 1;
                match self.people_runs.last_mut() {
                    Some(r) if r[0] + r[1] == idx => r[1] += 1,
                    _ => self.people_runs.push([idx, 1]),
                }
            }
        }
    }
}

const BLOCK: u32 = 32;

/// PTX writer shared by the setups' point streams.
struct Ptx {
    out: Option<std::io::BufWriter<std::fs::File>>,
    error: Option<std::io::Error>,
}

impl Ptx {
    fn header(&mut self, s: &Setup, grid: &Grid) {
        let Some(w) = self.out.as_mut() else { return };
        let (sy, cy) = s.yaw.sin_cos();
        // Row-vector form: the upper 3×3 is Rᵀ (rows are the scan axes in the
        // world), the fourth row the translation; the same pose as the E57.
        let r = [[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]];
        let p = s.position;
        let mut text = format!(
            "{}\n{}\n{:.6} {:.6} {:.6}\n",
            grid.columns, grid.rows, p[0], p[1], p[2]
        );
        for row in r {
            text += &format!("{:.9} {:.9} {:.9}\n", row[0], row[1], row[2]);
        }
        for row in r {
            text += &format!("{:.9} {:.9} {:.9} 0\n", row[0], row[1], row[2]);
        }
        text += &format!("{:.6} {:.6} {:.6} 1\n", p[0], p[1], p[2]);
        if let Err(e) = w.write_all(text.as_bytes()) {
            self.error.get_or_insert(e);
        }
    }

    fn points(&mut self, pts: &[(RawPoint, Return)]) {
        let Some(w) = self.out.as_mut() else { return };
        let mut text = String::with_capacity(pts.len() * 48);
        use std::fmt::Write as _;
        for (p, _) in pts {
            if p.invalid_state != 0 || p.xyz == [0.0; 3] {
                text.push_str("0 0 0 0.500000 0 0 0\n");
            } else {
                let _ = writeln!(
                    text,
                    "{:.4} {:.4} {:.4} {:.6} {} {} {}",
                    p.xyz[0], p.xyz[1], p.xyz[2], p.intensity, p.color[0], p.color[1], p.color[2]
                );
            }
        }
        if let Err(e) = w.write_all(text.as_bytes()) {
            self.error.get_or_insert(e);
        }
    }
}

/// Lazily scans one setup in parallel column blocks.
struct SetupStream<'a> {
    scene: &'a Scene,
    setup: &'a Setup,
    index: u32,
    grid: Grid,
    seed: u64,
    next_column: u32,
    buffer: std::vec::IntoIter<(RawPoint, Return)>,
    ptx: &'a RefCell<Ptx>,
    truth: &'a RefCell<Vec<SetupTruth>>,
    progress: &'a (dyn Fn(u64) + Sync),
    started: bool,
}

impl Iterator for SetupStream<'_> {
    type Item = RawPoint;
    fn next(&mut self) -> Option<RawPoint> {
        if !self.started {
            self.started = true;
            self.ptx.borrow_mut().header(self.setup, &self.grid);
        }
        if let Some((p, _)) = self.buffer.next() {
            return Some(p);
        }
        if self.next_column >= self.grid.columns {
            return None;
        }
        let batch = (rayon::current_num_threads() * 4) as u32 * BLOCK;
        let end = (self.next_column + batch).min(self.grid.columns);
        let starts: Vec<u32> = (self.next_column..end).step_by(BLOCK as usize).collect();
        let blocks: Vec<Vec<(RawPoint, Return)>> = starts
            .par_iter()
            .map(|&c0| {
                let mut out = Vec::with_capacity((BLOCK * self.grid.rows) as usize);
                for c in c0..(c0 + BLOCK).min(end) {
                    scan_column(
                        self.scene, self.setup, &self.grid, self.seed, self.index, c, &mut out,
                    );
                }
                out
            })
            .collect();
        let all: Vec<(RawPoint, Return)> = blocks.into_iter().flatten().collect();
        {
            let mut t = self.truth.borrow_mut();
            let t = &mut t[self.index as usize];
            for (p, kind) in &all {
                t.add(
                    p.column as u64 * self.grid.rows as u64 + p.row as u64,
                    *kind,
                );
            }
        }
        self.ptx.borrow_mut().points(&all);
        (self.progress)((end - self.next_column) as u64);
        self.next_column = end;
        self.buffer = all.into_iter();
        self.buffer.next().map(|(p, _)| p)
    }
}

/// Scan every setup; write `e57` and, if given, `ptx`. Returns per-setup truth.
pub fn write_scans(
    scene: &Scene,
    setups: &[Setup],
    grid: Grid,
    seed: u64,
    e57: &Path,
    ptx: Option<&Path>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<SetupTruth>, String> {
    let ptx_tmp = match ptx {
        Some(p) => {
            let dir = scene::output::folder_of(p);
            Some(
                tempfile::Builder::new()
                    .prefix(".ptx-")
                    .suffix(".partial")
                    .permissions(scene::output::output_permissions())
                    .tempfile_in(dir)
                    .map_err(|e| e.to_string())?,
            )
        }
        None => None,
    };
    let writer = match &ptx_tmp {
        Some(t) => Some(std::io::BufWriter::with_capacity(
            1 << 22,
            t.reopen().map_err(|e| e.to_string())?,
        )),
        None => None,
    };
    let ptx_state = RefCell::new(Ptx {
        out: writer,
        error: None,
    });
    let truth = RefCell::new(vec![SetupTruth::default(); setups.len()]);
    let streams: Vec<(SetupSpec, Box<dyn Iterator<Item = RawPoint> + '_>)> = setups
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mut spec = SetupSpec::new(s.name.clone());
            spec.rotation_wxyz = s.rotation_wxyz();
            spec.translation = s.position;
            spec.xyz_limit = crate::scanner::MAX_RANGE + 10.0;
            spec.max_row = grid.rows - 1;
            spec.max_column = grid.columns - 1;
            let stream = SetupStream {
                scene,
                setup: s,
                index: i as u32,
                grid,
                seed,
                next_column: 0,
                buffer: Vec::new().into_iter(),
                ptx: &ptx_state,
                truth: &truth,
                progress,
                started: false,
            };
            (spec, Box::new(stream) as Box<dyn Iterator<Item = RawPoint>>)
        })
        .collect();
    write_e57(e57, streams).map_err(|e| e.to_string())?;
    let mut st = ptx_state.into_inner();
    if let Some(e) = st.error.take() {
        return Err(format!("writing PTX: {e}"));
    }
    if let (Some(mut w), Some(tmp), Some(p)) = (st.out.take(), ptx_tmp, ptx) {
        w.flush().map_err(|e| e.to_string())?;
        tmp.persist(p).map_err(|e| e.error.to_string())?;
    }
    Ok(truth.into_inner())
}
