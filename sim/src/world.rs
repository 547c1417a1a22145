//! A scene folder loaded for simulation: the render mesh and its ray-cast
//! hierarchy, per-triangle instances from `objects.json` (HM3D instance ids:
//! object id + 1, 0 = unlabelled, as `<name>.semantic.txt` numbers them),
//! the navigability grid for the agent, and the landmarks when present.

use crate::raycast::{Bvh, Hit};
use landmarks::body::Body;
use landmarks::file::Landmarks;
use landmarks::nav::{self, NavGrid, NavParams};
use scene::Mesh;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct SceneError {
    pub path: PathBuf,
    pub message: String,
}

fn err(path: &Path, message: impl Into<String>) -> SceneError {
    SceneError {
        path: path.to_owned(),
        message: message.into(),
    }
}

/// One annotated object (`objects.json`).
#[derive(Clone, Debug)]
pub struct Object {
    pub id: u32,
    pub category: String,
    pub center: [f64; 3],
    pub half: [f64; 3],
    /// Box orientation (x, y, z, w).
    pub rotation: [f64; 4],
}

impl Object {
    /// Points on the box (centre and the corners pulled 20 % in) to test
    /// whether the object is in sight.
    pub fn sample_points(&self) -> Vec<[f64; 3]> {
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            self.rotation[3],
            self.rotation[0],
            self.rotation[1],
            self.rotation[2],
        ));
        let c = nalgebra::Vector3::from(self.center);
        let mut out = vec![self.center];
        for sx in [-0.8, 0.8] {
            for sy in [-0.8, 0.8] {
                for sz in [-0.8, 0.8] {
                    let local = nalgebra::Vector3::new(
                        sx * self.half[0],
                        sy * self.half[1],
                        sz * self.half[2],
                    );
                    let p = c + q * local;
                    out.push([p.x, p.y, p.z]);
                }
            }
        }
        out
    }
}

pub struct SimScene {
    pub name: String,
    pub folder: PathBuf,
    pub mesh: Mesh,
    pub bvh: Bvh,
    /// Per triangle: HM3D instance id (object id + 1), 0 where unlabelled.
    pub instance: Vec<u32>,
    /// By instance id.
    pub objects: BTreeMap<u32, Object>,
    pub nav: NavGrid,
    /// The settings `nav` was built with (landmarks.json's, else default).
    pub nav_params: NavParams,
    pub agent: Body,
    pub landmarks: Option<Landmarks>,
}

/// Margin (m) around object boxes when labelling faces: as `scan2scene`
/// uses for `<name>.semantic.glb`, so both agree.
const LABEL_MARGIN: f64 = 0.03;

impl SimScene {
    /// Loads the scene folder for `agent`, which must be the body its
    /// landmarks.json records (when it records one); the grid is built
    /// with the recorded settings. Without `objects.json` the scene renders
    /// but has no instances (no goals can be seen).
    pub fn load(folder: &Path, agent: &Body) -> Result<SimScene, SceneError> {
        let opened =
            scene::folder::SceneFolder::open(folder).map_err(|e| err(&e.path, e.message))?;
        let mesh_path = opened
            .mesh_path()
            .map_err(|e| err(&e.path, e.message))?
            .to_owned();
        let (mesh, _) =
            ingest::read_mesh(&mesh_path).map_err(|e| err(&mesh_path, e.to_string()))?;
        if mesh.triangles.is_empty() {
            return Err(err(&mesh_path, "the scene has no triangles"));
        }
        let boxes = match opened.objects_path() {
            Some(obj_path) => {
                let objects =
                    scene::objects::read(&obj_path).map_err(|e| err(&obj_path, e.message))?;
                scene::objects::boxes(&objects).map_err(|m| err(&obj_path, m))?
            }
            None => Vec::new(),
        };
        let labels = scene::objects::label_triangles(&mesh, &boxes, LABEL_MARGIN);
        let instance = labels
            .iter()
            .map(|l| l.map_or(0, |k| boxes[k].id + 1))
            .collect();
        let objects = boxes
            .iter()
            .map(|b| {
                let q = b.rotation.quaternion();
                (
                    b.id + 1,
                    Object {
                        id: b.id,
                        category: b.category.clone(),
                        center: [b.center.x, b.center.y, b.center.z],
                        half: [b.half.x, b.half.y, b.half.z],
                        rotation: [q.i, q.j, q.k, q.w],
                    },
                )
            })
            .collect();
        let lm = opened.landmarks_path();
        let landmarks = if lm.exists() {
            Some(Landmarks::read(&lm).map_err(|e| err(&lm, e.message()))?)
        } else {
            None
        };
        let (_, nav_params) = landmarks::auto::settled_body(
            landmarks.as_ref().map(|m| (m, lm.as_path())),
            Some(agent),
        )
        .map_err(|e| err(&lm, e.message()))?;
        let nav =
            nav::build(&mesh, agent, &nav_params).map_err(|e| err(&mesh_path, e.to_string()))?;
        let bvh = Bvh::build(&mesh.positions, &mesh.triangles);
        let name = folder
            .canonicalize()
            .ok()
            .and_then(|p| p.file_name().map(|n| n.to_string_lossy().to_string()))
            .unwrap_or_else(|| "scene".into());
        Ok(SimScene {
            name,
            folder: folder.to_owned(),
            mesh,
            bvh,
            instance,
            objects,
            nav,
            nav_params,
            agent: agent.clone(),
            landmarks,
        })
    }

    /// The colour seen at a hit: the material's texture at the
    /// interpolated UV (nearest texel), else vertex colours, else the
    /// material's base colour.
    pub fn color_at(&self, hit: &Hit) -> [u8; 3] {
        let t = hit.triangle as usize;
        let tri = self.mesh.triangles[t];
        let w = [1.0 - hit.u - hit.v, hit.u, hit.v];
        let material = self
            .mesh
            .triangle_material
            .get(t)
            .and_then(|&m| self.mesh.materials.get(m as usize));
        if let Some(tex) = material.and_then(|m| m.texture.as_ref()) {
            if !self.mesh.uvs.is_empty() {
                let mut uv = [0.0f32; 2];
                for k in 0..3 {
                    let q = self.mesh.uvs[tri[k] as usize];
                    uv[0] += w[k] * q[0];
                    uv[1] += w[k] * q[1];
                }
                let (wd, ht) = (tex.image.width(), tex.image.height());
                // Repeat wrapping, glTF's default sampler.
                let x = ((uv[0].rem_euclid(1.0) * wd as f32) as u32).min(wd - 1);
                let y = ((uv[1].rem_euclid(1.0) * ht as f32) as u32).min(ht - 1);
                let p = tex.image.get_pixel(x, y).0;
                let b = material.map_or([1.0; 4], |m| m.base_color);
                return [0, 1, 2].map(|k| (p[k] as f32 * b[k]).round().clamp(0.0, 255.0) as u8);
            }
        }
        if !self.mesh.colors.is_empty() {
            let mut c = [0.0f32; 3];
            for k in 0..3 {
                let v = self.mesh.colors[tri[k] as usize];
                for (ch, acc) in c.iter_mut().enumerate() {
                    *acc += w[k] * v[ch] as f32;
                }
            }
            return c.map(|x| x.round().clamp(0.0, 255.0) as u8);
        }
        let b = material.map_or([0.8; 4], |m| m.base_color);
        [0, 1, 2].map(|k| (b[k] * 255.0).round().clamp(0.0, 255.0) as u8)
    }

    /// Whether an object of instance `inst` is in sight from `eye`: the
    /// first surface on the way to one of its sample points is its own.
    pub fn sees(&self, eye: [f64; 3], inst: u32) -> bool {
        let Some(o) = self.objects.get(&inst) else {
            return false;
        };
        o.sample_points().iter().any(|p| {
            let d = [p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]];
            let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            if len < 1e-6 {
                return true;
            }
            let dir = d.map(|x| (x / len) as f32);
            let eye32 = eye.map(|x| x as f32);
            match self.bvh.cast(eye32, dir, len as f32 + 0.05) {
                Some(h) => self.instance[h.triangle as usize] == inst,
                None => false,
            }
        })
    }

    /// Instance ids of the objects of `category`.
    pub fn instances_of<'a>(&'a self, category: &'a str) -> impl Iterator<Item = u32> + 'a {
        self.objects
            .iter()
            .filter(move |(_, o)| o.category == category)
            .map(|(&k, _)| k)
    }
}
