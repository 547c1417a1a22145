//! Furniture and objects of the 21 Habitat ObjectNav categories, placed with
//! room-type priors that resemble real homes (plus a few exceptions),
//! standing on the floor, hanging on walls or lying on other furniture,
//! without intersecting each other or blocking doorways.

use crate::building::{Axis, Building, Opening, Segment, WALL_HEIGHT, WALL_THICKNESS};
use crate::geometry::{Geometry, Owner};
use scene::rng::SplitMix64;

/// The 21 ObjectNav categories with their mpcat40 indices.
pub const CATEGORIES: [(&str, u32); 21] = scene::vocab::OBJECTNAV_CATEGORIES;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Place {
    /// On the floor, back against a wall.
    Wall,
    /// On the floor, free-standing.
    Free,
    /// Hung on a wall with its bottom at this height.
    Hung(f64),
    /// Lying on top of one of these categories (else on the floor).
    On(&'static [&'static str]),
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Shape {
    Block,
    Table,
    Chair,
    Bed,
    Sofa,
    Toilet,
    Plant,
    Round,
    Shower,
}

struct Spec {
    category: &'static str,
    /// Width (along the wall), depth, height ranges: (min, max).
    size: [(f64, f64); 3],
    place: Place,
    shape: Shape,
    color: [u8; 3],
    reflectance: f32,
}

const fn spec(
    category: &'static str,
    size: [(f64, f64); 3],
    place: Place,
    shape: Shape,
    color: [u8; 3],
    reflectance: f32,
) -> Spec {
    Spec {
        category,
        size,
        place,
        shape,
        color,
        reflectance,
    }
}

const SPECS: [Spec; 21] = [
    spec(
        "chair",
        [(0.42, 0.5), (0.45, 0.52), (0.85, 0.95)],
        Place::Free,
        Shape::Chair,
        [120, 84, 52],
        0.35,
    ),
    spec(
        "table",
        [(1.0, 1.6), (0.7, 0.9), (0.72, 0.76)],
        Place::Free,
        Shape::Table,
        [140, 100, 64],
        0.40,
    ),
    spec(
        "picture",
        [(0.4, 0.9), (0.03, 0.04), (0.3, 0.7)],
        Place::Hung(1.35),
        Shape::Block,
        [70, 90, 140],
        0.30,
    ),
    spec(
        "cabinet",
        [(0.6, 1.2), (0.4, 0.55), (0.8, 1.9)],
        Place::Wall,
        Shape::Block,
        [210, 200, 180],
        0.60,
    ),
    spec(
        "cushion",
        [(0.35, 0.45), (0.35, 0.45), (0.1, 0.15)],
        Place::On(&["sofa", "bed", "seating"]),
        Shape::Block,
        [180, 40, 50],
        0.45,
    ),
    spec(
        "sofa",
        [(1.6, 2.2), (0.85, 0.95), (0.8, 0.9)],
        Place::Wall,
        Shape::Sofa,
        [90, 100, 110],
        0.30,
    ),
    spec(
        "bed",
        [(0.9, 1.8), (1.95, 2.1), (0.5, 0.6)],
        Place::Wall,
        Shape::Bed,
        [230, 230, 236],
        0.70,
    ),
    spec(
        "chest_of_drawers",
        [(0.8, 1.2), (0.45, 0.5), (0.8, 1.1)],
        Place::Wall,
        Shape::Block,
        [160, 120, 80],
        0.45,
    ),
    spec(
        "plant",
        [(0.4, 0.6), (0.4, 0.6), (0.6, 1.4)],
        Place::Free,
        Shape::Plant,
        [60, 120, 50],
        0.35,
    ),
    spec(
        "sink",
        [(0.5, 0.8), (0.45, 0.55), (0.85, 0.9)],
        Place::Wall,
        Shape::Block,
        [245, 245, 245],
        0.80,
    ),
    spec(
        "toilet",
        [(0.38, 0.42), (0.65, 0.72), (0.75, 0.82)],
        Place::Wall,
        Shape::Toilet,
        [250, 250, 250],
        0.85,
    ),
    spec(
        "stool",
        [(0.35, 0.4), (0.35, 0.4), (0.45, 0.75)],
        Place::Free,
        Shape::Round,
        [100, 70, 40],
        0.35,
    ),
    spec(
        "towel",
        [(0.4, 0.6), (0.04, 0.06), (0.5, 0.7)],
        Place::Hung(0.9),
        Shape::Block,
        [90, 160, 200],
        0.55,
    ),
    spec(
        "tv_monitor",
        [(0.9, 1.3), (0.06, 0.08), (0.55, 0.75)],
        Place::Hung(1.0),
        Shape::Block,
        [20, 20, 24],
        0.08,
    ),
    spec(
        "shower",
        [(0.85, 0.95), (0.85, 0.95), (2.0, 2.05)],
        Place::Wall,
        Shape::Shower,
        [200, 220, 230],
        0.50,
    ),
    spec(
        "bathtub",
        [(1.6, 1.75), (0.7, 0.8), (0.55, 0.6)],
        Place::Wall,
        Shape::Block,
        [248, 248, 248],
        0.85,
    ),
    spec(
        "counter",
        [(1.6, 2.6), (0.6, 0.65), (0.9, 0.92)],
        Place::Wall,
        Shape::Block,
        [200, 190, 170],
        0.55,
    ),
    spec(
        "fireplace",
        [(1.2, 1.6), (0.4, 0.5), (1.0, 1.2)],
        Place::Wall,
        Shape::Block,
        [150, 70, 50],
        0.30,
    ),
    spec(
        "gym_equipment",
        [(0.7, 0.9), (1.6, 1.9), (1.2, 1.4)],
        Place::Free,
        Shape::Block,
        [40, 40, 44],
        0.15,
    ),
    spec(
        "seating",
        [(1.0, 1.4), (0.4, 0.5), (0.45, 0.5)],
        Place::Wall,
        Shape::Block,
        [110, 80, 60],
        0.35,
    ),
    spec(
        "clothes",
        [(0.4, 0.6), (0.3, 0.5), (0.05, 0.1)],
        Place::On(&["bed", "chest_of_drawers", "seating"]),
        Shape::Block,
        [60, 60, 120],
        0.40,
    ),
];

/// (category, probability, how many) per room type.
fn priors(kind: &str) -> &'static [(&'static str, f64, usize)] {
    match kind {
        "bedroom" => &[
            ("bed", 1.0, 1),
            ("chest_of_drawers", 0.7, 1),
            ("cushion", 0.6, 2),
            ("picture", 0.6, 1),
            ("cabinet", 0.4, 1),
            ("clothes", 0.4, 1),
            ("chair", 0.3, 1),
            ("plant", 0.2, 1),
            ("tv_monitor", 0.2, 1),
        ],
        "bathroom" => &[
            ("sink", 1.0, 1),
            ("toilet", 0.9, 1),
            ("towel", 0.8, 2),
            ("bathtub", 0.5, 1),
            ("shower", 0.5, 1),
            ("cabinet", 0.3, 1),
            ("plant", 0.1, 1),
        ],
        "toilet" => &[
            ("toilet", 1.0, 1),
            ("sink", 0.8, 1),
            ("towel", 0.5, 1),
            ("picture", 0.3, 1),
        ],
        "kitchen" => &[
            ("counter", 1.0, 1),
            ("sink", 0.9, 1),
            ("cabinet", 0.8, 2),
            ("table", 0.5, 1),
            ("chair", 0.6, 2),
            ("stool", 0.4, 2),
            ("plant", 0.2, 1),
        ],
        "living room" => &[
            ("sofa", 1.0, 1),
            ("table", 0.8, 1),
            ("tv_monitor", 0.8, 1),
            ("cushion", 0.7, 3),
            ("picture", 0.7, 2),
            ("plant", 0.6, 2),
            ("chair", 0.5, 2),
            ("cabinet", 0.4, 1),
            ("fireplace", 0.3, 1),
            ("seating", 0.3, 1),
        ],
        "dining room" => &[
            ("table", 1.0, 1),
            ("chair", 1.0, 4),
            ("picture", 0.5, 1),
            ("plant", 0.4, 1),
            ("cabinet", 0.4, 1),
        ],
        "office" => &[
            ("table", 1.0, 1),
            ("chair", 1.0, 1),
            ("cabinet", 0.6, 1),
            ("tv_monitor", 0.6, 1),
            ("picture", 0.4, 1),
            ("plant", 0.3, 1),
            ("seating", 0.2, 1),
        ],
        "hallway" => &[
            ("picture", 0.5, 2),
            ("plant", 0.3, 1),
            ("cabinet", 0.3, 1),
            ("seating", 0.2, 1),
        ],
        "closet" => &[
            ("clothes", 0.9, 2),
            ("cabinet", 0.5, 1),
            ("chest_of_drawers", 0.3, 1),
        ],
        "laundry room" => &[
            ("cabinet", 0.7, 1),
            ("sink", 0.6, 1),
            ("towel", 0.5, 1),
            ("clothes", 0.5, 1),
        ],
        "family room" => &[
            ("sofa", 0.9, 1),
            ("tv_monitor", 0.7, 1),
            ("gym_equipment", 0.4, 1),
            ("table", 0.5, 1),
            ("cushion", 0.5, 2),
            ("plant", 0.4, 1),
            ("seating", 0.3, 1),
        ],
        "entryway" => &[
            ("cabinet", 0.5, 1),
            ("seating", 0.5, 1),
            ("plant", 0.4, 1),
            ("picture", 0.5, 1),
            ("clothes", 0.3, 1),
        ],
        _ => &[("chair", 0.5, 1), ("table", 0.3, 1)],
    }
}

/// An object as placed: an oriented box in the world frame (Z-up).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Object {
    pub id: u32,
    pub category: &'static str,
    pub room: usize,
    /// Centre of the box (x, y, z).
    pub center: [f64; 3],
    /// Half sizes along the box's own axes (width, depth, height).
    pub half: [f64; 3],
    /// Turn about +Z, radians.
    pub yaw: f64,
}

impl Object {
    /// Plan footprint as an axis-aligned rectangle (yaw is a multiple of 90°).
    pub fn footprint(&self) -> [f64; 4] {
        let quarter = ((self.yaw / std::f64::consts::FRAC_PI_2).round() as i64).rem_euclid(2) == 1;
        let (hx, hy) = if quarter {
            (self.half[1], self.half[0])
        } else {
            (self.half[0], self.half[1])
        };
        [
            self.center[0] - hx,
            self.center[1] - hy,
            self.center[0] + hx,
            self.center[1] + hy,
        ]
    }
}

fn overlaps(a: [f64; 4], b: [f64; 4], margin: f64) -> bool {
    a[0] < b[2] + margin && b[0] < a[2] + margin && a[1] < b[3] + margin && b[1] < a[3] + margin
}

/// Space kept free in front of and behind every door.
fn door_zones(openings: &[Opening]) -> Vec<[f64; 4]> {
    openings
        .iter()
        .filter(|o| o.door)
        .map(|o| match o.axis {
            Axis::X => [o.lo - 0.1, o.at - 0.8, o.hi + 0.1, o.at + 0.8],
            Axis::Y => [o.at - 0.8, o.lo - 0.1, o.at + 0.8, o.hi + 0.1],
        })
        .collect()
}

/// Choose and place objects in every room; adds their triangles to the
/// building's geometry and returns them.
pub fn furnish(seed: u64, b: &mut Building) -> Vec<Object> {
    let mut rng = SplitMix64::seeded(seed ^ 0xF0_11_F0_11);
    let mut objects: Vec<Object> = Vec::new();
    let doors = door_zones(&b.openings);
    for room in b.rooms.clone() {
        // (category, attempts): what defines a room gets more tries.
        let mut wanted: Vec<(&'static str, usize)> = Vec::new();
        for &(cat, p, n) in priors(room.kind) {
            for _ in 0..n {
                if rng.chance(p) {
                    wanted.push((cat, if p >= 1.0 { 400 } else { 40 }));
                }
            }
        }
        // The exceptions that real homes have.
        if rng.chance(0.15) {
            wanted.push((CATEGORIES[rng.below_modulo(CATEGORIES.len())].0, 40));
        }
        let segs: Vec<Segment> = b
            .segments
            .iter()
            .copied()
            .filter(|s| s.room == room.id || s.other == Some(room.id))
            .collect();
        for (cat, attempts) in wanted {
            let sp = SPECS
                .iter()
                .find(|s| s.category == cat)
                .expect("every category has a spec");
            for _attempt in 0..attempts {
                let size = sp.size.map(|(lo, hi)| rng.range(lo, hi));
                let placed = match sp.place {
                    Place::Wall | Place::Hung(_) => {
                        if segs.is_empty() {
                            None
                        } else {
                            let s = segs[rng.below_modulo(segs.len())];
                            against_wall(&mut rng, &room, &s, size, sp.place)
                        }
                    }
                    Place::Free => {
                        let r = room.rects[rng.below_modulo(room.rects.len())];
                        let m = 0.3 + WALL_THICKNESS;
                        if r.w() < size[0] + 2.0 * m || r.h() < size[1] + 2.0 * m {
                            None
                        } else {
                            let yaw = rng.below_modulo(4) as f64 * std::f64::consts::FRAC_PI_2;
                            let c = [
                                rng.range(r.x0 + m + size[1], r.x1 - m - size[1]),
                                rng.range(r.y0 + m + size[1], r.y1 - m - size[1]),
                            ];
                            Some((c, 0.0, yaw, None))
                        }
                    }
                    Place::On(hosts) => {
                        let cands: Vec<&Object> = objects
                            .iter()
                            .filter(|o| o.room == room.id && hosts.contains(&o.category))
                            .collect();
                        if cands.is_empty() {
                            None
                        } else {
                            let h = cands[rng.below_modulo(cands.len())];
                            let f = h.footprint();
                            let (w, d) = (
                                (f[2] - f[0]) / 2.0 - size[0] / 2.0,
                                (f[3] - f[1]) / 2.0 - size[1] / 2.0,
                            );
                            if w <= 0.0 || d <= 0.0 {
                                None
                            } else {
                                let c = [
                                    h.center[0] + rng.range(-w, w) * 0.8,
                                    h.center[1] + rng.range(-d, d) * 0.8,
                                ];
                                Some((c, h.center[2] + h.half[2], h.yaw, Some(h.id)))
                            }
                        }
                    }
                };
                let Some((c, z0, yaw, host)) = placed else {
                    continue;
                };
                let o = Object {
                    id: objects.len() as u32,
                    category: cat,
                    room: room.id,
                    center: [c[0], c[1], z0 + size[2] / 2.0],
                    half: size.map(|v| v / 2.0),
                    yaw,
                };
                let fp = o.footprint();
                let inside = room.rects.iter().any(|r| {
                    fp[0] >= r.x0 + WALL_THICKNESS / 2.0 - 1e-9
                        && fp[2] <= r.x1 - WALL_THICKNESS / 2.0 + 1e-9
                        && fp[1] >= r.y0 + WALL_THICKNESS / 2.0 - 1e-9
                        && fp[3] <= r.y1 - WALL_THICKNESS / 2.0 + 1e-9
                });
                if !inside {
                    continue;
                }
                let hung = matches!(sp.place, Place::Hung(_));
                let clash = if hung {
                    // Hung objects only clash with other hung objects and openings on their wall.
                    let z = (o.center[2] - o.half[2], o.center[2] + o.half[2]);
                    objects.iter().any(|p| {
                        matches!(
                            SPECS
                                .iter()
                                .find(|s| s.category == p.category)
                                .map(|s| s.place),
                            Some(Place::Hung(_))
                        ) && overlaps(fp, p.footprint(), 0.05)
                            && z.0 < p.center[2] + p.half[2]
                            && p.center[2] - p.half[2] < z.1
                    }) || b.openings.iter().any(|op| {
                        let r = match op.axis {
                            Axis::X => [op.lo, op.at - 0.2, op.hi, op.at + 0.2],
                            Axis::Y => [op.at - 0.2, op.lo, op.at + 0.2, op.hi],
                        };
                        overlaps(fp, r, 0.1) && z.0 < op.z1 && op.z0 < z.1
                    })
                } else if host.is_some() {
                    objects.iter().any(|p| {
                        p.center[2] - p.half[2] >= z0 - 1e-9
                            && overlaps(fp, p.footprint(), 0.02)
                            && Some(p.id) != host
                    })
                } else {
                    objects.iter().any(|p| {
                        !matches!(
                            SPECS
                                .iter()
                                .find(|s| s.category == p.category)
                                .map(|s| s.place),
                            Some(Place::Hung(_)) | Some(Place::On(_))
                        ) && overlaps(fp, p.footprint(), 0.1)
                    }) || doors.iter().any(|d| overlaps(fp, *d, 0.0))
                        || b.openings.iter().any(|op| {
                            !op.door
                                && o.center[2] + o.half[2] > op.z0
                                && overlaps(
                                    fp,
                                    match op.axis {
                                        Axis::X => [op.lo, op.at - 0.3, op.hi, op.at + 0.3],
                                        Axis::Y => [op.at - 0.3, op.lo, op.at + 0.3, op.hi],
                                    },
                                    0.0,
                                )
                        })
                };
                if clash {
                    continue;
                }
                add_shape(&mut b.geometry, &o, sp);
                objects.push(o);
                break;
            }
        }
    }
    objects
}

/// A spot against segment `s` inside `room`: centre, base height, yaw.
fn against_wall(
    rng: &mut SplitMix64,
    room: &crate::building::Room,
    s: &Segment,
    size: [f64; 3],
    place: Place,
) -> Option<([f64; 2], f64, f64, Option<u32>)> {
    let inward = if s.room == room.id {
        s.inward
    } else {
        -s.inward
    };
    if s.len() < size[0] + 0.3 {
        return None;
    }
    let u = rng.range(s.lo + size[0] / 2.0 + 0.1, s.hi - size[0] / 2.0 - 0.1);
    let off = WALL_THICKNESS / 2.0 + 0.01 + size[1] / 2.0;
    let p = s.point(u);
    let (c, yaw) = match s.axis {
        // Object's +y (depth, its front) faces into the room.
        Axis::X => (
            [p[0], p[1] + inward * off],
            if inward > 0.0 {
                0.0
            } else {
                std::f64::consts::PI
            },
        ),
        Axis::Y => (
            [p[0] + inward * off, p[1]],
            if inward > 0.0 {
                -std::f64::consts::FRAC_PI_2
            } else {
                std::f64::consts::FRAC_PI_2
            },
        ),
    };
    let z0 = match place {
        Place::Hung(z) => z.min(WALL_HEIGHT - size[2] - 0.1),
        _ => 0.0,
    };
    Some((c, z0, yaw, None))
}

/// Boxes and cylinders composing one object.
fn add_shape(g: &mut Geometry, o: &Object, sp: &Spec) {
    let s = g.surface(sp.category, sp.color, sp.reflectance);
    let dark = g.surface(
        &format!("{} (dark)", sp.category),
        sp.color.map(|c| (c as f32 * 0.6) as u8),
        sp.reflectance * 0.7,
    );
    let owner = Owner::Object(o.id);
    let (z0, z1) = (o.center[2] - o.half[2], o.center[2] + o.half[2]);
    let [hw, hd, _] = o.half;
    let (sn, cs) = o.yaw.sin_cos();
    // Local (u along width, v along depth towards the front) → world plan.
    let at = |u: f64, v: f64| [o.center[0] + cs * u - sn * v, o.center[1] + sn * u + cs * v];
    let part = |g: &mut Geometry, u: f64, v: f64, hu: f64, hv: f64, za: f64, zb: f64, surf: u32| {
        g.add_oriented_box(at(u, v), za, zb, [hu, hv], o.yaw, [surf; 6], owner);
    };
    let h = z1 - z0;
    match sp.shape {
        Shape::Block => part(g, 0.0, 0.0, hw, hd, z0, z1, s),
        Shape::Table => {
            part(g, 0.0, 0.0, hw, hd, z1 - 0.04, z1, s);
            for (du, dv) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                part(
                    g,
                    du * (hw - 0.04),
                    dv * (hd - 0.04),
                    0.025,
                    0.025,
                    z0,
                    z1 - 0.04,
                    dark,
                );
            }
        }
        Shape::Chair => {
            let seat = z0 + 0.45;
            part(g, 0.0, 0.0, hw, hd, seat - 0.04, seat, s);
            for (du, dv) in [(-1.0, -1.0), (1.0, -1.0), (-1.0, 1.0), (1.0, 1.0)] {
                part(
                    g,
                    du * (hw - 0.03),
                    dv * (hd - 0.03),
                    0.02,
                    0.02,
                    z0,
                    seat - 0.04,
                    dark,
                );
            }
            part(g, 0.0, -hd + 0.02, hw, 0.02, seat, z1, s);
        }
        Shape::Bed => {
            part(g, 0.0, 0.0, hw, hd, z0, z0 + 0.3, dark);
            part(g, 0.0, 0.05, hw, hd - 0.05, z0 + 0.3, z1, s);
            part(g, 0.0, -hd + 0.04, hw, 0.04, z0, z0 + 1.0, dark);
        }
        Shape::Sofa => {
            part(g, 0.0, 0.05, hw - 0.12, hd - 0.05, z0, z0 + 0.42, s);
            part(g, 0.0, -hd + 0.1, hw, 0.1, z0, z1, s);
            for du in [-1.0, 1.0] {
                part(
                    g,
                    du * (hw - 0.06),
                    0.05,
                    0.06,
                    hd - 0.05,
                    z0,
                    z0 + 0.6,
                    dark,
                );
            }
        }
        Shape::Toilet => {
            let c = at(0.0, 0.1);
            g.add_cylinder(c, z0, z0 + 0.42, hw.min(hd) * 0.95, 16, s, owner);
            part(g, 0.0, -hd + 0.09, hw, 0.09, z0 + 0.42, z1, s);
        }
        Shape::Plant => {
            g.add_cylinder(at(0.0, 0.0), z0, z0 + 0.3, hw * 0.5, 12, dark, owner);
            g.add_cylinder(at(0.0, 0.0), z0 + 0.3, z1, hw, 12, s, owner);
        }
        Shape::Round => g.add_cylinder(at(0.0, 0.0), z0, z1, hw.min(hd), 16, s, owner),
        Shape::Shower => {
            part(g, 0.0, 0.0, hw, hd, z0, z0 + 0.06, s);
            part(g, hw - 0.01, 0.0, 0.01, hd, z0 + 0.06, z1, dark);
            part(g, 0.0, hd - 0.01, hw, 0.01, z0 + 0.06, z0 + h * 0.95, dark);
        }
    }
}

/// The mpcat40 index of a category.
pub fn mpcat40(category: &str) -> Option<u32> {
    CATEGORIES.iter().find(|c| c.0 == category).map(|c| c.1)
}
