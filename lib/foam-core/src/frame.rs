//! One frame of the `foam.bubbles/1` table, in memory: what the simulation produces, the
//! file formats store, and the geometry stage reads.

use crate::Vec3;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct BubbleFrame {
    pub frame: u32,
    pub time_s: f64,
    /// Rows sorted by `id`.
    pub id: Vec<u64>,
    pub pos: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub vel: Vec<Vec3>,
    /// `|NB_i|`: overlapping bubbles.
    pub neighbours: Vec<u32>,
    /// `|NO_i|`: object surfaces touched.
    pub contacts: Vec<u32>,
    /// Film thickness and lineage, one value per row, when the scene has a film model
    /// (`[films]`); `None` otherwise.
    pub films: Option<FilmColumns>,
    /// The liquid fraction at each bubble, when the scene has a drainage model
    /// (`[drainage]`); `None` otherwise.
    pub liquid_fraction: Option<Vec<f32>>,
}

/// What a film model adds to each row of a [`BubbleFrame`] (docs/model.md §11).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FilmColumns {
    /// The thickness of the bubble's films, nm: the model keeps one thickness per bubble
    /// for all its films (the film between two bubbles is as thin as the mean of theirs).
    pub thickness_nm: Vec<f32>,
    /// The two bubbles whose coalescence made this one. Both equal the row's own `id` for
    /// a bubble that a source made.
    pub parent_a: Vec<u64>,
    pub parent_b: Vec<u64>,
}

impl BubbleFrame {
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
}
