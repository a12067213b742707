//! What is shaded at each sphere event (docs/model.md §9, rules 1–4): a pure function of the ray
//! state and the events around it, testable without rendering.

use crate::event::{Event, EventKind};
use crate::state::RayState;
use foam_core::{Ray, Vec3};

/// Which Plateau-border condition held.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Border {
    /// PB1: entering a sphere from free space less than the border width after leaving
    /// another. Carries the normal of that previous exit, the border's other side.
    Gap { prev_normal: Vec3 },
    /// PB2: inside exactly three spheres, leaving the one entered first.
    Triple,
}

/// What the shader does at one event.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shade {
    PlateauBorder(Border),
    /// A film on the event's sphere (F1 entering or F2 leaving into free space), at the
    /// event's point with its normal.
    Film,
    /// The film between two spheres, at the averaged point and normal of this exit and of
    /// the other sphere's entry (normals facing the same way); `normal` is unit.
    SeparatingFilm {
        point: Vec3,
        normal: Vec3,
    },
    Nothing,
}

impl Shade {
    pub fn is_shaded(&self) -> bool {
        !matches!(self, Shade::Nothing)
    }
}

/// The decision at `events[i]`, given the `state` before it (the spheres the ray is inside,
/// in entry order), the neighbouring events (for the PB1 gap and the F2 look-ahead), the
/// ray (for event points) and the Plateau-border width `w`. Rules, first match wins:
///
/// 1. Plateau border: (PB1) entry from free space with `t - t_prev < w`, the previous event
///    being an exit; or (PB2) inside exactly three spheres, leaving the oldest.
/// 2. Film: (F1) entry from free space; or (F2) exit into free space unless the next event
///    is a PB1 entry (`t_next - t < w`): that border takes the film's place.
/// 3. Separating film: inside exactly two spheres, leaving the oldest.
/// 4. Nothing.
pub fn decide(state: &RayState, events: &[Event], i: usize, ray: &Ray, w: f64) -> Shade {
    let ev = &events[i];
    match ev.kind {
        EventKind::Entry => {
            if !state.is_empty() {
                return Shade::Nothing;
            }
            if let Some(prev) = i.checked_sub(1).map(|j| &events[j]) {
                if prev.kind == EventKind::Exit && ev.t - prev.t < w {
                    return Shade::PlateauBorder(Border::Gap {
                        prev_normal: prev.normal,
                    });
                }
            }
            Shade::Film
        }
        EventKind::Exit => {
            let oldest = state.first().is_some_and(|e| e.sphere == ev.sphere);
            if !oldest {
                return Shade::Nothing;
            }
            match state.len() {
                3 => Shade::PlateauBorder(Border::Triple),
                1 => {
                    let next_is_pb1 = events
                        .get(i + 1)
                        .is_some_and(|nx| nx.kind == EventKind::Entry && nx.t - ev.t < w);
                    if next_is_pb1 {
                        Shade::Nothing
                    } else {
                        Shade::Film
                    }
                }
                2 => match state.get(1) {
                    Some(other) => {
                        let point = (ray.at(ev.t) + ray.at(other.t)) * 0.5;
                        let flip = if ev.normal.dot(&other.normal) < 0.0 {
                            -1.0
                        } else {
                            1.0
                        };
                        match foam_core::try_normalize(ev.normal + other.normal * flip) {
                            Some(normal) => Shade::SeparatingFilm { point, normal },
                            // Exactly opposite normals cannot be averaged; they were flipped
                            // to agree, so this needs a non-finite input.
                            None => Shade::Nothing,
                        }
                    }
                    // The other sphere is untracked (more than MAX_TRACKED nested before).
                    None => Shade::Nothing,
                },
                _ => Shade::Nothing,
            }
        }
    }
}

/// Walks `events` (sorted by [`Event::order`]) in order, calling `f(i, event, decision,
/// state before the event)` for each event at `t >= 0`; events behind the ray origin (the
/// entries of spheres the origin is inside) only update the state. `f` returns `false` to
/// stop. Returns `true` when every event was walked. `state` is cleared first.
pub fn walk(
    events: &[Event],
    ray: &Ray,
    w: f64,
    state: &mut RayState,
    f: impl FnMut(usize, &Event, Shade, &RayState) -> bool,
) -> bool {
    walk_between(events, ray, w, state, 0.0, f64::INFINITY, f)
}

/// [`walk`] over the events with `from <= t < to` only: those before `from` only update
/// the state (they stay available as the previous event of PB1), the walk ends at the
/// first event at or past `to` (which stays available as the next event of F2). So a long
/// ray can be walked piece by piece, each piece's events gathered from a little before
/// it to a little past it, with the same decisions as in one walk.
pub fn walk_between(
    events: &[Event],
    ray: &Ray,
    w: f64,
    state: &mut RayState,
    from: f64,
    to: f64,
    mut f: impl FnMut(usize, &Event, Shade, &RayState) -> bool,
) -> bool {
    state.clear();
    for (i, ev) in events.iter().enumerate() {
        if ev.t >= to {
            break;
        }
        if ev.t >= from {
            let shade = decide(state, events, i, ray, w);
            if !f(i, ev, shade, state) {
                return false;
            }
        }
        state.apply(ev);
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::event::sort_events;

    /// The events of a ray along +x from x = -10 through spheres `(centre x, centre y,
    /// radius)` in the z = 0 plane.
    fn events(spheres: &[(f64, f64, f64)]) -> (Ray, Vec<Event>) {
        let ray = Ray::new(Vec3::new(-10.0, 0.0, 0.0), Vec3::x());
        let mut ev = vec![];
        for (k, &(x, y, r)) in spheres.iter().enumerate() {
            let c = Vec3::new(x, y, 0.0);
            let (a, b) = foam_core::ray_sphere(&ray, &c, r).unwrap();
            ev.push(Event {
                t: a,
                kind: EventKind::Entry,
                sphere: k as u32,
                normal: (ray.at(a) - c) / r,
            });
            ev.push(Event {
                t: b,
                kind: EventKind::Exit,
                sphere: k as u32,
                normal: (ray.at(b) - c) / r,
            });
        }
        sort_events(&mut ev);
        (ray, ev)
    }

    #[derive(Debug, PartialEq)]
    enum K {
        Pb1,
        Pb2,
        Film,
        Sep,
        No,
    }

    fn kinds(spheres: &[(f64, f64, f64)], w: f64) -> Vec<K> {
        let (ray, ev) = events(spheres);
        let mut out = vec![];
        let mut st = RayState::new();
        walk(&ev, &ray, w, &mut st, |_, _, s, _| {
            out.push(match s {
                Shade::PlateauBorder(Border::Gap { .. }) => K::Pb1,
                Shade::PlateauBorder(Border::Triple) => K::Pb2,
                Shade::Film => K::Film,
                Shade::SeparatingFilm { .. } => K::Sep,
                Shade::Nothing => K::No,
            });
            true
        });
        out
    }

    #[test]
    fn one_sphere_is_a_film_in_and_a_film_out() {
        assert_eq!(kinds(&[(0.0, 0.0, 1.0)], 0.01), vec![K::Film, K::Film]);
    }

    #[test]
    fn two_overlapping_spheres_are_film_separating_film_film() {
        // Entries at x = -2, -0.5; exits at 0 (A, the oldest of two), 2.5.
        assert_eq!(
            kinds(&[(-1.0, 0.0, 1.0), (1.0, 0.0, 1.5)], 0.01),
            vec![K::Film, K::No, K::Sep, K::Film]
        );
    }

    #[test]
    fn separating_film_averages_exit_and_other_entry() {
        let (ray, ev) = events(&[(-1.0, 0.0, 1.0), (1.0, 0.0, 1.5)]);
        let mut st = RayState::new();
        let mut sep = None;
        walk(&ev, &ray, 0.01, &mut st, |_, _, s, _| {
            if let Shade::SeparatingFilm { point, normal } = s {
                sep = Some((point, normal));
            }
            true
        });
        let (p, n) = sep.unwrap();
        // Exit of A at x = 0 (t = 10), entry of B at x = -0.5: midpoint x = -0.25. A's exit
        // normal is +x, B's entry normal -x: flipped to agree, +x.
        assert!((p - Vec3::new(-0.25, 0.0, 0.0)).norm() < 1e-12, "{p}");
        assert!((n - Vec3::x()).norm() < 1e-12, "{n}");
    }

    #[test]
    fn separating_film_bends_toward_the_larger_bubble() {
        // Off-axis ray: the normals differ; the average lies between them.
        let ray = Ray::new(Vec3::new(-10.0, 0.3, 0.0), Vec3::x());
        let (ca, cb) = (Vec3::new(-1.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0));
        let (_, xa) = foam_core::ray_sphere(&ray, &ca, 1.2).unwrap();
        let (eb, _) = foam_core::ray_sphere(&ray, &cb, 1.5).unwrap();
        let na = (ray.at(xa) - ca) / 1.2;
        let nb = (ray.at(eb) - cb) / 1.5;
        let mut ev = vec![
            Event {
                t: 0.0,
                kind: EventKind::Entry,
                sphere: 0,
                normal: -Vec3::x(),
            },
            Event {
                t: eb,
                kind: EventKind::Entry,
                sphere: 1,
                normal: nb,
            },
            Event {
                t: xa,
                kind: EventKind::Exit,
                sphere: 0,
                normal: na,
            },
        ];
        sort_events(&mut ev);
        let mut st = RayState::new();
        st.apply(&ev[0]);
        st.apply(&ev[1]);
        match decide(&st, &ev, 2, &ray, 0.01) {
            Shade::SeparatingFilm { point, normal } => {
                assert!((point - (ray.at(xa) + ray.at(eb)) * 0.5).norm() < 1e-12);
                assert!((normal - (na - nb).normalize()).norm() < 1e-12);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn three_overlapping_spheres_make_a_triple_border() {
        // Entries -2, -1.2, -0.5; exits 0 (A, oldest of three: PB2), 1.2 (B: separating
        // film), 1.5 (C: film).
        assert_eq!(
            kinds(&[(-1.0, 0.0, 1.0), (0.0, 0.0, 1.2), (0.5, 0.0, 1.0)], 0.01),
            vec![K::Film, K::No, K::No, K::Pb2, K::Sep, K::Film]
        );
    }

    #[test]
    fn leaving_a_younger_sphere_shades_nothing() {
        // B lies inside A along the ray: entries -2 (A), -0.5 (B), exits 0.5 (B), 2 (A).
        assert_eq!(
            kinds(&[(0.0, 0.0, 2.0), (0.0, 0.0, 0.5)], 0.01),
            vec![K::Film, K::No, K::No, K::Film]
        );
    }

    #[test]
    fn nearly_touching_spheres_are_a_border_below_the_width_and_two_films_above() {
        // Gap of 0.005 between x = 0 and x = 0.005.
        let s = [(-1.0, 0.0, 1.0), (1.005, 0.0, 1.0)];
        assert_eq!(
            kinds(&s, 0.01),
            vec![K::Film, K::No, K::Pb1, K::Film],
            "gap below w"
        );
        assert_eq!(
            kinds(&s, 0.004),
            vec![K::Film, K::Film, K::Film, K::Film],
            "gap above w"
        );
        // Touching exactly: zero gap, a border for any positive width; none for w = 0.
        let s = [(-1.0, 0.0, 1.0), (1.0, 0.0, 1.0)];
        assert_eq!(kinds(&s, 1e-9), vec![K::Film, K::No, K::Pb1, K::Film]);
        assert_eq!(kinds(&s, 0.0), vec![K::Film, K::Film, K::Film, K::Film]);
    }

    #[test]
    fn pb1_carries_the_previous_exit_normal() {
        let (ray, ev) = events(&[(-1.0, 0.0, 1.0), (1.005, 0.0, 1.0)]);
        let mut st = RayState::new();
        st.apply(&ev[0]);
        st.apply(&ev[1]);
        assert_eq!(
            decide(&st, &ev, 2, &ray, 0.01),
            Shade::PlateauBorder(Border::Gap {
                prev_normal: ev[1].normal
            })
        );
    }

    #[test]
    fn f2_look_ahead_only_replaces_the_film_before_a_border() {
        // The exit at x = 0 is followed by an entry 0.005 later: no film there (the border
        // takes its place); the exit at 2.005 is followed by an entry 0.505 later: a film.
        let s = [(-1.0, 0.0, 1.0), (1.005, 0.0, 1.0), (3.51, 0.0, 1.0)];
        assert_eq!(
            kinds(&s, 0.01),
            vec![K::Film, K::No, K::Pb1, K::Film, K::Film, K::Film]
        );
        // And the pure function: the F2 candidate with and without a close next entry.
        let (ray, ev) = events(&s);
        let mut st = RayState::new();
        st.apply(&ev[0]);
        assert_eq!(decide(&st, &ev, 1, &ray, 0.01), Shade::Nothing);
        assert_eq!(decide(&st, &ev, 1, &ray, 0.001), Shade::Film);
        // The last exit has no next event: a film.
        let mut st = RayState::new();
        st.apply(&ev[4]);
        assert_eq!(decide(&st, &ev, 5, &ray, 0.01), Shade::Film);
    }

    #[test]
    fn events_behind_the_origin_only_set_the_state() {
        // The origin is inside sphere A: its entry is behind; its exit is a film (F2).
        let ray = Ray::new(Vec3::zeros(), Vec3::x());
        let ev = [
            Event {
                t: -1.0,
                kind: EventKind::Entry,
                sphere: 0,
                normal: -Vec3::x(),
            },
            Event {
                t: 1.0,
                kind: EventKind::Exit,
                sphere: 0,
                normal: Vec3::x(),
            },
        ];
        let mut st = RayState::new();
        let mut seen = vec![];
        walk(&ev, &ray, 0.01, &mut st, |i, _, s, _| {
            seen.push((i, s));
            true
        });
        assert_eq!(seen, vec![(1, Shade::Film)]);
    }
}
