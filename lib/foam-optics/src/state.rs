//! The foam shader's ray state: the spheres a ray is inside, in the order it entered them
//! (docs/model.md §9). A small fixed-size type: no allocation per ray.

use crate::event::{Event, EventKind};
use foam_core::Vec3;

/// How many nested spheres the state remembers individually. The decisions only look at
/// the first three entered, so this is far more than a foam needs (in a jammed foam a
/// point lies inside at most a handful of spheres). Deeper nesting is still counted, see
/// [`RayState`].
pub const MAX_TRACKED: usize = 16;

/// A sphere the ray is inside, as it was entered.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entered {
    pub sphere: u32,
    /// Ray parameter of the entry.
    pub t: f64,
    /// Outward normal at the entry.
    pub normal: Vec3,
}

/// The spheres the ray is inside, in entry order.
///
/// The first [`MAX_TRACKED`] are kept with their entry data; any beyond are only counted.
/// Since untracked spheres were all entered after every tracked one, the tracked list is
/// always exactly the oldest part of the true list: [`first`](Self::first) and
/// [`get`](Self::get) stay right, and [`len`](Self::len) is the true count.
#[derive(Clone, Debug)]
pub struct RayState {
    entered: [Entered; MAX_TRACKED],
    tracked: usize,
    untracked: usize,
}

impl Default for RayState {
    fn default() -> Self {
        Self::new()
    }
}

impl RayState {
    pub fn new() -> Self {
        RayState {
            entered: [Entered {
                sphere: u32::MAX,
                t: 0.0,
                normal: Vec3::zeros(),
            }; MAX_TRACKED],
            tracked: 0,
            untracked: 0,
        }
    }
    pub fn clear(&mut self) {
        self.tracked = 0;
        self.untracked = 0;
    }
    /// How many spheres the ray is inside.
    pub fn len(&self) -> usize {
        self.tracked + self.untracked
    }
    /// In free space (inside no sphere).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The sphere entered first among those the ray is still inside.
    pub fn first(&self) -> Option<&Entered> {
        self.get(0)
    }
    /// The `i`-th oldest sphere the ray is inside, when it is tracked.
    pub fn get(&self, i: usize) -> Option<&Entered> {
        self.entered[..self.tracked].get(i)
    }
    /// The tracked spheres, oldest first.
    pub fn tracked(&self) -> &[Entered] {
        &self.entered[..self.tracked]
    }
    pub fn contains(&self, sphere: u32) -> bool {
        self.tracked().iter().any(|e| e.sphere == sphere)
    }
    pub fn enter(&mut self, e: Entered) {
        if self.untracked == 0 && self.tracked < MAX_TRACKED {
            self.entered[self.tracked] = e;
            self.tracked += 1;
        } else {
            self.untracked += 1;
        }
    }
    /// Leaves `sphere`, keeping the order of the rest. A sphere that is not tracked is
    /// taken from the untracked count (if any). Returns whether it was tracked.
    pub fn leave(&mut self, sphere: u32) -> bool {
        if let Some(k) = self.tracked().iter().position(|e| e.sphere == sphere) {
            self.entered.copy_within(k + 1..self.tracked, k);
            self.tracked -= 1;
            true
        } else {
            self.untracked = self.untracked.saturating_sub(1);
            false
        }
    }
    /// Updates the state past `ev`.
    pub fn apply(&mut self, ev: &Event) {
        match ev.kind {
            EventKind::Entry => self.enter(Entered {
                sphere: ev.sphere,
                t: ev.t,
                normal: ev.normal,
            }),
            EventKind::Exit => {
                self.leave(ev.sphere);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(sphere: u32) -> Entered {
        Entered {
            sphere,
            t: sphere as f64,
            normal: Vec3::x(),
        }
    }

    #[test]
    fn keeps_entry_order_through_exits() {
        let mut s = RayState::new();
        assert!(s.is_empty() && s.first().is_none());
        for k in [5, 2, 9] {
            s.enter(e(k));
        }
        assert_eq!(s.len(), 3);
        assert!(s.leave(2));
        assert_eq!(
            s.tracked().iter().map(|e| e.sphere).collect::<Vec<_>>(),
            vec![5, 9]
        );
        assert_eq!(s.first().unwrap().sphere, 5);
        assert!(!s.leave(7), "not inside 7");
        assert_eq!(s.len(), 2);
        s.leave(5);
        s.leave(9);
        assert!(s.is_empty());
    }

    #[test]
    fn deep_nesting_is_counted_and_the_oldest_stay_right() {
        let mut s = RayState::new();
        for k in 0..(MAX_TRACKED as u32 + 4) {
            s.enter(e(k));
        }
        assert_eq!(s.len(), MAX_TRACKED + 4);
        assert_eq!(s.tracked().len(), MAX_TRACKED);
        // An untracked sphere leaves: the count drops, the tracked prefix is unchanged.
        assert!(!s.leave(MAX_TRACKED as u32 + 1));
        assert_eq!(s.len(), MAX_TRACKED + 3);
        // The oldest leaves: the next oldest is first.
        assert!(s.leave(0));
        assert_eq!(s.first().unwrap().sphere, 1);
        // A new entry while untracked ones remain goes to the count (it is the youngest).
        s.enter(e(100));
        assert!(!s.contains(100));
        assert_eq!(s.len(), MAX_TRACKED + 3);
    }

    #[test]
    fn apply_follows_events() {
        let mut s = RayState::new();
        let ev = |kind, sphere| Event {
            t: 1.0,
            kind,
            sphere,
            normal: Vec3::y(),
        };
        s.apply(&ev(EventKind::Entry, 3));
        assert_eq!(s.first().unwrap().normal, Vec3::y());
        s.apply(&ev(EventKind::Exit, 3));
        assert!(s.is_empty());
    }
}
