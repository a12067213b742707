//! The integrator: walks one camera ray through the foam and the opaque objects and turns
//! the shading decisions of [`crate::decide`] into colour, for each shading model.

use crate::bvh::{Bvh, TraversalStats};
use crate::decide::{walk, Border, Shade};
use crate::event::{sort_events, Event};
use crate::objects::{nearest, occluded, opaque_objects, ObjectHit, Opaque};
use crate::plateau::{border_lobe, principal_direction};
use crate::scatter::{film_reflectance_at, reflect, thin_film_rgb};
use crate::state::RayState;
use crate::RenderStats;
use foam_core::{GeometryFrame, Ray, Vec3};
use foam_scene::{Light, Shader, ShaderModel, ShadingParams, View};

/// The ray stops when every channel of the weight it still carries (the share of what lies
/// behind that reaches the camera) is below this: whatever it would add is at most a
/// thousandth of the radiance behind, under the 1/255 step of an 8-bit image for radiance
/// up to about 4.
pub const WEIGHT_CUTOFF: f64 = 1e-3;

/// Exponent of the film highlight lobe `max(0, r·ω)^HIGHLIGHT_EXPONENT`, with `r` the mirror
/// direction and `ω` the direction to the light. A film is a perfect mirror, so a point or
/// directional light would be a single point in it; the lobe gives that point a small
/// size (half the peak at about 3°) and a peak of `R_film * I`, like a light source of
/// small angular size. A power of two, so that [`highlight_lobe`] computes it by squaring.
pub const HIGHLIGHT_EXPONENT: u32 = 512;

const _: () = assert!(
    HIGHLIGHT_EXPONENT.is_power_of_two(),
    "highlight_lobe squares: the exponent must be a power of two"
);

/// The lobe `max(0, x)^HIGHLIGHT_EXPONENT`, by squaring `log2(HIGHLIGHT_EXPONENT)` times.
#[inline]
pub fn highlight_lobe(x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let mut y = x.min(1.0);
    for _ in 0..HIGHLIGHT_EXPONENT.trailing_zeros() {
        y *= y;
    }
    y
}

/// What one camera sample gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleResult {
    /// Linear RGB.
    pub rgb: [f64; 3],
    /// The ray met a sphere event (at `t >= 0`) or an object.
    pub hit: bool,
    /// Distance to the first sphere event or object; infinite when none.
    pub depth: f64,
    /// Normal of the first shaded event (its film's or border's sphere normal, a separating
    /// film's averaged normal), else of the object hit; zero when none.
    pub normal: Vec3,
    /// Shaded events along the ray (up to where the walk stopped).
    pub shaded: u32,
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

/// A light as the shader sees it at a point.
#[derive(Clone, Copy, Debug)]
struct LightAt {
    /// Unit direction from the point towards the light.
    to_light: Vec3,
    /// Distance to the light (infinite for a directional light).
    distance: f64,
    intensity: [f64; 3],
}

fn light_at(light: &Light, p: &Vec3) -> LightAt {
    match light {
        // Point lights do not fall off with distance (choice): `intensity` is what arrives
        // at the scene, which is small next to its distance from the lights, as for the
        // directional lights. Shading then does not depend on the scene's unit.
        Light::Point {
            position,
            intensity,
        } => {
            let v = position - p;
            let distance = v.norm();
            let to_light = if distance > 0.0 {
                v / distance
            } else {
                Vec3::y()
            };
            LightAt {
                to_light,
                distance,
                intensity: *intensity,
            }
        }
        Light::Directional {
            direction,
            intensity,
        } => LightAt {
            to_light: -direction.normalize(),
            distance: f64::INFINITY,
            intensity: *intensity,
        },
    }
}

fn add_scaled(acc: &mut [f64; 3], w: &[f64; 3], c: &[f64; 3]) {
    for k in 0..3 {
        acc[k] += w[k] * c[k];
    }
}

/// Everything a frame's rendering reads, built once: the BVH, the opaque objects with their
/// materials, the lights and the shader parameters.
pub struct Scene<'a> {
    pub geom: &'a GeometryFrame,
    pub bvh: Bvh,
    pub objects: Vec<Opaque>,
    /// The view's lights, directional ones with unit directions.
    pub lights: Vec<Light>,
    pub environment: [f64; 3],
    pub model: ShaderModel,
    pub params: &'a ShadingParams,
    /// Sum of all light intensities (the diffusion term's base).
    light_sum: [f64; 3],
    /// Offset for shadow-ray origins, relative to the scene's size.
    eps: f64,
}

impl<'a> Scene<'a> {
    pub fn new(geom: &'a GeometryFrame, view: &'a View, shader: &'a Shader) -> Self {
        let bvh = Bvh::build(geom);
        let mut light_sum = [0.0; 3];
        for l in &view.lights {
            let i = l.intensity();
            for k in 0..3 {
                light_sum[k] += i[k];
            }
        }
        let b = bvh.bounds();
        let mut scale = view.camera.position.abs().max();
        if !b.is_empty() {
            scale = scale.max(b.min.abs().max()).max(b.max.abs().max());
        }
        Scene {
            geom,
            bvh,
            objects: opaque_objects(&geom.objects, shader),
            lights: view
                .lights
                .iter()
                .map(|l| match *l {
                    Light::Directional {
                        direction,
                        intensity,
                    } => Light::Directional {
                        direction: direction.normalize(),
                        intensity,
                    },
                    other => other,
                })
                .collect(),
            environment: view.environment,
            model: shader.model,
            params: &shader.foam,
            light_sum,
            eps: 1e-9 * (1.0 + scale),
        }
    }

    /// Collects the ray's sorted sphere events up to the first opaque object, which it
    /// returns.
    fn gather(&self, ray: &Ray, s: &mut Scratch) -> Option<ObjectHit> {
        let obj = nearest(&self.objects, ray, 0.0, f64::INFINITY);
        let t_max = obj.map_or(f64::INFINITY, |h| h.t);
        s.events.clear();
        let mut tr = TraversalStats::default();
        self.bvh.events(ray, t_max, &mut s.events, &mut tr);
        sort_events(&mut s.events);
        s.stats.primary_rays += 1;
        s.stats.bvh_nodes_visited += tr.nodes_visited;
        s.stats.spheres_tested += tr.spheres_tested;
        s.stats.sphere_events += s.events.len() as u64;
        s.stats.object_hits += u64::from(obj.is_some());
        obj
    }

    /// One camera sample under the scene's shading model.
    pub fn trace(&self, ray: &Ray, s: &mut Scratch) -> SampleResult {
        match self.model {
            ShaderModel::Kueck2002 => self.trace_kueck(ray, s),
            ShaderModel::Classify => self.trace_classify(ray, s),
            ShaderModel::Normals => self.trace_normals(ray, s),
        }
    }

    /// Depth and hit flag shared by all models: the first event at `t >= 0`, else the
    /// object.
    fn first_depth(events: &[Event], obj: &Option<ObjectHit>) -> f64 {
        events
            .iter()
            .find(|e| e.t >= 0.0)
            .map(|e| e.t)
            .or(obj.map(|h| h.t))
            .unwrap_or(f64::INFINITY)
    }

    fn shade_normal(ev: &Event, shade: &Shade) -> Vec3 {
        match shade {
            Shade::SeparatingFilm { normal, .. } => *normal,
            _ => ev.normal,
        }
    }

    /// The paper's shader (docs/model.md §9).
    fn trace_kueck(&self, ray: &Ray, s: &mut Scratch) -> SampleResult {
        let obj = self.gather(ray, s);
        let Scratch {
            events,
            state,
            stats,
        } = s;
        let p = self.params;
        let mut rgb = [0.0; 3];
        let mut weight = [1.0; 3];
        let mut normal = None;
        let mut shaded = 0;
        let complete = walk(events, ray, p.plateau_width, state, |_, ev, shade, st| {
            if !shade.is_shaded() {
                return true;
            }
            shaded += 1;
            normal.get_or_insert(Self::shade_normal(ev, &shade));
            match shade {
                Shade::Film => {
                    stats.films += 1;
                    self.film(&ray.at(ev.t), &ev.normal, ray, &mut rgb, &mut weight);
                }
                Shade::SeparatingFilm { point, normal } => {
                    stats.separating_films += 1;
                    self.film(&point, &normal, ray, &mut rgb, &mut weight);
                }
                Shade::PlateauBorder(b) => {
                    stats.plateau_borders += 1;
                    let point = ray.at(ev.t);
                    let mut ns = [Vec3::zeros(); 3];
                    let count = match b {
                        Border::Gap { prev_normal } => {
                            ns[0] = prev_normal;
                            ns[1] = ev.normal;
                            2
                        }
                        Border::Triple => {
                            // This exit's normal and the other two spheres' normals at the
                            // point (their radial directions: the border lies on all three).
                            ns[0] = ev.normal;
                            let mut c = 1;
                            for e in st.tracked().iter().skip(1).take(2) {
                                if let Some(n) = foam_core::try_normalize(
                                    point - self.geom.center[e.sphere as usize],
                                ) {
                                    ns[c] = n;
                                    c += 1;
                                }
                            }
                            c
                        }
                    };
                    self.border(&point, &ns[..count], ray, &mut rgb, &mut weight);
                }
                Shade::Nothing => {}
            }
            let go_on = weight.iter().any(|&w| w >= WEIGHT_CUTOFF);
            if !go_on {
                stats.early_exits += 1;
            }
            go_on
        });
        stats.shaded_events += shaded as u64;
        if complete {
            let behind = match obj {
                Some(h) => self.shade_object(ray, &h, stats),
                None => self.environment,
            };
            add_scaled(&mut rgb, &weight, &behind);
        }
        let depth = Self::first_depth(events, &obj);
        SampleResult {
            rgb,
            hit: depth.is_finite(),
            depth,
            normal: normal.or(obj.map(|h| h.normal)).unwrap_or_else(Vec3::zeros),
            shaded,
        }
    }

    /// A film at `point` with unit normal `n`: reflects the environment and the lights'
    /// highlights with the film reflectance; the ray carries on with the transmittance
    /// times `film_tint`.
    fn film(&self, point: &Vec3, n: &Vec3, ray: &Ray, rgb: &mut [f64; 3], weight: &mut [f64; 3]) {
        let p = self.params;
        let cos = n.dot(&ray.dir);
        let r = if p.interference {
            thin_film_rgb(cos, p.ior, p.film_thickness_nm)
        } else {
            [film_reflectance_at(cos, p.ior); 3]
        };
        let mut seen = self.environment;
        if !self.lights.is_empty() {
            let mirror = reflect(&ray.dir, n);
            for l in &self.lights {
                let la = light_at(l, point);
                let lobe = highlight_lobe(mirror.dot(&la.to_light));
                if lobe > 0.0 {
                    for (s, i) in seen.iter_mut().zip(la.intensity) {
                        *s += i * lobe;
                    }
                }
            }
        }
        for k in 0..3 {
            rgb[k] += weight[k] * r[k] * seen[k];
            weight[k] *= (1.0 - r[k]) * p.film_tint[k];
        }
    }

    /// A Plateau border at `point` between spheres with the given normals: each light's
    /// `cos^n` cone lobe plus the diffusion term, times `plateau_color`, weighted by the
    /// border's opacity; the ray carries on with `1 - opacity`.
    fn border(
        &self,
        point: &Vec3,
        normals: &[Vec3],
        ray: &Ray,
        rgb: &mut [f64; 3],
        weight: &mut [f64; 3],
    ) {
        let p = self.params;
        let mut light = [0.0; 3];
        if let Some(d) = principal_direction(normals) {
            for l in &self.lights {
                let la = light_at(l, point);
                // The light travels along -to_light; the camera lies back along the ray.
                let lobe = border_lobe(&-la.to_light, &-ray.dir, &d, p.plateau_exponent);
                for (acc, i) in light.iter_mut().zip(la.intensity) {
                    *acc += i * lobe;
                }
            }
        }
        for k in 0..3 {
            light[k] += p.diffusion * self.light_sum[k];
            let c = light[k] * p.plateau_color[k];
            rgb[k] += weight[k] * p.plateau_opacity * c;
            weight[k] *= 1.0 - p.plateau_opacity;
        }
    }

    /// Lambertian shading of an opaque object: `albedo * (environment + sum I max(0, n·ω)
    /// V)`. The uniform environment lights it as it would an unoccluded diffuse surface
    /// (irradiance `pi E` times `albedo / pi`); `V` is 0 when another opaque object (or the
    /// object itself) lies between the point and the light. Foam casts no shadows (choice:
    /// the paper's shader is local, and films pass almost all light).
    fn shade_object(&self, ray: &Ray, h: &ObjectHit, stats: &mut RenderStats) -> [f64; 3] {
        let o = &self.objects[h.object];
        let point = ray.at(h.t);
        let mut e = self.environment;
        let origin = point + h.normal * self.eps * (1.0 + h.t);
        for l in &self.lights {
            let la = light_at(l, &point);
            let cos = h.normal.dot(&la.to_light);
            if cos <= 0.0 {
                continue;
            }
            stats.shadow_rays += 1;
            let shadow = Ray {
                origin,
                dir: la.to_light,
            };
            if occluded(&self.objects, &shadow, 0.0, la.distance) {
                continue;
            }
            for (acc, i) in e.iter_mut().zip(la.intensity) {
                *acc += i * cos;
            }
        }
        [o.albedo[0] * e[0], o.albedo[1] * e[1], o.albedo[2] * e[2]]
    }

    /// Debug: R, G, B = the ray met at least one Plateau border, film, separating film
    /// (walked to the first opaque object, without the weight cut-off).
    fn trace_classify(&self, ray: &Ray, s: &mut Scratch) -> SampleResult {
        let obj = self.gather(ray, s);
        let Scratch {
            events,
            state,
            stats,
        } = s;
        let mut rgb = [0.0; 3];
        let mut normal = None;
        let mut shaded = 0;
        walk(
            events,
            ray,
            self.params.plateau_width,
            state,
            |_, ev, shade, _| {
                let channel = match shade {
                    Shade::PlateauBorder(_) => 0,
                    Shade::Film => 1,
                    Shade::SeparatingFilm { .. } => 2,
                    Shade::Nothing => return true,
                };
                rgb[channel] = 1.0;
                shaded += 1;
                normal.get_or_insert(Self::shade_normal(ev, &shade));
                true
            },
        );
        stats.shaded_events += shaded as u64;
        let depth = Self::first_depth(events, &obj);
        SampleResult {
            rgb,
            hit: depth.is_finite(),
            depth,
            normal: normal.or(obj.map(|h| h.normal)).unwrap_or_else(Vec3::zeros),
            shaded,
        }
    }

    /// Debug: the first shaded event's normal as `n * 0.5 + 0.5` (the outward sphere
    /// normal; a separating film's averaged normal); where no event is shaded before an
    /// opaque object, that object's normal (facing the camera); the environment colour
    /// where the ray meets nothing.
    fn trace_normals(&self, ray: &Ray, s: &mut Scratch) -> SampleResult {
        let obj = self.gather(ray, s);
        let Scratch {
            events,
            state,
            stats,
        } = s;
        let mut normal = None;
        walk(
            events,
            ray,
            self.params.plateau_width,
            state,
            |_, ev, shade, _| {
                if shade.is_shaded() {
                    normal = Some(Self::shade_normal(ev, &shade));
                    return false;
                }
                true
            },
        );
        let shaded = u32::from(normal.is_some());
        stats.shaded_events += shaded as u64;
        let normal = normal.or(obj.map(|h| h.normal));
        let rgb = match normal {
            Some(n) => [n.x * 0.5 + 0.5, n.y * 0.5 + 0.5, n.z * 0.5 + 0.5],
            None => self.environment,
        };
        let depth = Self::first_depth(events, &obj);
        SampleResult {
            rgb,
            hit: depth.is_finite(),
            depth,
            normal: normal.unwrap_or_else(Vec3::zeros),
            shaded,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_scene::Camera;

    /// The border's lobe as the renderer computes it, on a hand-worked case: a border
    /// along z (between spheres whose normals there are x and y), a directional light
    /// travelling down at 45° to the axis. The light goes on along the cone 135° from +z,
    /// so a camera below the border on that cone sees the whole lobe and one above, on the
    /// light's side, sees none (with opacity 1, no diffusion and a white border, what the
    /// ray takes is the lobe itself).
    #[test]
    fn a_border_sends_the_light_on_towards_a_camera_on_its_cone() {
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let view = View {
            camera: Camera {
                position: Vec3::new(0.0, 0.0, 10.0),
                look_at: Vec3::zeros(),
                up: Vec3::y(),
                fov_y_deg: 20.0,
            },
            width: 1,
            height: 1,
            samples: 1,
            lights: vec![Light::Directional {
                direction: Vec3::new(1.0, 0.0, -1.0),
                intensity: [1.0, 1.0, 1.0],
            }],
            environment: [0.0; 3],
        };
        let shader = Shader::parse(
            "format = \"foam.shader/1\"\n[foam]\nplateau_opacity = 1.0\ndiffusion = 0.0\nplateau_exponent = 30\n",
            "test-shader.toml",
        )
        .unwrap();
        let geom = GeometryFrame {
            clip_offsets: vec![0],
            ..GeometryFrame::default()
        };
        let scene = Scene::new(&geom, &view, &shader);
        let seen_from = |camera: Vec3| {
            let ray = Ray::new(camera, -camera);
            let (mut rgb, mut weight) = ([0.0; 3], [1.0; 3]);
            scene.border(
                &Vec3::zeros(),
                &[Vec3::x(), Vec3::y()],
                &ray,
                &mut rgb,
                &mut weight,
            );
            rgb
        };
        let below = seen_from(Vec3::new(0.0, h, -h) * 5.0);
        let above = seen_from(Vec3::new(0.0, h, h) * 5.0);
        for k in 0..3 {
            assert!((below[k] - 1.0).abs() < 1e-9, "below: {below:?}");
            assert!(above[k].abs() < 1e-9, "above: {above:?}");
        }
    }

    #[test]
    fn highlight_lobe_is_x_to_the_highlight_exponent() {
        for x in [0.0, 0.5, 0.99, 0.999, 1.0] {
            let want = f64::powi(x, HIGHLIGHT_EXPONENT as i32);
            assert!((highlight_lobe(x) - want).abs() < 1e-12);
        }
        assert_eq!(highlight_lobe(-0.3), 0.0);
        // Half the peak near 3 degrees, as the constant's doc says.
        let half = (0.5f64.ln() / HIGHLIGHT_EXPONENT as f64)
            .exp()
            .acos()
            .to_degrees();
        assert!((2.5..4.0).contains(&half), "{half}");
    }
}
