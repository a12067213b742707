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
}

impl BubbleFrame {
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
}
