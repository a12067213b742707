//! The paper's shader (docs/model.md §9): local, one ray per sample; films reflect the
//! environment and the lights' highlights, borders add the cone lobe of direct light and a
//! diffusion term.

use super::{add_scaled, light_at, SampleResult, Scene, Scratch};
use crate::decide::{Border, Shade};
use crate::objects::{occluded, ObjectHit};
use crate::plateau::{border_lobe, principal_direction};
use crate::scatter::{film_reflectance_at, reflect, thin_film_rgb};
use crate::RenderStats;
use foam_core::{Ray, Vec3};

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

impl Scene<'_> {
    pub(super) fn trace_kueck(&self, ray: &Ray, s: &mut Scratch) -> SampleResult {
        let mut rgb = [0.0; 3];
        let mut weight = [1.0; 3];
        let mut normal = None;
        let mut early_exit = false;
        let centers = &self.geom.center;
        let walked = self.walk_ray(ray, f64::INFINITY, f64::INFINITY, s, |ev, shade, st| {
            if !shade.is_shaded() {
                return true;
            }
            normal.get_or_insert(Self::shade_normal(ev, &shade));
            match shade {
                Shade::Film => {
                    let h = self.film_thickness_nm(ev, &shade, st);
                    self.film(&ray.at(ev.t), &ev.normal, h, ray, &mut rgb, &mut weight)
                }
                Shade::SeparatingFilm { point, normal } => {
                    let h = self.film_thickness_nm(ev, &shade, st);
                    self.film(&point, &normal, h, ray, &mut rgb, &mut weight)
                }
                Shade::PlateauBorder(b) => {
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
                                if let Some(n) =
                                    foam_core::try_normalize(point - centers[e.sphere as usize])
                                {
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
            early_exit = !go_on;
            go_on
        });
        let stats = &mut s.stats;
        stats.early_exits += u64::from(early_exit);
        stats.object_hits += u64::from(walked.obj.is_some());
        if walked.complete {
            let behind = match walked.obj {
                Some(h) => self.shade_object(ray, &h, stats),
                None => self.environment.radiance(&ray.dir),
            };
            add_scaled(&mut rgb, &weight, &behind);
        }
        walked.sample(rgb, normal)
    }

    /// A film at `point` with unit normal `n` and thickness `thickness_nm` (for
    /// interference): reflects the environment and the lights' highlights with the film
    /// reflectance; the ray carries on with the transmittance times `film_tint`.
    #[allow(clippy::too_many_arguments)]
    fn film(
        &self,
        point: &Vec3,
        n: &Vec3,
        thickness_nm: f64,
        ray: &Ray,
        rgb: &mut [f64; 3],
        weight: &mut [f64; 3],
    ) {
        let p = self.params;
        let cos = n.dot(&ray.dir);
        let r = if p.interference {
            thin_film_rgb(cos, p.ior, thickness_nm)
        } else {
            [film_reflectance_at(cos, p.ior); 3]
        };
        let mirror = reflect(&ray.dir, n);
        let mut seen = self.environment.radiance(&mirror);
        for l in &self.lights {
            let la = light_at(l, point);
            let lobe = highlight_lobe(mirror.dot(&la.to_light));
            if lobe > 0.0 {
                for (s, i) in seen.iter_mut().zip(la.intensity) {
                    *s += i * lobe;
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
    pub(super) fn border(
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
    /// V)`. The environment lights it as it would an unoccluded diffuse surface
    /// (its irradiance over the hemisphere around the normal, over pi; `E` for a uniform
    /// environment `E`);
    /// `V` is 0 when another opaque object (or the object itself) lies between the point
    /// and the light. Foam casts no shadows (choice: the paper's shader is local, and films
    /// pass almost all light).
    fn shade_object(&self, ray: &Ray, h: &ObjectHit, stats: &mut RenderStats) -> [f64; 3] {
        let o = &self.objects[h.object];
        let point = ray.at(h.t);
        let mut e = self.environment.diffuse(&h.normal);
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::Environment;
    use foam_core::GeometryFrame;
    use foam_scene::{Camera, Light, Shader, View};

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
            environment_map: None,
            camera_keys: vec![],
            lod: foam_scene::Lod::default(),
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
        let scene = Scene::new(&geom, &view, &shader, Environment::uniform([0.0; 3]));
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
