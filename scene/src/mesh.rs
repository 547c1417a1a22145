//! Triangle meshes with materials and textures.

/// Which axis a mesh file treats as up. Scene products are always Y-up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum UpAxis {
    Y,
    Z,
}

#[derive(Clone, Debug)]
pub struct Texture {
    /// Where it came from (file name or `image #N` inside a glb), for messages.
    pub source: String,
    pub image: image::RgbaImage,
    /// How the glb stores it: `None` PNG (lossless, keeps alpha), `Some(q)`
    /// JPEG at quality q (alpha dropped; scanned colour is opaque).
    pub jpeg_quality: Option<u8>,
}

#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    /// Linear RGBA factor (glTF `baseColorFactor`, MTL `Kd` + `d`).
    pub base_color: [f32; 4],
    pub texture: Option<Texture>,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            name: "default".into(),
            base_color: [1.0; 4],
            texture: None,
        }
    }
}

/// An indexed triangle mesh. Per-vertex attribute vectors are empty or as long
/// as `positions`; `triangle_material` is empty or one entry per triangle.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Relative to `offset`, in the file's axes (see `up`).
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub uvs: Vec<[f32; 2]>,
    pub colors: Vec<[u8; 4]>,
    pub triangles: Vec<[u32; 3]>,
    pub triangle_material: Vec<u32>,
    pub materials: Vec<Material>,
    /// Added back to `positions` to get file coordinates.
    pub offset: [f64; 3],
    pub up: Option<UpAxis>,
}

impl Mesh {
    /// Check the invariants; returns what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.positions.len();
        for (name, len) in [
            ("normals", self.normals.len()),
            ("uvs", self.uvs.len()),
            ("colors", self.colors.len()),
        ] {
            if len != 0 && len != n {
                return Err(format!("{name} has {len} entries for {n} vertices"));
            }
        }
        if let Some(t) = self
            .triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= n))
        {
            return Err(format!("triangle {t:?} indexes past {n} vertices"));
        }
        if !self.triangle_material.is_empty() {
            if self.triangle_material.len() != self.triangles.len() {
                return Err("triangle_material length differs from triangle count".into());
            }
            if let Some(m) = self
                .triangle_material
                .iter()
                .find(|&&m| m as usize >= self.materials.len())
            {
                return Err(format!(
                    "material index {m} past {} materials",
                    self.materials.len()
                ));
            }
        }
        Ok(())
    }
}
