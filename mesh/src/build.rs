//! `scan2scene build`: scans → per-setup voxel clouds (min range, crop) →
//! levelling → free-space carving of moving things → (optional statistical
//! outliers) → TSDF fusion along each setup's rays → marching tetrahedra →
//! quadric simplification → mesh clean-up and hole filling → UV atlas and
//! baked texture pages → a Y-up glb scene folder. A single mesh export takes
//! the mesh path instead (`build_from_mesh`).
//!
//! With `objects`, faces are labelled and HM3D semantic files written.

use crate::carve::{carve, CarveParams, SetupCloud};
use crate::tsdf::{Tsdf, TsdfParams};
use crate::voxel::VoxelGrid;
use ingest::{all_setups, for_each_setup_parallel, ReadOptions, ScanSet};
use scene::folder::{SceneManifest, SemanticFiles, MANIFEST};
use scene::hash::Fnv1a64;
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
    pub cleanup: crate::cleanup::CleanupParams,
    /// Flat caps over the unseen floor disc under each scanner.
    pub tripod_caps: crate::tripod::CapParams,
    /// UV atlas and baked texture pages; `None`: vertex colours only.
    pub texture: Option<crate::texture::TextureParams>,
    /// Points nearer than this to their own scanner (metres) are dropped:
    /// the tripod, the operator, spikes at the origin.
    pub min_range: f64,
    /// Keep only points inside this box (file coordinates, Z-up:
    /// min x, y, z, max x, y, z).
    pub crop: Option<[f64; 6]>,
    /// Level the scans when the estimated floor tilt is at least this many
    /// degrees (`Some(0.0)`: always; `None`: never).
    pub level_min_tilt_deg: Option<f64>,
    /// Rebuild even when the scene folder is up to date.
    #[serde(skip)]
    pub force: bool,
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
            cleanup: Default::default(),
            tripod_caps: Default::default(),
            texture: Some(Default::default()),
            min_range: 0.3,
            crop: None,
            level_min_tilt_deg: Some(0.2),
            force: false,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct BuildReport {
    pub setups: usize,
    pub points_in: u64,
    /// Dropped for lying within `min_range` of their scanner.
    pub near_scanner: u64,
    /// Dropped by the crop box.
    pub cropped: u64,
    pub levelling: Option<crate::level::Levelling>,
    pub levelled: bool,
    pub after_voxel: u64,
    pub carved: u64,
    pub outliers: u64,
    pub tsdf_grid_points: usize,
    pub extracted_triangles: usize,
    /// Largest deviation simplification introduced (metres).
    pub simplify_error: f32,
    pub cleanup: crate::cleanup::CleanupReport,
    #[serde(default)]
    pub tripod_caps: crate::tripod::CapReport,
    pub texture: Option<crate::texture::TextureReport>,
    pub labelled_triangles: Option<usize>,
    pub vertices: usize,
    pub triangles: usize,
    pub offset_file: [f64; 3],
    /// Seconds per stage (timings.json; kept out of scene.json so reruns
    /// give the same bytes).
    pub timings: Vec<(String, f64)>,
    /// The scene folder was current: nothing was rebuilt.
    #[serde(default)]
    pub up_to_date: bool,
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
    let mut h = Fnv1a64::default();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f
            .read(&mut buf)
            .map_err(|e| BuildError::Input(format!("{}: {e}", path.display())))?;
        if n == 0 {
            break;
        }
        h.bytes(&buf[..n]);
    }
    Ok(format!("fnv1a64:{}", h.hex()))
}

/// What a build depends on: the tool version, every input's content (and
/// the objects file's), and the parameters.
struct BuildKey {
    key: String,
    inputs: Vec<serde_json::Value>,
}

fn build_key(inputs: &[PathBuf], p: &BuildParams) -> Result<BuildKey, BuildError> {
    let mut listed = Vec::new();
    for i in inputs {
        listed.push(json!({"path": i.display().to_string(), "hash": file_hash(i)?}));
    }
    let objects = match &p.objects {
        Some(o) => Some(file_hash(o)?),
        None => None,
    };
    let all = json!({
        "tool": env!("CARGO_PKG_VERSION"),
        "inputs": listed.iter().map(|v| &v["hash"]).collect::<Vec<_>>(),
        "objects": objects,
        "parameters": p,
    });
    let bytes = serde_json::to_vec(&all).expect("plain data");
    Ok(BuildKey {
        key: format!("fnv1a64:{}", Fnv1a64::default().bytes(&bytes).hex()),
        inputs: listed,
    })
}

/// Whether `out` already holds what this build would write: scene.json with
/// the same build key, and every output it lists with the hash it lists.
/// Then its recorded counts are the report.
fn up_to_date(out: &Path, key: &str) -> Option<BuildReport> {
    let sj = SceneManifest::read(&out.join(MANIFEST)).ok()?;
    if sj.build_key != key {
        return None;
    }
    for (name, hash) in &sj.outputs {
        if &file_hash(&out.join(name)).ok()? != hash {
            return None;
        }
    }
    let mut counts = sj.stages;
    counts["timings"] = json!([]);
    serde_json::from_value(counts).ok()
}

/// Stage-by-stage progress for a user interface; every method defaults to
/// nothing.
pub trait Progress: Sync {
    /// A stage starts; `total` is its amount of work (0: unknown).
    fn begin(&self, _stage: &str, _total: u64) {}
    fn advance(&self, _amount: u64) {}
    fn end(&self, _stage: &str, _seconds: f64) {}
}

/// No progress shown.
pub struct Quiet;
impl Progress for Quiet {}

/// Times stages and tells `progress` when each begins and ends.
struct Stages<'a> {
    progress: &'a dyn Progress,
    current: Option<(String, Instant)>,
    timings: Vec<(String, f64)>,
}

impl<'a> Stages<'a> {
    fn new(progress: &'a dyn Progress) -> Self {
        Self {
            progress,
            current: None,
            timings: Vec::new(),
        }
    }

    fn begin(&mut self, stage: &str, total: u64) {
        self.finish();
        self.progress.begin(stage, total);
        self.current = Some((stage.to_string(), Instant::now()));
    }

    fn finish(&mut self) {
        if let Some((stage, t)) = self.current.take() {
            let s = t.elapsed().as_secs_f64();
            self.progress.end(&stage, s);
            self.timings.push((stage, s));
        }
    }
}

pub fn build(inputs: &[PathBuf], out: &Path, p: &BuildParams) -> Result<BuildReport, BuildError> {
    build_with_progress(inputs, out, p, &Quiet)
}

pub fn build_with_progress(
    inputs: &[PathBuf],
    out: &Path,
    p: &BuildParams,
    progress: &dyn Progress,
) -> Result<BuildReport, BuildError> {
    let mut stages = Stages::new(progress);
    // A bad objects file fails before any heavy work.
    let objects = match &p.objects {
        Some(path) => {
            let objects =
                scene::objects::read(path).map_err(|e| BuildError::Input(e.to_string()))?;
            Some(
                scene::objects::boxes(&objects)
                    .map_err(|e| BuildError::Input(format!("{}: {e}", path.display())))?,
            )
        }
        None => None,
    };
    // Every input is hashed once, here: for the up-to-date check and scene.json.
    let key = build_key(inputs, p)?;
    if !p.force {
        if let Some(mut r) = up_to_date(out, &key.key) {
            tracing::info!("{}: up to date", out.display());
            r.up_to_date = true;
            return Ok(r);
        }
    }
    if let [single] = inputs {
        let src = ingest::Source::file(single);
        let is_mesh = match ingest::Format::detect(&src)? {
            ingest::Format::Obj | ingest::Format::Gltf | ingest::Format::Glb => true,
            ingest::Format::Ply => ingest::ply::is_mesh(&src)?,
            _ => false,
        };
        if is_mesh {
            return build_from_mesh(single, out, p, objects.as_deref(), &key);
        }
    }
    let opts = ReadOptions::default();
    let set = ScanSet::open(inputs, &opts)?;
    let offset = set.offset;
    let refs = all_setups(&set.files);
    if refs.is_empty() {
        let names: Vec<String> = inputs.iter().map(|p| p.display().to_string()).collect();
        return Err(BuildError::Input(format!(
            "{}: no scan setups (no point cloud) in the input{}",
            names.join(", "),
            if names.len() == 1 { "" } else { "s" }
        )));
    }
    let records: u64 = set
        .files
        .iter()
        .flat_map(|f| f.setups.iter().filter_map(|s| s.records))
        .sum();
    stages.begin("read+voxel", records);
    // Per setup, a voxel cloud relative to the offset (file axes, Z-up).
    let clouds: Vec<(SetupPoints, [u64; 3])> =
        for_each_setup_parallel(&set.files, &refs, |f, r| {
            let mut grid = VoxelGrid::centred(p.voxel);
            let (mut n, mut near, mut cropped) = (0u64, 0u64, 0u64);
            let o = f.setups[r.setup].pose.translation();
            let min_r2 = p.min_range * p.min_range;
            f.read_setup(r.setup, r.id, &opts, &mut |c: &PointChunk| {
                n += c.len() as u64;
                progress.advance(c.len() as u64);
                for i in 0..c.len() {
                    let q = c.positions[i];
                    let d2 = (q[0] - o[0]).powi(2) + (q[1] - o[1]).powi(2) + (q[2] - o[2]).powi(2);
                    if d2 < min_r2 {
                        near += 1;
                        continue;
                    }
                    if let Some(b) = &p.crop {
                        if (0..3).any(|k| q[k] < b[k] || q[k] > b[k + 3]) {
                            cropped += 1;
                            continue;
                        }
                    }
                    grid.add(
                        [q[0] - offset[0], q[1] - offset[1], q[2] - offset[2]],
                        0.0,
                        c.color.get(i).copied().unwrap_or([180; 3]),
                        r.id,
                    );
                }
                Ok(())
            })?;
            let cents = grid.centroids();
            Ok((
                SetupPoints {
                    origin: [o[0] - offset[0], o[1] - offset[1], o[2] - offset[2]],
                    points: cents.iter().map(|c| c.0.map(|v| v as f32)).collect(),
                    colors: cents.iter().map(|c| c.2).collect(),
                },
                [n, near, cropped],
            ))
        })
        .into_iter()
        .collect::<ingest::Result<_>>()?;
    let total = |k: usize| clouds.iter().map(|c| c.1[k]).sum::<u64>();
    let (points_in, near_scanner, cropped) = (total(0), total(1), total(2));
    let mut clouds: Vec<SetupPoints> = clouds.into_iter().map(|c| c.0).collect();
    let after_voxel: u64 = clouds.iter().map(|c| c.points.len() as u64).sum();
    if after_voxel < 100 {
        return Err(BuildError::Input(format!(
            "{} points after down-sampling{}: too few to build a surface",
            after_voxel,
            if p.crop.is_some() {
                " and cropping"
            } else {
                ""
            }
        )));
    }

    // Levelling: estimated on every 4th point of every setup.
    let mut levelling = None;
    let mut levelled = false;
    if let Some(min_tilt) = p.level_min_tilt_deg {
        stages.begin("level", 0);
        let sample: Vec<[f32; 3]> = clouds
            .iter()
            .flat_map(|c| c.points.iter().step_by(4).copied())
            .collect();
        levelling = crate::level::estimate(&sample, 0.08);
        if let Some(l) = &levelling {
            if l.tilt_deg >= min_tilt {
                levelled = true;
                for c in clouds.iter_mut() {
                    c.origin = l.apply(c.origin);
                    for q in c.points.iter_mut() {
                        *q = l.apply_f32(*q);
                    }
                }
            }
        }
    }

    let mut carved = 0u64;
    if let (Some(bin), true) = (p.carve_bin_deg, clouds.len() > 1) {
        stages.begin("carve", 0);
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
    }

    // Statistical outliers per setup (Open3D's definition), when asked for.
    let mut outliers = 0u64;
    if let Some((k, ratio)) = p.outliers {
        stages.begin("outliers", clouds.len() as u64);
        for c in clouds.iter_mut() {
            if c.points.len() <= k {
                continue;
            }
            let keep = crate::clean::statistical_outliers(&c.points, k, ratio, p.voxel as f32);
            outliers += keep.iter().filter(|&&x| !x).count() as u64;
            c.points = crate::clean::apply(&c.points, &keep);
            c.colors = crate::clean::apply(&c.colors, &keep);
        }
    }
    let mut tsdf = Tsdf::new(TsdfParams {
        voxel: p.tsdf_voxel,
        truncation: p.truncation,
        min_weight: p.min_weight,
    });
    stages.begin("tsdf", clouds.iter().map(|c| c.points.len() as u64).sum());
    for c in &clouds {
        tsdf.integrate(c.origin, &c.points, &c.colors);
        progress.advance(c.points.len() as u64);
    }
    stages.begin("extract", 0);
    let extracted = tsdf.extract().map_err(BuildError::Input)?;
    if extracted.triangles.is_empty() {
        return Err(BuildError::Input(
            "no surface could be extracted (too few overlapping observations)".into(),
        ));
    }
    stages.begin("simplify", 0);
    let (mut surface, simplify_error) = crate::simplify::simplify(&extracted, &p.simplify);
    stages.begin("cleanup", 0);
    let cleanup = crate::cleanup::clean_mesh(&mut surface, &p.cleanup);
    stages.begin("tripod caps", clouds.len() as u64);
    let origins: Vec<[f32; 3]> = clouds.iter().map(|c| c.origin.map(|v| v as f32)).collect();
    let tripod_caps = crate::tripod::cap_blind_discs(&mut surface, &origins, &p.tripod_caps);
    let to_scene = |q: &[f32; 3]| scan_to_scene(q.map(|v| v as f64)).map(|v| v as f32);
    let coloured = Mesh {
        positions: surface.positions.iter().map(to_scene).collect(),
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
    let mut texture_report = None;
    let mesh = match &p.texture {
        None => coloured.clone(),
        Some(tp) => {
            stages.begin("texture", 0);
            let mut samples = crate::texture::ColourSamples::default();
            for (i, c) in clouds.iter().enumerate() {
                samples.origins.push(c.origin.map(|v| v as f32));
                samples.points.extend_from_slice(&c.points);
                samples.colors.extend_from_slice(&c.colors);
                samples
                    .setup
                    .extend(std::iter::repeat_n(i as u16, c.points.len()));
            }
            drop(clouds);
            let (t, r) = crate::texture::texture(&surface, &samples, tp);
            texture_report = Some(r);
            Mesh {
                positions: t.positions.iter().map(to_scene).collect(),
                uvs: t.uvs,
                triangles: t.triangles,
                triangle_material: t.triangle_page,
                materials: t
                    .pages
                    .into_iter()
                    .enumerate()
                    .map(|(i, page)| Material {
                        name: format!("scan_page_{i}"),
                        base_color: [1.0; 4],
                        texture: Some(scene::Texture {
                            source: format!("baked page {i}"),
                            image: image::DynamicImage::ImageRgb8(page).to_rgba8(),
                            jpeg_quality: tp.jpeg_quality,
                        }),
                    })
                    .collect(),
                offset: scan_to_scene(offset),
                up: Some(UpAxis::Y),
                ..Default::default()
            }
        }
    };
    let mut report = BuildReport {
        setups: refs.len(),
        points_in,
        near_scanner,
        cropped,
        levelling,
        levelled,
        after_voxel,
        carved,
        outliers,
        tsdf_grid_points: tsdf.len(),
        extracted_triangles: extracted.triangles.len(),
        simplify_error,
        cleanup,
        tripod_caps,
        texture: texture_report,
        labelled_triangles: None,
        vertices: mesh.positions.len(),
        triangles: mesh.triangles.len(),
        offset_file: offset,
        timings: stages.timings.clone(),
        up_to_date: false,
    };
    stages.begin("write", 0);
    report.labelled_triangles = write_scene_folder(
        out,
        p,
        &FolderContents {
            mesh: &mesh,
            preview: &coloured,
            objects: objects.as_deref(),
            report: &report,
            key: &key,
        },
    )?;
    stages.finish();
    report.timings = stages.timings;
    Ok(report)
}

/// What goes into a scene folder besides the parameters.
struct FolderContents<'a> {
    mesh: &'a Mesh,
    /// A vertex-coloured version of `mesh` for preview.png.
    preview: &'a Mesh,
    objects: Option<&'a [scene::objects::ObjectBox]>,
    /// Counts go into scene.json, timings into timings.json.
    report: &'a BuildReport,
    key: &'a BuildKey,
}

/// `scan2scene semantic SCENE`: the HM3D semantic files rewritten from the
/// folder's objects.json (after proposals or edits) on the mesh as built,
/// without rebuilding it; scene.json's `semantic` entry and the hashes of
/// what changed follow, so the folder stays current for the next `build`.
/// Faces are labelled as `build` labels them (`write_semantic_files`).
pub fn rewrite_semantics(scene_dir: &Path) -> Result<SemanticFiles, BuildError> {
    let werr = |path: &Path, message: String| BuildError::Write {
        path: path.to_path_buf(),
        message,
    };
    let manifest_path = scene_dir.join(MANIFEST);
    if !manifest_path.is_file() {
        return Err(BuildError::Input(format!(
            "{}: no scene.json: not a folder `scan2scene build` wrote",
            scene_dir.display()
        )));
    }
    let mut manifest =
        SceneManifest::read(&manifest_path).map_err(|e| BuildError::Input(e.to_string()))?;
    let glb_name = manifest.glb.clone().expect("checked by read");
    let objects_path = scene_dir.join(scene::folder::OBJECTS);
    if !objects_path.is_file() {
        return Err(BuildError::Input(format!(
            "{}: no objects: `mklandmarks object propose` or `object add` makes them",
            objects_path.display()
        )));
    }
    let objects = scene::objects::read(&objects_path)
        .map_err(|e| BuildError::Input(format!("{}: {}", e.path.display(), e.message)))?;
    let boxes = scene::objects::boxes(&objects)
        .map_err(|m| BuildError::Input(format!("{}: {m}", objects_path.display())))?;
    let mesh_path = scene_dir.join(&glb_name);
    let (mesh, _) = ingest::read_mesh(&mesh_path)
        .map_err(|e| BuildError::Input(format!("{}: {e}", mesh_path.display())))?;
    let name = glb_name.strip_suffix(".glb").unwrap_or(&glb_name);
    let files = write_semantic_files(scene_dir, name, &mesh, &boxes)?;
    let before = (manifest.outputs.clone(), manifest.semantic.clone());
    for n in [&files.glb, &files.txt] {
        manifest
            .outputs
            .insert(n.clone(), file_hash(&scene_dir.join(n))?);
    }
    // An objects.json the build copied in is now the edited one.
    if manifest.outputs.contains_key(scene::folder::OBJECTS) {
        manifest.outputs.insert(
            scene::folder::OBJECTS.to_string(),
            file_hash(&objects_path)?,
        );
    }
    if let Some(c) = manifest.stages.as_object_mut() {
        c.insert("labelled_triangles".into(), json!(files.labelled_triangles));
    }
    manifest.semantic = Some(files.clone());
    // Written only when something changed: serde_json's float parsing is
    // not exact in the last digit, so a read-and-write round trip would
    // change unrelated bytes of an unchanged folder.
    if (manifest.outputs.clone(), manifest.semantic.clone()) != before {
        scene::output::write_json(&manifest_path, &manifest.to_value())
            .map_err(|e| werr(&manifest_path, e.to_string()))?;
    }
    Ok(files)
}

/// `<name>.semantic.glb` and `<name>.semantic.txt` in `dir`: faces labelled
/// by the simulator's rule (`label_triangles`, 3 cm margin), every object
/// included. What `build` writes and `semantic` rewrites.
fn write_semantic_files(
    dir: &Path,
    name: &str,
    mesh: &Mesh,
    objects: &[scene::objects::ObjectBox],
) -> Result<SemanticFiles, BuildError> {
    let werr = |path: &Path, message: String| BuildError::Write {
        path: path.to_path_buf(),
        message,
    };
    let labels = scene::objects::label_triangles(mesh, objects, 0.03);
    let (sem, txt) = crate::semantics::semantic(mesh, objects, &labels);
    let files = SemanticFiles {
        glb: format!("{name}.semantic.glb"),
        txt: format!("{name}.semantic.txt"),
        objects: objects.len(),
        labelled_triangles: labels.iter().filter(|l| l.is_some()).count(),
    };
    let g = dir.join(&files.glb);
    scene::glb::write_glb(&g, &sem).map_err(|m| werr(&g, m))?;
    let t = dir.join(&files.txt);
    scene::output::write_atomic(&t, txt.as_bytes()).map_err(|e| werr(&t, e.to_string()))?;
    Ok(files)
}

/// What a person made in a scene folder, which a rebuild over it must not
/// delete: the landmarks (hand edits live there) and an objects.json that
/// the previous build did not write (proposals and their labels). Copied
/// into the new folder, outside its `outputs`.
pub const ANNOTATION_FILES: [&str; 2] = ["landmarks.json", "objects.json"];

fn carry_annotations(out: &Path, tmp: &Path) -> Result<(), (PathBuf, String)> {
    let written_before: Vec<String> = SceneManifest::read(&out.join(MANIFEST))
        .map(|m| m.outputs.into_keys().collect())
        .unwrap_or_default();
    for name in ANNOTATION_FILES {
        let (from, to) = (out.join(name), tmp.join(name));
        if from.is_file() && !to.exists() && !written_before.iter().any(|w| w == name) {
            std::fs::copy(&from, &to)
                .map_err(|e| (from.clone(), format!("cannot keep it: {e}")))?;
        }
    }
    Ok(())
}

/// The scene folder: `<name>.glb`, preview.png, semantic files (with
/// objects), scene.json; assembled in a temporary folder beside `out` and
/// renamed over it. Returns how many triangles got an object label.
fn write_scene_folder(
    out: &Path,
    p: &BuildParams,
    folder: &FolderContents,
) -> Result<Option<usize>, BuildError> {
    let FolderContents {
        mesh,
        preview,
        objects,
        report,
        ..
    } = *folder;
    let offset = report.offset_file;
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
    if let Some(img) = crate::preview::render_top(preview, 0.02, 2048, 1.8) {
        let pv = tmp.path().join("preview.png");
        let mut png = std::io::Cursor::new(Vec::new());
        img.write_to(&mut png, image::ImageFormat::Png)
            .map_err(|e| werr(&pv, e.to_string()))?;
        scene::output::write_atomic(&pv, png.get_ref()).map_err(|e| werr(&pv, e.to_string()))?;
    }
    let mut labelled_triangles = None;
    let mut semantic = None;
    if let (Some(objs), Some(path)) = (objects, &p.objects) {
        let files = write_semantic_files(tmp.path(), &p.name, mesh, objs)?;
        labelled_triangles = Some(files.labelled_triangles);
        let o = tmp.path().join("objects.json");
        std::fs::copy(path, &o).map_err(|e| werr(&o, e.to_string()))?;
        semantic = Some(files);
    }
    // Hashes of what was written, so a rerun can tell the folder is intact.
    let mut outputs = std::collections::BTreeMap::new();
    let mut names: Vec<String> = std::fs::read_dir(tmp.path())
        .map_err(|e| werr(tmp.path(), e.to_string()))?
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect();
    names.sort();
    for n in names {
        outputs.insert(n.clone(), file_hash(&tmp.path().join(&n))?);
    }
    let mut counts = serde_json::to_value(report).expect("plain data");
    counts.as_object_mut().expect("an object").remove("timings");
    counts["labelled_triangles"] = json!(labelled_triangles);
    let levelling = report.levelling.filter(|_| report.levelled);
    let manifest = SceneManifest {
        tool: format!("scan2scene {}", env!("CARGO_PKG_VERSION")),
        name: p.name.clone(),
        build_key: folder.key.key.clone(),
        inputs: serde_json::to_value(&folder.key.inputs).expect("plain data"),
        parameters: serde_json::to_value(p).expect("plain data"),
        glb: Some(format!("{}.glb", p.name)),
        frame: json!({"up": [0, 1, 0], "front": [0, 0, -1], "units": "metres"}),
        habitat_stage: json!({"up": [0, 1, 0], "front": [0, 0, -1]}),
        offset_scene: scan_to_scene(offset),
        offset_file: offset,
        // scene = transform_file_to_scene · levelling_rotation · (file − offset_file)
        levelling_rotation: levelling.map(|l| l.rotation).unwrap_or([
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
        ]),
        transform_file_to_scene: scene::SCAN_TO_SCENE,
        setups: report.setups,
        vertices: mesh.positions.len(),
        triangles: mesh.triangles.len(),
        semantic,
        stages: counts,
        outputs,
    };
    // Timings change from run to run: their own file, outside the
    // byte-identical set (and outside `outputs`).
    let tj = tmp.path().join("timings.json");
    scene::output::write_json(&tj, &json!({"seconds": report.timings}))
        .map_err(|e| werr(&tj, e.to_string()))?;
    let sj = tmp.path().join(MANIFEST);
    scene::output::write_json(&sj, &manifest.to_value()).map_err(|e| werr(&sj, e.to_string()))?;
    carry_annotations(out, tmp.path()).map_err(|(path, m)| werr(&path, m))?;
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
    objects: Option<&[scene::objects::ObjectBox]>,
    key: &BuildKey,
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
    let mut report = BuildReport {
        setups: 0,
        points_in: 0,
        near_scanner: 0,
        cropped: 0,
        levelling: None,
        levelled: false,
        after_voxel: 0,
        carved: 0,
        outliers: 0,
        tsdf_grid_points: 0,
        extracted_triangles: n_tris,
        simplify_error: error,
        cleanup: Default::default(),
        tripod_caps: Default::default(),
        texture: None,
        labelled_triangles: None,
        vertices: mesh.positions.len(),
        triangles: mesh.triangles.len(),
        offset_file: m.offset,
        timings: vec![("mesh".into(), t0.elapsed().as_secs_f64())],
        up_to_date: false,
    };
    report.labelled_triangles = write_scene_folder(
        out,
        p,
        &FolderContents {
            mesh: &mesh,
            preview: &mesh,
            objects,
            report: &report,
            key,
        },
    )?;
    Ok(report)
}
