//! A virtual terrestrial laser scanner in the manner of a Leica RTC360 on a
//! levelled tripod: spherical sampling (azimuth 360°, elevation −60°…+90°),
//! range noise growing with distance, intensity from reflectance and
//! incidence, RGB from the surface, no-return cells as unflagged (0,0,0),
//! some flagged-invalid returns, mixed pixels at depth edges, and people who
//! stand somewhere else in every setup.

use crate::building::{Building, WALL_THICKNESS};
use crate::furniture::Object;
use crate::geometry::Geometry;
use ingest::e57_write::RawPoint;
use parry3d::math::{Isometry, Point, Vector};
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{FeatureId, TriMesh};
use scene::rng::{hash01, hash_normal, key, SplitMix64};

pub const TRIPOD_HEIGHT: f64 = 1.5;
pub const MIN_ELEVATION_DEG: f64 = -60.0;
pub const MAX_RANGE: f64 = 60.0;

#[derive(Clone, Debug, serde::Serialize)]
pub struct Person {
    pub position: [f64; 2],
    pub radius: f64,
    pub height: f64,
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Setup {
    pub name: String,
    /// Scanner origin in the world frame.
    pub position: [f64; 3],
    /// Heading about +Z (levelled: no tilt).
    pub yaw: f64,
    pub room: Option<usize>,
    pub people: Vec<Person>,
}

impl Setup {
    /// Quaternion of the scan → world rotation, w x y z (E57 order).
    pub fn rotation_wxyz(&self) -> [f64; 4] {
        [(self.yaw / 2.0).cos(), 0.0, 0.0, (self.yaw / 2.0).sin()]
    }
}

/// The sampling grid: column = azimuth step, row = elevation step from +90°.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Grid {
    pub step: f64,
    pub columns: u32,
    pub rows: u32,
}

impl Grid {
    /// RTC360-style resolution: point spacing in millimetres at 10 m.
    pub fn from_resolution_mm(mm: f64) -> Self {
        let step = mm / 1000.0 / 10.0;
        let columns = (std::f64::consts::TAU / step).round() as u32;
        let rows = ((90.0 - MIN_ELEVATION_DEG).to_radians() / step).floor() as u32 + 1;
        Grid {
            step: std::f64::consts::TAU / columns as f64,
            columns,
            rows,
        }
    }

    pub fn records(&self) -> u64 {
        self.columns as u64 * self.rows as u64
    }

    /// Unit direction of a cell in the scan frame.
    pub fn direction(&self, row: u32, column: u32) -> [f64; 3] {
        let el = std::f64::consts::FRAC_PI_2 - row as f64 * self.step;
        let az = column as f64 * self.step;
        [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()]
    }
}

/// Setups: one per room (at the free spot nearest its centre), then, when
/// more are asked for, in doorways; people placed per setup.
pub fn place_setups(
    seed: u64,
    b: &Building,
    objects: &[Object],
    count: Option<usize>,
    people: usize,
) -> Vec<Setup> {
    let mut rng = SplitMix64::seeded(seed ^ 0x5CA7_7E57);
    let free = |p: [f64; 2], r: f64| {
        objects.iter().all(|o| {
            let f = o.footprint();
            p[0] < f[0] - r || p[0] > f[2] + r || p[1] < f[1] - r || p[1] > f[3] + r
        })
    };
    let mut spots: Vec<([f64; 2], Option<usize>)> = Vec::new();
    let mut rooms: Vec<&crate::building::Room> = b.rooms.iter().collect();
    rooms.sort_by(|a, c| c.area().total_cmp(&a.area()));
    for room in &rooms {
        let c = room.centre();
        // Spiral out from the centre to the first free spot.
        let mut found = None;
        'search: for ring in 0..30 {
            let r = ring as f64 * 0.15;
            for k in 0..(1 + ring * 6) {
                let a = k as f64 / (1 + ring * 6) as f64 * std::f64::consts::TAU;
                let p = [c[0] + r * a.cos(), c[1] + r * a.sin()];
                if room.contains(p, 0.35 + WALL_THICKNESS) && free(p, 0.35) {
                    found = Some(p);
                    break 'search;
                }
            }
        }
        if let Some(p) = found {
            spots.push((p, Some(room.id)));
        }
    }
    let want = count.unwrap_or(spots.len());
    let doors: Vec<[f64; 2]> = b
        .openings
        .iter()
        .filter(|o| o.door && o.rooms[1].is_some())
        .map(|o| o.center())
        .collect();
    let mut k = 0;
    while spots.len() < want && !doors.is_empty() && k < doors.len() * 4 {
        let d = doors[k % doors.len()];
        if k < doors.len() && free(d, 0.3) {
            spots.push((d, None));
        }
        k += 1;
    }
    spots.truncate(want);
    let n = spots.len();
    spots
        .into_iter()
        .enumerate()
        .map(|(i, (p, room))| {
            let mut crowd = Vec::new();
            let mut tries = 0;
            while crowd.len() < people && tries < 200 {
                tries += 1;
                let r = &b.rooms[rng.below_modulo(b.rooms.len())];
                let rect = r.rects[rng.below_modulo(r.rects.len())];
                let q = [
                    rng.range(rect.x0 + 0.4, rect.x1 - 0.4),
                    rng.range(rect.y0 + 0.4, rect.y1 - 0.4),
                ];
                let near = ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt() < 1.2;
                let crowded = crowd.iter().any(|o: &Person| {
                    ((q[0] - o.position[0]).powi(2) + (q[1] - o.position[1]).powi(2)).sqrt() < 0.8
                });
                if rect.w() > 0.8 && rect.h() > 0.8 && !near && !crowded && free(q, 0.3) {
                    crowd.push(Person {
                        position: q,
                        radius: rng.range(0.18, 0.25),
                        height: rng.range(1.55, 1.9),
                    });
                }
            }
            Setup {
                name: format!("Setup {:0w$}", i + 1, w = if n >= 10 { 2 } else { 1 }),
                position: [p[0], p[1], TRIPOD_HEIGHT],
                yaw: rng.range(0.0, std::f64::consts::TAU),
                room,
                people: crowd,
            }
        })
        .collect()
}

/// The static scene as parry sees it.
pub struct Scene {
    pub mesh: TriMesh,
    pub geometry: Geometry,
}

impl Scene {
    pub fn new(geometry: Geometry) -> Self {
        let v: Vec<Point<f32>> = geometry
            .positions
            .iter()
            .map(|p| Point::new(p[0] as f32, p[1] as f32, p[2] as f32))
            .collect();
        let mesh = TriMesh::new(v, geometry.triangles.clone()).expect("the building has triangles");
        Scene { mesh, geometry }
    }

    /// First hit along a world-frame ray: (distance, triangle, normal).
    pub fn cast(&self, o: [f64; 3], d: [f64; 3], max: f64) -> Option<(f64, usize, [f64; 3])> {
        let ray = Ray::new(
            Point::new(o[0] as f32, o[1] as f32, o[2] as f32),
            Vector::new(d[0] as f32, d[1] as f32, d[2] as f32),
        );
        let hit =
            self.mesh
                .cast_ray_and_get_normal(&Isometry::identity(), &ray, max as f32, false)?;
        let n_tri = self.mesh.indices().len() as u32;
        let tri = match hit.feature {
            FeatureId::Face(f) => (f % n_tri) as usize,
            _ => self.mesh.indices().len(),
        };
        let tri = tri.min(self.geometry.triangles.len() - 1);
        Some((
            hit.time_of_impact as f64,
            tri,
            [
                hit.normal.x as f64,
                hit.normal.y as f64,
                hit.normal.z as f64,
            ],
        ))
    }
}

/// Distance along a ray to the nearest person (vertical cylinders).
pub fn cast_people(people: &[Person], o: [f64; 3], d: [f64; 3]) -> Option<(f64, usize, [f64; 3])> {
    let mut best: Option<(f64, usize, [f64; 3])> = None;
    for (k, p) in people.iter().enumerate() {
        let (ox, oy) = (o[0] - p.position[0], o[1] - p.position[1]);
        let a = d[0] * d[0] + d[1] * d[1];
        if a < 1e-12 {
            continue;
        }
        let bq = 2.0 * (ox * d[0] + oy * d[1]);
        let c = ox * ox + oy * oy - p.radius * p.radius;
        let disc = bq * bq - 4.0 * a * c;
        if disc < 0.0 {
            continue;
        }
        let t = (-bq - disc.sqrt()) / (2.0 * a);
        if t <= 0.0 {
            continue;
        }
        let z = o[2] + t * d[2];
        if z < 0.0 || z > p.height {
            continue;
        }
        if best.is_none_or(|b| t < b.0) {
            let n = [(ox + t * d[0]) / p.radius, (oy + t * d[1]) / p.radius, 0.0];
            best = Some((t, k, n));
        }
    }
    best
}

/// What became of each record of a setup (for the truth file).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Return {
    #[default]
    Surface,
    Person,
    Mixed,
    NoReturn,
    FlaggedInvalid,
}

/// Simulate one column of a setup: `rows` records, top to bottom.
pub fn scan_column(
    scene: &Scene,
    setup: &Setup,
    grid: &Grid,
    seed: u64,
    setup_index: u32,
    column: u32,
    out: &mut Vec<(RawPoint, Return)>,
) {
    let (sy, cy) = setup.yaw.sin_cos();
    let to_world = |d: [f64; 3]| [cy * d[0] - sy * d[1], sy * d[0] + cy * d[1], d[2]];
    let o = setup.position;
    let first = |dir_scan: [f64; 3]| -> Option<(f64, [u8; 3], f32, f64, bool)> {
        let d = to_world(dir_scan);
        let wall = scene.cast(o, d, MAX_RANGE);
        let person = cast_people(&setup.people, o, d);
        let (t, color, refl, normal, is_person) = match (wall, person) {
            (Some(w), Some(p)) if p.0 < w.0 => (p.0, [150, 110, 90], 0.35f32, p.2, true),
            (None, Some(p)) => (p.0, [150, 110, 90], 0.35, p.2, true),
            (Some((t, tri, n)), _) => {
                let s = &scene.geometry.surfaces[scene.geometry.surface[tri] as usize];
                (t, s.color, s.reflectance, n, false)
            }
            (None, None) => return None,
        };
        let cos = (normal[0] * d[0] + normal[1] * d[1] + normal[2] * d[2]).abs();
        Some((t, color, refl, cos, is_person))
    };
    // The next column's ranges, for mixed pixels at depth edges.
    let next_col = (column + 1) % grid.columns;
    for row in 0..grid.rows {
        let k = key(&[seed, setup_index as u64, row as u64, column as u64]);
        let dir = grid.direction(row, column);
        let Some((t, color, refl, cos, is_person)) = first(dir) else {
            out.push((
                RawPoint {
                    row,
                    column,
                    ..Default::default()
                },
                Return::NoReturn,
            ));
            continue;
        };
        // Grazing, dark returns come back flagged invalid.
        if cos < 0.03 || (refl < 0.1 && t > 8.0 && hash01(k ^ 1) < 0.3) {
            out.push((
                RawPoint {
                    row,
                    column,
                    invalid_state: 2,
                    ..Default::default()
                },
                Return::FlaggedInvalid,
            ));
            continue;
        }
        let sigma = 0.0005 + 0.0002 * t;
        let mut r = t + sigma * hash_normal(k ^ 2);
        let mut kind = if is_person {
            Return::Person
        } else {
            Return::Surface
        };
        // A beam straddling a depth edge returns a range between both surfaces.
        if hash01(k ^ 3) < 0.25 {
            if let Some((t2, ..)) = first(grid.direction(row, next_col)) {
                if (t2 - t).abs() > 0.05 && (t2 - t).abs() < 5.0 {
                    let u = 0.2 + 0.6 * hash01(k ^ 4);
                    r = t + u * (t2 - t);
                    kind = Return::Mixed;
                }
            }
        }
        let intensity = (refl as f64 * (0.35 + 0.65 * cos) / (1.0 + t / 40.0)
            + 0.01 * hash_normal(k ^ 5))
        .clamp(0.0, 1.0);
        let jitter = |c: u8, s: u64| {
            (c as f64 + 3.0 * hash_normal(k ^ s))
                .round()
                .clamp(0.0, 255.0) as u8
        };
        out.push((
            RawPoint {
                xyz: dir.map(|v| v * r),
                invalid_state: 0,
                intensity: intensity as f32,
                color: [
                    jitter(color[0], 6),
                    jitter(color[1], 7),
                    jitter(color[2], 8),
                ],
                row,
                column,
            },
            kind,
        ));
    }
}
