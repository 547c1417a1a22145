//! glTF 2.0, `.gltf` (JSON with external or data-URI buffers and images) and
//! `.glb` (binary chunk), flattened through the scene graph into one mesh.
//!
//! Every accessor is bounds-checked against its buffer before it is read, and
//! external URIs are resolved inside the input folder only.

use crate::error::{Error, ErrorKind, Result};
use crate::resolve::{decode_data_uri, Resolver};
use crate::source::Source;
use gltf::mesh::Mode;
use gltf::Semantic;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use scene::{Material, Mesh, Texture};

const FORMAT: &str = "glTF";

fn bad(src: &Source, d: impl Into<String>) -> Error {
    Error::malformed(src.path(), FORMAT, d)
}

fn load_uri(src: &Source, resolver: &dyn Resolver, uri: &str) -> Result<Vec<u8>> {
    if uri.starts_with("data:") {
        decode_data_uri(src.path(), uri)
    } else {
        resolver.read(uri).map_err(|e| match e.kind {
            ErrorKind::EscapingPath(_) => Error::new(src.path(), e.kind),
            _ => e,
        })
    }
}

fn check_accessor(src: &Source, a: &gltf::Accessor, buffers: &[Vec<u8>], what: &str) -> Result<()> {
    if a.sparse().is_some() {
        return Err(Error::new(
            src.path(),
            ErrorKind::Unsupported(format!("sparse accessor for {what}")),
        ));
    }
    let view = a
        .view()
        .ok_or_else(|| bad(src, format!("{what} accessor has no buffer view")))?;
    let data = &buffers[view.buffer().index()];
    let elem = a.size();
    let stride = view.stride().unwrap_or(elem);
    if stride < elem {
        return Err(bad(
            src,
            format!("{what}: stride {stride} is less than the element size {elem}"),
        ));
    }
    let view_end = view.offset().checked_add(view.length());
    if view_end.is_none_or(|e| e > data.len()) {
        return Err(bad(
            src,
            format!("{what}: buffer view runs past its buffer"),
        ));
    }
    if a.count() > 0 {
        let need = (a.count() - 1)
            .checked_mul(stride)
            .and_then(|v| v.checked_add(a.offset() + elem));
        if need.is_none_or(|n| n > view.length()) {
            return Err(bad(
                src,
                format!(
                    "{what}: accessor of {} elements runs past its buffer view",
                    a.count()
                ),
            ));
        }
    }
    Ok(())
}

pub fn read_mesh(src: &Source, resolver: &dyn Resolver) -> Result<(Mesh, Vec<String>)> {
    let bytes = src.read_all()?;
    if bytes.is_empty() {
        return Err(Error::new(src.path(), ErrorKind::Empty));
    }
    let raw =
        gltf::Gltf::from_slice_without_validation(&bytes).map_err(|e| bad(src, e.to_string()))?;
    // gltf-json's own validation indexes POSITION accessors unchecked (found by
    // our mutation test), so those indices are checked first.
    let root = raw.document.into_json();
    let n_accessors = root.accessors.len();
    for m in &root.meshes {
        for p in &m.primitives {
            if let Some(i) = p
                .attributes
                .values()
                .map(|a| a.value())
                .find(|&i| i >= n_accessors)
            {
                return Err(bad(
                    src,
                    format!("attribute accessor {i} does not exist ({n_accessors} accessors)"),
                ));
            }
        }
    }
    let doc = gltf::Document::from_json(root).map_err(|e| bad(src, e.to_string()))?;
    let g = gltf::Gltf {
        document: doc,
        blob: raw.blob,
    };
    let doc = &g.document;
    let mut warnings = Vec::new();
    let mut buffers = Vec::new();
    for b in doc.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => g.blob.clone().ok_or_else(|| {
                bad(
                    src,
                    "buffer refers to a binary chunk the file does not have",
                )
            })?,
            gltf::buffer::Source::Uri(uri) => load_uri(src, resolver, uri)?,
        };
        if data.len() < b.length() {
            return Err(bad(
                src,
                format!(
                    "buffer {} holds {} bytes, declares {}",
                    b.index(),
                    data.len(),
                    b.length()
                ),
            ));
        }
        buffers.push(data);
    }
    let mut textures: Vec<Option<Texture>> = Vec::new();
    for img in doc.images() {
        let (bytes, name) = match img.source() {
            gltf::image::Source::View { view, .. } => {
                let data = &buffers[view.buffer().index()];
                let end = view
                    .offset()
                    .checked_add(view.length())
                    .filter(|&e| e <= data.len())
                    .ok_or_else(|| bad(src, "image view runs past its buffer"))?;
                (
                    data[view.offset()..end].to_vec(),
                    format!("image #{}", img.index()),
                )
            }
            gltf::image::Source::Uri { uri, .. } => (
                load_uri(src, resolver, uri)?,
                if uri.starts_with("data:") {
                    format!("image #{}", img.index())
                } else {
                    uri.to_string()
                },
            ),
        };
        let decoded =
            image::load_from_memory(&bytes).map_err(|e| bad(src, format!("{name}: {e}")))?;
        textures.push(Some(Texture {
            source: name,
            image: decoded.to_rgba8(),
            jpeg_quality: None,
        }));
    }
    let mut mesh = Mesh {
        up: Some(scene::UpAxis::Y),
        ..Default::default()
    };
    for m in doc.materials() {
        let pbr = m.pbr_metallic_roughness();
        let texture = pbr.base_color_texture().and_then(|t| {
            textures
                .get(t.texture().source().index())
                .cloned()
                .flatten()
        });
        mesh.materials.push(Material {
            name: m.name().unwrap_or("material").to_string(),
            base_color: pbr.base_color_factor(),
            texture,
        });
    }
    let default_material = mesh.materials.len() as u32;
    let mut used_default = false;
    let mut stack: Vec<(gltf::Node, Matrix4<f32>)> = Vec::new();
    match doc.default_scene().or_else(|| doc.scenes().next()) {
        Some(scene) => stack.extend(scene.nodes().map(|n| (n, Matrix4::identity()))),
        None => warnings.push(format!(
            "{}: no scene; nothing to read",
            src.path().display()
        )),
    }
    let mut visited = 0usize;
    while let Some((node, parent)) = stack.pop() {
        visited += 1;
        if visited > doc.nodes().len() * 4 + 16 {
            return Err(bad(src, "the node hierarchy has a cycle"));
        }
        let local = Matrix4::from(node.transform().matrix());
        let world = parent * local;
        for c in node.children() {
            stack.push((c, world));
        }
        let Some(gm) = node.mesh() else { continue };
        let normal_m: Matrix3<f32> = world
            .fixed_view::<3, 3>(0, 0)
            .into_owned()
            .try_inverse()
            .map(|m| m.transpose())
            .unwrap_or_else(Matrix3::identity);
        for prim in gm.primitives() {
            if prim.mode() != Mode::Triangles {
                warnings.push(format!(
                    "{}: primitive in mesh {} is {:?}, not triangles; skipped",
                    src.path().display(),
                    gm.index(),
                    prim.mode()
                ));
                continue;
            }
            let pos_acc = prim
                .get(&Semantic::Positions)
                .ok_or_else(|| bad(src, "primitive without POSITION"))?;
            check_accessor(src, &pos_acc, &buffers, "POSITION")?;
            for (sem, what) in [
                (Semantic::Normals, "NORMAL"),
                (Semantic::TexCoords(0), "TEXCOORD_0"),
                (Semantic::Colors(0), "COLOR_0"),
            ] {
                if let Some(a) = prim.get(&sem) {
                    check_accessor(src, &a, &buffers, what)?;
                }
            }
            if let Some(a) = prim.indices() {
                check_accessor(src, &a, &buffers, "indices")?;
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|v| v.as_slice()));
            let base = mesh.positions.len() as u32;
            let positions: Vec<[f32; 3]> = reader
                .read_positions()
                .ok_or_else(|| bad(src, "unreadable POSITION"))?
                .collect();
            let n = positions.len();
            for p in &positions {
                let w = world * Vector4::new(p[0], p[1], p[2], 1.0);
                if !(w.x.is_finite() && w.y.is_finite() && w.z.is_finite()) {
                    return Err(bad(src, "a vertex has a non-finite coordinate"));
                }
                mesh.positions.push([w.x, w.y, w.z]);
            }
            if let Some(ns) = reader.read_normals() {
                mesh.normals.resize(base as usize, [0.0; 3]);
                mesh.normals.extend(ns.map(|v| {
                    let t = (normal_m * Vector3::from(v)).normalize();
                    [t.x, t.y, t.z]
                }));
            }
            mesh.normals.resize(
                if mesh.normals.is_empty() {
                    0
                } else {
                    base as usize + n
                },
                [0.0; 3],
            );
            if let Some(uv) = reader.read_tex_coords(0) {
                mesh.uvs.resize(base as usize, [0.0; 2]);
                mesh.uvs.extend(uv.into_f32());
            }
            mesh.uvs.resize(
                if mesh.uvs.is_empty() {
                    0
                } else {
                    base as usize + n
                },
                [0.0; 2],
            );
            if let Some(c) = reader.read_colors(0) {
                mesh.colors.resize(base as usize, [255; 4]);
                mesh.colors.extend(c.into_rgba_u8());
            }
            mesh.colors.resize(
                if mesh.colors.is_empty() {
                    0
                } else {
                    base as usize + n
                },
                [255; 4],
            );
            let indices: Vec<u32> = match reader.read_indices() {
                Some(ix) => ix.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if let Some(i) = indices.iter().find(|&&i| i as usize >= n) {
                return Err(bad(
                    src,
                    format!("index {i} past the primitive's {n} vertices"),
                ));
            }
            let mat = match prim.material().index() {
                Some(i) => i as u32,
                None => {
                    used_default = true;
                    default_material
                }
            };
            for t in indices.chunks_exact(3) {
                mesh.triangles.push([base + t[0], base + t[1], base + t[2]]);
                mesh.triangle_material.push(mat);
            }
        }
    }
    if used_default || mesh.materials.is_empty() {
        mesh.materials.push(Material::default());
    }
    mesh.validate().map_err(|e| bad(src, e))?;
    Ok((mesh, warnings))
}
