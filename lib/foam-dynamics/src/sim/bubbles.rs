//! The foam's arrays ([`Bubbles`]) and the edits the simulation makes to them.

use crate::par::BLOCK;
use foam_core::Vec3;
use rayon::prelude::*;

/// A bubble given from outside (a file source).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seeded {
    pub pos: Vec3,
    pub radius: f64,
    pub vel: Vec3,
}

/// The foam: one row per living bubble, in an internal order (cell order after each
/// neighbour rebuild). Ids are stable and never reused.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bubbles {
    pub id: Vec<u64>,
    pub pos: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub vel: Vec<Vec3>,
    /// The thickness of each bubble's films, nm (a film model's state; the initial
    /// thickness when the scene has none).
    #[serde(default)]
    pub film_nm: Vec<f64>,
    /// The ids of the two bubbles that merged into each one; `[id, id]` for a bubble that
    /// a source made.
    #[serde(default)]
    pub parents: Vec<[u64; 2]>,
}

impl Bubbles {
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
    /// The smallest radius (infinite for an empty foam).
    pub(super) fn min_radius(&self) -> f64 {
        self.radius.iter().cloned().fold(f64::INFINITY, f64::min)
    }
    pub(super) fn push(
        &mut self,
        id: u64,
        pos: Vec3,
        radius: f64,
        vel: Vec3,
        film_nm: f64,
        parents: [u64; 2],
    ) {
        self.id.push(id);
        self.pos.push(pos);
        self.radius.push(radius);
        self.vel.push(vel);
        self.film_nm.push(film_nm);
        self.parents.push(parents);
    }
    pub(super) fn swap_remove(&mut self, i: usize) {
        self.id.swap_remove(i);
        self.pos.swap_remove(i);
        self.radius.swap_remove(i);
        self.vel.swap_remove(i);
        self.film_nm.swap_remove(i);
        self.parents.swap_remove(i);
    }
    /// Keeps the bubbles whose `alive` is true, in order.
    pub(super) fn retain(&mut self, alive: &[bool]) {
        fn keep<T>(v: &mut Vec<T>, alive: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                alive[k - 1]
            });
        }
        keep(&mut self.id, alive);
        keep(&mut self.pos, alive);
        keep(&mut self.radius, alive);
        keep(&mut self.vel, alive);
        keep(&mut self.film_nm, alive);
        keep(&mut self.parents, alive);
    }
    /// Reorders every array so that new bubble `k` is old bubble `order[k]`, through
    /// `spare` buffers that keep their memory from one reordering to the next.
    pub(super) fn permute(&mut self, order: &[u32], spare: &mut Spare) {
        fn apply<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32], spare: &mut Vec<T>) {
            order
                .par_iter()
                .with_min_len(BLOCK)
                .map(|&i| v[i as usize])
                .collect_into_vec(spare);
            std::mem::swap(v, spare);
        }
        apply(&mut self.id, order, &mut spare.ids);
        apply(&mut self.pos, order, &mut spare.vectors);
        apply(&mut self.radius, order, &mut spare.scalars);
        apply(&mut self.vel, order, &mut spare.vectors);
        apply(&mut self.film_nm, order, &mut spare.scalars);
        apply(&mut self.parents, order, &mut spare.pairs);
    }
}

/// Scratch for [`Bubbles::permute`] and the frame table's id order.
#[derive(Default)]
pub(super) struct Spare {
    ids: Vec<u64>,
    vectors: Vec<Vec3>,
    scalars: Vec<f64>,
    pairs: Vec<[u64; 2]>,
    /// The ids, in internal order, for which `by_id` was computed.
    pub(super) sorted_ids: Vec<u64>,
    /// Internal indices in ascending id order.
    pub(super) by_id: Vec<usize>,
}
