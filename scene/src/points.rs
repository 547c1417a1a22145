//! Setups and the chunked point stream.

use crate::pose::Pose;
use serde::Serialize;

/// Which per-point attributes a setup carries besides position.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Fields {
    pub intensity: bool,
    pub color: bool,
    pub row_column: bool,
    pub label: bool,
    pub instance: bool,
}

impl Fields {
    /// Field names as `inspect` reports them.
    pub fn names(&self) -> Vec<&'static str> {
        let mut names = vec!["x", "y", "z"];
        if self.intensity {
            names.push("intensity");
        }
        if self.color {
            names.extend(["red", "green", "blue"]);
        }
        if self.row_column {
            names.extend(["row", "column"]);
        }
        if self.label {
            names.push("label");
        }
        if self.instance {
            names.push("instance");
        }
        names
    }

    pub fn union(self, o: Fields) -> Fields {
        Fields {
            intensity: self.intensity || o.intensity,
            color: self.color || o.color,
            row_column: self.row_column || o.row_column,
            label: self.label || o.label,
            instance: self.instance || o.instance,
        }
    }
}

/// A bounded batch of points of one setup, positions in the file's registered
/// frame (pose applied, axes as written) as f64 so large coordinates stay exact.
///
/// Attribute vectors are either empty (field absent) or as long as `positions`.
#[derive(Clone, Debug, Default)]
pub struct PointChunk {
    pub setup: u32,
    pub positions: Vec<[f64; 3]>,
    /// Normalised to [0, 1].
    pub intensity: Vec<f32>,
    pub color: Vec<[u8; 3]>,
    /// `[row, column]` in the scanner's grid.
    pub row_column: Vec<[u32; 2]>,
    pub label: Vec<i32>,
    pub instance: Vec<i32>,
}

impl PointChunk {
    pub fn with_capacity(setup: u32, fields: Fields, n: usize) -> Self {
        let cap = |on: bool| if on { n } else { 0 };
        Self {
            setup,
            positions: Vec::with_capacity(n),
            intensity: Vec::with_capacity(cap(fields.intensity)),
            color: Vec::with_capacity(cap(fields.color)),
            row_column: Vec::with_capacity(cap(fields.row_column)),
            label: Vec::with_capacity(cap(fields.label)),
            instance: Vec::with_capacity(cap(fields.instance)),
        }
    }

    pub fn len(&self) -> usize {
        self.positions.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions.is_empty()
    }

    pub fn clear(&mut self) {
        self.positions.clear();
        self.intensity.clear();
        self.color.clear();
        self.row_column.clear();
        self.label.clear();
        self.instance.clear();
    }
}

/// Returns that were read but not kept, by reason.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct DropCounts {
    /// Flagged invalid by the file (E57 `cartesianInvalidState`/`sphericalInvalidState` = 2).
    pub flagged_invalid: u64,
    /// Direction only, no range (E57 invalid state 1).
    pub direction_only: u64,
    /// Unflagged (0, 0, 0) in scan coordinates: a missing return (PTX `0 0 0 0.5`).
    pub missing_return: u64,
    /// NaN or infinite coordinates.
    pub non_finite: u64,
}

impl DropCounts {
    pub fn total(&self) -> u64 {
        self.flagged_invalid + self.direction_only + self.missing_return + self.non_finite
    }

    pub fn add(&mut self, o: &DropCounts) {
        self.flagged_invalid += o.flagged_invalid;
        self.direction_only += o.direction_only;
        self.missing_return += o.missing_return;
        self.non_finite += o.non_finite;
    }
}

/// Axis-aligned bounds; empty until the first point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Bounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Default for Bounds {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Bounds {
    pub const EMPTY: Bounds = Bounds {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
    };

    #[inline]
    pub fn include(&mut self, p: [f64; 3]) {
        for (k, v) in p.into_iter().enumerate() {
            self.min[k] = self.min[k].min(v);
            self.max[k] = self.max[k].max(v);
        }
    }

    pub fn merge(&mut self, o: &Bounds) {
        if !o.is_empty() {
            self.include(o.min);
            self.include(o.max);
        }
    }

    pub fn is_empty(&self) -> bool {
        self.min[0] > self.max[0]
    }

    pub fn center(&self) -> [f64; 3] {
        [0, 1, 2].map(|k| 0.5 * (self.min[k] + self.max[k]))
    }
}

/// What is known of a setup before its points are streamed.
#[derive(Clone, Debug)]
pub struct SetupInfo {
    pub name: String,
    /// Scan frame → file frame.
    pub pose: Pose,
    pub fields: Fields,
    /// Records the file says it holds (valid and invalid), when it says.
    pub records: Option<u64>,
    /// E57 guid, when there is one (images refer to setups by it).
    pub guid: Option<String>,
}

/// An image's projection model with its intrinsics (E57 Image2D).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "model", rename_all = "snake_case")]
pub enum ImageProjection {
    Pinhole {
        focal_length: f64,
        pixel_width: f64,
        pixel_height: f64,
        principal_x: f64,
        principal_y: f64,
    },
    Spherical {
        pixel_width: f64,
        pixel_height: f64,
    },
    Cylindrical {
        radius: f64,
        principal_y: f64,
        pixel_width: f64,
        pixel_height: f64,
    },
    /// A visual reference only: no projection model.
    Visual,
}

/// How an image was matched to its setup.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SetupMatch {
    /// The image names the setup (`associatedData3DGuid`).
    Guid,
    /// No (resolvable) guid: the setup whose scanner is nearest the camera.
    Nearest,
    None,
}

#[derive(Clone, Debug, Serialize)]
pub struct ImageInfo {
    pub name: String,
    pub projection: ImageProjection,
    pub width: u32,
    pub height: u32,
    #[serde(skip)]
    pub pose: Pose,
    /// Index of the setup in its file.
    pub setup: Option<usize>,
    pub setup_match: SetupMatch,
}
