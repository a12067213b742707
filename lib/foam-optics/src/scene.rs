//! What every shading model renders: the frame's bubbles and their BVH, the opaque
//! objects, the lights and the environment ([`RenderScene`], built once per frame), and
//! the one trace loop they all walk rays with ([`RenderScene::walk_ray`]). What only one
//! model needs lives in that model's type ([`crate::integrator`]).

use crate::bvh::{Bvh, TraversalStats};
use crate::color::Rgb;
use crate::decide::{walk_between, Shade};
use crate::environment::Environment;
use crate::event::{sort_events, Event};
use crate::lights::Lights;
use crate::objects::{nearest, opaque_objects, ObjectHit, Opaque};
use crate::state::RayState;
use crate::stats::RenderStats;
use foam_core::{GeometryFrame, Ray, Vec3};
use foam_scene::{Shader, ShadingParams, View};

/// What one camera sample gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleResult {
    /// Linear RGB.
    pub rgb: Rgb,
    /// The ray met a sphere event (at `t >= 0`) or an object.
    pub hit: bool,
    /// Distance to the first sphere event or object; infinite when none.
    pub depth: f64,
    /// Normal of the first shaded event (its film's or border's sphere normal, a separating
    /// film's averaged normal), else of the object hit; zero when none.
    pub normal: Vec3,
    /// Shaded events along the ray (up to where the walk stopped); for the physical model,
    /// along the whole path.
    pub shaded: u32,
    /// The denoiser's albedo (the physical model's; zero for the others), in `[0, 1]`: that
    /// of the path's first scattering vertex (a Plateau border, an object, the far field),
    /// weighted by the films' reflectance or transmittance on the way there, so that the
    /// pixel's mean is their Fresnel blend (Open Image Denoise's advice for specular
    /// surfaces); where the path leaves through films alone, the environment's radiance.
    pub albedo: Rgb,
    /// The normal at that vertex, facing the ray; zero in the far field's medium and where
    /// the path leaves.
    pub albedo_normal: Vec3,
}

/// Per-tile scratch: buffers reused for every ray, so a ray allocates nothing.
pub struct Scratch {
    pub events: Vec<Event>,
    pub state: RayState,
    pub stats: RenderStats,
}

impl Default for Scratch {
    fn default() -> Self {
        Scratch {
            events: Vec::with_capacity(256),
            state: RayState::new(),
            stats: RenderStats::default(),
        }
    }
}

/// What [`RenderScene::walk_ray`] saw of one ray.
#[derive(Clone, Copy, Debug)]
pub struct Walked {
    /// The first opaque object along the ray (the walk's end).
    pub obj: Option<ObjectHit>,
    /// Every event was walked (the visitor never stopped it).
    pub complete: bool,
    /// Distance to the first sphere event at `t >= 0`, else to the object; infinite when
    /// neither.
    pub depth: f64,
    /// Events visited whose decision was not [`Shade::Nothing`].
    pub shaded: u32,
}

impl Walked {
    /// The camera sample of a one-walk model: its colour and the normal of its first
    /// shaded event (else the object's), with this walk's depth and counts.
    pub fn sample(&self, rgb: Rgb, first_normal: Option<Vec3>) -> SampleResult {
        SampleResult {
            rgb,
            hit: self.depth.is_finite(),
            depth: self.depth,
            normal: first_normal
                .or(self.obj.map(|h| h.normal))
                .unwrap_or_else(Vec3::zeros),
            shaded: self.shaded,
            albedo: Rgb::BLACK,
            albedo_normal: Vec3::zeros(),
        }
    }
}

/// The scene every model renders, built once per frame: the bubbles with their BVH, the
/// opaque objects with their materials, the lights, the environment and the foam's
/// parameters (which the decision and the film thickness read).
pub struct RenderScene<'a> {
    pub geom: &'a GeometryFrame,
    pub bvh: Bvh,
    pub objects: Vec<Opaque>,
    pub lights: Lights,
    pub environment: Environment,
    pub foam: &'a ShadingParams,
    /// Offset for secondary-ray origins, relative to the scene's size.
    pub eps: f64,
}

impl<'a> RenderScene<'a> {
    pub fn new(
        geom: &'a GeometryFrame,
        view: &View,
        shader: &'a Shader,
        environment: Environment,
    ) -> Self {
        let bvh = Bvh::build(geom);
        let b = bvh.bounds();
        let mut scale = view.camera.position.abs().max();
        if !b.is_empty() {
            scale = scale.max(b.min.abs().max()).max(b.max.abs().max());
        }
        RenderScene {
            geom,
            bvh,
            objects: opaque_objects(&geom.objects, shader),
            lights: Lights::new(&view.lights),
            environment,
            foam: &shader.foam,
            eps: 1e-9 * (1.0 + scale),
        }
    }

    /// The one trace loop every model uses: collects the ray's sphere events up to the
    /// first opaque object (or `t_max`, and the border width beyond it, which the decision
    /// looks ahead into), sorts them, and walks them through the decision
    /// ([`crate::decide::walk`]), calling `visit(event, decision, state before it)` for
    /// each event at `t >= 0` until it returns `false`. Counts what it walked.
    ///
    /// `piece`: the length of ray gathered and walked at a time (infinite: all at once).
    /// A path segment of the physical model usually ends at its first border or film
    /// reflection, so gathering the whole ray through a deep foam would mostly be wasted.
    /// Each piece `[a, b)` gathers its events from `a - w` to `b + w` (`w` the border
    /// width), on the same ray so that every piece computes the same parameters, and the
    /// decision sees the events around it as in one walk (a test holds them equal).
    pub fn walk_ray(
        &self,
        ray: &Ray,
        t_max: f64,
        piece: f64,
        s: &mut Scratch,
        mut visit: impl FnMut(&Event, Shade, &RayState) -> bool,
    ) -> Walked {
        let obj = nearest(&self.objects, ray, 0.0, t_max);
        let t_end = obj.map_or(t_max, |h| h.t);
        // No sphere events past the bubbles' box: the last piece ends there.
        let t_last = t_end.min(self.bounds_exit(ray));
        let w = self.foam.plateau_width;
        let Scratch {
            events,
            state,
            stats,
        } = s;
        stats.rays_walked += 1;
        let mut shaded = 0;
        let mut first_event = None;
        let mut start = 0.0;
        let complete = loop {
            let end = (start + piece).min(t_last);
            let last = end >= t_last;
            events.clear();
            let mut tr = TraversalStats::default();
            // Where this piece's visits stop, and how far its events are gathered: a piece
            // ends at its end, or at `t_max`, with the events a border width past it that
            // the decision looks ahead into (a film's exit, say, whose next event is a
            // border's entry); the last piece before an object, or of an endless ray, is
            // visited to its last event.
            let (stop, gather_to) = if !last {
                (end, end + w)
            } else if obj.is_none() && t_end.is_finite() {
                (t_end, t_end + w)
            } else {
                (f64::INFINITY, t_end)
            };
            self.bvh
                .events_between(ray, (start - w).max(0.0), gather_to, events, &mut tr);
            sort_events(events);
            stats.bvh_nodes_visited += tr.nodes_visited;
            stats.spheres_tested += tr.spheres_tested;
            stats.sphere_events += events.len() as u64;
            let went_on = walk_between(events, ray, w, state, start, stop, |_, ev, sh, st| {
                first_event.get_or_insert(ev.t);
                match sh {
                    Shade::Film => stats.films += 1,
                    Shade::SeparatingFilm { .. } => stats.separating_films += 1,
                    Shade::PlateauBorder(_) => stats.plateau_borders += 1,
                    Shade::Nothing => return visit(ev, sh, st),
                }
                shaded += 1;
                visit(ev, sh, st)
            });
            if !went_on {
                break false;
            }
            if last {
                break true;
            }
            start = end;
        };
        stats.shaded_events += shaded as u64;
        let depth = first_event.or(obj.map(|h| h.t)).unwrap_or(f64::INFINITY);
        Walked {
            obj,
            complete,
            depth,
            shaded,
        }
    }

    /// Where `ray` leaves the box of all bubbles (0 if it never meets it or there are
    /// none).
    fn bounds_exit(&self, ray: &Ray) -> f64 {
        let b = self.bvh.bounds();
        if b.is_empty() {
            return 0.0;
        }
        match b.ray_span(ray, f64::INFINITY) {
            // A little past it: events on the box's faces are still gathered.
            Some((_, t1)) => t1 * (1.0 + 1e-12) + self.eps,
            None => 0.0,
        }
    }

    /// The thickness of the film shaded at `ev` (nm): the geometry's per-bubble
    /// `film_thickness_nm` when it has one (for a separating film, the mean of its two
    /// bubbles'; `state` is the state before the event, whose second sphere is the other
    /// bubble), else the shader's `foam.film_thickness_nm`.
    pub fn film_thickness_nm(&self, ev: &Event, shade: &Shade, state: &RayState) -> f64 {
        let Some(h) = &self.geom.film_thickness_nm else {
            return self.foam.film_thickness_nm;
        };
        let own = h[ev.sphere as usize] as f64;
        match (shade, state.get(1)) {
            (Shade::SeparatingFilm { .. }, Some(other)) => {
                0.5 * (own + h[other.sphere as usize] as f64)
            }
            _ => own,
        }
    }
}

/// The normal a shaded event reports (its sphere's, a separating film's averaged one).
pub fn shade_normal(ev: &Event, shade: &Shade) -> Vec3 {
    match shade {
        Shade::SeparatingFilm { normal, .. } => *normal,
        _ => ev.normal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::event::EventKind;
    use crate::state::Entered;
    use foam_testkit::synthetic::{foam_view, jammed_foam};

    #[test]
    fn film_thickness_comes_from_the_geometry_when_it_has_one() {
        let shader = Shader::parse(
            "format = \"foam.shader/1\"\n[foam]\nfilm_thickness_nm = 500\n",
            "t.toml",
        )
        .unwrap();
        let view = foam_view(4, 4, 1);
        let mut geom = GeometryFrame {
            id: vec![0, 1],
            center: vec![Vec3::zeros(), Vec3::x()],
            radius: vec![0.7, 0.7],
            clip_offsets: vec![0, 0, 0],
            ..Default::default()
        };
        let ev = Event {
            t: 1.0,
            kind: EventKind::Exit,
            sphere: 0,
            normal: Vec3::x(),
        };
        let mut state = RayState::new();
        for sphere in [0, 1] {
            state.enter(Entered {
                sphere,
                t: 0.0,
                normal: -Vec3::x(),
            });
        }
        let sep = Shade::SeparatingFilm {
            point: Vec3::zeros(),
            normal: Vec3::x(),
        };
        let none = RenderScene::new(&geom, &view, &shader, Environment::uniform([0.0; 3]));
        assert_eq!(none.film_thickness_nm(&ev, &Shade::Film, &state), 500.0);
        geom.film_thickness_nm = Some(vec![100.0, 300.0]);
        let per_bubble = RenderScene::new(&geom, &view, &shader, Environment::uniform([0.0; 3]));
        assert_eq!(
            per_bubble.film_thickness_nm(&ev, &Shade::Film, &state),
            100.0
        );
        assert_eq!(per_bubble.film_thickness_nm(&ev, &sep, &state), 200.0);
    }

    /// Walking a ray piece by piece must take the same decisions at the same events as one
    /// walk: the pieces' margins give the decision the events around each seam.
    #[test]
    fn a_ray_walked_in_pieces_meets_the_same_decisions() {
        let shader = Shader::parse(
            "format = \"foam.shader/1\"\n[foam]\nplateau_width = 0.02\n",
            "t.toml",
        )
        .unwrap();
        let view = foam_view(4, 4, 1);
        let geom = jammed_foam(3000, 2);
        let scene = RenderScene::new(&geom, &view, &shader, Environment::uniform([0.0; 3]));
        let mut rng = foam_core::Rng::seed_from_u64(3);
        let mut s = Scratch::default();
        let mut seams = 0;
        for _ in 0..400 {
            let origin = Vec3::new(
                rng.uniform(-0.6, 0.6),
                rng.uniform(-0.1, 1.1),
                rng.uniform(-0.6, 0.6),
            );
            let dir = crate::prism::uniform_sphere(&mut rng);
            let ray = Ray::new(origin, dir);
            let record = |piece: f64, s: &mut Scratch| {
                let mut seen = vec![];
                let w = scene.walk_ray(&ray, f64::INFINITY, piece, s, |ev, sh, st| {
                    let kind = match sh {
                        Shade::Film => 1,
                        Shade::SeparatingFilm { .. } => 2,
                        Shade::PlateauBorder(_) => 3,
                        Shade::Nothing => 0,
                    };
                    seen.push((ev.sphere, ev.kind, kind, st.len(), ev.t));
                    true
                });
                (seen, w.depth, w.complete)
            };
            let (whole, depth, complete) = record(f64::INFINITY, &mut s);
            let (pieces, depth_p, complete_p) = record(0.037, &mut s);
            assert_eq!(whole.len(), pieces.len());
            for (a, b) in whole.iter().zip(&pieces) {
                assert_eq!((a.0, a.1, a.2, a.3), (b.0, b.1, b.2, b.3));
                assert!((a.4 - b.4).abs() < 1e-9);
            }
            assert!((depth - depth_p).abs() < 1e-9 || depth == depth_p);
            assert_eq!(complete, complete_p);
            seams += usize::from(whole.len() > 20);
        }
        assert!(
            seams > 50,
            "rays long enough to cross several pieces: {seams}"
        );
    }
}
