//! Wavefront OBJ + MTL (through `tobj`), with diffuse textures.
//!
//! Every file the OBJ names (MTL libraries, textures) is resolved inside the
//! OBJ's folder; a path that leaves it is refused. UVs are flipped to glTF's
//! top-left origin.

use crate::error::{Error, ErrorKind, Result};
use crate::resolve::Resolver;
use crate::source::Source;
use scene::{Material, Mesh, Texture};
use std::cell::RefCell;

const FORMAT: &str = "OBJ";

pub fn load_texture(resolver: &dyn Resolver, uri: &str) -> Result<Texture> {
    let bytes = resolver.read(uri)?;
    let img = image::load_from_memory(&bytes).map_err(|e| {
        Error::new(
            uri,
            ErrorKind::Malformed {
                format: "image",
                detail: e.to_string(),
            },
        )
    })?;
    Ok(Texture {
        source: uri.to_string(),
        image: img.to_rgba8(),
        jpeg_quality: None,
    })
}

/// The texture file of an MTL map statement: options (`-s 1 1 1`) come first.
fn map_file(spec: &str) -> &str {
    spec.split_whitespace().last().unwrap_or(spec)
}

pub fn read_mesh(src: &Source, resolver: &dyn Resolver) -> Result<(Mesh, Vec<String>)> {
    let bytes = src.read_all()?;
    if bytes.is_empty() {
        return Err(Error::new(src.path(), ErrorKind::Empty));
    }
    let mut warnings = Vec::new();
    // Why a side channel: tobj's material-loader error type cannot carry ours.
    let mtl_error: RefCell<Option<Error>> = RefCell::new(None);
    let mtl_resolvers: RefCell<Vec<Box<dyn Resolver>>> = RefCell::new(Vec::new());
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, materials) = tobj::load_obj_buf(&mut bytes.as_slice(), &opts, |p| {
        let uri = p.to_string_lossy().into_owned();
        let loaded = resolver
            .read(&uri)
            .and_then(|b| Ok((b, resolver.child(&uri)?)));
        match loaded {
            Ok((b, child)) => {
                mtl_resolvers.borrow_mut().push(child);
                tobj::load_mtl_buf(&mut b.as_slice())
            }
            Err(e) => {
                mtl_error.borrow_mut().get_or_insert(e);
                Err(tobj::LoadError::OpenFileFailed)
            }
        }
    })
    .map_err(|e| Error::malformed(src.path(), FORMAT, e.to_string()))?;
    if let Some(e) = mtl_error.into_inner() {
        if matches!(e.kind, ErrorKind::EscapingPath(_)) {
            return Err(e);
        }
        warnings.push(format!(
            "{}: material library not loaded: {e}",
            src.path().display()
        ));
    }
    // Textures are relative to the (first) MTL file.
    let mtl_res = mtl_resolvers.into_inner();
    let tex_resolver: &dyn Resolver = mtl_res.first().map_or(resolver, |b| b.as_ref());
    let mut mats: Vec<Material> = Vec::new();
    match materials {
        Ok(ms) => {
            for m in ms {
                let d = m.diffuse.unwrap_or([1.0, 1.0, 1.0]);
                let texture = match &m.diffuse_texture {
                    Some(t) if !t.trim().is_empty() => Some(
                        load_texture(tex_resolver, map_file(t)).map_err(|e| match e.kind {
                            ErrorKind::EscapingPath(_) => Error::new(src.path(), e.kind),
                            _ => e,
                        })?,
                    ),
                    _ => None,
                };
                mats.push(Material {
                    name: m.name.clone(),
                    base_color: [d[0], d[1], d[2], m.dissolve.unwrap_or(1.0)],
                    texture,
                });
            }
        }
        Err(e) => {
            if !models.iter().all(|m| m.mesh.material_id.is_none()) {
                warnings.push(format!(
                    "{}: materials not loaded: {e}",
                    src.path().display()
                ));
            }
        }
    }
    let default_material = mats.len() as u32;
    let mut mesh = Mesh::default();
    let mut need_default = false;
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u32;
        let n = m.positions.len() / 3;
        mesh.positions
            .extend(m.positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        if !m.normals.is_empty() || !mesh.normals.is_empty() {
            mesh.normals.resize(base as usize, [0.0; 3]);
            if m.normals.len() / 3 == n {
                mesh.normals
                    .extend(m.normals.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
            } else {
                mesh.normals.resize(base as usize + n, [0.0; 3]);
            }
        }
        if !m.texcoords.is_empty() || !mesh.uvs.is_empty() {
            mesh.uvs.resize(base as usize, [0.0; 2]);
            if m.texcoords.len() / 2 == n {
                mesh.uvs
                    .extend(m.texcoords.chunks_exact(2).map(|c| [c[0], 1.0 - c[1]]));
            } else {
                mesh.uvs.resize(base as usize + n, [0.0; 2]);
            }
        }
        if !m.vertex_color.is_empty() || !mesh.colors.is_empty() {
            mesh.colors.resize(base as usize, [255; 4]);
            if m.vertex_color.len() / 3 == n {
                mesh.colors.extend(m.vertex_color.chunks_exact(3).map(|c| {
                    let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
                    [q(c[0]), q(c[1]), q(c[2]), 255]
                }));
            } else {
                mesh.colors.resize(base as usize + n, [255; 4]);
            }
        }
        let mat = match m.material_id {
            Some(id) if (id as u32) < default_material => id as u32,
            _ => {
                need_default = true;
                default_material
            }
        };
        for t in m.indices.chunks_exact(3) {
            if t.iter().any(|&i| i as usize >= n) {
                return Err(Error::malformed(
                    src.path(),
                    FORMAT,
                    format!(
                        "object '{}' has a face index past its {n} vertices",
                        model.name
                    ),
                ));
            }
            mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
            mesh.triangle_material.push(mat);
        }
    }
    if need_default || mats.is_empty() {
        mats.push(Material::default());
    }
    mesh.materials = mats;
    mesh.up = Some(scene::UpAxis::Y);
    if mesh
        .positions
        .iter()
        .any(|p| !p.iter().all(|v| v.is_finite()))
    {
        return Err(Error::malformed(
            src.path(),
            FORMAT,
            "a vertex has a non-finite coordinate",
        ));
    }
    mesh.validate()
        .map_err(|e| Error::malformed(src.path(), FORMAT, e))?;
    Ok((mesh, warnings))
}
