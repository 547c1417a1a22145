//! Writing a [`Mesh`] as binary glTF 2.0 (`.glb`), Y-up, one primitive per
//! material, unlit materials (scanned scenes carry their light in their
//! colours; Habitat renders `KHR_materials_unlit` as is).

use crate::mesh::{Mesh, UpAxis};
use std::path::Path;

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_BYTE: u32 = 5121;
const UNSIGNED_INT: u32 = 5125;

struct Builder {
    bin: Vec<u8>,
    views: Vec<serde_json::Value>,
    accessors: Vec<serde_json::Value>,
}

impl Builder {
    fn view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let mut v = serde_json::json!({"buffer": 0, "byteOffset": self.bin.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = t.into();
        }
        self.bin.extend_from_slice(bytes);
        self.views.push(v);
        self.views.len() - 1
    }

    fn accessor(
        &mut self,
        view: usize,
        component: u32,
        count: usize,
        kind: &str,
        normalized: bool,
    ) -> usize {
        let mut a = serde_json::json!({"bufferView": view, "componentType": component, "count": count, "type": kind});
        if normalized {
            a["normalized"] = true.into();
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }
}

fn f32_bytes<const N: usize>(v: &[[f32; N]]) -> Vec<u8> {
    v.iter()
        .flat_map(|a| a.iter().flat_map(|x| x.to_le_bytes()))
        .collect()
}

/// The glb bytes of `mesh` (which must be Y-up, or of unknown axes).
pub fn glb_bytes(mesh: &Mesh) -> Result<Vec<u8>, String> {
    if mesh.up == Some(UpAxis::Z) {
        return Err("a glb is Y-up: convert the mesh with scene::frame first".into());
    }
    mesh.validate()?;
    if mesh.positions.is_empty() || mesh.triangles.is_empty() {
        return Err("the mesh has no triangles".into());
    }
    let mut b = Builder {
        bin: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let n = mesh.positions.len();
    let v = b.view(&f32_bytes(&mesh.positions), Some(ARRAY_BUFFER));
    let pos = b.accessor(v, FLOAT, n, "VEC3", false);
    let mut min = [f32::INFINITY; 3];
    let mut max = [f32::NEG_INFINITY; 3];
    for p in &mesh.positions {
        for k in 0..3 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
    }
    b.accessors[pos]["min"] = serde_json::json!(min);
    b.accessors[pos]["max"] = serde_json::json!(max);
    let mut attributes = serde_json::json!({"POSITION": pos});
    if !mesh.normals.is_empty() {
        let v = b.view(&f32_bytes(&mesh.normals), Some(ARRAY_BUFFER));
        attributes["NORMAL"] = b.accessor(v, FLOAT, n, "VEC3", false).into();
    }
    if !mesh.uvs.is_empty() {
        let v = b.view(&f32_bytes(&mesh.uvs), Some(ARRAY_BUFFER));
        attributes["TEXCOORD_0"] = b.accessor(v, FLOAT, n, "VEC2", false).into();
    }
    if !mesh.colors.is_empty() {
        let bytes: Vec<u8> = mesh.colors.iter().flatten().copied().collect();
        let v = b.view(&bytes, Some(ARRAY_BUFFER));
        attributes["COLOR_0"] = b.accessor(v, UNSIGNED_BYTE, n, "VEC4", true).into();
    }
    // One primitive per material, triangles in their original order.
    let n_mat = mesh.materials.len().max(1);
    let mut by_material: Vec<Vec<u32>> = vec![Vec::new(); n_mat];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let m = mesh.triangle_material.get(t).copied().unwrap_or(0) as usize;
        by_material[m].extend_from_slice(tri);
    }
    let mut primitives = Vec::new();
    for (m, idx) in by_material.iter().enumerate() {
        if idx.is_empty() {
            continue;
        }
        let bytes: Vec<u8> = idx.iter().flat_map(|i| i.to_le_bytes()).collect();
        let v = b.view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
        let a = b.accessor(v, UNSIGNED_INT, idx.len(), "SCALAR", false);
        primitives.push(
            serde_json::json!({"attributes": attributes, "indices": a, "material": m, "mode": 4}),
        );
    }
    let mut materials = Vec::new();
    let mut textures = Vec::new();
    let mut images = Vec::new();
    let default = [crate::mesh::Material::default()];
    let mats = if mesh.materials.is_empty() {
        &default[..]
    } else {
        &mesh.materials[..]
    };
    for m in mats {
        let mut pbr = serde_json::json!({"baseColorFactor": m.base_color, "metallicFactor": 0.0, "roughnessFactor": 1.0});
        if let Some(t) = &m.texture {
            let mut bytes = std::io::Cursor::new(Vec::new());
            let mime = match t.jpeg_quality {
                None => {
                    t.image
                        .write_to(&mut bytes, image::ImageFormat::Png)
                        .map_err(|e| format!("encoding texture {}: {e}", t.source))?;
                    "image/png"
                }
                Some(q) => {
                    let rgb = image::DynamicImage::ImageRgba8(t.image.clone()).to_rgb8();
                    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, q.clamp(1, 100))
                        .encode_image(&rgb)
                        .map_err(|e| format!("encoding texture {}: {e}", t.source))?;
                    "image/jpeg"
                }
            };
            let v = b.view(bytes.get_ref(), None);
            images.push(serde_json::json!({"bufferView": v, "mimeType": mime}));
            textures.push(serde_json::json!({"source": images.len() - 1, "sampler": 0}));
            pbr["baseColorTexture"] = serde_json::json!({"index": textures.len() - 1});
        }
        materials.push(serde_json::json!({
            "name": m.name,
            "pbrMetallicRoughness": pbr,
            "extensions": {"KHR_materials_unlit": {}},
        }));
    }
    while !b.bin.len().is_multiple_of(4) {
        b.bin.push(0);
    }
    let mut doc = serde_json::json!({
        "asset": {"version": "2.0", "generator": "hlpo-scan"},
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": primitives}],
        "materials": materials,
        "accessors": b.accessors,
        "bufferViews": b.views,
        "buffers": [{"byteLength": b.bin.len()}],
    });
    if !textures.is_empty() {
        doc["textures"] = textures.into();
        doc["images"] = images.into();
        // Linear filtering, repeat wrapping.
        doc["samplers"] = serde_json::json!([{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}]);
    }
    if mesh.offset != [0.0; 3] {
        doc["scenes"][0]["extras"] = serde_json::json!({"offset": mesh.offset});
    }
    let mut json = serde_json::to_vec(&doc).map_err(|e| e.to_string())?;
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let total = 12 + 8 + json.len() + 8 + b.bin.len();
    let total =
        u32::try_from(total).map_err(|_| "the mesh exceeds the 4 GiB glb limit".to_string())?;
    let mut out = Vec::with_capacity(total as usize);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&total.to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    out.extend_from_slice(&(b.bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&b.bin);
    Ok(out)
}

/// Write `mesh` to `path` as glb, atomically.
pub fn write_glb(path: &Path, mesh: &Mesh) -> Result<(), String> {
    let bytes = glb_bytes(mesh)?;
    crate::output::write_atomic(path, &bytes).map_err(|e| e.to_string())
}
