//! The physically based model (docs/model.md §10): a Monte Carlo path tracer over the
//! films and borders the decision reconstructs.
//!
//! A path starts at the camera and is walked like any ray. At a film it is reflected or
//! goes straight on, chosen by the film's reflectance (a transmission continues the same
//! walk); at a Plateau border it scatters by the border's phase function; at an opaque
//! object it bounces diffusely; in the far field's medium it scatters isotropically. At
//! each such scattering vertex one light, chosen in proportion to its intensity, is
//! sampled directly (next-event estimation: a shadow ray through the foam's films,
//! stopped by borders and objects); where the path leaves the scene it takes the
//! environment's radiance, and the radiance of any light it looks into. Lights are small
//! discs ([`crate::lights::light_angular_radius`], or their own `radius` or `angle`:
//! [`crate::lights::ConeLight`]), so a path that reaches one after film reflections,
//! which no shadow ray can follow, still brings its light; where both
//! strategies could find the same light they share it by the balance heuristic (Veach
//! 1997). An HDR environment map is one more light: next-event estimation draws
//! directions where it is bright ([`MapDistribution`]), and a path that leaves shares the
//! map's light with it the same way (a constant environment is not sampled: a path
//! finds it wherever it leaves). With `[physical] caustics = false`, a path that has
//! bounced off an object no longer takes a light it reaches through a film reflection: a
//! caustic, which only such chance paths find and which speckles; dropping it is a bias.
//! Russian roulette by the path's weight after [`ROULETTE_DEPTH`] scatterings, and a hard
//! stop at `[physical] max_depth`.

use super::Integrator;
use crate::color::Rgb;
use crate::decide::Shade;
use crate::environment::MapDistribution;
use crate::event::Event;
use crate::lights::{mis, Emitter, Lights};
use crate::materials::{sample_film, sample_lambert, Materials};
use crate::medium::{Collision, Medium};
use crate::objects::ObjectHit;
use crate::periodic::Periodic;
use crate::prism::{uniform_sphere, BorderPhase};
use crate::scatter::reflect;
use crate::scene::{RenderScene, SampleResult, Scratch};
use crate::state::RayState;
use foam_core::{Ray, Rng, Vec3};
use foam_scene::{PhysicalParams, Shader};
use std::f64::consts::FRAC_1_PI;

/// The density (and value) of isotropic scattering, per steradian: the far field's phase
/// function.
const ISOTROPIC: f64 = 0.25 * FRAC_1_PI;

/// Scatterings before Russian roulette may end a path.
pub const ROULETTE_DEPTH: u32 = 8;

/// How a path segment takes the decisions along it, given where it starts. A segment that
/// starts where the path scattered must not meet that same liquid again:
///
/// - After a Plateau border it starts in that border's liquid, which the decision sees as
///   the region inside three spheres (rule PB2): every exit of the oldest of them would be
///   "a border" again, though the border's scattering, the whole prism, is done. Until
///   the ray is first inside fewer than three spheres, border decisions are ignored.
/// - A separating film's point is the middle of the lens two spheres share along the ray;
///   a segment reflected there starts at that point, and along the mirrored direction
///   the lens's middle is the same point again. A separating film counts only when its
///   point lies ahead of the segment's origin.
///
/// (docs/model.md §10.) A camera ray starts outside the foam's liquid: nothing is ignored.
struct Departure {
    in_border: bool,
    origin: Vec3,
    dir: Vec3,
    /// Points closer than this ahead of the origin are taken to be at it.
    eps: f64,
}

impl Departure {
    fn new(ray: &Ray, from_border: bool, eps: f64) -> Self {
        Departure {
            in_border: from_border,
            origin: ray.origin,
            dir: ray.dir,
            eps,
        }
    }

    /// The decision as this segment takes it, given the state before the event.
    fn filter(&mut self, shade: Shade, state: &RayState) -> Shade {
        if self.in_border && state.len() < 3 {
            self.in_border = false;
        }
        match shade {
            Shade::PlateauBorder(_) if self.in_border => Shade::Nothing,
            Shade::SeparatingFilm { point, .. }
                if (point - self.origin).dot(&self.dir) <= self.eps =>
            {
                Shade::Nothing
            }
            other => other,
        }
    }
}

/// The path tracer over `scene`, with what only it needs: the materials, the far field's
/// medium, the length of ray it walks at a time, and, for the slab measurements, a
/// periodic cell.
pub struct PathTracer<'a> {
    pub scene: &'a RenderScene<'a>,
    pub materials: Materials,
    /// The far field as a scattering medium.
    pub medium: Option<Medium>,
    physical: &'a PhysicalParams,
    /// The length of ray walked at a time ([`RenderScene::walk_ray`]): eight mean bubble
    /// radii, so that a piece holds a few bubbles' events.
    piece: f64,
    /// Laterally periodic scenes (the slab measurements of [`crate::slab`]).
    periodic: Option<Periodic>,
    /// The environment map's distribution, when next-event estimation samples it.
    environment: Option<MapDistribution<'a>>,
    /// The scene's lights as next-event estimation picks them: with the environment map
    /// among them when it is sampled.
    lights: Lights,
}

/// The scattering at a vertex of the path: its density (and value: for the phase
/// functions and the Lambertian `cos/π` used here they are the same) and how the next
/// direction is drawn.
enum Lobe<'m> {
    /// A Plateau border's phase function, for a path that arrived along `incoming`.
    Border {
        phase: &'m BorderPhase,
        incoming: Vec3,
    },
    /// A Lambertian surface with unit normal `normal`.
    Lambert { normal: Vec3 },
    /// The far field's medium.
    Isotropic,
}

impl Lobe<'_> {
    /// Density per steradian towards `w`.
    fn density(&self, w: &Vec3) -> f64 {
        match self {
            Lobe::Border { phase, incoming } => phase.eval(incoming.dot(w)),
            Lobe::Lambert { normal } => normal.dot(w).max(0.0) * FRAC_1_PI,
            Lobe::Isotropic => ISOTROPIC,
        }
    }

    fn sample(&self, rng: &mut Rng) -> Vec3 {
        match self {
            Lobe::Border { phase, incoming } => {
                phase.sample(incoming, rng.next_f64(), rng.next_f64(), rng.next_f64())
            }
            Lobe::Lambert { normal } => sample_lambert(normal, rng.next_f64(), rng.next_f64()),
            Lobe::Isotropic => uniform_sphere(rng),
        }
    }
}

/// A scattering vertex: where the path scatters, the point the next segment and the shadow
/// ray start from (lifted off a surface), the share of the weight it keeps, and how it
/// scatters.
struct Vertex<'m> {
    point: Vec3,
    from: Vec3,
    albedo: Rgb,
    lobe: Lobe<'m>,
}

/// How a segment walked by [`PathTracer::walk_segment`] ended.
struct Segment {
    /// The opaque object it ended on.
    obj: Option<ObjectHit>,
    /// The visitor never stopped it.
    complete: bool,
    /// Where the far field's medium scattered it.
    collision: Option<Collision>,
    /// Distance to the first sphere event, object or collision on its first stretch (up to
    /// a periodic cell's side); infinite when none.
    depth: f64,
    /// Shaded events walked.
    shaded: u32,
}

impl<'a> PathTracer<'a> {
    pub fn new(scene: &'a RenderScene<'a>, shader: &'a Shader) -> Self {
        let materials = Materials::new(&shader.foam, &shader.physical);
        let geom = scene.geom;
        let medium = geom
            .far_field
            .as_ref()
            .and_then(|far| Medium::new(far, materials.border.albedo));
        let environment = scene
            .environment
            .map
            .as_ref()
            .and_then(MapDistribution::new);
        let lights = match &environment {
            Some(d) => scene.lights.with_environment(d.power()),
            None => scene.lights.clone(),
        };
        PathTracer {
            scene,
            materials,
            medium,
            physical: &shader.physical,
            piece: if geom.is_empty() {
                f64::INFINITY
            } else {
                let mean_radius = geom.radius.iter().sum::<f64>() / geom.len() as f64;
                (8.0 * mean_radius).max(4.0 * shader.foam.plateau_width)
            },
            periodic: None,
            environment,
            lights,
        }
    }

    /// Next-event estimation leaves the environment map alone: a path finds its light only
    /// where it leaves. For measurements that read the environment as where paths leave
    /// ([`crate::slab`]: red above, green below), and as the baseline that sampling the
    /// map is measured against.
    pub fn without_environment_sampling(mut self) -> Self {
        self.environment = None;
        self.lights = self.scene.lights.clone();
        self
    }

    /// The same scene repeated along `x` and `z` (see [`Periodic`]).
    pub fn with_periodic_sides(mut self, cell: Periodic) -> Self {
        self.periodic = Some(cell);
        self
    }
}

impl Integrator for PathTracer<'_> {
    fn trace(&self, camera_ray: &Ray, stream: u64, s: &mut Scratch) -> SampleResult {
        let scene = self.scene;
        let m = &self.materials;
        let mut rng = Rng::seed_from_u64(stream);
        let mut radiance = Rgb::BLACK;
        let mut beta = Rgb::WHITE;
        let mut ray = *camera_ray;
        // The camera ray's own depth and normal (the AOVs).
        let mut first: Option<(f64, Option<Vec3>)> = None;
        let mut first_normal = None;
        // The denoiser's albedo and normal: the first scattering vertex's (or the
        // environment's), set once.
        let mut aux: Option<(Rgb, Vec3)> = None;
        let mut shaded = 0;
        let mut scatterings = 0u32;
        let mut from_border = false;
        // The density (per steradian) with which the last scattering vertex drew the
        // path's direction, while nothing but straight film transmissions followed: then
        // next-event estimation could also have found a light this path meets, and the two
        // share it by multiple importance sampling. `None` from the camera and after a film
        // reflection (which no shadow ray follows).
        let mut nee_pdf: Option<f64> = None;
        // The path has bounced off an opaque object: with `[physical] caustics = false` it
        // no longer takes light it meets through a film's mirror reflection.
        let mut diffuse = false;
        loop {
            let on_camera_ray = first.is_none();
            // A film's mirror reflection (the point and the new direction), or the point
            // of a Plateau border.
            let mut mirror = None;
            let mut border = None;
            let seg = self.walk_segment(
                &mut ray,
                f64::INFINITY,
                from_border,
                true,
                &mut rng,
                s,
                |ray, ev, shade, st, rng| {
                    let (point, n) = match shade {
                        Shade::Nothing => return true,
                        Shade::PlateauBorder(_) => {
                            if on_camera_ray {
                                first_normal.get_or_insert(ev.normal);
                            }
                            border = Some((ray.at(ev.t), ev.normal));
                            return false;
                        }
                        Shade::Film => (ray.at(ev.t), ev.normal),
                        Shade::SeparatingFilm { point, normal } => (point, normal),
                    };
                    if on_camera_ray {
                        first_normal.get_or_insert(n);
                    }
                    let h = scene.film_thickness_nm(ev, &shade, st);
                    let r = m.film_reflectance(n.dot(&ray.dir), h);
                    let (reflects, factor) = sample_film(&r, rng.next_f64());
                    beta *= factor;
                    if reflects {
                        mirror = Some((point, reflect(&ray.dir, &n)));
                    }
                    !reflects
                },
            );
            shaded += seg.shaded;
            if on_camera_ray {
                s.stats.object_hits += u64::from(seg.obj.is_some());
                first = Some((seg.depth, first_normal.or(seg.obj.map(|h| h.normal))));
            }
            let (origin, dir) = if let Some((point, dir)) = mirror {
                from_border = false;
                nee_pdf = None;
                (point, dir)
            } else {
                let v = match (border, seg.obj, seg.collision) {
                    (Some((point, _)), _, _) => Vertex {
                        point,
                        from: point,
                        albedo: Rgb(m.border.albedo),
                        lobe: Lobe::Border {
                            phase: &m.border,
                            incoming: ray.dir,
                        },
                    },
                    (None, Some(h), _) => {
                        let point = ray.at(h.t);
                        Vertex {
                            point,
                            from: point + h.normal * (scene.eps * (1.0 + h.t)),
                            albedo: Rgb(scene.objects[h.object].albedo),
                            lobe: Lobe::Lambert { normal: h.normal },
                        }
                    }
                    (None, None, Some(c)) => {
                        s.stats.medium_scatterings += 1;
                        let point = ray.at(c.t);
                        Vertex {
                            point,
                            from: point,
                            albedo: Rgb(c.albedo),
                            lobe: Lobe::Isotropic,
                        }
                    }
                    (None, None, None) => {
                        // The environment and the lights this path looks into: all of
                        // their light when only mirrors led here, shared with next-event
                        // estimation otherwise (the environment where it is sampled).
                        // Without caustics, a path that came by a mirror after an object
                        // takes none of what next-event estimation treats as a light (the
                        // lights, a sampled map); a constant environment, no light, stays.
                        let caustic = diffuse && nee_pdf.is_none() && !self.physical.caustics;
                        let mut sky = Rgb(scene.environment.radiance(&ray.dir));
                        aux.get_or_insert((clamp01(beta * sky), Vec3::zeros()));
                        if let (Some(p), Some(env)) = (nee_pdf, &self.environment) {
                            let chosen = self.lights.environment_chosen();
                            sky *= mis(p, chosen * env.pdf(&ray.dir));
                        }
                        if !(caustic && self.environment.is_some()) {
                            radiance += beta * sky;
                        }
                        if caustic {
                            break;
                        }
                        for (cone, chosen) in self.lights.cones_at(&ray.origin) {
                            if cone.contains(&ray.dir) {
                                let w = nee_pdf.map_or(1.0, |p| mis(p, chosen * cone.pdf()));
                                radiance += beta * w * cone.radiance;
                            }
                        }
                        break;
                    }
                };
                // The scattering vertex: next-event estimation, the albedo, the next
                // direction.
                aux.get_or_insert_with(|| {
                    // Facing the ray; none in the medium.
                    let n = match (border, seg.obj) {
                        (Some((_, n)), _) => n,
                        (None, Some(h)) => h.normal,
                        (None, None) => Vec3::zeros(),
                    };
                    let n = if n.dot(&ray.dir) > 0.0 { -n } else { n };
                    (clamp01(beta * v.albedo), n)
                });
                from_border = matches!(v.lobe, Lobe::Border { .. });
                diffuse |= matches!(v.lobe, Lobe::Lambert { .. });
                let d = self.direct(&v, from_border, &mut rng, s);
                radiance += beta * v.albedo * d;
                beta *= v.albedo;
                let dir = v.lobe.sample(&mut rng);
                nee_pdf = Some(v.lobe.density(&dir));
                (v.from, dir)
            };
            scatterings += 1;
            if scatterings >= self.physical.max_depth {
                s.stats.paths_cut += 1;
                break;
            }
            if scatterings >= ROULETTE_DEPTH {
                let q = beta.max().min(1.0);
                if q < 1.0 {
                    if rng.next_f64() >= q {
                        break;
                    }
                    beta = beta / q;
                }
            }
            ray = Ray {
                origin: origin + dir * scene.eps,
                dir,
            };
        }
        s.stats.scatterings += scatterings as u64;
        let (depth, normal) = first.unwrap_or((f64::INFINITY, None));
        let (albedo, albedo_normal) = aux.unwrap_or((Rgb::BLACK, Vec3::zeros()));
        SampleResult {
            rgb: radiance,
            hit: depth.is_finite(),
            depth,
            normal: normal.unwrap_or_else(Vec3::zeros),
            shaded,
            albedo,
            albedo_normal,
        }
    }
}

/// `c` clamped to `[0, 1]` per channel: the range a denoiser's albedo must keep (a
/// coloured film's sampled weight may exceed 1).
fn clamp01(c: Rgb) -> Rgb {
    c.map(|x| x.clamp(0.0, 1.0))
}

impl PathTracer<'_> {
    /// Walks one segment of a path, or a shadow ray, from `ray` to `t_max` through the
    /// decisions as [`Departure`] takes them (`from_border`: the ray starts where a border
    /// scattered), calling `visit(ray, event, decision, state before it, rng)` at each
    /// shaded event until it returns `false`. It stops there, at an opaque object, or,
    /// with `track_medium`, where the far field's medium scatters (delta tracking; by the
    /// exponential's lack of memory, a collision drawn anew on the next segment is as good
    /// as this one). In a periodic scene, a ray that reaches the cell's side goes on from
    /// the opposite one (not a scattering); `ray` is left as its last stretch began.
    #[allow(clippy::too_many_arguments)]
    fn walk_segment(
        &self,
        ray: &mut Ray,
        t_max: f64,
        from_border: bool,
        track_medium: bool,
        rng: &mut Rng,
        s: &mut Scratch,
        mut visit: impl FnMut(&Ray, &Event, Shade, &RayState, &mut Rng) -> bool,
    ) -> Segment {
        let mut left = t_max;
        let mut from_border = from_border;
        let mut first_depth = None;
        let mut shaded = 0;
        loop {
            let side = match &self.periodic {
                Some(cell) => cell.to_side(ray),
                None => f64::INFINITY,
            };
            let reach = left.min(side);
            let collision = match (&self.medium, track_medium) {
                (Some(md), true) => md.collide(ray, reach, rng),
                _ => None,
            };
            let limit = collision.map_or(reach, |c| c.t);
            let r = *ray;
            let mut departure = Departure::new(&r, from_border, 4.0 * self.scene.eps);
            let walked = self
                .scene
                .walk_ray(&r, limit, self.piece, s, |ev, shade, st| {
                    match departure.filter(shade, st) {
                        Shade::Nothing => true,
                        shade => visit(&r, ev, shade, st, rng),
                    }
                });
            shaded += walked.shaded;
            let depth = walked.depth.min(collision.map_or(f64::INFINITY, |c| c.t));
            let depth = *first_depth.get_or_insert(depth);
            if walked.obj.is_some() || !walked.complete || collision.is_some() || side >= left {
                return Segment {
                    obj: walked.obj,
                    complete: walked.complete,
                    collision,
                    depth,
                    shaded,
                };
            }
            // On through the periodic cell's side.
            left -= side;
            ray.origin = ray.at(side);
            from_border = false;
        }
    }

    /// Next-event estimation at the vertex `v`: one light drawn (or the environment map),
    /// a direction in its cone (where the map is bright), and the light that arrives along
    /// it, shadowed by what lies between (from `v.from`), weighted against the path's own
    /// sampling by the balance heuristic. Zero without lights or when the vertex's density
    /// towards the light is zero.
    fn direct(&self, v: &Vertex, from_border: bool, rng: &mut Rng, s: &mut Scratch) -> Rgb {
        let Some((emitter, chosen)) = self.lights.pick_at(rng.next_f64(), &v.point) else {
            return Rgb::BLACK;
        };
        let (u1, u2) = (rng.next_f64(), rng.next_f64());
        let (w, radiance, pdf, distance) = match (emitter, &self.environment) {
            (Emitter::Cone(cone), _) => {
                let w = cone.sample(u1, u2);
                (w, cone.radiance, cone.pdf(), cone.distance_along(&w))
            }
            (Emitter::Environment, Some(env)) => {
                let e = env.sample(u1, u2);
                (e.dir, Rgb(e.radiance), e.pdf, f64::INFINITY)
            }
            // The environment is picked only where it is sampled.
            (Emitter::Environment, None) => unreachable!("an unsampled environment picked"),
        };
        let p = v.lobe.density(&w);
        if p <= 0.0 || pdf <= 0.0 {
            return Rgb::BLACK;
        }
        let t = self.transmittance(&v.from, &w, distance, from_border, rng, s);
        let light_pdf = chosen * pdf;
        let f = mis(light_pdf, p) / light_pdf * p;
        radiance * f * t
    }

    /// The share of the light arriving at `from` along `-to_light` (unit) from `distance`
    /// away that comes straight: the product of the transmittances of the films on the way;
    /// zero when a border or an opaque object is in the way (a border scatters what it
    /// does not reflect, and that light arrives by other paths), and the far field's medium's
    /// transmittance. `from_border`: `from` is where a border scattered (see
    /// [`Departure`]).
    fn transmittance(
        &self,
        from: &Vec3,
        to_light: &Vec3,
        distance: f64,
        from_border: bool,
        rng: &mut Rng,
        s: &mut Scratch,
    ) -> Rgb {
        let scene = self.scene;
        let m = &self.materials;
        s.stats.shadow_rays += 1;
        let mut ray = Ray {
            origin: from + to_light * scene.eps,
            dir: *to_light,
        };
        let start = ray;
        let mut t = Rgb::WHITE;
        let seg = self.walk_segment(
            &mut ray,
            distance,
            from_border,
            false,
            rng,
            s,
            |ray, ev, shade, st, _| {
                let n = match shade {
                    Shade::Nothing => return true,
                    Shade::PlateauBorder(_) => {
                        t = Rgb::BLACK;
                        return false;
                    }
                    Shade::Film => ev.normal,
                    Shade::SeparatingFilm { normal, .. } => normal,
                };
                let r =
                    m.film_reflectance(n.dot(&ray.dir), scene.film_thickness_nm(ev, &shade, st));
                t *= Rgb::WHITE - r;
                true
            },
        );
        if seg.obj.is_some() || !seg.complete {
            return Rgb::BLACK;
        }
        // The far field's share (ratio tracking), where any light gets through.
        if let (Some(md), true) = (&self.medium, t.any(|x| x > 0.0)) {
            t *= md.transmittance(&start, distance, rng);
        }
        t
    }
}
