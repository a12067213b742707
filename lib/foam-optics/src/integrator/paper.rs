//! The paper's shader (docs/model.md §9): local, one ray per sample; films reflect the
//! environment and the lights' highlights, borders add the cone lobe of direct light and a
//! diffusion term.

use super::Integrator;
use crate::color::Rgb;
use crate::decide::{Border, Shade};
use crate::lights::highlight_lobe;
use crate::objects::{occluded, ObjectHit};
use crate::plateau::{border_lobe, principal_direction};
use crate::scatter::{film_reflectance_at, reflect, thin_film_rgb};
use crate::scene::{shade_normal, RenderScene, SampleResult, Scratch};
use crate::stats::RenderStats;
use foam_core::{Ray, Vec3};

/// The ray stops when every channel of the weight it still carries (the share of what lies
/// behind that reaches the camera) is below this: whatever it would add is at most a
/// thousandth of the radiance behind, under the 1/255 step of an 8-bit image for radiance
/// up to about 4.
pub const WEIGHT_CUTOFF: f64 = 1e-3;

/// The paper's shader over `scene`, with the one thing only it needs: the sum of the
/// lights' intensities (the diffusion term's base).
pub struct PaperShader<'a> {
    pub scene: &'a RenderScene<'a>,
    light_sum: Rgb,
}

impl<'a> PaperShader<'a> {
    pub fn new(scene: &'a RenderScene<'a>, lights: &[foam_scene::Light]) -> Self {
        let mut light_sum = Rgb::BLACK;
        for l in lights {
            light_sum += Rgb(l.intensity());
        }
        PaperShader { scene, light_sum }
    }
}

impl Integrator for PaperShader<'_> {
    fn trace(&self, ray: &Ray, _: u64, s: &mut Scratch) -> SampleResult {
        let mut rgb = Rgb::BLACK;
        let mut weight = Rgb::WHITE;
        let mut normal = None;
        let mut early_exit = false;
        let scene = self.scene;
        let centers = &scene.geom.center;
        let walked = scene.walk_ray(ray, f64::INFINITY, f64::INFINITY, s, |ev, shade, st| {
            if !shade.is_shaded() {
                return true;
            }
            normal.get_or_insert(shade_normal(ev, &shade));
            match shade {
                Shade::Film => {
                    let h = scene.film_thickness_nm(ev, &shade, st);
                    self.film(&ray.at(ev.t), &ev.normal, h, ray, &mut rgb, &mut weight)
                }
                Shade::SeparatingFilm { point, normal } => {
                    let h = scene.film_thickness_nm(ev, &shade, st);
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
            let go_on = weight.any(|w| w >= WEIGHT_CUTOFF);
            early_exit = !go_on;
            go_on
        });
        let stats = &mut s.stats;
        stats.early_exits += u64::from(early_exit);
        stats.object_hits += u64::from(walked.obj.is_some());
        if walked.complete {
            let behind = match walked.obj {
                Some(h) => self.shade_object(ray, &h, stats),
                None => Rgb(scene.environment.radiance(&ray.dir)),
            };
            rgb += weight * behind;
        }
        walked.sample(rgb, normal)
    }
}

impl PaperShader<'_> {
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
        rgb: &mut Rgb,
        weight: &mut Rgb,
    ) {
        let p = self.scene.foam;
        let cos = n.dot(&ray.dir);
        let r = if p.interference {
            Rgb(thin_film_rgb(cos, p.ior, thickness_nm))
        } else {
            Rgb::splat(film_reflectance_at(cos, p.ior))
        };
        let mirror = reflect(&ray.dir, n);
        let mut seen = Rgb(self.scene.environment.radiance(&mirror));
        for la in self.scene.lights.at(point) {
            let lobe = highlight_lobe(mirror.dot(&la.to_light));
            if lobe > 0.0 {
                seen += la.intensity * lobe;
            }
        }
        *rgb += *weight * r * seen;
        *weight *= (Rgb::WHITE - r) * Rgb(p.film_tint);
    }

    /// A Plateau border at `point` between spheres with the given normals: each light's
    /// `cos^n` cone lobe plus the diffusion term, times `plateau_color`, weighted by the
    /// border's opacity; the ray carries on with `1 - opacity`.
    fn border(&self, point: &Vec3, normals: &[Vec3], ray: &Ray, rgb: &mut Rgb, weight: &mut Rgb) {
        let p = self.scene.foam;
        let mut light = Rgb::BLACK;
        if let Some(d) = principal_direction(normals) {
            for la in self.scene.lights.at(point) {
                // The light travels along -to_light; the camera lies back along the ray.
                let lobe = border_lobe(&-la.to_light, &-ray.dir, &d, p.plateau_exponent);
                light += la.intensity * lobe;
            }
        }
        light += self.light_sum * p.diffusion;
        let c = light * Rgb(p.plateau_color);
        *rgb += *weight * p.plateau_opacity * c;
        *weight *= 1.0 - p.plateau_opacity;
    }

    /// Lambertian shading of an opaque object: `albedo * (environment + sum I max(0, n·ω)
    /// V)`. The environment lights it as it would an unoccluded diffuse surface
    /// (its irradiance over the hemisphere around the normal, over pi; `E` for a uniform
    /// environment `E`);
    /// `V` is 0 when another opaque object (or the object itself) lies between the point
    /// and the light. Foam casts no shadows (choice: the paper's shader is local, and films
    /// pass almost all light).
    fn shade_object(&self, ray: &Ray, h: &ObjectHit, stats: &mut RenderStats) -> Rgb {
        let scene = self.scene;
        let o = &scene.objects[h.object];
        let point = ray.at(h.t);
        let mut e = Rgb(scene.environment.diffuse(&h.normal));
        let origin = point + h.normal * scene.eps * (1.0 + h.t);
        for la in scene.lights.at(&point) {
            let cos = h.normal.dot(&la.to_light);
            if cos <= 0.0 {
                continue;
            }
            stats.shadow_rays += 1;
            let shadow = Ray {
                origin,
                dir: la.to_light,
            };
            if occluded(&scene.objects, &shadow, 0.0, la.distance) {
                continue;
            }
            e += la.intensity * cos;
        }
        Rgb(o.albedo) * e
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
            adaptive: foam_scene::Adaptive::default(),
            denoise: None,
            lights: vec![Light::Directional {
                direction: Vec3::new(1.0, 0.0, -1.0),
                intensity: [1.0, 1.0, 1.0],
                angle_deg: None,
            }],
            environment: [0.0; 3],
            environment_map: None,
            display: Default::default(),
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
        let scene = RenderScene::new(&geom, &view, &shader, Environment::uniform([0.0; 3]));
        let paper = PaperShader::new(&scene, &view.lights);
        let seen_from = |camera: Vec3| {
            let ray = Ray::new(camera, -camera);
            let (mut rgb, mut weight) = (Rgb::BLACK, Rgb::WHITE);
            paper.border(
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
}
