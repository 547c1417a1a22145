//! Procedural single-floor buildings: a footprint split into rooms (some
//! L-shaped), walls with thickness, doorways joining every room, windows in
//! exterior walls, floor and ceiling. World frame: Z-up, metres, floor at 0.

use crate::geometry::{Geometry, Owner};
use scene::rng::SplitMix64;

pub const WALL_HEIGHT: f64 = 2.6;
pub const WALL_THICKNESS: f64 = 0.12;
pub const DOOR_WIDTH: f64 = 0.9;
pub const DOOR_HEIGHT: f64 = 2.1;
pub const WINDOW_SILL: f64 = 0.9;
pub const WINDOW_TOP: f64 = 2.0;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

impl Rect {
    pub fn w(&self) -> f64 {
        self.x1 - self.x0
    }
    pub fn h(&self) -> f64 {
        self.y1 - self.y0
    }
    pub fn area(&self) -> f64 {
        self.w() * self.h()
    }
    pub fn center(&self) -> [f64; 2] {
        [(self.x0 + self.x1) / 2.0, (self.y0 + self.y1) / 2.0]
    }
    pub fn contains(&self, p: [f64; 2], margin: f64) -> bool {
        p[0] >= self.x0 + margin
            && p[0] <= self.x1 - margin
            && p[1] >= self.y0 + margin
            && p[1] <= self.y1 - margin
    }
}

/// Orientation of a wall line: `X` runs along x (at fixed y), `Y` along y.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum Axis {
    X,
    Y,
}

/// A piece of a room's boundary on one wall line.
#[derive(Clone, Copy, Debug)]
pub struct Segment {
    pub axis: Axis,
    /// The fixed coordinate (y for `X`, x for `Y`).
    pub at: f64,
    pub lo: f64,
    pub hi: f64,
    pub room: usize,
    /// The room on the other side; `None` outside.
    pub other: Option<usize>,
    /// +1 when the room lies on the side of increasing fixed coordinate.
    pub inward: f64,
}

impl Segment {
    pub fn len(&self) -> f64 {
        self.hi - self.lo
    }
    pub fn is_empty(&self) -> bool {
        self.len() <= 0.0
    }
    /// Plan point at parameter `u` along the line.
    pub fn point(&self, u: f64) -> [f64; 2] {
        match self.axis {
            Axis::X => [u, self.at],
            Axis::Y => [self.at, u],
        }
    }
}

#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Opening {
    pub axis: Axis,
    pub at: f64,
    pub lo: f64,
    pub hi: f64,
    pub z0: f64,
    pub z1: f64,
    /// Rooms on either side (`None`: outside).
    pub rooms: [Option<usize>; 2],
    pub door: bool,
}

impl Opening {
    pub fn center(&self) -> [f64; 2] {
        let u = (self.lo + self.hi) / 2.0;
        match self.axis {
            Axis::X => [u, self.at],
            Axis::Y => [self.at, u],
        }
    }
}

#[derive(Clone, Debug)]
pub struct Room {
    pub id: usize,
    pub kind: &'static str,
    /// One rectangle, or two for an L-shaped room.
    pub rects: Vec<Rect>,
    /// Counter-clockwise floor polygon.
    pub polygon: Vec<[f64; 2]>,
}

impl Room {
    pub fn area(&self) -> f64 {
        self.rects.iter().map(Rect::area).sum()
    }
    pub fn contains(&self, p: [f64; 2], margin: f64) -> bool {
        self.rects.iter().any(|r| r.contains(p, margin))
    }
    /// The area centroid when it lies inside the room, else the centre of
    /// its largest rectangle.
    pub fn centre(&self) -> [f64; 2] {
        let a = self.area();
        let c = self.rects.iter().fold([0.0, 0.0], |acc, r| {
            let m = r.center();
            [acc[0] + m[0] * r.area() / a, acc[1] + m[1] * r.area() / a]
        });
        if self.contains(c, 0.0) {
            c
        } else {
            self.largest().center()
        }
    }
    pub fn largest(&self) -> Rect {
        *self
            .rects
            .iter()
            .max_by(|a, b| a.area().total_cmp(&b.area()))
            .expect("a room has a rectangle")
    }
}

pub struct Building {
    pub footprint: Rect,
    pub rooms: Vec<Room>,
    pub segments: Vec<Segment>,
    pub openings: Vec<Opening>,
    pub geometry: Geometry,
}

const EPS: f64 = 1e-6;
const MIN_SIDE: f64 = 2.2;

/// Split the footprint into `n` rectangles (binary space partition).
fn partition(rng: &mut SplitMix64, footprint: Rect, n: usize) -> Vec<Rect> {
    let mut rects = vec![footprint];
    let mut stuck = 0;
    while rects.len() < n && stuck < 50 {
        rects.sort_by(|a, b| b.area().total_cmp(&a.area()));
        let k = if rng.chance(0.7) {
            0
        } else {
            rng.below_modulo(rects.len().min(3))
        };
        let r = rects[k];
        let along_x = if (r.w() - r.h()).abs() < 0.5 {
            rng.chance(0.5)
        } else {
            r.w() > r.h()
        };
        let side = if along_x { r.w() } else { r.h() };
        if side < 2.0 * MIN_SIDE {
            stuck += 1;
            continue;
        }
        let t = rng
            .range(MIN_SIDE / side, 1.0 - MIN_SIDE / side)
            .clamp(0.3, 0.7);
        // Walls on a 5 cm grid, as people build.
        let cut = |a: f64, b: f64| ((a + (b - a) * t) * 20.0).round() / 20.0;
        rects.remove(k);
        if along_x {
            let x = cut(r.x0, r.x1);
            rects.push(Rect { x1: x, ..r });
            rects.push(Rect { x0: x, ..r });
        } else {
            let y = cut(r.y0, r.y1);
            rects.push(Rect { y1: y, ..r });
            rects.push(Rect { y0: y, ..r });
        }
    }
    rects.sort_by(|a, b| (a.y0, a.x0).partial_cmp(&(b.y0, b.x0)).expect("finite"));
    rects
}

/// Overlap of rectangle edges `a` and `b`: the shared wall line, if any.
fn shared_edge(a: &Rect, b: &Rect) -> Option<(Axis, f64, f64, f64)> {
    let ov = |lo1: f64, hi1: f64, lo2: f64, hi2: f64| (lo1.max(lo2), hi1.min(hi2));
    for (at1, at2, axis) in [
        (a.x1, b.x0, Axis::Y),
        (a.x0, b.x1, Axis::Y),
        (a.y1, b.y0, Axis::X),
        (a.y0, b.y1, Axis::X),
    ] {
        if (at1 - at2).abs() < EPS {
            let (lo, hi) = match axis {
                Axis::Y => ov(a.y0, a.y1, b.y0, b.y1),
                Axis::X => ov(a.x0, a.x1, b.x0, b.x1),
            };
            if hi - lo > EPS {
                return Some((axis, at1, lo, hi));
            }
        }
    }
    None
}

/// Two rectangles make an L when the shared edge is a whole side of one and
/// ends flush with an end of the other's side.
fn makes_l(a: &Rect, b: &Rect) -> bool {
    let Some((axis, _, lo, hi)) = shared_edge(a, b) else {
        return false;
    };
    let (alo, ahi, blo, bhi) = match axis {
        Axis::Y => (a.y0, a.y1, b.y0, b.y1),
        Axis::X => (a.x0, a.x1, b.x0, b.x1),
    };
    let whole = |l: f64, h: f64| (l - lo).abs() < EPS && (h - hi).abs() < EPS;
    let flush = |l: f64, h: f64| (l - lo).abs() < EPS || (h - hi).abs() < EPS;
    let a_whole = whole(alo, ahi);
    let b_whole = whole(blo, bhi);
    (a_whole ^ b_whole)
        && if a_whole {
            flush(blo, bhi)
        } else {
            flush(alo, ahi)
        }
}

/// Outline of a union of rectangles (counter-clockwise), by tracing the
/// boundary of the cells of their coordinate grid.
pub fn union_polygon(rects: &[Rect]) -> Vec<[f64; 2]> {
    let mut xs: Vec<f64> = rects.iter().flat_map(|r| [r.x0, r.x1]).collect();
    let mut ys: Vec<f64> = rects.iter().flat_map(|r| [r.y0, r.y1]).collect();
    xs.sort_by(f64::total_cmp);
    ys.sort_by(f64::total_cmp);
    xs.dedup_by(|a, b| (*a - *b).abs() < EPS);
    ys.dedup_by(|a, b| (*a - *b).abs() < EPS);
    let filled = |i: usize, j: usize| {
        let c = [(xs[i] + xs[i + 1]) / 2.0, (ys[j] + ys[j + 1]) / 2.0];
        rects.iter().any(|r| r.contains(c, 0.0))
    };
    let (nx, ny) = (xs.len() - 1, ys.len() - 1);
    let cell = |i: isize, j: isize| {
        i >= 0 && j >= 0 && (i as usize) < nx && (j as usize) < ny && filled(i as usize, j as usize)
    };
    // Directed boundary edges (grid vertex → grid vertex) with the room on the left.
    let mut edges: Vec<((usize, usize), (usize, usize))> = Vec::new();
    for i in 0..nx as isize {
        for j in 0..ny as isize {
            if !cell(i, j) {
                continue;
            }
            let (iu, ju) = (i as usize, j as usize);
            if !cell(i, j - 1) {
                edges.push(((iu, ju), (iu + 1, ju)));
            }
            if !cell(i + 1, j) {
                edges.push(((iu + 1, ju), (iu + 1, ju + 1)));
            }
            if !cell(i, j + 1) {
                edges.push(((iu + 1, ju + 1), (iu, ju + 1)));
            }
            if !cell(i - 1, j) {
                edges.push(((iu, ju + 1), (iu, ju)));
            }
        }
    }
    let start = edges
        .iter()
        .min()
        .expect("a union of rectangles has a boundary")
        .0;
    let mut loop_pts = vec![start];
    let mut at = start;
    for _ in 0..edges.len() {
        let next = edges
            .iter()
            .find(|e| e.0 == at)
            .expect("boundary edges form a loop")
            .1;
        if next == start {
            break;
        }
        loop_pts.push(next);
        at = next;
    }
    // Drop collinear vertices.
    let n = loop_pts.len();
    let mut out = Vec::new();
    for k in 0..n {
        let (p, q, r) = (
            loop_pts[(k + n - 1) % n],
            loop_pts[k],
            loop_pts[(k + 1) % n],
        );
        let collinear = (p.0 == q.0 && q.0 == r.0) || (p.1 == q.1 && q.1 == r.1);
        if !collinear {
            out.push([xs[q.0], ys[q.1]]);
        }
    }
    out
}

/// Room types for rooms sorted as given, from the Matterport3D region
/// vocabulary: the largest is the living room, elongated ones hallways, the
/// smallest closets and toilets, the rest from a list real homes resemble.
fn assign_types(rooms: &[Vec<Rect>]) -> Vec<&'static str> {
    let n = rooms.len();
    let area = |k: usize| rooms[k].iter().map(Rect::area).sum::<f64>();
    let aspect = |k: usize| {
        let r = rooms[k][0];
        if rooms[k].len() > 1 {
            1.0
        } else {
            r.w().max(r.h()) / r.w().min(r.h())
        }
    };
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| area(b).total_cmp(&area(a)));
    let mut kinds: Vec<Option<&'static str>> = vec![None; n];
    kinds[order[0]] = Some("living room");
    if let Some(&h) = order[1..].iter().find(|&&k| aspect(k) > 2.4) {
        kinds[h] = Some("hallway");
    }
    let mut small: Vec<usize> = order
        .iter()
        .rev()
        .copied()
        .filter(|&k| kinds[k].is_none())
        .collect();
    if n >= 5 {
        if let Some(k) = small.first().copied().filter(|&k| area(k) < 6.0) {
            kinds[k] = Some(if n >= 8 { "closet" } else { "toilet" });
            small.remove(0);
        }
    }
    if let Some(&k) = small.first() {
        kinds[k] = Some("bathroom");
    }
    let rest = [
        "kitchen",
        "bedroom",
        "dining room",
        "office",
        "bedroom",
        "laundry room",
        "family room",
        "entryway",
        "bedroom",
        "toilet",
        "office",
    ];
    let mut it = rest.iter();
    for &k in &order {
        if kinds[k].is_none() {
            kinds[k] = Some(it.next().copied().unwrap_or("bedroom"));
        }
    }
    kinds
        .into_iter()
        .map(|k| k.expect("every room typed"))
        .collect()
}

/// Boundary segments of every room, split where the neighbour changes.
fn boundaries(rooms: &[Room]) -> Vec<Segment> {
    let mut out = Vec::new();
    let all: Vec<(usize, Rect)> = rooms
        .iter()
        .flat_map(|r| r.rects.iter().map(move |x| (r.id, *x)))
        .collect();
    for (room, r) in &all {
        // The four sides: (axis, at, lo, hi, inward).
        let sides = [
            (Axis::X, r.y0, r.x0, r.x1, 1.0),
            (Axis::X, r.y1, r.x0, r.x1, -1.0),
            (Axis::Y, r.x0, r.y0, r.y1, 1.0),
            (Axis::Y, r.x1, r.y0, r.y1, -1.0),
        ];
        for (axis, at, lo, hi, inward) in sides {
            // Who is across: pieces of other rectangles' opposite sides on this line.
            let mut cuts: Vec<(f64, f64, Option<usize>)> = Vec::new();
            for (o_room, o) in &all {
                if o == r {
                    continue;
                }
                let (o_at, o_lo, o_hi) = match (axis, inward > 0.0) {
                    (Axis::X, true) => (o.y1, o.x0, o.x1),
                    (Axis::X, false) => (o.y0, o.x0, o.x1),
                    (Axis::Y, true) => (o.x1, o.y0, o.y1),
                    (Axis::Y, false) => (o.x0, o.y0, o.y1),
                };
                if (o_at - at).abs() < EPS {
                    let (a, b) = (lo.max(o_lo), hi.min(o_hi));
                    if b - a > EPS {
                        cuts.push((a, b, Some(*o_room)));
                    }
                }
            }
            let mut points = vec![lo, hi];
            points.extend(cuts.iter().flat_map(|c| [c.0, c.1]));
            points.sort_by(f64::total_cmp);
            points.dedup_by(|a, b| (*a - *b).abs() < EPS);
            for w in points.windows(2) {
                let mid = (w[0] + w[1]) / 2.0;
                let other = cuts
                    .iter()
                    .find(|c| c.0 <= mid && mid <= c.1)
                    .and_then(|c| c.2);
                if other == Some(*room) {
                    continue; // inside an L-shaped room: no wall
                }
                out.push(Segment {
                    axis,
                    at,
                    lo: w[0],
                    hi: w[1],
                    room: *room,
                    other,
                    inward,
                });
            }
        }
    }
    // Merge collinear neighbours with the same rooms on both sides.
    out.sort_by(|a, b| {
        (a.room, a.axis as u8, a.inward > 0.0)
            .cmp(&(b.room, b.axis as u8, b.inward > 0.0))
            .then(a.at.total_cmp(&b.at))
            .then(a.lo.total_cmp(&b.lo))
    });
    let mut merged: Vec<Segment> = Vec::new();
    for s in out {
        if let Some(m) = merged.last_mut() {
            if m.room == s.room
                && m.axis == s.axis
                && m.inward == s.inward
                && (m.at - s.at).abs() < EPS
                && m.other == s.other
                && (m.hi - s.lo).abs() < EPS
            {
                m.hi = s.hi;
                continue;
            }
        }
        merged.push(s);
    }
    merged
}

/// Generate a building of about `n_rooms` rooms (4–12).
pub fn generate(seed: u64, n_rooms: usize) -> Building {
    let n_rooms = n_rooms.clamp(4, 12);
    let mut rng = SplitMix64::seeded(seed);
    let area = n_rooms as f64 * rng.range(11.0, 16.0);
    let w = ((area * rng.range(1.1, 1.6)).sqrt() * 20.0).round() / 20.0;
    let d = ((area / w) * 20.0).round() / 20.0;
    let footprint = Rect {
        x0: 0.0,
        y0: 0.0,
        x1: w,
        y1: d,
    };
    let n_l = (n_rooms / 4).max(1);
    let rects = partition(&mut rng, footprint, n_rooms + n_l);
    // Merge pairs into L-shaped rooms until the room count is reached.
    let mut groups: Vec<Vec<Rect>> = rects.iter().map(|r| vec![*r]).collect();
    let mut tries = 0;
    while groups.len() > n_rooms && tries < 400 {
        tries += 1;
        let i = rng.below_modulo(groups.len());
        let j = rng.below_modulo(groups.len());
        if i == j || groups[i].len() > 1 || groups[j].len() > 1 {
            continue;
        }
        let (a, b) = (groups[i][0], groups[j][0]);
        // L-shapes first; a plain rectangle union after many tries.
        let rect_union = shared_edge(&a, &b).is_some_and(|(axis, _, lo, hi)| match axis {
            Axis::Y => {
                (a.y0 - lo).abs() < EPS
                    && (a.y1 - hi).abs() < EPS
                    && (b.y0 - lo).abs() < EPS
                    && (b.y1 - hi).abs() < EPS
            }
            Axis::X => {
                (a.x0 - lo).abs() < EPS
                    && (a.x1 - hi).abs() < EPS
                    && (b.x0 - lo).abs() < EPS
                    && (b.x1 - hi).abs() < EPS
            }
        });
        if makes_l(&a, &b) || (tries > 200 && rect_union) {
            let merged = if rect_union {
                vec![Rect {
                    x0: a.x0.min(b.x0),
                    y0: a.y0.min(b.y0),
                    x1: a.x1.max(b.x1),
                    y1: a.y1.max(b.y1),
                }]
            } else {
                vec![a, b]
            };
            let (lo, hi) = (i.min(j), i.max(j));
            groups.remove(hi);
            groups[lo] = merged;
        }
    }
    let kinds = assign_types(&groups);
    let rooms: Vec<Room> = groups
        .into_iter()
        .zip(kinds)
        .enumerate()
        .map(|(id, (rects, kind))| {
            let polygon = union_polygon(&rects);
            Room {
                id,
                kind,
                rects,
                polygon,
            }
        })
        .collect();
    let segments = boundaries(&rooms);
    let openings = place_openings(&mut rng, &rooms, &segments);
    let geometry = build_geometry(&mut rng, &rooms, &segments, &openings);
    Building {
        footprint,
        rooms,
        segments,
        openings,
        geometry,
    }
}

/// Rooms one enters, not passes through.
fn private(kind: &str) -> bool {
    matches!(
        kind,
        "bedroom" | "bathroom" | "toilet" | "closet" | "laundry room"
    )
}

/// Doors along a spanning tree of the room adjacency (plus a few extra),
/// one entrance from outside, windows in exterior walls.
fn place_openings(rng: &mut SplitMix64, rooms: &[Room], segs: &[Segment]) -> Vec<Opening> {
    let n = rooms.len();
    // Longest shared segment per room pair.
    let mut best: Vec<Vec<Option<Segment>>> = vec![vec![None; n]; n];
    for s in segs {
        if let Some(o) = s.other {
            if s.room < o
                && s.len() >= DOOR_WIDTH + 0.3
                && best[s.room][o].is_none_or(|b: Segment| s.len() > b.len())
            {
                best[s.room][o] = Some(*s);
            }
        }
    }
    let door_on = |rng: &mut SplitMix64, s: &Segment, rooms2: [Option<usize>; 2]| {
        let margin = 0.15 + WALL_THICKNESS;
        let lo = s.lo + margin;
        let hi = (s.hi - margin - DOOR_WIDTH).max(lo);
        let u = ((rng.range(lo, hi)) * 20.0).round() / 20.0;
        Opening {
            axis: s.axis,
            at: s.at,
            lo: u,
            hi: u + DOOR_WIDTH,
            z0: 0.0,
            z1: DOOR_HEIGHT,
            rooms: rooms2,
            door: true,
        }
    };
    let mut openings = Vec::new();
    // Spanning tree from the living room (room with the largest area).
    let root = (0..n)
        .max_by(|&a, &b| rooms[a].area().total_cmp(&rooms[b].area()))
        .unwrap_or(0);
    let mut reached = vec![false; n];
    reached[root] = true;
    let mut linked = vec![vec![false; n]; n];
    loop {
        let mut frontier: Vec<(usize, usize)> = Vec::new();
        for a in 0..n {
            for b in 0..n {
                let (lo, hi) = (a.min(b), a.max(b));
                if reached[a] && !reached[b] && best[lo][hi].is_some() {
                    frontier.push((a, b));
                }
            }
        }
        if frontier.is_empty() {
            break;
        }
        // Join through the living room or a hallway, as homes do; private
        // rooms stay dead ends when the plan allows.
        let hub = |k: usize| matches!(rooms[k].kind, "living room" | "hallway" | "entryway");
        let hubs: Vec<(usize, usize)> = frontier.iter().copied().filter(|&(a, _)| hub(a)).collect();
        let public: Vec<(usize, usize)> = frontier
            .iter()
            .copied()
            .filter(|&(a, _)| !private(rooms[a].kind))
            .collect();
        let pick = if !hubs.is_empty() && rng.chance(0.8) {
            hubs[rng.below_modulo(hubs.len())]
        } else if !public.is_empty() {
            public[rng.below_modulo(public.len())]
        } else {
            frontier[rng.below_modulo(frontier.len())]
        };
        let (a, b) = pick;
        reached[b] = true;
        let (lo, hi) = (a.min(b), a.max(b));
        linked[lo][hi] = true;
        let s = best[lo][hi].expect("frontier pairs share a wall");
        openings.push(door_on(rng, &s, [Some(lo), Some(hi)]));
    }
    for a in 0..n {
        for b in a + 1..n {
            if let Some(s) = best[a][b] {
                if !linked[a][b]
                    && !private(rooms[a].kind)
                    && !private(rooms[b].kind)
                    && rng.chance(0.15)
                {
                    openings.push(door_on(rng, &s, [Some(a), Some(b)]));
                }
            }
        }
    }
    // Entrance, then windows.
    let exterior: Vec<&Segment> = segs.iter().filter(|s| s.other.is_none()).collect();
    // The entrance: through the entryway if it has an outside wall, else the
    // living room, else a hallway, else the room with the longest outside wall.
    let rank = |s: &Segment| match rooms[s.room].kind {
        "entryway" => 0,
        "living room" => 1,
        "hallway" => 2,
        _ => 3,
    };
    if let Some(s) = exterior
        .iter()
        .filter(|s| s.len() > 1.5)
        .min_by(|a, b| rank(a).cmp(&rank(b)).then(b.len().total_cmp(&a.len())))
    {
        openings.push(door_on(rng, s, [Some(s.room), None]));
    }
    for s in &exterior {
        if s.len() < 2.2 || matches!(rooms[s.room].kind, "closet" | "hallway") || !rng.chance(0.6) {
            continue;
        }
        let w = rng.range(0.8, (s.len() - 1.0).min(1.8));
        let c = rng.range(s.lo + 0.5 + w / 2.0, s.hi - 0.5 - w / 2.0);
        let (lo, hi) = (
            ((c - w / 2.0) * 20.0).round() / 20.0,
            ((c + w / 2.0) * 20.0).round() / 20.0,
        );
        let clash = openings.iter().any(|o| {
            o.axis == s.axis && (o.at - s.at).abs() < EPS && o.lo < hi + 0.3 && lo < o.hi + 0.3
        });
        if !clash {
            openings.push(Opening {
                axis: s.axis,
                at: s.at,
                lo,
                hi,
                z0: WINDOW_SILL,
                z1: WINDOW_TOP,
                rooms: [Some(s.room), None],
                door: false,
            });
        }
    }
    openings
}

fn paint(rng: &mut SplitMix64, kind: &str) -> ([u8; 3], f32) {
    let palette: [([u8; 3], f32); 6] = [
        ([236, 232, 222], 0.82),
        ([214, 226, 232], 0.78),
        ([238, 224, 196], 0.80),
        ([206, 220, 200], 0.74),
        ([240, 240, 240], 0.85),
        ([226, 206, 200], 0.76),
    ];
    if matches!(kind, "bathroom" | "toilet") {
        return ([220, 230, 236], 0.7);
    }
    palette[rng.below_modulo(palette.len())]
}

fn floor_of(kind: &str) -> (&'static str, [u8; 3], f32) {
    match kind {
        "bathroom" | "toilet" | "laundry room" | "kitchen" => {
            ("floor tiles", [180, 176, 168], 0.55)
        }
        "bedroom" | "family room" => ("carpet", [132, 118, 104], 0.30),
        _ => ("wood floor", [150, 108, 70], 0.40),
    }
}

fn build_geometry(
    rng: &mut SplitMix64,
    rooms: &[Room],
    segs: &[Segment],
    openings: &[Opening],
) -> Geometry {
    let mut g = Geometry::default();
    let ceiling = g.surface("ceiling", [245, 245, 242], 0.85);
    let exterior = g.surface("facade", [190, 180, 170], 0.6);
    let slab = g.surface("concrete", [128, 128, 128], 0.35);
    let walls: Vec<u32> = rooms
        .iter()
        .map(|r| {
            let (c, refl) = paint(rng, r.kind);
            g.surface(&format!("wall paint, room {}", r.id), c, refl)
        })
        .collect();
    for r in rooms {
        let (name, c, refl) = floor_of(r.kind);
        let f = g.surface(name, c, refl);
        for rect in &r.rects {
            let owner = Owner::Structure { room: r.id as u32 };
            g.add_box(
                [rect.x0, rect.y0, -0.05],
                [rect.x1, rect.y1, 0.0],
                [slab, slab, slab, slab, slab, f],
                owner,
            );
            g.add_box(
                [rect.x0, rect.y0, WALL_HEIGHT],
                [rect.x1, rect.y1, WALL_HEIGHT + 0.05],
                [slab, slab, slab, slab, ceiling, slab],
                owner,
            );
        }
    }
    let t = WALL_THICKNESS / 2.0;
    for s in segs {
        if s.other.is_some_and(|o| o < s.room) {
            continue; // built from the other room's side
        }
        let inner = walls[s.room];
        let outer = s.other.map_or(exterior, |o| walls[o]);
        // Faces towards the room get its paint, the far side the neighbour's.
        let (neg, pos) = if s.inward > 0.0 {
            (outer, inner)
        } else {
            (inner, outer)
        };
        let owner = Owner::Structure {
            room: s.room as u32,
        };
        let mine: Vec<&Opening> = openings
            .iter()
            .filter(|o| o.axis == s.axis && (o.at - s.at).abs() < EPS && o.lo < s.hi && o.hi > s.lo)
            .collect();
        let mut cuts = vec![s.lo - t, s.hi + t];
        for o in &mine {
            cuts.push(o.lo.max(s.lo));
            cuts.push(o.hi.min(s.hi));
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup_by(|a, b| (*a - *b).abs() < EPS);
        for w in cuts.windows(2) {
            let mid = (w[0] + w[1]) / 2.0;
            let hole = mine.iter().find(|o| o.lo <= mid && mid <= o.hi);
            let spans: Vec<(f64, f64)> = match hole {
                None => vec![(0.0, WALL_HEIGHT)],
                Some(o) => vec![(0.0, o.z0), (o.z1, WALL_HEIGHT)],
            };
            for (z0, z1) in spans {
                if z1 - z0 < EPS {
                    continue;
                }
                let (min, max, faces) = match s.axis {
                    Axis::X => (
                        [w[0], s.at - t, z0],
                        [w[1], s.at + t, z1],
                        [inner, inner, neg, pos, slab, slab],
                    ),
                    Axis::Y => (
                        [s.at - t, w[0], z0],
                        [s.at + t, w[1], z1],
                        [neg, pos, inner, inner, slab, slab],
                    ),
                };
                g.add_box(min, max, faces, owner);
            }
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn union_of_an_l_has_six_corners_and_the_right_area() {
        let a = Rect {
            x0: 0.0,
            y0: 0.0,
            x1: 4.0,
            y1: 2.0,
        };
        let b = Rect {
            x0: 0.0,
            y0: 2.0,
            x1: 2.0,
            y1: 5.0,
        };
        assert!(makes_l(&a, &b));
        let p = union_polygon(&[a, b]);
        assert_eq!(p.len(), 6);
        // Shoelace: positive (counter-clockwise) and equal to the rectangles' sum.
        let area: f64 = (0..p.len())
            .map(|i| {
                let (u, v) = (p[i], p[(i + 1) % p.len()]);
                u[0] * v[1] - v[0] * u[1]
            })
            .sum::<f64>()
            / 2.0;
        assert!((area - (8.0 + 6.0)).abs() < 1e-9, "{area}");
        // Side by side along a full edge is a rectangle, not an L.
        let c = Rect {
            x0: 4.0,
            y0: 0.0,
            x1: 6.0,
            y1: 2.0,
        };
        assert!(!makes_l(&a, &c));
        assert_eq!(union_polygon(&[a, c]).len(), 4);
    }
}
