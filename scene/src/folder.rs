//! A scene folder as `scan2scene build` writes it and every later stage
//! opens it: `scene.json` (the manifest; its schema is [`SceneManifest`],
//! defined here and nowhere else), the scene glb the manifest names,
//! `objects.json` (schema: [`crate::objects`]) and `landmarks.json`
//! (written by `mklandmarks`). [`SceneFolder::open`] finds and checks them
//! once, with one error text per rule; `mklandmarks`, `mkepisodes`, the
//! annotation page and the simulator all open folders through it.

use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The manifest's file name.
pub const MANIFEST: &str = "scene.json";
/// The objects' file name (`crate::objects`).
pub const OBJECTS: &str = "objects.json";
/// The landmarks' file name (`landmarks::file`).
pub const LANDMARKS: &str = "landmarks.json";

/// `scene.json`. Written once per build by `scan2scene` (through
/// `serde_json::Value`, so keys are sorted and the bytes do not depend on
/// field order here). Readers need `glb`; a build's currency check needs
/// `build_key`, `outputs` and `stages`. The parts only `mesh` interprets
/// (its parameters, inputs and stage counts) stay JSON values here.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SceneManifest {
    /// The tool and version that wrote it (`scan2scene 0.1.0`).
    #[serde(default)]
    pub tool: String,
    #[serde(default)]
    pub name: String,
    /// The scene mesh: a file name in the folder.
    pub glb: Option<String>,
    /// The hash of every input byte and parameter of the build.
    #[serde(default)]
    pub build_key: String,
    #[serde(default)]
    pub inputs: Value,
    #[serde(default)]
    pub parameters: Value,
    /// Axes and units of the scene frame (Y up, −Z front, metres).
    #[serde(default)]
    pub frame: Value,
    #[serde(default)]
    pub habitat_stage: Value,
    /// scene = `transform_file_to_scene` · `levelling_rotation` ·
    /// (file − `offset_file`); `offset_scene` is `offset_file` in the scene
    /// frame.
    #[serde(default)]
    pub offset_scene: [f64; 3],
    #[serde(default)]
    pub offset_file: [f64; 3],
    #[serde(default)]
    pub levelling_rotation: [[f64; 3]; 3],
    #[serde(default)]
    pub transform_file_to_scene: [[f64; 3]; 3],
    /// Scanner setups read (0 for a mesh input).
    #[serde(default)]
    pub setups: usize,
    #[serde(default)]
    pub vertices: usize,
    #[serde(default)]
    pub triangles: usize,
    /// The HM3D semantic files, when the build had objects.
    #[serde(default)]
    pub semantic: Option<SemanticFiles>,
    /// The build's counts per stage (mesh's `BuildReport` without timings).
    #[serde(default)]
    pub stages: Value,
    /// Every file written, by name, with its content hash.
    #[serde(default)]
    pub outputs: BTreeMap<String, String>,
}

/// `scene.json`'s `semantic` entry.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SemanticFiles {
    pub glb: String,
    pub txt: String,
    pub objects: usize,
    pub labelled_triangles: usize,
}

/// What is wrong, and with which file.
#[derive(Debug, Clone, PartialEq)]
pub struct FolderError {
    pub path: PathBuf,
    pub message: String,
}

impl std::fmt::Display for FolderError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for FolderError {}

fn error(path: &Path, message: impl Into<String>) -> FolderError {
    FolderError {
        path: path.to_owned(),
        message: message.into(),
    }
}

impl SceneManifest {
    /// `scene.json` parsed and checked: valid JSON of this shape, and a
    /// `glb` that names a file in the folder (no path separators).
    pub fn parse(path: &Path, bytes: &[u8]) -> Result<SceneManifest, FolderError> {
        let value: Value =
            serde_json::from_slice(bytes).map_err(|e| error(path, format!("not JSON: {e}")))?;
        let m: SceneManifest = serde_json::from_value(value)
            .map_err(|e| error(path, format!("not a scene manifest: {e}")))?;
        let glb = m
            .glb
            .as_deref()
            .ok_or_else(|| error(path, "no `glb` entry naming the scene mesh"))?;
        if glb.is_empty() || glb.contains('/') || glb.contains('\\') || glb == ".." {
            return Err(error(
                path,
                format!("`glb` must name a file in the folder, got `{glb}`"),
            ));
        }
        Ok(m)
    }

    pub fn read(path: &Path) -> Result<SceneManifest, FolderError> {
        let bytes = std::fs::read(path).map_err(|e| error(path, format!("cannot read: {e}")))?;
        SceneManifest::parse(path, &bytes)
    }

    /// As a JSON value (`scene::output::write_json` writes it with sorted
    /// keys, the bytes `scan2scene` always wrote).
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).expect("plain data")
    }
}

/// A scene folder, opened: where its mesh is and what else it holds.
#[derive(Clone, Debug)]
pub struct SceneFolder {
    pub path: PathBuf,
    /// `scene.json`, when the folder has one (hand-made folders may hold
    /// only a glb; imported ones only landmarks and objects).
    pub manifest: Option<SceneManifest>,
    /// The scene mesh: the manifest's `glb`, else the folder's one glb
    /// (semantic glbs aside); why there is none otherwise.
    mesh: Result<PathBuf, String>,
}

impl SceneFolder {
    /// The folder and its manifest (an unreadable or malformed scene.json
    /// is an error here); a missing mesh is an error only when asked for
    /// (`mesh_path`): the statistic reads folders without one.
    pub fn open(folder: &Path) -> Result<SceneFolder, FolderError> {
        if !folder.is_dir() {
            return Err(error(folder, "not a scene folder (no such directory)"));
        }
        let manifest_path = folder.join(MANIFEST);
        if manifest_path.exists() {
            let manifest = SceneManifest::read(&manifest_path)?;
            let glb = manifest.glb.clone().expect("checked by parse");
            return Ok(SceneFolder {
                path: folder.to_owned(),
                mesh: Ok(folder.join(glb)),
                manifest: Some(manifest),
            });
        }
        let mut glbs: Vec<PathBuf> = std::fs::read_dir(folder)
            .map_err(|e| error(folder, format!("cannot list: {e}")))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                let n = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
                n.ends_with(".glb") && !n.ends_with(".semantic.glb")
            })
            .collect();
        glbs.sort();
        let mesh = match glbs.len() {
            1 => Ok(glbs.remove(0)),
            0 => Err("no scene.json and no .glb scene mesh".to_string()),
            _ => Err("no scene.json and several .glb files; which is the scene?".to_string()),
        };
        Ok(SceneFolder {
            path: folder.to_owned(),
            manifest: None,
            mesh,
        })
    }

    /// The scene mesh, or why the folder has none (the error names the
    /// folder).
    pub fn mesh_path(&self) -> Result<&Path, FolderError> {
        self.mesh
            .as_deref()
            .map_err(|m| error(&self.path, m.clone()))
    }

    /// `objects.json`, if the folder has one.
    pub fn objects_path(&self) -> Option<PathBuf> {
        let p = self.path.join(OBJECTS);
        p.is_file().then_some(p)
    }

    /// Where the folder's `landmarks.json` is (or will be).
    pub fn landmarks_path(&self) -> PathBuf {
        self.path.join(LANDMARKS)
    }

    /// The folder's own name (its canonical path's last part): the scene's
    /// name in datasets.
    pub fn name(&self) -> String {
        self.path
            .canonicalize()
            .ok()
            .and_then(|p| p.file_name().map(|n| n.to_string_lossy().to_string()))
            .unwrap_or_else(|| "scene".into())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_manifest_names_the_mesh_or_the_one_glb_does() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path();
        assert!(SceneFolder::open(&f.join("absent"))
            .unwrap_err()
            .message
            .contains("no such directory"));
        let no_mesh = SceneFolder::open(f).unwrap();
        assert_eq!(
            no_mesh.mesh_path().unwrap_err().to_string(),
            format!("{}: no scene.json and no .glb scene mesh", f.display())
        );
        assert_eq!(no_mesh.objects_path(), None);
        std::fs::write(f.join(OBJECTS), b"[]").unwrap();
        assert_eq!(no_mesh.objects_path(), Some(f.join(OBJECTS)));
        std::fs::write(f.join("a.glb"), b"").unwrap();
        std::fs::write(f.join("a.semantic.glb"), b"").unwrap();
        assert_eq!(
            SceneFolder::open(f).unwrap().mesh_path().unwrap(),
            f.join("a.glb")
        );
        std::fs::write(f.join("b.glb"), b"").unwrap();
        assert!(SceneFolder::open(f)
            .unwrap()
            .mesh_path()
            .unwrap_err()
            .message
            .contains("several .glb files"));
        std::fs::write(f.join(MANIFEST), br#"{"glb": "b.glb", "name": "b"}"#).unwrap();
        let opened = SceneFolder::open(f).unwrap();
        assert_eq!(opened.mesh_path().unwrap(), f.join("b.glb"));
        assert_eq!(opened.manifest.unwrap().name, "b");
    }

    #[test]
    fn each_manifest_rule_has_its_message() {
        let p = Path::new("s/scene.json");
        let msg = |b: &[u8]| SceneManifest::parse(p, b).unwrap_err().to_string();
        assert!(msg(b"{").starts_with("s/scene.json: not JSON"));
        assert_eq!(
            msg(b"{}"),
            "s/scene.json: no `glb` entry naming the scene mesh"
        );
        assert!(msg(br#"{"glb": 3}"#).contains("not a scene manifest"));
        assert_eq!(
            msg(br#"{"glb": "../x.glb"}"#),
            "s/scene.json: `glb` must name a file in the folder, got `../x.glb`"
        );
        assert!(msg(br#"{"glb": "x.glb", "outputs": {"a": 1}}"#).contains("not a scene manifest"));
    }
}
