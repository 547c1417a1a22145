//! Floor under each scanner: a terrestrial scanner cannot see below its
//! lowest elevation (−60° on an RTC360), so every setup leaves a disc of
//! floor unseen around its tripod (r ≈ 0.9 m at 1.5 m). The rim of that
//! disc is ragged and usually runs into other unseen floor (shadows at wall
//! feet, under furniture), so the loop filler in [`crate::cleanup`] never
//! gets it as a small flat loop. Here the disc is found on a floor grid
//! around each scanner and capped with flat faces at the floor's height.
//!
//! Per setup: the floor height is the most common height of upward faces
//! within the search radius below the scanner; cells of 5 cm whose centres
//! no floor face covers, reached from the cell below the scanner, within the
//! radius where rings of cells become mostly covered (the blind disc's edge,
//! measured, not assumed), are capped, one cell wider to tuck under the
//! ragged rim, a few millimetres low so the scanned floor wins where both
//! are. A scanner whose own cell is covered (another setup saw the floor
//! there) or whose disc does not close within the search radius (stairs,
//! a balcony edge) gets no cap.

use crate::tsdf::ColoredMesh;
use scene::vec3::{cross, norm, sub};

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct CapParams {
    /// Largest blind-disc radius (m) searched for; 0 disables capping.
    pub max_radius: f64,
    /// Grid cell (m).
    pub cell: f64,
}

impl Default for CapParams {
    fn default() -> Self {
        Self {
            max_radius: 1.5,
            cell: 0.05,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct CapReport {
    pub capped_setups: usize,
    /// Setups whose floor below was surface already (another setup saw it,
    /// or the hole filler closed the disc).
    #[serde(default)]
    pub already_closed: usize,
    /// Setups left without a cap (no floor found, the disc runs off an
    /// edge, or no edge within the search radius).
    #[serde(default)]
    pub left_open: usize,
    pub cap_faces: usize,
    pub cap_area_m2: f64,
}

/// The largest search radius accepted (m): the grid round a scanner is
/// (2r / cell)² cells.
pub const MAX_RADIUS: f64 = 5.0;

/// How far below the floor the cap lies (m).
const SINK: f32 = 0.004;
/// Faces within this height of the floor count as floor (m).
const FLOOR_BAND: f32 = 0.05;
/// Upward faces: normal within ~25° of +Z.
const MIN_UP: f32 = 0.9;

/// Cap the blind disc under each scanner `origins` (Z up, the mesh's
/// frame). New vertices take the mean colour of the floor round the disc.
pub fn cap_blind_discs(m: &mut ColoredMesh, origins: &[[f32; 3]], p: &CapParams) -> CapReport {
    let mut report = CapReport::default();
    if p.max_radius <= 0.0 {
        return report;
    }
    // Upward faces once: (centroid, area, face).
    let up: Vec<([f32; 3], f32, usize)> = m
        .triangles
        .iter()
        .enumerate()
        .filter_map(|(f, t)| {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            let n = cross(sub(b, a), sub(c, a));
            let len = norm(n);
            (len > 0.0 && n[2] / len >= MIN_UP).then(|| {
                let centre = [0, 1, 2].map(|k| (a[k] + b[k] + c[k]) / 3.0);
                (centre, len / 2.0, f)
            })
        })
        .collect();
    for o in origins {
        match disc(m, &up, *o, p) {
            Err(true) => report.already_closed += 1,
            Err(false) => report.left_open += 1,
            Ok(cap) => {
                report.capped_setups += 1;
                report.cap_faces += cap.triangles.len();
                report.cap_area_m2 += cap.triangles.len() as f64 / 2.0 * p.cell * p.cell;
                let base = m.positions.len() as u32;
                m.positions.extend(cap.positions);
                m.colors.extend(cap.colors);
                m.triangles
                    .extend(cap.triangles.iter().map(|t| t.map(|i| i + base)));
            }
        }
    }
    report
}

/// The cap for one scanner (see the module notes), or why there is none:
/// `Err(true)` when the floor under it is surface already.
fn disc(
    m: &ColoredMesh,
    up: &[([f32; 3], f32, usize)],
    o: [f32; 3],
    p: &CapParams,
) -> Result<ColoredMesh, bool> {
    let reach = p.max_radius.min(MAX_RADIUS) as f32;
    let cell = p.cell.max(0.01) as f32;
    let near = |c: &[f32; 3]| (c[0] - o[0]).powi(2) + (c[1] - o[1]).powi(2) <= reach * reach;
    // Floor height: the lowest 2 cm bin (with its neighbours) holding at
    // least a third of the largest such upward area, half a metre or more
    // below the scanner — not the largest: a bed or table top near the
    // tripod can out-area a floor seen sparsely — then the area-weighted
    // mean of that band.
    let mut bins: std::collections::BTreeMap<i64, f32> = Default::default();
    for (c, a, _) in up.iter().filter(|(c, ..)| near(c) && c[2] < o[2] - 0.5) {
        *bins.entry((c[2] / 0.02).floor() as i64).or_default() += a;
    }
    let band = |b: i64| {
        (b - 1..=b + 1)
            .map(|k| bins.get(&k).copied().unwrap_or(0.0))
            .sum::<f32>()
    };
    let most = bins.keys().map(|&b| band(b)).fold(0f32, f32::max);
    let bin = *bins.keys().find(|&&b| band(b) >= most / 3.0).ok_or(false)?;
    let (mut sum, mut weight) = (0f32, 0f32);
    for (c, a, _) in up.iter().filter(|(c, ..)| near(c)) {
        if (c[2] - (bin as f32 + 0.5) * 0.02).abs() <= 0.02 {
            sum += c[2] * a;
            weight += a;
        }
    }
    let floor = sum / weight;

    // Coverage of cell centres by floor faces, on a square grid round o.
    let half = (reach / cell).ceil() as i64 + 2;
    let side = (2 * half + 1) as usize;
    let index = |i: i64, j: i64| ((j + half) as usize) * side + (i + half) as usize;
    let centre_of = |i: i64, j: i64| [o[0] + i as f32 * cell, o[1] + j as f32 * cell];
    let mut covered = vec![false; side * side];
    let (mut colour, mut coloured) = ([0f64; 3], 0usize);
    for (c, _, f) in up {
        if (c[2] - floor).abs() > FLOOR_BAND || !near(c) {
            continue;
        }
        let t = m.triangles[*f];
        let [a, b, d] = t.map(|i| m.positions[i as usize]);
        let lo = [0, 1].map(|k| a[k].min(b[k]).min(d[k]));
        let hi = [0, 1].map(|k| a[k].max(b[k]).max(d[k]));
        let (i0, i1) = (
            ((lo[0] - o[0]) / cell).floor() as i64,
            ((hi[0] - o[0]) / cell).ceil() as i64,
        );
        let (j0, j1) = (
            ((lo[1] - o[1]) / cell).floor() as i64,
            ((hi[1] - o[1]) / cell).ceil() as i64,
        );
        for j in j0.max(-half)..=j1.min(half) {
            for i in i0.max(-half)..=i1.min(half) {
                if inside(centre_of(i, j), a, b, d) {
                    covered[index(i, j)] = true;
                }
            }
        }
        for &v in &t {
            let q = m.positions[v as usize];
            let r2 = (q[0] - o[0]).powi(2) + (q[1] - o[1]).powi(2);
            if r2 <= reach * reach {
                let col = m.colors[v as usize];
                for k in 0..3 {
                    colour[k] += col[k] as f64;
                }
                coloured += 1;
            }
        }
    }
    if covered[index(0, 0)] {
        return Err(true);
    }
    // Walls and furniture between knee and head height: the XY tracks of
    // their faces' edges (a wall's faces project onto its line).
    let mut blocked = vec![false; side * side];
    for t in &m.triangles {
        let q = t.map(|i| m.positions[i as usize]);
        let (zlo, zhi) = (
            q[0][2].min(q[1][2]).min(q[2][2]),
            q[0][2].max(q[1][2]).max(q[2][2]),
        );
        // (Floor faces lie below the band.)
        if zhi < floor + 0.1 || zlo > floor + 1.8 {
            continue;
        }
        for k in 0..3 {
            let (a, b) = (q[k], q[(k + 1) % 3]);
            let steps = ((((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt() / (cell / 2.0))
                .ceil() as usize)
                .min(4 * side);
            for s in 0..=steps {
                let w = s as f32 / steps.max(1) as f32;
                let (x, y) = (a[0] + (b[0] - a[0]) * w, a[1] + (b[1] - a[1]) * w);
                let (i, j) = (
                    ((x - o[0]) / cell).round() as i64,
                    ((y - o[1]) / cell).round() as i64,
                );
                if i.abs() <= half && j.abs() <= half {
                    blocked[index(i, j)] = true;
                }
            }
        }
    }
    // The disc's edge: along 72 rays from the scanner, the first covered
    // cell; the median over the rays that meet floor within reach. A ray
    // that meets a wall first says nothing; one that meets neither runs
    // off an edge (a stairwell, a balcony): more than a quarter of those and
    // the unseen floor is no closed disc.
    let (mut edges, mut open) = (Vec::new(), 0);
    for s in 0..72 {
        let (sin, cos) = (s as f32 * std::f32::consts::TAU / 72.0).sin_cos();
        let mut met = None;
        for k in 0..=(2.0 * reach / cell) as usize {
            let r = k as f32 * cell / 2.0;
            let (i, j) = (
                (r * cos / cell).round() as i64,
                (r * sin / cell).round() as i64,
            );
            if covered[index(i, j)] {
                met = Some(Some(r));
                break;
            }
            if blocked[index(i, j)] {
                met = Some(None);
                break;
            }
        }
        match met {
            Some(Some(r)) => edges.push(r),
            Some(None) => {}
            None => open += 1,
        }
    }
    if open > 18 || edges.len() < 18 {
        return Err(false);
    }
    edges.sort_by(f32::total_cmp);
    let edge = edges[edges.len() / 2];
    if edge < 2.0 * cell {
        return Err(false);
    }
    // Unseen, unblocked cells reached from the centre, within a cell of
    // the edge.
    let limit = (edge / cell).ceil() as i64 + 1;
    let mut cap = vec![false; side * side];
    let mut stack = vec![(0i64, 0i64)];
    cap[index(0, 0)] = true;
    while let Some((i, j)) = stack.pop() {
        for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let (a, b) = (i + di, j + dj);
            if a * a + b * b > limit * limit
                || cap[index(a, b)]
                || covered[index(a, b)]
                || blocked[index(a, b)]
            {
                continue;
            }
            cap[index(a, b)] = true;
            stack.push((a, b));
        }
    }
    // One cell wider, under the rim.
    let mut grown = cap.clone();
    for j in -half + 1..half {
        for i in -half + 1..half {
            if cap[index(i, j)] {
                for (di, dj) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
                    grown[index(i + di, j + dj)] = true;
                }
            }
        }
    }
    let colour = if coloured > 0 {
        colour.map(|c| (c / coloured as f64).round() as u8)
    } else {
        [128; 3]
    };
    // Quads on cell corners, shared between neighbours: one piece.
    let mut out = ColoredMesh::default();
    let mut corner: std::collections::HashMap<(i64, i64), u32> = Default::default();
    let z = floor - SINK;
    let mut vertex = |i: i64, j: i64, out: &mut ColoredMesh| {
        *corner.entry((i, j)).or_insert_with(|| {
            // Corner (i, j) is the lower-left corner of cell (i, j).
            let c = centre_of(i, j);
            out.positions
                .push([c[0] - cell / 2.0, c[1] - cell / 2.0, z]);
            out.colors.push(colour);
            out.positions.len() as u32 - 1
        })
    };
    for j in -half..=half {
        for i in -half..=half {
            if !grown[index(i, j)] {
                continue;
            }
            let a = vertex(i, j, &mut out);
            let b = vertex(i + 1, j, &mut out);
            let c = vertex(i + 1, j + 1, &mut out);
            let d = vertex(i, j + 1, &mut out);
            out.triangles.push([a, b, c]);
            out.triangles.push([a, c, d]);
        }
    }
    Ok(out)
}

/// Whether `q` lies in the XY projection of triangle `a b c` (either winding).
fn inside(q: [f32; 2], a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> bool {
    let s =
        |p: [f32; 3], r: [f32; 3]| (r[0] - p[0]) * (q[1] - p[1]) - (r[1] - p[1]) * (q[0] - p[0]);
    let (x, y, z) = (s(a, b), s(b, c), s(c, a));
    (x >= 0.0 && y >= 0.0 && z >= 0.0) || (x <= 0.0 && y <= 0.0 && z <= 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 m × 4 m floor at z = 0 of 5 cm cells, without the cells whose
    /// centre `gone(x, y)`, under a scanner at (2, 2, 1.5).
    fn floor(gone: impl Fn(f32, f32) -> bool) -> ColoredMesh {
        let n = 80u32;
        let mut m = ColoredMesh::default();
        for j in 0..=n {
            for i in 0..=n {
                m.positions.push([i as f32 * 0.05, j as f32 * 0.05, 0.0]);
                m.colors.push([100, 120, 140]);
            }
        }
        let id = |i: u32, j: u32| j * (n + 1) + i;
        for j in 0..n {
            for i in 0..n {
                if gone((i as f32 + 0.5) * 0.05, (j as f32 + 0.5) * 0.05) {
                    continue;
                }
                m.triangles.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
                m.triangles.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
            }
        }
        m
    }

    const SCANNER: [f32; 3] = [2.0, 2.0, 1.5];

    /// Whether a face added after the first `old` faces lies under (x, y).
    fn capped(m: &ColoredMesh, old: usize, x: f32, y: f32) -> bool {
        m.triangles[old..].iter().any(|t| {
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            inside([x, y], a, b, c)
        })
    }

    #[test]
    fn the_blind_disc_is_capped_and_real_holes_stay_open() {
        // The disc (r 0.87 m: 1.5 m / tan 60°), a 10 cm shadow running from
        // it to the wall at x = 4, and a 0.5 m stairwell elsewhere.
        let r = |x: f32, y: f32| ((x - 2.0).powi(2) + (y - 2.0).powi(2)).sqrt();
        let gone = |x: f32, y: f32| {
            r(x, y) < 0.87
                || ((1.95..2.05).contains(&y) && x > 2.0)
                || (x > 3.2 && x < 3.7 && y < 0.7 && y > 0.2)
        };
        let mut m = floor(gone);
        let old = m.triangles.len();
        let rep = cap_blind_discs(&mut m, &[SCANNER], &CapParams::default());
        assert_eq!(rep.capped_setups, 1, "{rep:?}");
        for k in 0..400 {
            // Points over the disc, on a spiral out to 0.85 m.
            let (rr, a) = (0.85 * (k as f32 / 400.0).sqrt(), k as f32 * 2.39996);
            let (x, y) = (2.0 + rr * a.cos(), 2.0 + rr * a.sin());
            assert!(capped(&m, old, x, y), "({x}, {y}) left open");
        }
        for t in &m.triangles[old..] {
            for &v in t {
                let q = m.positions[v as usize];
                assert!((q[2] + SINK).abs() < 1e-6, "caps lie just below the floor");
                // Edge (0.87) + 2 cells of flood + 1 cell of growth, at most.
                assert!(
                    r(q[0], q[1]) < 0.87 + 0.05 * 3.0 + 0.08,
                    "cap reaches {q:?}"
                );
            }
            let [a, b, c] = t.map(|i| m.positions[i as usize]);
            assert!(cross(sub(b, a), sub(c, a))[2] > 0.0, "caps face up");
        }
        assert!(
            !capped(&m, old, 3.5, 2.0),
            "the shadow beyond the disc stays open"
        );
        assert!(!capped(&m, old, 3.45, 0.45), "the stairwell stays open");
        // Area: the disc and the grown ring round it, in whole cells.
        let disc = std::f64::consts::PI * 0.87f64.powi(2);
        assert!(
            rep.cap_area_m2 > disc
                && rep.cap_area_m2 < disc + 2.0 * std::f64::consts::PI * 0.87 * 0.15,
            "{rep:?}"
        );
        assert_eq!(rep.cap_faces, m.triangles.len() - old);
        assert!(
            m.colors[m.colors.len() - 1] == [100, 120, 140],
            "floor colour"
        );
    }

    #[test]
    fn a_disc_in_a_corridor_is_capped_between_its_walls() {
        // A 1.2 m corridor (y 1.4–2.6) between two 2.5 m walls: the disc
        // (r 0.87) runs under both; rays across the corridor meet the walls.
        let r = |x: f32, y: f32| ((x - 2.0).powi(2) + (y - 2.0).powi(2)).sqrt();
        let mut m = floor(|x, y| r(x, y) < 0.87 || !(1.4..2.6).contains(&y));
        for y in [1.4f32, 2.6] {
            let k = m.positions.len() as u32;
            m.positions
                .extend([[0.0, y, 0.0], [4.0, y, 0.0], [4.0, y, 2.5], [0.0, y, 2.5]]);
            m.colors.extend([[200; 3]; 4]);
            m.triangles.extend([[k, k + 1, k + 2], [k, k + 2, k + 3]]);
        }
        let old = m.triangles.len();
        let rep = cap_blind_discs(&mut m, &[SCANNER], &CapParams::default());
        assert_eq!(rep.capped_setups, 1, "{rep:?}");
        assert!(
            capped(&m, old, 2.0, 2.0) && capped(&m, old, 2.8, 2.1) && capped(&m, old, 1.3, 1.6)
        );
        for t in &m.triangles[old..] {
            for &v in t {
                let y = m.positions[v as usize][1];
                assert!((1.3..=2.7).contains(&y), "cap crosses a wall: y {y}");
            }
        }
    }

    #[test]
    fn no_cap_where_the_floor_was_seen_or_no_disc_closes() {
        // Another setup saw the floor under this one.
        let mut m = floor(|_, _| false);
        let n = m.triangles.len();
        let rep = cap_blind_discs(&mut m, &[SCANNER], &CapParams::default());
        assert_eq!(
            (rep.capped_setups, rep.already_closed, rep.left_open),
            (0, 1, 0)
        );
        assert_eq!(m.triangles.len(), n);
        // The scanner stands by a 3 m drop: floor only on one side, nothing
        // beyond 0.87 m on most rays.
        let mut m = floor(|x, y| {
            ((x - 2.0).powi(2) + (y - 2.0).powi(2)).sqrt() < 0.87 || x > 2.2 || y > 2.4
        });
        let n = m.triangles.len();
        let rep = cap_blind_discs(&mut m, &[SCANNER], &CapParams::default());
        assert_eq!(
            (rep.capped_setups, rep.already_closed, rep.left_open),
            (0, 0, 1),
            "{rep:?}"
        );
        assert_eq!(m.triangles.len(), n);
        // Capping disabled.
        let mut m = floor(|x, y| ((x - 2.0).powi(2) + (y - 2.0).powi(2)).sqrt() < 0.87);
        let off = CapParams {
            max_radius: 0.0,
            ..Default::default()
        };
        assert_eq!(
            cap_blind_discs(&mut m, &[SCANNER], &off),
            CapReport::default()
        );
    }
}
