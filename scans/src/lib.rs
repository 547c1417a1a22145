//! Virtual buildings and a virtual terrestrial laser scanner with ground
//! truth: what an RTC360 + Cyclone REGISTER 360 export of a known building
//! would contain, for every later stage to be measured against.

pub mod building;
pub mod export;
pub mod furniture;
pub mod geometry;
pub mod scanner;
pub mod truth;

use serde_json::json;
use std::path::{Path, PathBuf};

/// What to generate.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Config {
    pub seed: u64,
    pub rooms: usize,
    /// Default: one per room.
    pub setups: Option<usize>,
    /// Point spacing at 10 m in millimetres (RTC360: 3, 6, 12).
    pub resolution_mm: f64,
    pub people: usize,
    pub ptx: bool,
    /// Truth points per m² (1 per cm² = 10 000).
    pub truth_density: f64,
}

impl Config {
    /// The embedded sample the README's main command runs on.
    pub fn sample() -> Self {
        Config {
            seed: 7,
            rooms: 6,
            setups: None,
            resolution_mm: 40.0,
            people: 2,
            ptx: true,
            truth_density: 2_500.0,
        }
    }
    /// A much smaller one for tests.
    pub fn tiny() -> Self {
        Config {
            seed: 3,
            rooms: 4,
            setups: None,
            resolution_mm: 250.0,
            people: 1,
            ptx: true,
            truth_density: 50.0,
        }
    }
}

#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    pub out: PathBuf,
    pub rooms: usize,
    pub objects: usize,
    pub setups: usize,
    pub records: u64,
    pub valid: u64,
    pub people_points: u64,
    pub visible_points: usize,
    pub triangles: usize,
}

fn write_json(path: &Path, v: &serde_json::Value) -> Result<(), String> {
    scene::output::write_json(path, v).map_err(|e| format!("{}: {e}", path.display()))
}

/// The truth of a building without scanning it: its mesh (scene frame),
/// `objects.json` and `rooms.json` values, as `run` writes them.
pub struct TruthScene {
    pub mesh: scene::Mesh,
    pub objects: serde_json::Value,
    pub rooms: serde_json::Value,
}

pub fn truth_scene(seed: u64, rooms: usize) -> TruthScene {
    let mut b = building::generate(seed, rooms);
    let objects = furniture::furnish(seed, &mut b);
    let scene = scanner::Scene::new(b.geometry.clone());
    TruthScene {
        mesh: truth::truth_mesh(&scene),
        objects: truth::objects_json(&objects),
        rooms: truth::rooms_json(&b),
    }
}

/// Each room of building `seed` as its type and its objects' categories,
/// without the geometry (fast: for statistics over many buildings).
pub fn truth_plan(seed: u64, rooms: usize) -> Vec<(String, Vec<String>)> {
    let mut b = building::generate(seed, rooms);
    let objects = furniture::furnish(seed, &mut b);
    let mut out: Vec<(String, Vec<String>)> = b
        .rooms
        .iter()
        .map(|r| (r.kind.to_string(), Vec::new()))
        .collect();
    for o in &objects {
        out[o.room].1.push(o.category.to_string());
    }
    out
}

/// Generate the building, scan it, and write `scans.e57`, `scans.ptx` and
/// `truth/` under `out`. `progress` gets the columns scanned (of `total`,
/// told once through `start`).
pub fn run(
    cfg: &Config,
    out: &Path,
    start: &dyn Fn(u64),
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Summary, String> {
    if !(4..=12).contains(&cfg.rooms) {
        return Err(format!("--rooms must be 4–12, got {}", cfg.rooms));
    }
    if !(cfg.resolution_mm.is_finite() && cfg.resolution_mm >= 1.0) {
        return Err(format!(
            "--resolution must be at least 1 mm, got {}",
            cfg.resolution_mm
        ));
    }
    std::fs::create_dir_all(out.join("truth")).map_err(|e| format!("{}: {e}", out.display()))?;
    let mut b = building::generate(cfg.seed, cfg.rooms);
    let objects = furniture::furnish(cfg.seed, &mut b);
    let setups = scanner::place_setups(cfg.seed, &b, &objects, cfg.setups, cfg.people);
    if setups.is_empty() {
        return Err("no setup could be placed".into());
    }
    let grid = scanner::Grid::from_resolution_mm(cfg.resolution_mm);
    start(grid.columns as u64 * setups.len() as u64);
    let scene = scanner::Scene::new(b.geometry.clone());
    let ptx = cfg.ptx.then(|| out.join("scans.ptx"));
    let per_setup = export::write_scans(
        &scene,
        &setups,
        grid,
        cfg.seed,
        &out.join("scans.e57"),
        ptx.as_deref(),
        progress,
    )?;

    let t = out.join("truth");
    scene::glb::write_glb(&t.join("mesh.glb"), &truth::truth_mesh(&scene))?;
    write_json(&t.join("objects.json"), &truth::objects_json(&objects))?;
    write_json(&t.join("rooms.json"), &truth::rooms_json(&b))?;
    let visible = truth::visible_points(&scene, &objects, &setups, cfg.truth_density, cfg.seed);
    truth::write_visible(&t.join("visible.ply"), &visible)?;
    let setups_json: Vec<_> = setups
        .iter()
        .zip(&per_setup)
        .map(|(s, st)| {
            json!({
                "name": s.name,
                "room": s.room,
                "position_file": s.position,
                "position_scene": scene::scan_to_scene(s.position),
                "rotation_wxyz": s.rotation_wxyz(),
                "translation": s.position,
                "rows": grid.rows,
                "columns": grid.columns,
                "records": st.records,
                "points": st.valid,
                "no_return": st.no_return,
                "flagged_invalid": st.flagged_invalid,
                "mixed_pixels": st.mixed,
                "people": s.people,
                "people_points": st.people_points,
                "people_runs": st.people_runs,
            })
        })
        .collect();
    write_json(
        &t.join("truth.json"),
        &json!({
            "generator": format!("virtualscan {}", env!("CARGO_PKG_VERSION")),
            "seed": cfg.seed,
            "parameters": cfg,
            "scan_frame": "scans.e57 / scans.ptx: Z-up, metres; points in scan coordinates, poses scan → file",
            "truth_frame": "truth/*: scene frame, Y-up = scan_to_scene(x, y, z) = (x, z, -y)",
            "grid": grid,
            "record_order": "column-major: column * rows + row; row 0 looks straight up",
            "setups": setups_json,
        }),
    )?;
    Ok(Summary {
        out: out.to_path_buf(),
        rooms: b.rooms.len(),
        objects: objects.len(),
        setups: setups.len(),
        records: per_setup.iter().map(|s| s.records).sum(),
        valid: per_setup.iter().map(|s| s.valid).sum(),
        people_points: per_setup.iter().map(|s| s.people_points).sum(),
        visible_points: visible.len(),
        triangles: scene.geometry.triangles.len(),
    })
}
