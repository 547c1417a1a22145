//! Triangle soup of a virtual building in its world frame (Z-up, metres, as
//! a registered scanner export), with a surface and an owner per triangle.

/// What a surface looks like to the scanner.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Surface {
    pub name: String,
    pub color: [u8; 3],
    /// Diffuse reflectance at the scanner's wavelength, 0..1 (drives intensity).
    pub reflectance: f32,
}

/// Who a triangle belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Owner {
    /// Walls, floors, ceilings of a room.
    Structure { room: u32 },
    /// An object (index into the building's objects).
    Object(u32),
}

#[derive(Clone, Debug, Default)]
pub struct Geometry {
    pub positions: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
    pub surface: Vec<u32>,
    pub owner: Vec<Owner>,
    pub surfaces: Vec<Surface>,
}

/// Faces of an axis-aligned box, in the order `-x +x -y +y -z +z`.
pub type FaceSurfaces = [u32; 6];

impl Geometry {
    pub fn surface(&mut self, name: &str, color: [u8; 3], reflectance: f32) -> u32 {
        if let Some(i) = self.surfaces.iter().position(|s| s.name == name) {
            return i as u32;
        }
        self.surfaces.push(Surface {
            name: name.to_string(),
            color,
            reflectance,
        });
        self.surfaces.len() as u32 - 1
    }

    fn quad(&mut self, q: [[f64; 3]; 4], s: u32, owner: Owner) {
        let b = self.positions.len() as u32;
        self.positions.extend_from_slice(&q);
        self.triangles.push([b, b + 1, b + 2]);
        self.triangles.push([b, b + 2, b + 3]);
        self.surface.extend([s, s]);
        self.owner.extend([owner, owner]);
    }

    /// An axis-aligned box; faces wound outwards.
    pub fn add_box(&mut self, min: [f64; 3], max: [f64; 3], faces: FaceSurfaces, owner: Owner) {
        self.add_oriented_box(
            [(min[0] + max[0]) / 2.0, (min[1] + max[1]) / 2.0],
            min[2],
            max[2],
            [(max[0] - min[0]) / 2.0, (max[1] - min[1]) / 2.0],
            0.0,
            faces,
            owner,
        );
    }

    /// A box standing on `z0` up to `z1`, centred at `c` in plan, half sizes
    /// `h` along its own axes, turned by `yaw` about +Z.
    #[allow(clippy::too_many_arguments)]
    pub fn add_oriented_box(
        &mut self,
        c: [f64; 2],
        z0: f64,
        z1: f64,
        h: [f64; 2],
        yaw: f64,
        faces: FaceSurfaces,
        owner: Owner,
    ) {
        let (s, co) = yaw.sin_cos();
        let p = |u: f64, v: f64, z: f64| [c[0] + co * u - s * v, c[1] + s * u + co * v, z];
        let (a, b) = (h[0], h[1]);
        // -x, +x, -y, +y, -z, +z (in the box's own axes), counter-clockwise seen from outside.
        self.quad(
            [p(-a, -b, z0), p(-a, -b, z1), p(-a, b, z1), p(-a, b, z0)],
            faces[0],
            owner,
        );
        self.quad(
            [p(a, -b, z0), p(a, b, z0), p(a, b, z1), p(a, -b, z1)],
            faces[1],
            owner,
        );
        self.quad(
            [p(-a, -b, z0), p(a, -b, z0), p(a, -b, z1), p(-a, -b, z1)],
            faces[2],
            owner,
        );
        self.quad(
            [p(-a, b, z0), p(-a, b, z1), p(a, b, z1), p(a, b, z0)],
            faces[3],
            owner,
        );
        self.quad(
            [p(-a, -b, z0), p(-a, b, z0), p(a, b, z0), p(a, -b, z0)],
            faces[4],
            owner,
        );
        self.quad(
            [p(-a, -b, z1), p(a, -b, z1), p(a, b, z1), p(-a, b, z1)],
            faces[5],
            owner,
        );
    }

    /// A vertical cylinder (capped prism of `n` sides).
    #[allow(clippy::too_many_arguments)]
    pub fn add_cylinder(
        &mut self,
        c: [f64; 2],
        z0: f64,
        z1: f64,
        r: f64,
        n: usize,
        s: u32,
        owner: Owner,
    ) {
        let ring = |z: f64| -> Vec<[f64; 3]> {
            (0..n)
                .map(|i| {
                    let a = i as f64 / n as f64 * std::f64::consts::TAU;
                    [c[0] + r * a.cos(), c[1] + r * a.sin(), z]
                })
                .collect()
        };
        let (lo, hi) = (ring(z0), ring(z1));
        for i in 0..n {
            let j = (i + 1) % n;
            self.quad([lo[i], lo[j], hi[j], hi[i]], s, owner);
        }
        for (ring, up) in [(lo, false), (hi, true)] {
            let b = self.positions.len() as u32;
            self.positions.push([c[0], c[1], ring[0][2]]);
            self.positions.extend_from_slice(&ring);
            for i in 0..n as u32 {
                let (p, q) = (b + 1 + i, b + 1 + (i + 1) % n as u32);
                self.triangles.push(if up { [b, p, q] } else { [b, q, p] });
                self.surface.push(s);
                self.owner.push(owner);
            }
        }
    }

    /// Area of triangle `t`.
    pub fn area(&self, t: usize) -> f64 {
        let [a, b, c] = self.triangles[t].map(|i| self.positions[i as usize]);
        let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let v = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
        let x = [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ];
        0.5 * (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_has_the_area_of_a_box() {
        let mut g = Geometry::default();
        g.add_box([0.0, 0.0, 0.0], [2.0, 3.0, 4.0], [0; 6], Owner::Object(0));
        let a: f64 = (0..g.triangles.len()).map(|t| g.area(t)).sum();
        assert!((a - 2.0 * (6.0 + 8.0 + 12.0)).abs() < 1e-9);
        // Outward winding: the +z face's normal points up.
        let t = g.triangles[10].map(|i| g.positions[i as usize]);
        let n_z =
            (t[1][0] - t[0][0]) * (t[2][1] - t[0][1]) - (t[1][1] - t[0][1]) * (t[2][0] - t[0][0]);
        assert!(n_z > 0.0);
        let mut c = Geometry::default();
        c.add_cylinder([0.0, 0.0], 0.0, 1.0, 1.0, 64, 0, Owner::Object(0));
        let a: f64 = (0..c.triangles.len()).map(|t| c.area(t)).sum();
        let exact = 2.0 * std::f64::consts::PI + 2.0 * std::f64::consts::PI;
        assert!((a - exact).abs() / exact < 0.01, "{a}");
    }
}
