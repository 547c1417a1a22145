//! The robot body (`Body`): a cylinder (radius, height) with a camera, either
//! Habitat's ObjectNav agent or measured from a robot's URDF.
//!
//! From a URDF: every link's collision geometry is placed by the chain of
//! joint origins from the root link (joints at zero), the root's origin being
//! on the ground. The footprint radius is the largest horizontal distance of
//! that geometry from the root's vertical axis (the axis the robot turns
//! about), the height its highest point.

use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("{path}: {message}")]
    Urdf { path: PathBuf, message: String },
    #[error("{path}: cannot read: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Body {
    /// Where the model came from: "habitat-objectnav" or the URDF path.
    pub source: String,
    pub radius: f64,
    pub height: f64,
    pub camera_height: f64,
    /// Camera position in the robot frame (x forward, y left, z up).
    pub camera_offset: [f64; 3],
    pub hfov_deg: f64,
    pub depth_min: f64,
    pub depth_max: f64,
    /// The highest step the agent climbs (navigability's max climb).
    pub max_climb: f64,
    pub max_slope_deg: f64,
    /// Collision geometry that could not be measured (meshes we cannot read).
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub warnings: Vec<String>,
}

impl Default for Body {
    /// Habitat's ObjectNav agent (habitat-lab `objectnav_hm3d.yaml`).
    fn default() -> Self {
        Body {
            source: "habitat-objectnav".into(),
            radius: 0.18,
            height: 0.88,
            camera_height: 0.88,
            camera_offset: [0.0, 0.0, 0.88],
            hfov_deg: 79.0,
            depth_min: 0.5,
            depth_max: 5.0,
            max_climb: 0.2,
            max_slope_deg: 45.0,
            warnings: Vec::new(),
        }
    }
}

/// Replace `$(optenv NAME default…)` by its default; any other `$(…)` (xacro
/// `$(find …)`, `$(arg …)`, `$(env …)` without default) is an error, since
/// only a ROS launch context could resolve it.
pub fn resolve_substitutions(text: &str) -> Result<String, String> {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find("$(") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let end = after.find(')').ok_or_else(|| {
            format!(
                "line {}: unterminated `$(`",
                line_of(text, text.len() - rest.len() + start)
            )
        })?;
        let inner = after[..end].trim();
        let mut words = inner.split_whitespace();
        match words.next() {
            Some("optenv") if words.next().is_some() => {
                out.push_str(&words.collect::<Vec<_>>().join(" "));
            }
            _ => {
                return Err(format!(
                "line {}: `$({inner})` is a ROS substitution that only `$(optenv NAME default)` \
                     can stand in for here; run xacro/roslaunch first",
                line_of(text, text.len() - rest.len() + start)
            ))
            }
        }
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

fn line_of(text: &str, byte: usize) -> usize {
    text[..byte].bytes().filter(|&b| b == b'\n').count() + 1
}

type Mat3 = [[f64; 3]; 3];

#[derive(Clone, Copy, Debug)]
struct Transform {
    r: Mat3,
    t: [f64; 3],
}

impl Transform {
    const IDENTITY: Transform = Transform {
        r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        t: [0.0; 3],
    };

    /// URDF origin: rotation R = Rz(yaw)·Ry(pitch)·Rx(roll), then translation.
    fn from_pose(xyz: [f64; 3], rpy: [f64; 3]) -> Transform {
        let (sr, cr) = rpy[0].sin_cos();
        let (sp, cp) = rpy[1].sin_cos();
        let (sy, cy) = rpy[2].sin_cos();
        Transform {
            r: [
                [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                [-sp, cp * sr, cp * cr],
            ],
            t: xyz,
        }
    }

    fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.r;
        [
            r[0][0] * p[0] + r[0][1] * p[1] + r[0][2] * p[2] + self.t[0],
            r[1][0] * p[0] + r[1][1] * p[1] + r[1][2] * p[2] + self.t[1],
            r[2][0] * p[0] + r[2][1] * p[1] + r[2][2] * p[2] + self.t[2],
        ]
    }

    fn then(&self, inner: &Transform) -> Transform {
        let mut r = [[0.0; 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..3).map(|k| self.r[i][k] * inner.r[k][j]).sum();
            }
        }
        Transform {
            r,
            t: self.apply(inner.t),
        }
    }
}

/// Points whose convex hull is the shape (circles finely sampled: the
/// footprint radius errs by at most r·(1 − cos(π/360)) < 0.002 %).
fn shape_points(g: &urdf_rs::Geometry, base: &Path) -> Result<Vec<[f64; 3]>, String> {
    const N: usize = 360;
    let circle = |r: f64, z: f64| -> Vec<[f64; 3]> {
        (0..N)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / N as f64;
                [r * a.cos(), r * a.sin(), z]
            })
            .collect()
    };
    Ok(match g {
        urdf_rs::Geometry::Box { size } => {
            let h = [size[0] / 2.0, size[1] / 2.0, size[2] / 2.0];
            (0..8)
                .map(|i| {
                    [
                        if i & 1 == 0 { -h[0] } else { h[0] },
                        if i & 2 == 0 { -h[1] } else { h[1] },
                        if i & 4 == 0 { -h[2] } else { h[2] },
                    ]
                })
                .collect()
        }
        urdf_rs::Geometry::Cylinder { radius, length } => {
            let mut p = circle(*radius, -length / 2.0);
            p.extend(circle(*radius, length / 2.0));
            p
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            // A capsule's hull: the end spheres; their bounding boxes err
            // outwards by at most r·(√3 − 1) at the corners, so sample them.
            let mut p = Vec::new();
            for zc in [-length / 2.0, length / 2.0] {
                for k in 0..=36 {
                    let el = (k as f64 / 36.0 - 0.5) * std::f64::consts::PI;
                    for q in circle(radius * el.cos(), zc + radius * el.sin()) {
                        p.push(q);
                    }
                }
            }
            p
        }
        urdf_rs::Geometry::Sphere { radius } => {
            let mut p = Vec::new();
            for k in 0..=90 {
                let el = (k as f64 / 90.0 - 0.5) * std::f64::consts::PI;
                p.extend(circle(radius * el.cos(), radius * el.sin()));
            }
            p
        }
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let s = scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3]);
            let path = mesh_path(filename, base)?;
            let (lo, hi) = mesh_bounds(&path)?;
            (0..8)
                .map(|i| {
                    [
                        s[0] * if i & 1 == 0 { lo[0] } else { hi[0] },
                        s[1] * if i & 2 == 0 { lo[1] } else { hi[1] },
                        s[2] * if i & 4 == 0 { lo[2] } else { hi[2] },
                    ]
                })
                .collect()
        }
    })
}

fn mesh_path(filename: &str, base: &Path) -> Result<PathBuf, String> {
    if let Some(rest) = filename.strip_prefix("file://") {
        return Ok(PathBuf::from(rest));
    }
    if filename.starts_with("package://") {
        return Err(format!(
            "mesh `{filename}`: package:// paths need a ROS package path; skipped"
        ));
    }
    Ok(base.join(filename))
}

/// Axis-aligned bounds of a mesh file in its own frame (binary or ASCII STL,
/// or anything `ingest` reads: OBJ, PLY, glTF).
fn mesh_bounds(path: &Path) -> Result<([f64; 3], [f64; 3]), String> {
    let bytes =
        std::fs::read(path).map_err(|e| format!("mesh {}: {e}; skipped", path.display()))?;
    let is_stl = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("stl"));
    let points: Vec<[f64; 3]> = if is_stl {
        stl_vertices(&bytes)
            .ok_or_else(|| format!("mesh {}: not a readable STL; skipped", path.display()))?
    } else {
        let (mesh, _) = ingest::read_mesh(path).map_err(|e| format!("mesh {e}; skipped"))?;
        mesh.positions.iter().map(|p| p.map(f64::from)).collect()
    };
    if points.is_empty() {
        return Err(format!("mesh {}: no vertices; skipped", path.display()));
    }
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    Ok((lo, hi))
}

/// Vertices of a binary STL (80-byte header, u32 count, 50-byte facets) or
/// an ASCII one (`vertex x y z` lines).
fn stl_vertices(bytes: &[u8]) -> Option<Vec<[f64; 3]>> {
    if bytes.len() >= 84 {
        let n = u32::from_le_bytes(bytes[80..84].try_into().ok()?) as usize;
        if n.checked_mul(50).and_then(|b| b.checked_add(84)) == Some(bytes.len()) {
            let mut out = Vec::with_capacity(n * 3);
            for f in 0..n {
                let facet = &bytes[84 + 50 * f..84 + 50 * f + 50];
                for v in 0..3 {
                    let at = 12 + 12 * v;
                    let c = |k: usize| {
                        f32::from_le_bytes(facet[at + 4 * k..at + 4 * k + 4].try_into().unwrap())
                            as f64
                    };
                    out.push([c(0), c(1), c(2)]);
                }
            }
            return Some(out);
        }
    }
    let text = std::str::from_utf8(bytes).ok()?;
    let mut out = Vec::new();
    for line in text.lines() {
        let mut w = line.split_whitespace();
        if w.next() == Some("vertex") {
            let v: Vec<f64> = w.filter_map(|s| s.parse().ok()).collect();
            if v.len() != 3 {
                return None;
            }
            out.push([v[0], v[1], v[2]]);
        }
    }
    (!out.is_empty()).then_some(out)
}

/// Where each link sits in the root link's frame, joints at zero.
fn link_transforms(robot: &urdf_rs::Robot) -> Result<(String, HashMap<String, Transform>), String> {
    let mut parent_of: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
    for j in &robot.joints {
        if parent_of.insert(j.child.link.as_str(), j).is_some() {
            return Err(format!(
                "link `{}` is the child of two joints",
                j.child.link
            ));
        }
    }
    let roots: Vec<&str> = robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !parent_of.contains_key(n))
        .collect();
    let root = match roots.as_slice() {
        [one] => one.to_string(),
        [] => return Err("no root link (the joints form a cycle)".into()),
        many => {
            return Err(format!(
                "{} root links ({}); a robot has one",
                many.len(),
                many.join(", ")
            ))
        }
    };
    let mut out = HashMap::new();
    for link in &robot.links {
        let mut chain = Vec::new();
        let mut at = link.name.as_str();
        while let Some(j) = parent_of.get(at) {
            chain.push(Transform::from_pose(j.origin.xyz.0, j.origin.rpy.0));
            at = j.parent.link.as_str();
            if chain.len() > robot.joints.len() {
                return Err(format!(
                    "the joints above link `{}` form a cycle",
                    link.name
                ));
            }
        }
        let t = chain
            .iter()
            .rev()
            .fold(Transform::IDENTITY, |acc, j| acc.then(j));
        out.insert(link.name.clone(), t);
    }
    Ok((root, out))
}

/// The body a stage runs with, from its command line: a URDF (with the
/// camera's link), or Habitat's ObjectNav agent when none is given. One
/// copy for every tool that takes a body (`mklandmarks`, `mkepisodes`,
/// `hlpo`).
#[derive(clap::Args, Clone, Debug, Default)]
pub struct BodyArgs {
    /// The robot's URDF (default: the body the scene's landmarks.json
    /// records, else Habitat's ObjectNav agent).
    #[arg(long)]
    pub urdf: Option<PathBuf>,
    /// Link whose origin is the camera (default: on top of the robot).
    #[arg(long, requires = "urdf")]
    pub camera_link: Option<String>,
}

impl BodyArgs {
    /// The body the arguments name; `None` when no `--urdf` was given.
    pub fn given(&self) -> Result<Option<Body>, AgentError> {
        self.urdf
            .as_deref()
            .map(|p| Body::from_urdf(p, self.camera_link.as_deref()))
            .transpose()
    }
}

/// Two stages disagree on the robot body: the one recorded (in
/// landmarks.json or an episode file) and the one this stage was given.
#[derive(Debug, thiserror::Error)]
#[error("{}: {}", recorded_in.display(), self.explain())]
pub struct BodyMismatch {
    pub recorded_in: PathBuf,
    /// How the recorded body is introduced ("the landmarks were derived for").
    pub what: &'static str,
    pub recorded: Body,
    pub given: Body,
    /// What the user can do about it.
    pub remedy: String,
}

impl BodyMismatch {
    /// The message without the file (for callers that name it).
    pub fn explain(&self) -> String {
        format!(
            "{} {}, but this run's body is {}; {}",
            self.what,
            self.recorded.describe(),
            self.given.describe(),
            self.remedy
        )
    }
}

/// A micrometre (or a millionth of a degree): far below what tells two
/// robots apart, far above the error of a JSON round trip.
const SAME_BODY_TOLERANCE: f64 = 1e-6;

impl Body {
    /// Whether `other` is the same body for navigation and sensing (where
    /// each came from, and measuring warnings, aside).
    pub fn same_body(&self, other: &Body) -> bool {
        let a = self.measures();
        let b = other.measures();
        a.iter()
            .zip(&b)
            .all(|(x, y)| (x - y).abs() <= SAME_BODY_TOLERANCE)
    }

    fn measures(&self) -> [f64; 11] {
        let o = self.camera_offset;
        [
            self.radius,
            self.height,
            self.camera_height,
            o[0],
            o[1],
            o[2],
            self.hfov_deg,
            self.depth_min,
            self.depth_max,
            self.max_climb,
            self.max_slope_deg,
        ]
    }

    /// What every reader of a recorded body relies on.
    pub fn check(&self) -> Result<(), String> {
        if !self.measures().iter().all(|v| v.is_finite()) {
            return Err("a figure of the body is not a finite number".into());
        }
        if self.radius <= 0.0 || self.height <= 0.0 {
            return Err(format!(
                "radius {} m and height {} m must be positive",
                self.radius, self.height
            ));
        }
        if !(self.hfov_deg > 0.0 && self.hfov_deg < 180.0) {
            return Err(format!("hfov {}° is not between 0 and 180", self.hfov_deg));
        }
        if !(self.depth_min >= 0.0 && self.depth_max > self.depth_min) {
            return Err(format!(
                "depth range {}–{} m is empty",
                self.depth_min, self.depth_max
            ));
        }
        if self.max_climb < 0.0 || !(0.0..=90.0).contains(&self.max_slope_deg) {
            return Err(format!(
                "climb {} m must be ≥ 0 and slope {}° within 0–90",
                self.max_climb, self.max_slope_deg
            ));
        }
        Ok(())
    }

    /// `source` with the figures that tell bodies apart, for messages.
    pub fn describe(&self) -> String {
        format!(
            "`{}` (radius {:.3} m, height {:.3} m, camera at {:.3} m, climb {:.2} m, slope {}°, hfov {}°)",
            self.source,
            self.radius,
            self.height,
            self.camera_height,
            self.max_climb,
            self.max_slope_deg,
            self.hfov_deg
        )
    }
}

impl Body {
    /// The agent a URDF describes; `camera_link` names the link whose origin
    /// is the camera (else the camera sits on top, like Habitat's).
    pub fn from_urdf(path: &Path, camera_link: Option<&str>) -> Result<Body, AgentError> {
        let text = std::fs::read_to_string(path).map_err(|source| AgentError::Io {
            path: path.to_owned(),
            source,
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        let mut agent =
            Body::from_urdf_text(&text, base, camera_link).map_err(|message| AgentError::Urdf {
                path: path.to_owned(),
                message,
            })?;
        agent.source = path.display().to_string();
        Ok(agent)
    }

    pub fn from_urdf_text(
        text: &str,
        base: &Path,
        camera_link: Option<&str>,
    ) -> Result<Body, String> {
        let text = resolve_substitutions(text)?;
        let robot =
            urdf_rs::read_from_string(&text).map_err(|e| format!("not a valid URDF: {e}"))?;
        let (_root, at) = link_transforms(&robot)?;
        let mut radius: f64 = 0.0;
        let mut top = f64::NEG_INFINITY;
        let mut warnings = Vec::new();
        let mut measured = 0;
        for link in &robot.links {
            let t_link = at[&link.name];
            for c in &link.collision {
                let t = t_link.then(&Transform::from_pose(c.origin.xyz.0, c.origin.rpy.0));
                match shape_points(&c.geometry, base) {
                    Ok(points) => {
                        measured += 1;
                        for p in points {
                            let q = t.apply(p);
                            radius = radius.max(q[0].hypot(q[1]));
                            top = top.max(q[2]);
                        }
                    }
                    Err(w) => warnings.push(format!("link `{}`: {w}", link.name)),
                }
            }
        }
        if measured == 0 {
            return Err(format!(
                "robot `{}` has no collision geometry we can measure{}",
                robot.name,
                if warnings.is_empty() {
                    String::new()
                } else {
                    format!(" ({})", warnings.join("; "))
                }
            ));
        }
        let defaults = Body::default();
        let camera_offset = match camera_link {
            Some(name) => {
                let t = at.get(name).ok_or_else(|| {
                    let mut names: Vec<&str> =
                        robot.links.iter().map(|l| l.name.as_str()).collect();
                    names.sort_unstable();
                    format!(
                        "no link `{name}` for the camera; links: {}",
                        names.join(", ")
                    )
                })?;
                t.t
            }
            None => [0.0, 0.0, top],
        };
        Ok(Body {
            source: String::new(),
            radius,
            height: top,
            camera_height: camera_offset[2],
            camera_offset,
            warnings,
            ..defaults
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optenv_resolves_to_default_and_other_substitutions_fail() {
        let t = r#"<origin rpy="$(optenv HUSKY_IMU_RPY 0 -1.5708 3.1416)" xyz="$(optenv X 0.19 0 0.149)"/>"#;
        assert_eq!(
            resolve_substitutions(t).unwrap(),
            r#"<origin rpy="0 -1.5708 3.1416" xyz="0.19 0 0.149"/>"#
        );
        let e = resolve_substitutions("a\n<mesh filename=\"$(find husky_description)/x.stl\"/>")
            .unwrap_err();
        assert!(
            e.contains("line 2") && e.contains("$(find husky_description)"),
            "{e}"
        );
        // roslaunch: optenv without a default is the empty string.
        assert_eq!(
            resolve_substitutions("a$(optenv ONLY_NAME)b").unwrap(),
            "ab"
        );
        assert!(resolve_substitutions("$(optenv)").is_err());
        assert!(resolve_substitutions("$(optenv A 1")
            .unwrap_err()
            .contains("unterminated"));
    }

    #[test]
    fn rpy_is_fixed_axis_roll_pitch_yaw() {
        // Yaw 90°: x → y. Roll 90° then yaw 90°: z → (roll) −y → (yaw) x.
        let t = Transform::from_pose([0.0; 3], [0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let p = t.apply([1.0, 0.0, 0.0]);
        assert!((p[0]).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
        let t = Transform::from_pose(
            [0.0; 3],
            [
                std::f64::consts::FRAC_PI_2,
                0.0,
                std::f64::consts::FRAC_PI_2,
            ],
        );
        let p = t.apply([0.0, 0.0, 1.0]);
        assert!(
            (p[0] - 1.0).abs() < 1e-12 && p[1].abs() < 1e-12 && p[2].abs() < 1e-12,
            "{p:?}"
        );
    }

    #[test]
    fn binary_and_ascii_stl_vertices() {
        let mut b = vec![0u8; 80];
        b.extend(1u32.to_le_bytes());
        b.extend([0u8; 12]);
        for v in [1.0f32, 2.0, 3.0, -1.0, 0.5, 0.0, 4.0, 4.0, 4.0] {
            b.extend(v.to_le_bytes());
        }
        b.extend([0u8; 2]);
        assert_eq!(stl_vertices(&b).unwrap()[2], [4.0, 4.0, 4.0]);
        let a = "solid s\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 2 0\nendloop\nendfacet\nendsolid";
        assert_eq!(stl_vertices(a.as_bytes()).unwrap()[2], [0.0, 2.0, 0.0]);
        assert!(stl_vertices(b"solid nothing").is_none());
    }
}
