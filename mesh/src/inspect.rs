//! What a set of scan or mesh exports holds (`scan2scene inspect`), as
//! one JSON document.

use ingest::{all_setups, for_each_setup_parallel, ReadOptions, ScanFile, SetupStats};
use serde_json::{json, Value};

fn bounds_json(b: &scene::Bounds) -> Value {
    if b.is_empty() {
        Value::Null
    } else {
        json!({"min": b.min, "max": b.max})
    }
}

fn image_json(im: &scene::ImageInfo) -> Value {
    let mut v = serde_json::to_value(im).expect("plain data");
    v["pose"] =
        json!({"translation": im.pose.translation(), "rotation_xyzw": im.pose.rotation_xyzw()});
    v
}

/// `scan2scene inspect`'s report: every point of every setup of `files`
/// streamed (`on_points` told how many after each chunk), per file its
/// format, setups (points, dropped returns by reason, fields, bounds,
/// pose, images), images, warnings and, for a mesh, its counts and bounds.
pub fn report(
    files: &[ScanFile],
    opts: &ReadOptions,
    on_points: &(dyn Fn(u64) + Sync),
) -> ingest::Result<Value> {
    let setups = all_setups(files);
    let stats: Vec<SetupStats> = for_each_setup_parallel(files, &setups, |file, r| {
        file.read_setup(r.setup, r.id, opts, &mut |c| {
            on_points(c.len() as u64);
            Ok(())
        })
    })
    .into_iter()
    .collect::<ingest::Result<_>>()?;

    let mut out_files = Vec::new();
    let mut k = 0;
    for f in files {
        let mut setups_json = Vec::new();
        for (i, s) in f.setups.iter().enumerate() {
            let st = &stats[k];
            k += 1;
            let d = st.dropped;
            setups_json.push(json!({
                "name": s.name,
                "points": st.valid,
                "invalid": {
                    "total": d.total(),
                    "flagged_invalid": d.flagged_invalid,
                    "direction_only": d.direction_only,
                    "missing_return": d.missing_return,
                    "non_finite": d.non_finite,
                },
                "fields": s.fields.names(),
                "bounds": bounds_json(&st.bounds),
                "pose": {"translation": s.pose.translation(), "rotation_xyzw": s.pose.rotation_xyzw()},
                "images": f.images.iter().filter(|im| im.setup == Some(i)).count(),
            }));
        }
        let mut entry = json!({
            "path": f.path().display().to_string(),
            "format": f.format.name(),
            "setups": setups_json,
            "images": f.images.iter().map(image_json).collect::<Vec<_>>(),
            "warnings": f.warnings,
        });
        if f.is_mesh {
            let (m, warnings) = ingest::read_mesh(f.path())?;
            let mut b = scene::Bounds::EMPTY;
            for p in &m.positions {
                b.include(p.map(|v| v as f64));
            }
            entry["mesh"] = json!({
                "vertices": m.positions.len(),
                "triangles": m.triangles.len(),
                "materials": m.materials.len(),
                "textures": m.materials.iter().filter(|x| x.texture.is_some()).count(),
                "normals": !m.normals.is_empty(),
                "uvs": !m.uvs.is_empty(),
                "vertex_colors": !m.colors.is_empty(),
                "bounds": bounds_json(&b),
            });
            entry["warnings"]
                .as_array_mut()
                .expect("array")
                .extend(warnings.into_iter().map(Value::String));
        }
        out_files.push(entry);
    }
    Ok(json!({ "files": out_files }))
}
