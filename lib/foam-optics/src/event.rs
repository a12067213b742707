//! Sphere-surface events along a ray: where it enters or leaves a clipped sphere.

use foam_core::Vec3;
use std::cmp::Ordering;

/// Entering or leaving a bubble. `Exit` sorts before `Entry` so that when one sphere's
/// exit and another's entry fall on the same parameter (spheres that just touch), the ray
/// first leaves, then enters: a gap of zero, which is a Plateau border (PB1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum EventKind {
    Exit,
    Entry,
}

/// The ray crosses the surface of bubble `sphere` at parameter `t` (the distance from the
/// ray origin: ray directions are unit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub t: f64,
    pub kind: EventKind,
    /// Row of the bubble in the [`foam_core::GeometryFrame`].
    pub sphere: u32,
    /// Outward unit normal of the clipped sphere at the crossing (a cut face's normal
    /// there).
    pub normal: Vec3,
}

impl Event {
    /// The total order of events along a ray: by `t`, then exits first, then by sphere
    /// row. Total, so the order never depends on how events were collected.
    pub fn order(a: &Event, b: &Event) -> Ordering {
        a.t.total_cmp(&b.t)
            .then(a.kind.cmp(&b.kind))
            .then(a.sphere.cmp(&b.sphere))
    }
}

/// Sorts events into [`Event::order`]. Insertion sort: lists are short and nearly sorted
/// (the BVH is walked near child first), and it allocates nothing.
pub fn sort_events(events: &mut [Event]) {
    for i in 1..events.len() {
        let e = events[i];
        let mut j = i;
        while j > 0 && Event::order(&events[j - 1], &e) == Ordering::Greater {
            events[j] = events[j - 1];
            j -= 1;
        }
        events[j] = e;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exits_sort_before_entries_at_the_same_t() {
        let e = |t, kind, sphere| Event {
            t,
            kind,
            sphere,
            normal: Vec3::x(),
        };
        let mut v = [
            e(2.0, EventKind::Entry, 1),
            e(1.0, EventKind::Entry, 0),
            e(2.0, EventKind::Exit, 0),
            e(3.0, EventKind::Exit, 1),
        ];
        sort_events(&mut v);
        let got: Vec<_> = v.iter().map(|e| (e.t, e.kind, e.sphere)).collect();
        assert_eq!(
            got,
            vec![
                (1.0, EventKind::Entry, 0),
                (2.0, EventKind::Exit, 0),
                (2.0, EventKind::Entry, 1),
                (3.0, EventKind::Exit, 1)
            ]
        );
    }
}
