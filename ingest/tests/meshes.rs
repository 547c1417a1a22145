//! Meshes written here by hand (OBJ + MTL + PNG, glTF, glb, PLY) and read back.

use ingest::{read_mesh, ErrorKind};
use serde_json::json;
use std::path::Path;

fn png(path: &Path, w: u32, h: u32, px: [u8; 4]) {
    let mut img = image::RgbaImage::from_pixel(w, h, image::Rgba(px));
    img.put_pixel(0, 0, image::Rgba([1, 2, 3, 255]));
    img.save(path).unwrap();
}

fn png_bytes(w: u32, h: u32, px: [u8; 4]) -> Vec<u8> {
    let img = image::RgbaImage::from_pixel(w, h, image::Rgba(px));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

#[test]
fn obj_with_mtl_and_texture() {
    let d = tempfile::tempdir().unwrap();
    std::fs::create_dir(d.path().join("tex")).unwrap();
    png(&d.path().join("tex/wood.png"), 4, 2, [200, 100, 50, 255]);
    std::fs::write(
        d.path().join("room.mtl"),
        "newmtl wood\nKd 0.8 0.6 0.4\nd 1.0\nmap_Kd -s 1 1 1 tex/wood.png\nnewmtl red\nKd 1 0 0\n",
    )
    .unwrap();
    let obj = "mtllib room.mtl\n\
        v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\n\
        vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
        usemtl wood\nf 1/1 2/2 3/3 4/4\n\
        usemtl red\nf 1/1 2/2 5/3\n";
    std::fs::write(d.path().join("room.obj"), obj).unwrap();
    let (m, warnings) = read_mesh(d.path().join("room.obj")).unwrap();
    assert!(warnings.is_empty(), "{warnings:?}");
    // A quad fans into two triangles, plus one triangle.
    assert_eq!(m.triangles.len(), 3);
    assert_eq!(m.triangle_material.len(), 3);
    let wood = &m.materials[m.triangle_material[0] as usize];
    assert_eq!(wood.name, "wood");
    assert_eq!(wood.base_color, [0.8, 0.6, 0.4, 1.0]);
    let tex = wood.texture.as_ref().unwrap();
    assert_eq!(tex.image.dimensions(), (4, 2));
    assert_eq!(tex.image.get_pixel(0, 0).0, [1, 2, 3, 255]);
    assert_eq!(tex.image.get_pixel(3, 1).0, [200, 100, 50, 255]);
    let red = &m.materials[m.triangle_material[2] as usize];
    assert_eq!(red.name, "red");
    assert!(red.texture.is_none());
    // UVs flipped to a top-left origin: OBJ v = 0 becomes 1.
    let i = m
        .positions
        .iter()
        .position(|p| *p == [0.0, 0.0, 0.0])
        .unwrap();
    assert_eq!(m.uvs[i], [0.0, 1.0]);
    assert!(m.validate().is_ok());
}

#[test]
fn obj_paths_that_leave_the_folder_are_refused() {
    let d = tempfile::tempdir().unwrap();
    let sub = d.path().join("scene");
    std::fs::create_dir(&sub).unwrap();
    png(&d.path().join("outside.png"), 1, 1, [0; 4]);
    std::fs::write(d.path().join("outside.mtl"), "newmtl x\nKd 1 1 1\n").unwrap();
    std::fs::write(
        sub.join("a.obj"),
        "mtllib ../outside.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let err = read_mesh(sub.join("a.obj")).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::EscapingPath(_)), "{err}");
    assert!(err.to_string().contains("a.obj"), "{err}");
    std::fs::write(sub.join("b.mtl"), "newmtl x\nmap_Kd ../outside.png\n").unwrap();
    std::fs::write(
        sub.join("b.obj"),
        "mtllib b.mtl\nusemtl x\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    let err = read_mesh(sub.join("b.obj")).unwrap_err();
    assert!(matches!(err.kind, ErrorKind::EscapingPath(_)), "{err}");
}

/// A glTF document with one textured triangle under a translated node.
fn gltf_doc(
    buffer_uri: Option<&str>,
    image: serde_json::Value,
    bin_len: usize,
) -> serde_json::Value {
    let mut buffer = json!({"byteLength": bin_len});
    if let Some(u) = buffer_uri {
        buffer["uri"] = json!(u);
    }
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"children": [1], "translation": [10.0, 0.0, 0.0]}, {"mesh": 0, "scale": [2.0, 2.0, 2.0]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "materials": [{"name": "m", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0], "baseColorTexture": {"index": 0}}}],
        "textures": [{"source": 0}],
        "images": [image],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5123, "count": 3, "type": "SCALAR"}
        ],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 36},
            {"buffer": 0, "byteOffset": 36, "byteLength": 24},
            {"buffer": 0, "byteOffset": 60, "byteLength": 6}
        ],
        "buffers": [buffer]
    })
}

fn triangle_bin() -> Vec<u8> {
    let mut b = Vec::new();
    for v in [0f32, 0., 0., 1., 0., 0., 0., 1., 0.] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in [0f32, 0., 1., 0., 0., 1.] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for i in [0u16, 1, 2] {
        b.extend_from_slice(&i.to_le_bytes());
    }
    b
}

fn glb(json: &serde_json::Value, bin: &[u8]) -> Vec<u8> {
    let mut j = serde_json::to_vec(json).unwrap();
    while !j.len().is_multiple_of(4) {
        j.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let total = 12 + 8 + j.len() + 8 + bin.len();
    let mut out = Vec::new();
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(j.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&j);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

#[test]
fn glb_with_embedded_buffer_and_image() {
    let d = tempfile::tempdir().unwrap();
    let mut bin = triangle_bin();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let img = png_bytes(2, 2, [9, 8, 7, 255]);
    let img_offset = bin.len();
    bin.extend_from_slice(&img);
    let mut doc = gltf_doc(
        None,
        json!({"bufferView": 3, "mimeType": "image/png"}),
        bin.len(),
    );
    doc["bufferViews"]
        .as_array_mut()
        .unwrap()
        .push(json!({"buffer": 0, "byteOffset": img_offset, "byteLength": img.len()}));
    std::fs::write(d.path().join("t.glb"), glb(&doc, &bin)).unwrap();
    let (m, _) = read_mesh(d.path().join("t.glb")).unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
    // Node transforms compose: parent translate 10, child scale 2.
    assert_eq!(
        m.positions,
        vec![[10.0, 0.0, 0.0], [12.0, 0.0, 0.0], [10.0, 2.0, 0.0]]
    );
    assert_eq!(m.uvs[1], [1.0, 0.0]);
    assert_eq!(m.materials[0].base_color, [0.5, 0.5, 0.5, 1.0]);
    assert_eq!(
        m.materials[0]
            .texture
            .as_ref()
            .unwrap()
            .image
            .get_pixel(1, 1)
            .0,
        [9, 8, 7, 255]
    );
}

#[test]
fn gltf_with_external_buffer_and_image_files() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("t.bin"), triangle_bin()).unwrap();
    png(&d.path().join("t.png"), 3, 3, [1, 1, 1, 255]);
    let doc = gltf_doc(Some("t.bin"), json!({"uri": "t.png"}), 66);
    std::fs::write(d.path().join("t.gltf"), serde_json::to_vec(&doc).unwrap()).unwrap();
    let (m, _) = read_mesh(d.path().join("t.gltf")).unwrap();
    assert_eq!(m.positions.len(), 3);
    assert_eq!(
        m.materials[0].texture.as_ref().unwrap().image.dimensions(),
        (3, 3)
    );

    // The same with the buffer as a base64 data URI.
    let b64 = base64(&triangle_bin());
    let doc = gltf_doc(
        Some(&format!("data:application/octet-stream;base64,{b64}")),
        json!({"uri": "t.png"}),
        66,
    );
    std::fs::write(d.path().join("u.gltf"), serde_json::to_vec(&doc).unwrap()).unwrap();
    let (m2, _) = read_mesh(d.path().join("u.gltf")).unwrap();
    assert_eq!(m2.positions, m.positions);

    // URIs leaving the folder are refused, for buffers and images alike.
    for (buf, img) in [
        ("../t.bin", "t.png"),
        ("t.bin", "../../t.png"),
        ("/etc/passwd", "t.png"),
    ] {
        let doc = gltf_doc(Some(buf), json!({"uri": img}), 66);
        std::fs::write(d.path().join("bad.gltf"), serde_json::to_vec(&doc).unwrap()).unwrap();
        let err = read_mesh(d.path().join("bad.gltf")).unwrap_err();
        assert!(
            matches!(err.kind, ErrorKind::EscapingPath(_)),
            "{buf} {img}: {err}"
        );
        assert!(err.to_string().contains("bad.gltf"));
    }
}

#[test]
fn gltf_accessor_past_its_buffer_is_an_error_not_a_panic() {
    let d = tempfile::tempdir().unwrap();
    let mut doc = gltf_doc(None, json!({"uri": "missing.png"}), 66);
    doc["images"] = json!([]);
    doc["textures"] = json!([]);
    doc["materials"] = json!([{}]);
    doc["accessors"][0]["count"] = json!(3000);
    std::fs::write(d.path().join("x.glb"), glb(&doc, &triangle_bin())).unwrap();
    let err = read_mesh(d.path().join("x.glb")).unwrap_err();
    assert!(err.to_string().contains("x.glb"), "{err}");
}

#[test]
fn ply_meshes_ascii_and_binary() {
    let d = tempfile::tempdir().unwrap();
    let ascii = "ply\nformat ascii 1.0\ncomment TextureFile t.png\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nproperty float s\nproperty float t\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0 255 0 0\n1 0 0 1 0 0 255 0\n1 1 0 1 1 0 0 255\n0 1 0 0 1 10 20 30\n4 0 1 2 3\n";
    png(&d.path().join("t.png"), 2, 2, [5, 5, 5, 255]);
    std::fs::write(d.path().join("q.ply"), ascii).unwrap();
    let (m, _) = read_mesh(d.path().join("q.ply")).unwrap();
    assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3]]);
    assert_eq!(m.colors[3], [10, 20, 30, 255]);
    assert_eq!(m.uvs[2], [1.0, 0.0]);
    assert_eq!(
        m.materials[0].texture.as_ref().unwrap().image.dimensions(),
        (2, 2)
    );

    let mut bin = b"ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\nelement face 1\nproperty list uchar uint vertex_indices\nend_header\n".to_vec();
    for v in [0f64, 0., 0., 2., 0., 0., 0., 3., 0.] {
        bin.extend_from_slice(&v.to_be_bytes());
    }
    bin.push(3);
    for i in [0u32, 1, 2] {
        bin.extend_from_slice(&i.to_be_bytes());
    }
    std::fs::write(d.path().join("t.ply"), &bin).unwrap();
    let (m, _) = read_mesh(d.path().join("t.ply")).unwrap();
    assert_eq!(
        m.positions,
        vec![[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, 3.0, 0.0]]
    );
    assert_eq!(m.triangles, vec![[0, 1, 2]]);
}

fn base64(data: &[u8]) -> String {
    const A: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for i in 0..4 {
            if i <= c.len() {
                s.push(A[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[test]
fn glb_written_by_scene_reads_back() {
    // scene::glb writes, our reader (through the gltf crate) reads.
    let mut tex = image::RgbaImage::from_pixel(2, 2, image::Rgba([10, 20, 30, 255]));
    tex.put_pixel(1, 0, image::Rgba([200, 0, 0, 255]));
    let mesh = scene::Mesh {
        positions: vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        normals: vec![[0.0, 0.0, 1.0]; 4],
        uvs: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
        colors: vec![
            [255, 0, 0, 255],
            [0, 255, 0, 255],
            [0, 0, 255, 255],
            [9, 9, 9, 255],
        ],
        triangles: vec![[0, 1, 2], [0, 2, 3], [1, 2, 3]],
        triangle_material: vec![1, 0, 1],
        materials: vec![
            scene::Material {
                name: "plain".into(),
                base_color: [0.5, 0.5, 0.5, 1.0],
                texture: None,
            },
            scene::Material {
                name: "tex".into(),
                base_color: [1.0; 4],
                texture: Some(scene::Texture {
                    source: "t".into(),
                    image: tex,
                    jpeg_quality: None,
                }),
            },
        ],
        up: Some(scene::UpAxis::Y),
        ..Default::default()
    };
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("w.glb");
    scene::glb::write_glb(&p, &mesh).unwrap();
    let (m, _) = read_mesh(&p).unwrap();
    // Triangles regroup by material: material 0's first, then material 1's.
    assert_eq!(m.triangles.len(), 3);
    let tris: Vec<([u32; 3], u32)> = m
        .triangles
        .iter()
        .copied()
        .zip(m.triangle_material.iter().copied())
        .collect();
    let pos = |t: [u32; 3]| t.map(|i| m.positions[i as usize]);
    let want = |t: [u32; 3]| t.map(|i| mesh.positions[i as usize]);
    assert!(tris
        .iter()
        .any(|&(t, mat)| pos(t) == want([0, 2, 3]) && m.materials[mat as usize].name == "plain"));
    assert!(tris
        .iter()
        .any(|&(t, mat)| pos(t) == want([1, 2, 3]) && m.materials[mat as usize].name == "tex"));
    let tm = m.materials.iter().find(|x| x.name == "tex").unwrap();
    assert_eq!(
        tm.texture.as_ref().unwrap().image.get_pixel(1, 0).0,
        [200, 0, 0, 255]
    );
    assert_eq!(
        m.materials
            .iter()
            .find(|x| x.name == "plain")
            .unwrap()
            .base_color,
        [0.5, 0.5, 0.5, 1.0]
    );
    assert!(m.colors.contains(&[9, 9, 9, 255]));
    // Z-up meshes are refused rather than written sideways.
    let z = scene::Mesh {
        up: Some(scene::UpAxis::Z),
        ..mesh
    };
    assert!(scene::glb::glb_bytes(&z).is_err());
}
