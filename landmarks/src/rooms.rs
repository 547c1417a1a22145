//! Room segmentation of a level's room space (floor without walls), by
//! distance transform and watershed, as ipa_room_segmentation's "distance"
//! method: cells farther than a door's half width from any wall form one
//! seed per room (a doorway is narrower, so it cuts them apart); seeds grow
//! back over the room space, widest cells first; regions that meet along
//! an opening wider than a door, or along a border longer than a door is
//! wide, are one room after all; tiny regions join the neighbour they share
//! most border with.

use crate::nav::{components, distance_transform, neighbours};
use std::cmp::Reverse;
use std::collections::{BTreeMap, BinaryHeap};

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RoomParams {
    /// Seeds: cells at least this far (m) from a wall. Must exceed half
    /// the widest door and stay below half the narrowest room.
    pub seed_clearance: f64,
    /// Regions meeting where the room space is this far (m) from walls
    /// (an opening twice as wide) merge.
    pub merge_clearance: f64,
    /// Regions sharing a border longer than this (m) merge: a doorway's
    /// border is about the door's width.
    pub merge_border: f64,
    /// Regions smaller than this (m²) join a neighbour.
    pub min_room_area: f64,
    /// Regions up to this area (m²) that border no other region join the
    /// nearest one within `isolated_reach` (m).
    pub max_isolated_area: f64,
    pub isolated_reach: f64,
}

impl Default for RoomParams {
    fn default() -> Self {
        RoomParams {
            seed_clearance: 0.55,
            merge_clearance: 0.65,
            merge_border: 1.4,
            min_room_area: 2.0,
            max_isolated_area: 3.0,
            isolated_reach: 0.5,
        }
    }
}

/// Region label per cell (`u32::MAX` outside), and the number of regions.
pub fn segment(
    width: usize,
    height: usize,
    cell: f64,
    space: &[bool],
    p: &RoomParams,
) -> (Vec<u32>, usize) {
    let n = width * height;
    let min_cells = (p.min_room_area / (cell * cell)).ceil() as usize;
    // Bits of room space too small to be a room (slivers outside walls).
    let (comp, sizes) = components(width, height, space, |_, _| true);
    let space: Vec<bool> = (0..n)
        .map(|i| comp[i] != u32::MAX && sizes[comp[i] as usize] >= min_cells)
        .collect();
    let wall: Vec<bool> = space.iter().map(|&s| !s).collect();
    let dist: Vec<f64> = distance_transform(width, height, &wall)
        .into_iter()
        .map(|d| d * cell)
        .collect();
    // Distances as integer keys (0.1 mm) for a deterministic heap.
    let key = |i: usize| (dist[i].min(1e6) * 1e4) as u64;

    let seeds: Vec<bool> = (0..n)
        .map(|i| space[i] && dist[i] >= p.seed_clearance)
        .collect();
    let (mut label, seed_sizes) = components(width, height, &seeds, |_, _| true);
    let mut count = seed_sizes.len();

    // Watershed: grow every region into its widest unlabelled neighbours.
    let mut heap: BinaryHeap<(u64, Reverse<usize>, u32)> = BinaryHeap::new();
    let push_neighbours =
        |i: usize, l: u32, label: &[u32], heap: &mut BinaryHeap<(u64, Reverse<usize>, u32)>| {
            for j in neighbours(width, height, i) {
                if space[j] && label[j] == u32::MAX {
                    heap.push((key(j), Reverse(j), l));
                }
            }
        };
    for i in 0..n {
        if label[i] != u32::MAX {
            push_neighbours(i, label[i], &label, &mut heap);
        }
    }
    while let Some((_, Reverse(i), l)) = heap.pop() {
        if label[i] != u32::MAX {
            continue;
        }
        label[i] = l;
        push_neighbours(i, l, &label, &mut heap);
    }
    // Room space no seed reached (no spot a door's width from walls).
    let rest: Vec<bool> = (0..n).map(|i| space[i] && label[i] == u32::MAX).collect();
    let (rest_label, rest_sizes) = components(width, height, &rest, |_, _| true);
    for i in 0..n {
        if rest_label[i] != u32::MAX {
            label[i] = count as u32 + rest_label[i];
        }
    }
    count += rest_sizes.len();

    let mut parent: Vec<u32> = (0..count as u32).collect();
    fn find(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            parent[a as usize] = parent[parent[a as usize] as usize];
            a = parent[a as usize];
        }
        a
    }
    // Borders: for each pair of regions, the widest spot and the length.
    let borders = |label: &[u32]| {
        let mut b: BTreeMap<(u32, u32), (f64, usize)> = BTreeMap::new();
        for i in 0..n {
            if label[i] == u32::MAX {
                continue;
            }
            for j in [i + 1, i + width] {
                let same_row = j != i + 1 || (i % width) + 1 < width;
                if j >= n || !same_row || label[j] == u32::MAX || label[j] == label[i] {
                    continue;
                }
                let k = (label[i].min(label[j]), label[i].max(label[j]));
                let e = b.entry(k).or_insert((0.0, 0));
                e.0 = e.0.max(dist[i].min(dist[j]));
                e.1 += 1;
            }
        }
        b
    };
    for ((a, b), (widest, len)) in borders(&label) {
        if widest >= p.merge_clearance || len as f64 * cell >= p.merge_border {
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                parent[ra.max(rb) as usize] = ra.min(rb);
            }
        }
    }
    for l in label.iter_mut().filter(|l| **l != u32::MAX) {
        *l = find(&mut parent, *l);
    }
    // Tiny regions into the neighbour with the longest shared border,
    // smallest first, until none is left (or one has no neighbour).
    loop {
        let mut size: BTreeMap<u32, usize> = BTreeMap::new();
        for &l in label.iter().filter(|l| **l != u32::MAX) {
            *size.entry(l).or_default() += 1;
        }
        let Some((&tiny, _)) = size
            .iter()
            .filter(|(_, &s)| s < min_cells)
            .min_by_key(|(&l, &s)| (s, l))
        else {
            break;
        };
        let b = borders(&label);
        let best = b
            .iter()
            .filter(|((x, y), _)| *x == tiny || *y == tiny)
            .max_by_key(|((x, y), (_, len))| (*len, Reverse((*x).min(*y))))
            .map(|((x, y), _)| if *x == tiny { *y } else { *x });
        let into = best.unwrap_or(u32::MAX);
        for l in label.iter_mut().filter(|l| **l == tiny) {
            *l = into;
        }
    }
    // Small regions walled off from every other (a shower cabin, the space
    // behind a wardrobe) are part of the room across the wall: they join
    // the region nearest to them within `isolated_reach`.
    let bordered: std::collections::BTreeSet<u32> =
        borders(&label).keys().flat_map(|&(a, b)| [a, b]).collect();
    let mut size: BTreeMap<u32, usize> = BTreeMap::new();
    for &l in label.iter().filter(|l| **l != u32::MAX) {
        *size.entry(l).or_default() += 1;
    }
    let max_isolated = (p.max_isolated_area / (cell * cell)) as usize;
    let reach = (p.isolated_reach / cell).ceil() as usize;
    for (&l, &s) in &size {
        if bordered.contains(&l) || s > max_isolated {
            continue;
        }
        // Breadth-first out of the region, through anything, `reach` steps.
        let mut seen = vec![false; n];
        let mut frontier: Vec<usize> = (0..n).filter(|&i| label[i] == l).collect();
        for &i in &frontier {
            seen[i] = true;
        }
        let mut into = None;
        'grow: for _ in 0..reach {
            let mut next = Vec::new();
            for &i in &frontier {
                for j in neighbours(width, height, i) {
                    if seen[j] {
                        continue;
                    }
                    seen[j] = true;
                    if label[j] != u32::MAX && label[j] != l {
                        into = Some(label[j]);
                        break 'grow;
                    }
                    next.push(j);
                }
            }
            frontier = next;
        }
        if let Some(to) = into {
            for x in label.iter_mut().filter(|x| **x == l) {
                *x = to;
            }
        }
    }
    // Number the rooms by their first cell (row-major): deterministic.
    let mut renumber: BTreeMap<u32, u32> = BTreeMap::new();
    for l in label.iter_mut().filter(|l| **l != u32::MAX) {
        let next = renumber.len() as u32;
        *l = *renumber.entry(*l).or_insert(next);
    }
    (label, renumber.len())
}

/// The outer boundary of the cells labelled `l`, as grid-corner
/// coordinates, simplified within `tolerance` corners (Douglas–Peucker),
/// counter-clockwise seen from above: grid y is scene z, which points
/// south seen from +Y, so the shoelace sum in grid (x, y) is negative.
pub fn outline(
    width: usize,
    height: usize,
    label: &[u32],
    l: u32,
    tolerance: f64,
) -> Vec<[f64; 2]> {
    let inside = |x: isize, y: isize| {
        x >= 0
            && y >= 0
            && (x as usize) < width
            && (y as usize) < height
            && label[y as usize * width + x as usize] == l
    };
    // Directed boundary edges, clockwise from above (reversed at the end).
    let mut out_edges: BTreeMap<(isize, isize), Vec<(isize, isize)>> = BTreeMap::new();
    for y in 0..height as isize {
        for x in 0..width as isize {
            if !inside(x, y) {
                continue;
            }
            if !inside(x, y - 1) {
                out_edges.entry((x, y)).or_default().push((x + 1, y));
            }
            if !inside(x + 1, y) {
                out_edges
                    .entry((x + 1, y))
                    .or_default()
                    .push((x + 1, y + 1));
            }
            if !inside(x, y + 1) {
                out_edges
                    .entry((x + 1, y + 1))
                    .or_default()
                    .push((x, y + 1));
            }
            if !inside(x - 1, y) {
                out_edges.entry((x, y + 1)).or_default().push((x, y));
            }
        }
    }
    let mut loops: Vec<Vec<(isize, isize)>> = Vec::new();
    while let Some((&start, _)) = out_edges.iter().find(|(_, v)| !v.is_empty()) {
        let mut ring = vec![start];
        let mut at = start;
        let mut dir = (0isize, 0isize);
        loop {
            let outs = out_edges.get_mut(&at).expect("edges chain");
            // Where two regions' corners touch, turn the same way always
            // (pinch points split into separate loops).
            let pick = if outs.len() > 1 {
                let turn = |to: &(isize, isize)| {
                    let d = (to.0 - at.0, to.1 - at.1);
                    dir.0 * d.1 - dir.1 * d.0
                };
                (0..outs.len())
                    .max_by_key(|&k| turn(&outs[k]))
                    .expect("non-empty")
            } else {
                0
            };
            let to = outs.swap_remove(pick);
            dir = (to.0 - at.0, to.1 - at.1);
            at = to;
            if at == start {
                break;
            }
            ring.push(at);
        }
        loops.push(ring);
    }
    let area = |r: &Vec<(isize, isize)>| -> f64 {
        (0..r.len())
            .map(|k| {
                let (a, b) = (r[k], r[(k + 1) % r.len()]);
                (a.0 * b.1 - b.0 * a.1) as f64
            })
            .sum::<f64>()
            / 2.0
    };
    let Some(outer) = loops
        .into_iter()
        .max_by(|a, b| area(a).abs().total_cmp(&area(b).abs()))
    else {
        return Vec::new();
    };
    let pts: Vec<[f64; 2]> = outer
        .iter()
        .rev()
        .map(|&(x, y)| [x as f64, y as f64])
        .collect();
    simplify_closed(&pts, tolerance)
}

/// Douglas–Peucker on a closed ring, split at its two farthest-apart points.
fn simplify_closed(ring: &[[f64; 2]], tol: f64) -> Vec<[f64; 2]> {
    if ring.len() < 4 {
        return ring.to_vec();
    }
    // Start at a corner that must stay: the lowest (x, y) point.
    let first_corner = (0..ring.len())
        .min_by(|&a, &b| {
            (ring[a][0], ring[a][1])
                .partial_cmp(&(ring[b][0], ring[b][1]))
                .expect("finite")
        })
        .expect("ring has points");
    let ring: Vec<[f64; 2]> = ring[first_corner..]
        .iter()
        .chain(&ring[..first_corner])
        .copied()
        .collect();
    let far = (1..ring.len())
        .max_by(|&a, &b| dist2(ring[0], ring[a]).total_cmp(&dist2(ring[0], ring[b])))
        .expect("ring has points");
    let mut first: Vec<[f64; 2]> = ring[..=far].to_vec();
    let mut second: Vec<[f64; 2]> = ring[far..].to_vec();
    second.push(ring[0]);
    first = douglas_peucker(&first, tol);
    second = douglas_peucker(&second, tol);
    first.pop();
    second.pop();
    first.extend(second);
    first
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn douglas_peucker(line: &[[f64; 2]], tol: f64) -> Vec<[f64; 2]> {
    if line.len() < 3 {
        return line.to_vec();
    }
    let (a, b) = (line[0], line[line.len() - 1]);
    let len = dist2(a, b).sqrt();
    let off = |p: [f64; 2]| {
        if len == 0.0 {
            dist2(a, p).sqrt()
        } else {
            ((b[0] - a[0]) * (a[1] - p[1]) - (a[0] - p[0]) * (b[1] - a[1])).abs() / len
        }
    };
    let (k, d) = (1..line.len() - 1)
        .map(|k| (k, off(line[k])))
        .max_by(|x, y| x.1.total_cmp(&y.1))
        .expect("interior points");
    if d <= tol {
        return vec![a, b];
    }
    let mut left = douglas_peucker(&line[..=k], tol);
    let right = douglas_peucker(&line[k..], tol);
    left.pop();
    left.extend(right);
    left
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two 3 × 3 m rooms joined by a 0.9 m door in a 0.1 m wall, plus a
    /// 3 × 2 m room open to the second over 2 m (one room with it).
    #[test]
    fn door_splits_wide_opening_merges() {
        let cell = 0.05;
        let (w, h) = (200, 80); // 10 × 4 m
        let mut space = vec![false; w * h];
        let m = |x: f64| (x / cell).round() as usize;
        let mut fill = |x0: f64, x1: f64, y0: f64, y1: f64| {
            for y in m(y0)..m(y1) {
                for x in m(x0)..m(x1) {
                    space[y * w + x] = true;
                }
            }
        };
        fill(0.5, 3.5, 0.5, 3.5); // room A
        fill(3.6, 6.6, 0.5, 3.5); // room B
        fill(3.5, 3.6, 1.5, 2.4); // the door
        fill(6.6, 8.6, 1.0, 3.0); // a bay open to B over 2 m
        let (label, count) = segment(w, h, cell, &space, &RoomParams::default());
        assert_eq!(count, 2);
        let at = |x: f64, y: f64| label[m(y) * w + m(x)];
        assert_eq!(at(1.0, 1.0), 0);
        assert_eq!(at(5.0, 1.0), 1);
        assert_eq!(at(8.0, 2.0), 1);
        let area = |l: u32| label.iter().filter(|&&k| k == l).count() as f64 * cell * cell;
        // A keeps its 9 m², give or take the door's cells.
        assert!((area(0) - 9.0).abs() < 0.1, "{}", area(0));
        let poly = outline(w, h, &label, 0, 2.0);
        assert_eq!(poly.len(), 4, "{poly:?}");
        // Counter-clockwise from above: negative shoelace in grid (x, y).
        let s: f64 = (0..4)
            .map(|k| {
                let (a, b) = (poly[k], poly[(k + 1) % 4]);
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        assert!(
            (s / 2.0 + 60.0 * 60.0).abs() < 1.0,
            "area and orientation {poly:?}"
        );
    }
}
