//! `scan2scene build`, first version: scans → per-setup voxel clouds →
//! free-space carving of moving things → (optional statistical outliers) →
//! TSDF fusion along each setup's
//! rays → marching tetrahedra → quadric simplification → a vertex-coloured,
//! Y-up glb scene folder.
//!
//! With `objects`, faces are labelled and HM3D semantic files written.
//!
//! Not yet (issue 4): hole filling, the rest of mesh clean-up, UV atlas
//! textures, mesh inputs.

use crate::carve::{carve, CarveParams, SetupCloud};
use crate::tsdf::{Tsdf, TsdfParams};
use crate::voxel::VoxelGrid;
use ingest::{all_setups, for_each_setup_parallel, ReadOptions, ScanSet};
use scene::{scan_to_scene, Material, Mesh, PointChunk, UpAxis};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Clone, Debug, serde::Serialize)]
pub struct BuildParams {
    pub name: String,
    /// Down-sampling voxel (m).
    pub voxel: f64,
    pub tsdf_voxel: f64,
    pub truncation: f64,
    pub min_weight: f32,
    /// Angular bin of the carving range images (degrees); `None`: no carving.
    pub carve_bin_deg: Option<f64>,
    pub simplify: crate::simplify::SimplifyParams,
    /// Oriented object boxes (`objects.json`) to label faces with.
    pub objects: Option<PathBuf>,
    /// Up axis of a mesh input (`None`: OBJ and glTF are Y-up, PLY Z-up as
    /// scanner software writes it).
    pub mesh_up: Option<UpAxis>,
    /// Statistical outlier removal per setup (k, std ratio); off by default:
    /// on the sample house (k 20, σ 2) it took 3 % of the points and lowered
    /// F at 2 cm from 0.979 to 0.974 (recall 0.961 → 0.951, precision equal).
    pub outliers: Option<(usize, f64)>,
}

impl Default for BuildParams {
    fn default() -> Self {
        Self {
            name: "scene".into(),
            voxel: 0.01,
            tsdf_voxel: 0.02,
            truncation: 0.06,
            min_weight: 2.0,
            carve_bin_deg: Some(0.25),
            simplify: Default::default(),
            objects: None,
            outliers: None,
            mesh_up: None,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct BuildReport {
    pub setups: usize,
    pub points_in: u64,
    pub after_voxel: u64,
    pub carved: u64,
    pub outliers: u64,
    pub tsdf_grid_points: usize,
    pub extracted_triangles: usize,
    /// Largest deviation simplification introduced (metres).
    pub simplify_error: f32,
    pub labelled_triangles: Option<usize>,
    pub vertices: usize,
    pub triangles: usize,
    pub offset_file: [f64; 3],
    /// Seconds per stage (kept out of scene.json so reruns give the same bytes).
    pub timings: Vec<(String, f64)>,
}

#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error(transparent)]
    Ingest(#[from] ingest::Error),
    #[error("{0}")]
    Input(String),
    #[error("{}: {message}", path.display())]
    Write { path: PathBuf, message: String },
}

struct SetupPoints {
    origin: [f64; 3],
    points: Vec<[f32; 3]>,
    colors: Vec<[u8; 3]>,
}

/// A stable 64-bit FNV-1a content hash for scene.json's input list.
fn file_hash(path: &Path) -> Result<String, BuildError> {
    use std::io::Read;
    let mut f = std::fs::File::open(path)
        .map_err(|e| BuildError::Input(format!("{}: {e}", path.display())))?;
    let mut h: u64 = 0xcbf29ce484222325;
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f
            .read(&mut buf)
            .map_err(|e| BuildError::Input(format!("{}: {e}", path.display())))?;
        if n == 0 {
            break;
        }
        for &b in &buf[..n] {
            h = (h ^ b as u64).wrapping_mul(0x100000001b3);
        }
    }
    Ok(format!("fnv1a64:{h:016x}"))
}

pub fn build(inputs: &[PathBuf], out: &Path, p: &BuildParams) -> Result<BuildReport, BuildError> {
    let mut timings = Vec::new();
    let mut t = Instant::now();
    let mut lap = |name: &str, timings: &mut Vec<(String, f64)>| {
        timings.push((name.to_string(), t.elapsed().as_secs_f64()));
        t = Instant::now();
    };
    // A bad objects file fails before any heavy work.
    let objects = match &p.objects {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| BuildError::Input(format!("{}: {e}", path.display())))?;
            Some(
                crate::semantics::read_objects(&text)
                    .map_err(|e| BuildError::Input(format!("{}: {e}", path.display())))?,
            )
        }
        None => None,
    };
    if let [single] = inputs {
        let src = ingest::Source::file(single);
        let is_mesh = match ingest::Format::detect(&src)? {
            ingest::Format::Obj | ingest::Format::Gltf | ingest::Format::Glb => true,
            ingest::Format::Ply => ingest::ply::is_mesh(&src)?,
            _ => false,
        };
        if is_mesh {
            return build_from_mesh(single, out, p, objects.as_deref());
        }
    }
    let opts = ReadOptions::default();
    let set = ScanSet::open(inputs, &opts)?;
    let offset = set.offset;
    let refs = all_setups(&set.files);
    if refs.is_empty() {
        return Err(BuildError::Input("no scan setups in the inputs".into()));
    }
    // Per setup, a voxel cloud relative to the offset (file axes, Z-up).
    let clouds: Vec<(SetupPoints, u64)> = for_each_setup_parallel(&set.files, &refs, |f, r| {
        let mut grid = VoxelGrid::centred(p.voxel);
        let mut n = 0u64;
        f.read_setup(r.setup, r.id, &opts, &mut |c: &PointChunk| {
            n += c.len() as u64;
            for i in 0..c.len() {
                let q = c.positions[i];
                grid.add(
                    [q[0] - offset[0], q[1] - offset[1], q[2] - offset[2]],
                    0.0,
                    c.color.get(i).copied().unwrap_or([180; 3]),
                    r.id,
                );
            }
            Ok(())
        })?;
        let o = f.setups[r.setup].pose.translation();
        let cents = grid.centroids();
        Ok((
            SetupPoints {
                origin: [o[0] - offset[0], o[1] - offset[1], o[2] - offset[2]],
                points: cents.iter().map(|c| c.0.map(|v| v as f32)).collect(),
                colors: cents.iter().map(|c| c.2).collect(),
            },
            n,
        ))
    })
    .into_iter()
    .collect::<ingest::Result<_>>()?;
    let points_in: u64 = clouds.iter().map(|c| c.1).sum();
    let mut clouds: Vec<SetupPoints> = clouds.into_iter().map(|c| c.0).collect();
    let after_voxel: u64 = clouds.iter().map(|c| c.points.len() as u64).sum();
    if after_voxel < 100 {
        return Err(BuildError::Input(format!(
            "{} points after down-sampling: too few to build a surface",
            after_voxel
        )));
    }
    lap("read+voxel", &mut timings);

    let mut carved = 0u64;
    if let (Some(bin), true) = (p.carve_bin_deg, clouds.len() > 1) {
        let views: Vec<SetupCloud> = clouds
            .iter()
            .map(|c| SetupCloud {
                origin: c.origin,
                points: &c.points,
            })
            .collect();
        let keep = carve(
            &views,
            &CarveParams {
                bin: bin.to_radians(),
                ..Default::default()
            },
        )
        .keep;
        for (c, k) in clouds.iter_mut().zip(keep) {
            carved += k.iter().filter(|&&x| !x).count() as u64;
            c.points = crate::clean::apply(&c.points, &k);
            c.colors = crate::clean::apply(&c.colors, &k);
        }
        lap("carve", &mut timings);
    }

    // Statistical outliers per setup (Open3D's definition), when asked for.
    let mut outliers = 0u64;
    if let Some((k, ratio)) = p.outliers {
        for c in clouds.iter_mut() {
            if c.points.len() <= k {
                continue;
            }
            let idx = crate::neighbours::Neighbours::new(&c.points);
            let keep = crate::clean::statistical_outliers(&c.points, &idx, k, ratio);
            outliers += keep.iter().filter(|&&x| !x).count() as u64;
            c.points = crate::clean::apply(&c.points, &keep);
            c.colors = crate::clean::apply(&c.colors, &keep);
        }
        lap("outliers", &mut timings);
    }
    let mut tsdf = Tsdf::new(TsdfParams {
        voxel: p.tsdf_voxel,
        truncation: p.truncation,
        min_weight: p.min_weight,
    });
    for c in &clouds {
        tsdf.integrate(c.origin, &c.points, &c.colors);
    }
    lap("tsdf", &mut timings);
    let extracted = tsdf.extract();
    lap("extract", &mut timings);
    if extracted.triangles.is_empty() {
        return Err(BuildError::Input(
            "no surface could be extracted (too few overlapping observations)".into(),
        ));
    }
    let (surface, simplify_error) = crate::simplify::simplify(&extracted, &p.simplify);
    lap("simplify", &mut timings);
    let mesh = Mesh {
        positions: surface
            .positions
            .iter()
            .map(|q| scan_to_scene([q[0] as f64, q[1] as f64, q[2] as f64]).map(|v| v as f32))
            .collect(),
        colors: surface
            .colors
            .iter()
            .map(|c| [c[0], c[1], c[2], 255])
            .collect(),
        triangles: surface.triangles.clone(),
        materials: vec![Material {
            name: "scan".into(),
            base_color: [1.0; 4],
            texture: None,
        }],
        offset: scan_to_scene(offset),
        up: Some(UpAxis::Y),
        ..Default::default()
    };
    let labelled_triangles = write_scene_folder(
        out,
        p,
        &mesh,
        inputs,
        objects.as_deref(),
        refs.len(),
        offset,
    )?;
    lap("write", &mut timings);
    Ok(BuildReport {
        setups: refs.len(),
        points_in,
        after_voxel,
        carved,
        outliers,
        tsdf_grid_points: tsdf.len(),
        extracted_triangles: extracted.triangles.len(),
        simplify_error,
        labelled_triangles,
        vertices: mesh.positions.len(),
        triangles: mesh.triangles.len(),
        offset_file: offset,
        timings,
    })
}

/// The scene folder: `<name>.glb`, preview.png, semantic files (with
/// objects), scene.json; assembled in a temporary folder beside `out` and
/// renamed over it. Returns how many triangles got an object label.
fn write_scene_folder(
    out: &Path,
    p: &BuildParams,
    mesh: &Mesh,
    inputs: &[PathBuf],
    objects: Option<&[crate::semantics::ObjectBox]>,
    setups: usize,
    offset: [f64; 3],
) -> Result<Option<usize>, BuildError> {
    // Everything is written into a temporary folder beside `out`, then renamed.
    let parent = scene::output::folder_of(out);
    std::fs::create_dir_all(parent).map_err(|e| BuildError::Write {
        path: parent.to_path_buf(),
        message: e.to_string(),
    })?;
    let tmp = tempfile::Builder::new()
        .prefix(".scan2scene-build-")
        .tempdir_in(parent)
        .map_err(|e| BuildError::Write {
            path: out.to_path_buf(),
            message: e.to_string(),
        })?;
    let werr = |path: &Path, message: String| BuildError::Write {
        path: path.to_path_buf(),
        message,
    };
    let glb = tmp.path().join(format!("{}.glb", p.name));
    scene::glb::write_glb(&glb, mesh).map_err(|m| werr(&glb, m))?;
    // preview.png: top-down, ceiling cut at 1.8 m above the floor, 2 cm pixels.
    if let Some(img) = crate::preview::render_top(mesh, 0.02, 2048, 1.8) {
        let pv = tmp.path().join("preview.png");
        let mut png = std::io::Cursor::new(Vec::new());
        img.write_to(&mut png, image::ImageFormat::Png)
            .map_err(|e| werr(&pv, e.to_string()))?;
        scene::output::write_atomic(&pv, png.get_ref()).map_err(|e| werr(&pv, e.to_string()))?;
    }
    let mut labelled_triangles = None;
    let mut semantic_json = serde_json::Value::Null;
    if let (Some(objs), Some(path)) = (objects, &p.objects) {
        let labels = crate::semantics::label_triangles(mesh, objs, 0.03);
        let (sem, txt) = crate::semantics::semantic(mesh, objs, &labels);
        let n = labels.iter().filter(|l| l.is_some()).count();
        labelled_triangles = Some(n);
        let g = tmp.path().join(format!("{}.semantic.glb", p.name));
        scene::glb::write_glb(&g, &sem).map_err(|m| werr(&g, m))?;
        let t = tmp.path().join(format!("{}.semantic.txt", p.name));
        scene::output::write_atomic(&t, txt.as_bytes()).map_err(|e| werr(&t, e.to_string()))?;
        let o = tmp.path().join("objects.json");
        std::fs::copy(path, &o).map_err(|e| werr(&o, e.to_string()))?;
        semantic_json = json!({
            "glb": format!("{}.semantic.glb", p.name),
            "txt": format!("{}.semantic.txt", p.name),
            "objects": objs.len(),
            "labelled_triangles": n,
        });
    }
    let mut inputs_json = Vec::new();
    for i in inputs {
        inputs_json.push(json!({"path": i.display().to_string(), "hash": file_hash(i)?}));
    }
    let scene_json = json!({
        "tool": format!("scan2scene {}", env!("CARGO_PKG_VERSION")),
        "name": p.name,
        "inputs": inputs_json,
        "parameters": p,
        "glb": format!("{}.glb", p.name),
        "frame": {"up": [0, 1, 0], "front": [0, 0, -1], "units": "metres"},
        "habitat_stage": {"up": [0, 1, 0], "front": [0, 0, -1]},
        "offset_scene": scan_to_scene(offset),
        "offset_file": offset,
        "transform_file_to_scene": scene::SCAN_TO_SCENE,
        "setups": setups,
        "vertices": mesh.positions.len(),
        "triangles": mesh.triangles.len(),
        "semantic": semantic_json,
    });
    let sj = tmp.path().join("scene.json");
    scene::output::write_json(&sj, &scene_json).map_err(|e| werr(&sj, e.to_string()))?;
    if out.exists() {
        std::fs::remove_dir_all(out).map_err(|e| werr(out, e.to_string()))?;
    }
    let kept = tmp.keep();
    std::fs::rename(&kept, out).map_err(|e| werr(out, e.to_string()))?;
    Ok(labelled_triangles)
}

/// The mesh path: a textured export (RealityCapture-style OBJ+MTL, PLY or
/// glTF) re-oriented to Y-up, simplified per material with the borders
/// between materials locked (so textures keep their seams), written as the
/// same scene folder.
fn build_from_mesh(
    input: &Path,
    out: &Path,
    p: &BuildParams,
    objects: Option<&[crate::semantics::ObjectBox]>,
) -> Result<BuildReport, BuildError> {
    let t0 = Instant::now();
    let (m, warnings) = ingest::read_mesh(input)?;
    for w in &warnings {
        tracing::warn!("{w}");
    }
    if m.triangles.is_empty() {
        return Err(BuildError::Input(format!(
            "{}: the mesh has no triangles",
            input.display()
        )));
    }
    let up = p.mesh_up.or(m.up).unwrap_or(UpAxis::Z);
    let to_scene = |v: [f32; 3]| match up {
        UpAxis::Y => v,
        UpAxis::Z => scan_to_scene(v.map(|x| x as f64)).map(|x| x as f32),
    };
    let n_materials = m.materials.len().max(1);
    let n_tris = m.triangles.len();
    let mut kept: Vec<(u32, [u32; 3])> = Vec::new();
    let mut error = 0f32;
    for mat in 0..n_materials as u32 {
        let idx: Vec<u32> = m
            .triangles
            .iter()
            .enumerate()
            .filter(|(t, _)| m.triangle_material.get(*t).copied().unwrap_or(0) == mat)
            .flat_map(|(_, tri)| *tri)
            .collect();
        if idx.is_empty() {
            continue;
        }
        let budget = ((p.simplify.max_triangles as f64 * (idx.len() / 3) as f64 / n_tris as f64)
            .ceil() as usize)
            .max(1)
            * 3;
        let (out_idx, e) = crate::simplify::simplify_indices(
            &m.positions,
            &idx,
            budget,
            p.simplify.max_error,
            true,
        );
        error = error.max(e);
        kept.extend(out_idx.chunks_exact(3).map(|t| (mat, [t[0], t[1], t[2]])));
    }
    let flat: Vec<u32> = kept.iter().flat_map(|(_, t)| *t).collect();
    let (remap, n) = crate::simplify::compact(&flat, m.positions.len());
    let carry = |a| crate::simplify::remap_attribute(a, &remap, n);
    let mesh = Mesh {
        positions: carry(&m.positions).into_iter().map(to_scene).collect(),
        normals: carry(&m.normals).into_iter().map(to_scene).collect(),
        uvs: crate::simplify::remap_attribute(&m.uvs, &remap, n),
        colors: crate::simplify::remap_attribute(&m.colors, &remap, n),
        triangles: kept
            .iter()
            .map(|(_, t)| t.map(|i| remap[i as usize]))
            .collect(),
        triangle_material: kept.iter().map(|(mat, _)| *mat).collect(),
        materials: m.materials.clone(),
        offset: match up {
            UpAxis::Y => m.offset,
            UpAxis::Z => scan_to_scene(m.offset),
        },
        up: Some(UpAxis::Y),
    };
    let labelled_triangles =
        write_scene_folder(out, p, &mesh, &[input.to_path_buf()], objects, 0, m.offset)?;
    Ok(BuildReport {
        setups: 0,
        points_in: 0,
        after_voxel: 0,
        carved: 0,
        outliers: 0,
        tsdf_grid_points: 0,
        extracted_triangles: n_tris,
        simplify_error: error,
        labelled_triangles,
        vertices: mesh.positions.len(),
        triangles: mesh.triangles.len(),
        offset_file: m.offset,
        timings: vec![("mesh".into(), t0.elapsed().as_secs_f64())],
    })
}
