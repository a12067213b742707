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
