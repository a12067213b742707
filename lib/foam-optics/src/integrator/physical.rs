//! The physically based model (docs/model.md §10): a Monte Carlo path tracer over the
//! films and borders the decision reconstructs.
//!
//! A path starts at the camera and is walked like any ray. At a film it is reflected or
//! goes straight on, chosen by the film's reflectance (a transmission continues the same
//! walk); at a Plateau border it scatters by the border's phase function; at an opaque
//! object it bounces diffusely. Where it scatters off a border or an object, one light,
//! chosen in proportion to its intensity, is sampled directly (next-event estimation: a
//! shadow ray through the foam's films, stopped by borders and objects); where it leaves the scene it takes the environment's
//! radiance, and the radiance of any light it looks into. Lights are small discs
//! ([`light_angular_radius`]), so a path that reaches one after film reflections, which no
//! shadow ray can follow, still brings its light; where both strategies could find the
//! same light they share it by the balance heuristic (Veach 1997). Russian roulette by the
//! path's weight after [`ROULETTE_DEPTH`] scatterings, and a hard stop at
//! `[physical] max_depth`.

use super::{add_scaled, light_at, SampleResult, Scene, Scratch};
use crate::decide::Shade;
use crate::materials::{sample_film, sample_lambert, Materials};
use crate::prism::{around, uniform_sphere};
use crate::scatter::reflect;
use crate::state::RayState;
use foam_core::{Ray, Rng, Vec3};
use foam_scene::Light;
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

/// Where a path segment scattered.
enum Vertex {
    /// A film reflected it: the path goes on from `point` along `dir`.
    Mirror { point: Vec3, dir: Vec3 },
    /// A Plateau border at `point`.
    Border { point: Vec3 },
}

impl Scene<'_> {
    pub(super) fn trace_physical(
        &self,
        camera_ray: &Ray,
        stream: u64,
        s: &mut Scratch,
    ) -> SampleResult {
        let m = self.physical_materials();
        let mut rng = Rng::seed_from_u64(stream);
        let mut radiance = [0.0; 3];
        let mut beta = [1.0; 3];
        let mut ray = *camera_ray;
        // The camera ray's own depth and normal (the AOVs).
        let mut first: Option<(f64, Option<Vec3>)> = None;
        let mut first_normal = None;
        let mut shaded = 0;
        let mut scatterings = 0u32;
        let mut from_border = false;
        // The density (per steradian) with which the last border or object drew the
        // path's direction, while nothing but straight film transmissions followed: then
        // next-event estimation could also have found a light this path meets, and the two
        // share it by multiple importance sampling. `None` from the camera and after a film
        // reflection (which no shadow ray follows).
        let mut nee_pdf: Option<f64> = None;
        loop {
            let mut vertex = None;
            let on_camera_ray = first.is_none();
            let side = self.to_cell_side(&mut ray);
            // Where the far field's medium would scatter the path first (delta tracking);
            // the explicit foam is walked up to there. By the exponential's lack of
            // memory, a collision drawn anew on the next segment is as good as this one.
            let collision = self
                .medium
                .as_ref()
                .and_then(|md| md.collide(&ray, side, &mut rng));
            let limit = collision.map_or(side, |c| c.t);
            let mut departure = Departure::new(&ray, from_border, 4.0 * self.eps);
            let walked = self.walk_ray(&ray, limit, self.piece, s, |ev, shade, st| {
                let shade = departure.filter(shade, st);
                let (point, n) = match shade {
                    Shade::Nothing => return true,
                    Shade::PlateauBorder(_) => {
                        if on_camera_ray {
                            first_normal.get_or_insert(ev.normal);
                        }
                        vertex = Some(Vertex::Border {
                            point: ray.at(ev.t),
                        });
                        return false;
                    }
                    Shade::Film => (ray.at(ev.t), ev.normal),
                    Shade::SeparatingFilm { point, normal } => (point, normal),
                };
                if on_camera_ray {
                    first_normal.get_or_insert(n);
                }
                let r = m.film_reflectance(n.dot(&ray.dir), self.film_thickness_nm(ev, &shade, st));
                let (reflects, factor) = sample_film(&r, rng.next_f64());
                for k in 0..3 {
                    beta[k] *= factor[k];
                }
                if reflects {
                    vertex = Some(Vertex::Mirror {
                        point,
                        dir: reflect(&ray.dir, &n),
                    });
                }
                !reflects
            });
            shaded += walked.shaded;
            if on_camera_ray {
                s.stats.object_hits += u64::from(walked.obj.is_some());
                let depth = walked.depth.min(collision.map_or(f64::INFINITY, |c| c.t));
                first = Some((depth, first_normal.or(walked.obj.map(|h| h.normal))));
            }
            from_border = matches!(vertex, Some(Vertex::Border { .. }));
            let (origin, dir) = match vertex {
                Some(Vertex::Mirror { point, dir }) => {
                    nee_pdf = None;
                    (point, dir)
                }
                Some(Vertex::Border { point }) => {
                    let b = &m.border;
                    let phase = |w: &Vec3| b.eval(ray.dir.dot(w));
                    let d = self.direct(&point, &point, true, phase, &mut rng, s);
                    for k in 0..3 {
                        radiance[k] += beta[k] * b.albedo[k] * d[k];
                        beta[k] *= b.albedo[k];
                    }
                    let dir = b.sample(&ray.dir, rng.next_f64(), rng.next_f64(), rng.next_f64());
                    nee_pdf = Some(phase(&dir));
                    (point, dir)
                }
                None => match (walked.obj, collision) {
                    (Some(h), _) => {
                        let point = ray.at(h.t);
                        let albedo = self.objects[h.object].albedo;
                        let lift = point + h.normal * (self.eps * (1.0 + h.t));
                        let lambert = |w: &Vec3| h.normal.dot(w).max(0.0) * FRAC_1_PI;
                        let d = self.direct(&point, &lift, false, lambert, &mut rng, s);
                        for k in 0..3 {
                            radiance[k] += beta[k] * albedo[k] * d[k];
                            beta[k] *= albedo[k];
                        }
                        let dir = sample_lambert(&h.normal, rng.next_f64(), rng.next_f64());
                        nee_pdf = Some(lambert(&dir));
                        (lift, dir)
                    }
                    (None, Some(c)) => {
                        s.stats.medium_scatterings += 1;
                        let point = ray.at(c.t);
                        let d = self.direct(&point, &point, false, |_| ISOTROPIC, &mut rng, s);
                        for k in 0..3 {
                            radiance[k] += beta[k] * c.albedo[k] * d[k];
                            beta[k] *= c.albedo[k];
                        }
                        nee_pdf = Some(ISOTROPIC);
                        (point, uniform_sphere(&mut rng))
                    }
                    (None, None) if side.is_finite() => {
                        // On through the periodic cell's side: not a scattering.
                        ray.origin = ray.at(side);
                        from_border = false;
                        continue;
                    }
                    (None, None) => {
                        add_scaled(&mut radiance, &beta, &self.environment.radiance(&ray.dir));
                        // The lights this path looks into: all of their light when only
                        // mirrors led here, shared with next-event estimation otherwise.
                        for (l, chosen) in self.lights.iter().zip(&self.light_choice) {
                            let cone = ConeLight::at(l, &ray.origin, m.light_cos_max);
                            if cone.contains(&ray.dir) {
                                let w = nee_pdf.map_or(1.0, |p| mis(p, chosen * cone.pdf()));
                                for k in 0..3 {
                                    radiance[k] += beta[k] * w * cone.radiance[k];
                                }
                            }
                        }
                        break;
                    }
                },
            };
            scatterings += 1;
            if scatterings >= self.physical.max_depth {
                s.stats.paths_cut += 1;
                break;
            }
            if scatterings >= ROULETTE_DEPTH {
                let q = beta.iter().copied().fold(0.0, f64::max).min(1.0);
                if q < 1.0 {
                    if rng.next_f64() >= q {
                        break;
                    }
                    beta = beta.map(|b| b / q);
                }
            }
            ray = Ray {
                origin: origin + dir * self.eps,
                dir,
            };
        }
        s.stats.scatterings += scatterings as u64;
        let (depth, normal) = first.unwrap_or((f64::INFINITY, None));
        SampleResult {
            rgb: radiance,
            hit: depth.is_finite(),
            depth,
            normal: normal.unwrap_or_else(Vec3::zeros),
            shaded,
        }
    }

    /// What light does at films, borders and objects, which the scene builds for this model.
    fn physical_materials(&self) -> &Materials {
        self.materials
            .as_ref()
            .expect("the scene builds its materials for the physical model")
    }

    /// Next-event estimation where the path scatters at `point` with the density (and
    /// value: for the phase functions and the Lambertian `cos/π` used here they are the
    /// same) `density(w)` towards `w`: one light drawn, a direction in its cone, and the
    /// light that arrives along it, shadowed by what lies between (from `from`, `point`
    /// lifted off a surface), weighted against the path's own sampling by the balance
    /// heuristic. Zero without lights or when the density towards the light is zero.
    fn direct(
        &self,
        point: &Vec3,
        from: &Vec3,
        from_border: bool,
        density: impl Fn(&Vec3) -> f64,
        rng: &mut Rng,
        s: &mut Scratch,
    ) -> [f64; 3] {
        let m = self.physical_materials();
        let Some((l, chosen)) = self.pick_light(rng.next_f64()) else {
            return [0.0; 3];
        };
        let cone = ConeLight::at(l, point, m.light_cos_max);
        let w = cone.sample(rng.next_f64(), rng.next_f64());
        let p = density(&w);
        if p <= 0.0 {
            return [0.0; 3];
        }
        let t = self.transmittance(from, &w, cone.distance, from_border, rng, s);
        let light_pdf = chosen * cone.pdf();
        let f = mis(light_pdf, p) / light_pdf * p;
        std::array::from_fn(|k| f * cone.radiance[k] * t[k])
    }

    /// One light for next-event estimation, drawn with `u` in proportion to its
    /// intensity (the sum of its channels; all alike when every light is black), and the
    /// probability it had. `None` without lights.
    fn pick_light(&self, u: f64) -> Option<(&Light, f64)> {
        let mut acc = 0.0;
        for (l, &p) in self.lights.iter().zip(&self.light_choice) {
            acc += p;
            if u < acc {
                return Some((l, p));
            }
        }
        // u just below 1 with rounding in the sum: the last light.
        self.lights.last().zip(self.light_choice.last().copied())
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
    ) -> [f64; 3] {
        let m = self.physical_materials();
        s.stats.shadow_rays += 1;
        let mut ray = Ray {
            origin: from + to_light * self.eps,
            dir: *to_light,
        };
        let start = ray;
        let mut t = [1.0; 3];
        let mut left = distance;
        let mut from_border = from_border;
        loop {
            let side = self.to_cell_side(&mut ray);
            let mut departure = Departure::new(&ray, from_border, 4.0 * self.eps);
            let walked = self.walk_ray(&ray, left.min(side), self.piece, s, |ev, shade, st| {
                let shade = departure.filter(shade, st);
                let n = match shade {
                    Shade::Nothing => return true,
                    Shade::PlateauBorder(_) => {
                        t = [0.0; 3];
                        return false;
                    }
                    Shade::Film => ev.normal,
                    Shade::SeparatingFilm { normal, .. } => normal,
                };
                let r = m.film_reflectance(n.dot(&ray.dir), self.film_thickness_nm(ev, &shade, st));
                for k in 0..3 {
                    t[k] *= 1.0 - r[k];
                }
                true
            });
            if walked.obj.is_some() || !walked.complete {
                return [0.0; 3];
            }
            if side >= left {
                // The far field's share (ratio tracking), where any light gets through.
                if let (Some(md), true) = (&self.medium, t.iter().any(|&x| x > 0.0)) {
                    let medium = md.transmittance(&start, distance, rng);
                    t = t.map(|x| x * medium);
                }
                return t;
            }
            left -= side;
            ray.origin = ray.at(side);
            from_border = false;
        }
    }
}

/// The angular radius of every light in the physical model, radians: the half width at
/// half maximum of the paper's film highlight lobe ([`super::HIGHLIGHT_EXPONENT`]), so a
/// lamp has the same size in both models. A light of no size could not be seen in a
/// film: light that reaches a border or a surface after a film's mirror reflection would
/// be lost (no shadow ray can follow a mirror), and a deep foam would be darker than it is.
pub fn light_angular_radius() -> f64 {
    (0.5f64.ln() / super::HIGHLIGHT_EXPONENT as f64)
        .exp()
        .acos()
}

/// A light as a point of the scene sees it: a disc of uniform radiance filling the cone
/// of half angle [`light_angular_radius`] around the direction to it. Its radiance is set
/// so that the irradiance it gives a surface facing it is `pi * intensity` (the
/// convention under which a white diffuse plane facing a light of intensity `I` shows
/// `I`, as in the paper's model).
#[derive(Clone, Copy, Debug)]
struct ConeLight {
    axis: Vec3,
    cos_max: f64,
    radiance: [f64; 3],
    /// Distance to the light (infinite for a directional one).
    distance: f64,
}

impl ConeLight {
    /// `cos_max`: the cosine of [`light_angular_radius`].
    fn at(light: &Light, p: &Vec3, cos_max: f64) -> Self {
        let la = light_at(light, p);
        // Irradiance at normal incidence of a uniform cone: pi L sin²(alpha).
        let sin2 = 1.0 - cos_max * cos_max;
        ConeLight {
            axis: la.to_light,
            cos_max,
            radiance: la.intensity.map(|i| i / sin2),
            distance: la.distance,
        }
    }

    fn solid_angle(&self) -> f64 {
        std::f64::consts::TAU * (1.0 - self.cos_max)
    }

    /// Density (per steradian) of [`sample`](Self::sample).
    fn pdf(&self) -> f64 {
        1.0 / self.solid_angle()
    }

    /// A direction uniform in the cone.
    fn sample(&self, u1: f64, u2: f64) -> Vec3 {
        let cos = 1.0 - u1 * (1.0 - self.cos_max);
        around(&self.axis, cos, u2 * std::f64::consts::TAU)
    }

    fn contains(&self, dir: &Vec3) -> bool {
        dir.dot(&self.axis) >= self.cos_max
    }
}

/// The balance heuristic: the weight of a strategy with density `a` beside one with `b`.
fn mis(a: f64, b: f64) -> f64 {
    if a + b > 0.0 {
        a / (a + b)
    } else {
        0.0
    }
}
