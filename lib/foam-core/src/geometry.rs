//! One frame of render geometry (`foam.geometry/1`), in memory: what the geometry stage
//! produces, the file format stores and the renderer draws.

use crate::{Plane, Shape, Vec3};

/// The bubbles that survived culling, each a sphere plus clipping half-spaces, and the
/// frame's objects at the frame's time.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GeometryFrame {
    pub frame: u32,
    pub time_s: f64,
    /// Rows sorted by `id`.
    pub id: Vec<u64>,
    pub center: Vec<Vec3>,
    pub radius: Vec<f64>,
    /// Bubble `i`'s clipping planes are `clip[clip_offsets[i]..clip_offsets[i + 1]]`
    /// (`clip_offsets.len() == id.len() + 1`).
    pub clip_offsets: Vec<u32>,
    /// A clipping plane keeps the side its normal points to (the bubble's side, away from
    /// the object); the cut face is a film against the object.
    pub clip: Vec<Clip>,
    pub objects: Vec<GeomObject>,
    /// The thickness of each bubble's films, nm, per row (for thin-film interference),
    /// when the geometry carries it; `None` otherwise, and the renderer then uses the
    /// shader's `[foam] film_thickness_nm`. A film between two bubbles is drawn with the
    /// mean of their two values.
    pub film_thickness_nm: Option<Vec<f32>>,
    /// The liquid fraction of the foam at each bubble, per row, when the simulation
    /// drained its liquid; `None` otherwise (the shader's `[foam] liquid_fraction`).
    pub liquid_fraction: Option<Vec<f32>>,
    /// The bubbles too small on screen to draw one by one (level of detail), as a sparse
    /// grid of cells the renderer turns into a scattering medium; `None` when every bubble
    /// is drawn (level of detail off, or no bubble small enough).
    pub far_field: Option<FarField>,
}

/// The far field: a sparse grid of cubic cells of edge `cell_size`, aligned with the
/// scene's origin (cell `[i, j, k]` spans `[i h, (i + 1) h)` along x, and so on), each
/// holding what the medium's coefficients are derived from (docs/model.md §12). Only cells
/// with bubbles are listed, sorted by index (`i`, then `j`, then `k`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FarField {
    pub cell_size: f64,
    pub cells: Vec<FarCell>,
}

/// One cell of the far field: the bubbles whose centres lie in it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FarCell {
    pub index: [i32; 3],
    /// How many bubbles (>= 1).
    pub bubbles: u32,
    /// Their gas volume over the cell's volume, `Σ (π/6) d³ / h³` (overlapping bubbles
    /// count each in full, so a dry foam exceeds 1).
    pub volume_fraction: f64,
    /// Their Sauter mean diameter `Σ d³ / Σ d²`, scene units.
    pub sauter_diameter: f64,
}

impl FarCell {
    /// The bubbles' surface area per unit volume over π, `Σ d² / h³` (from the two
    /// stored means: `6 φ / (π d32)`): what scattering in the medium scales with.
    pub fn area_density(&self) -> f64 {
        6.0 * self.volume_fraction / (std::f64::consts::PI * self.sauter_diameter)
    }
}

/// One flattening cut of a bubble.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Clip {
    pub plane: Plane,
    /// Index into [`GeometryFrame::objects`] of the object that made the cut.
    pub object: u32,
}

/// A scene object as placed at the frame's time.
#[derive(Clone, Debug, PartialEq)]
pub struct GeomObject {
    pub name: String,
    pub shape: Shape,
    pub visible: bool,
}

impl GeometryFrame {
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
    /// The clipping planes of bubble `i`.
    pub fn clips(&self, i: usize) -> &[Clip] {
        &self.clip[self.clip_offsets[i] as usize..self.clip_offsets[i + 1] as usize]
    }
}
