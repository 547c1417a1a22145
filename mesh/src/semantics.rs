//! Per-face semantics from oriented object boxes (`objects.json`, read and
//! labelled by `scene::objects`), written in HM3D's format:
//! `<name>.semantic.glb` with one vertex colour per instance (vertices split
//! where instances meet, so no triangle mixes two) and `<name>.semantic.txt`
//! with lines `id,HEX,"category",region`.

use scene::objects::ObjectBox;
use scene::{Material, Mesh};
use std::collections::HashMap;

/// A distinct, non-black colour per instance id (deterministic).
fn instance_color(id: u32, used: &mut std::collections::HashSet<[u8; 3]>) -> [u8; 3] {
    let mut h = (id as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    loop {
        h ^= h >> 29;
        h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
        let c = [(h >> 8) as u8, (h >> 24) as u8, (h >> 40) as u8];
        if c != [0, 0, 0] && used.insert(c) {
            return c;
        }
    }
}

/// The semantic mesh (vertex colours = instance colours, 0 = unlabelled
/// black) and the HM3D table text.
pub fn semantic(m: &Mesh, objects: &[ObjectBox], labels: &[Option<usize>]) -> (Mesh, String) {
    let mut used = std::collections::HashSet::new();
    let colors: Vec<[u8; 3]> = objects
        .iter()
        .map(|o| instance_color(o.id, &mut used))
        .collect();
    let mut out = Mesh {
        offset: m.offset,
        up: m.up,
        materials: vec![Material {
            name: "semantic".into(),
            base_color: [1.0; 4],
            texture: None,
        }],
        ..Default::default()
    };
    let mut split: HashMap<(u32, Option<usize>), u32> = HashMap::new();
    for (t, tri) in m.triangles.iter().enumerate() {
        let l = labels[t];
        let mut nt = [0u32; 3];
        for (k, &v) in tri.iter().enumerate() {
            nt[k] = *split.entry((v, l)).or_insert_with(|| {
                out.positions.push(m.positions[v as usize]);
                let c = l.map_or([0, 0, 0], |o| colors[o]);
                out.colors.push([c[0], c[1], c[2], 255]);
                (out.positions.len() - 1) as u32
            });
        }
        out.triangles.push(nt);
    }
    let mut txt = String::from("HM3D Semantic Annotations\n");
    let present: std::collections::BTreeSet<usize> = labels.iter().flatten().copied().collect();
    for k in present {
        let (o, c) = (&objects[k], colors[k]);
        txt += &format!(
            "{},{:02X}{:02X}{:02X},\"{}\",{}\n",
            o.id + 1,
            c[0],
            c[1],
            c[2],
            o.category,
            o.region.max(0)
        );
    }
    (out, txt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use scene::objects::{boxes, label_triangles, parse};

    #[test]
    fn boxes_label_faces_in_hm3d_format() {
        let objs = boxes(&parse(br#"{"objects":[
            {"id":4,"category":"bed","room":2,"obb":{"center":[0,0.5,0],"half_extents":[1,0.5,2],"rotation_xyzw":[0,0.7071068,0,0.7071068]}},
            {"id":9,"category":"cushion","room":2,"obb":{"center":[0,1.05,0],"half_extents":[0.2,0.05,0.2],"rotation_xyzw":[0,0,0,1]}}]}"#).unwrap()).unwrap();
        let m = Mesh {
            positions: vec![
                [1.8, 0.2, 0.0],
                [1.9, 0.2, 0.0],
                [1.8, 0.3, 0.0],
                [0.0, 1.05, 0.0],
                [0.05, 1.05, 0.0],
                [0.0, 1.05, 0.05],
                [5.0, 5.0, 5.0],
            ],
            triangles: vec![[0, 1, 2], [3, 4, 5], [0, 1, 6]],
            ..Default::default()
        };
        let labels = label_triangles(&m, &objs, 0.03);
        // The cushion lies inside the bed's grown box too: the smaller box wins.
        assert_eq!(labels, vec![Some(0), Some(1), None]);
        let (sem, txt) = semantic(&m, &objs, &labels);
        let lines: Vec<&str> = txt.lines().collect();
        assert_eq!(lines[0], "HM3D Semantic Annotations");
        assert!(
            lines[1].starts_with("5,") && lines[1].ends_with(",\"bed\",2"),
            "{}",
            lines[1]
        );
        assert!(lines[2].starts_with("10,") && lines[2].contains("\"cushion\""));
        // Vertices 0 and 1 are shared by a labelled and an unlabelled face: split.
        assert_eq!(sem.positions.len(), 3 + 3 + 3);
        assert_ne!(
            sem.colors[sem.triangles[0][0] as usize],
            sem.colors[sem.triangles[2][0] as usize]
        );
    }
}
