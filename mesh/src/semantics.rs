//! Per-face semantics from oriented object boxes (`objects.json`, as
//! virtualscan writes it or an annotator would), written in HM3D's format:
//! `<name>.semantic.glb` with one vertex colour per instance (vertices split
//! where instances meet, so no triangle mixes two) and `<name>.semantic.txt`
//! with lines `id,HEX,"category",region`.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use scene::{Material, Mesh};
use std::collections::HashMap;

#[derive(Clone, Debug)]
pub struct ObjectBox {
    pub id: u32,
    pub category: String,
    pub region: i64,
    pub center: Vector3<f64>,
    pub half: Vector3<f64>,
    pub rotation: UnitQuaternion<f64>,
}

impl ObjectBox {
    fn contains(&self, p: Vector3<f64>, margin: f64) -> bool {
        let local = self.rotation.inverse() * (p - self.center);
        (0..3).all(|k| local[k].abs() <= self.half[k] + margin)
    }
    fn volume(&self) -> f64 {
        8.0 * self.half.x * self.half.y * self.half.z
    }
}

/// Read and check an objects file; errors name the object and the field.
pub fn read_objects(text: &str) -> Result<Vec<ObjectBox>, String> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    let list = v["objects"].as_array().ok_or("no \"objects\" array")?;
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (i, o) in list.iter().enumerate() {
        let num3 = |field: &str, x: &serde_json::Value| -> Result<Vector3<f64>, String> {
            let a = x
                .as_array()
                .filter(|a| a.len() == 3)
                .ok_or(format!("object {i}: {field} must be 3 numbers"))?;
            let f: Option<Vec<f64>> = a
                .iter()
                .map(|x| x.as_f64().filter(|v| v.is_finite()))
                .collect();
            let f = f.ok_or(format!("object {i}: {field} must be finite numbers"))?;
            Ok(Vector3::new(f[0], f[1], f[2]))
        };
        let id = o["id"]
            .as_u64()
            .filter(|&x| x < u32::MAX as u64 - 1)
            .ok_or(format!("object {i}: missing or invalid \"id\""))? as u32;
        if !seen.insert(id) {
            return Err(format!("object {i}: id {id} appears twice"));
        }
        let category = o["category"]
            .as_str()
            .filter(|c| !c.is_empty())
            .ok_or(format!("object {i}: missing \"category\""))?
            .to_string();
        let center = num3("obb.center", &o["obb"]["center"])?;
        let half = num3("obb.half_extents", &o["obb"]["half_extents"])?;
        if half.iter().any(|&h| h <= 0.0) {
            return Err(format!("object {i}: obb.half_extents must be positive"));
        }
        let q = o["obb"]["rotation_xyzw"]
            .as_array()
            .filter(|a| a.len() == 4)
            .ok_or(format!("object {i}: obb.rotation_xyzw must be 4 numbers"))?;
        let q: Option<Vec<f64>> = q
            .iter()
            .map(|x| x.as_f64().filter(|v| v.is_finite()))
            .collect();
        let q = q.ok_or(format!(
            "object {i}: obb.rotation_xyzw must be finite numbers"
        ))?;
        let quat = Quaternion::new(q[3], q[0], q[1], q[2]);
        if quat.norm() < 1e-9 {
            return Err(format!("object {i}: obb.rotation_xyzw is zero"));
        }
        out.push(ObjectBox {
            id,
            category,
            region: o["room"].as_i64().unwrap_or(-1),
            center,
            half,
            rotation: UnitQuaternion::from_quaternion(quat),
        });
    }
    Ok(out)
}

/// For each triangle, the index of the object whose box (grown by
/// `margin`) holds its centroid, the smallest box winning; `None` elsewhere.
/// `offset` is added to mesh positions to reach the objects' frame.
pub fn label_triangles(m: &Mesh, objects: &[ObjectBox], margin: f64) -> Vec<Option<usize>> {
    use rayon::prelude::*;
    m.triangles
        .par_iter()
        .map(|t| {
            let c = t.iter().fold(Vector3::zeros(), |acc, &i| {
                let p = m.positions[i as usize];
                acc + Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
            }) / 3.0
                + Vector3::from(m.offset);
            objects
                .iter()
                .enumerate()
                .filter(|(_, o)| o.contains(c, margin))
                .min_by(|a, b| a.1.volume().total_cmp(&b.1.volume()))
                .map(|(k, _)| k)
        })
        .collect()
}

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

    #[test]
    fn boxes_label_faces_and_bad_files_are_named() {
        let objs = read_objects(r#"{"objects":[
            {"id":4,"category":"bed","room":2,"obb":{"center":[0,0.5,0],"half_extents":[1,0.5,2],"rotation_xyzw":[0,0.7071068,0,0.7071068]}},
            {"id":9,"category":"cushion","room":2,"obb":{"center":[0,1.05,0],"half_extents":[0.2,0.05,0.2],"rotation_xyzw":[0,0,0,1]}}]}"#).unwrap();
        // Turned 90° about Y: the bed's 2 m half-length now runs along x.
        assert!(objs[0].contains(Vector3::new(1.9, 0.5, 0.0), 0.0));
        assert!(!objs[0].contains(Vector3::new(0.0, 0.5, 1.9), 0.0));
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
        for bad in [
            r#"{"objects":[{"id":1}]}"#,
            r#"{"objects":[{"id":1,"category":"x","obb":{"center":[0,0],"half_extents":[1,1,1],"rotation_xyzw":[0,0,0,1]}}]}"#,
            r#"{"nothing":1}"#,
        ] {
            assert!(read_objects(bad).is_err(), "{bad}");
        }
        let dup = r#"{"objects":[{"id":1,"category":"a","obb":{"center":[0,0,0],"half_extents":[1,1,1],"rotation_xyzw":[0,0,0,1]}},{"id":1,"category":"b","obb":{"center":[0,0,0],"half_extents":[1,1,1],"rotation_xyzw":[0,0,0,1]}}]}"#;
        assert!(read_objects(dup).unwrap_err().contains("twice"));
    }
}
