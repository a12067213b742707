//! The debug views: what the decision found along a camera ray ([`Classify`]) and the
//! normal it would shade with ([`Normals`]).

use super::Integrator;
use crate::color::Rgb;
use crate::decide::Shade;
use crate::scene::{shade_normal, RenderScene, SampleResult, Scratch};
use foam_core::{Ray, Vec3};

/// `classify`: R, G, B = the ray met at least one Plateau border, film, separating film
/// (walked to the first opaque object, without the weight cut-off).
pub struct Classify<'a> {
    pub scene: &'a RenderScene<'a>,
}

impl Integrator for Classify<'_> {
    fn trace(&self, ray: &Ray, _: u64, s: &mut Scratch) -> SampleResult {
        let mut rgb = Rgb::BLACK;
        let mut normal = None;
        let walked = self
            .scene
            .walk_ray(ray, f64::INFINITY, f64::INFINITY, s, |ev, shade, _| {
                let channel = match shade {
                    Shade::PlateauBorder(_) => 0,
                    Shade::Film => 1,
                    Shade::SeparatingFilm { .. } => 2,
                    Shade::Nothing => return true,
                };
                rgb.0[channel] = 1.0;
                normal.get_or_insert(shade_normal(ev, &shade));
                true
            });
        s.stats.object_hits += u64::from(walked.obj.is_some());
        walked.sample(rgb, normal)
    }
}

/// `normals`: the first shaded event's normal as `n * 0.5 + 0.5` (the outward sphere
/// normal; a separating film's averaged normal); where no event is shaded before an opaque
/// object, that object's normal (facing the camera); the environment where the ray meets
/// nothing.
pub struct Normals<'a> {
    pub scene: &'a RenderScene<'a>,
}

impl Integrator for Normals<'_> {
    fn trace(&self, ray: &Ray, _: u64, s: &mut Scratch) -> SampleResult {
        let mut normal = None;
        let walked = self
            .scene
            .walk_ray(ray, f64::INFINITY, f64::INFINITY, s, |ev, shade, _| {
                if shade.is_shaded() {
                    normal = Some(shade_normal(ev, &shade));
                    return false;
                }
                true
            });
        s.stats.object_hits += u64::from(walked.obj.is_some());
        let normal = normal.or(walked.obj.map(|h| h.normal));
        let rgb = match normal {
            Some(n) => Rgb([n.x * 0.5 + 0.5, n.y * 0.5 + 0.5, n.z * 0.5 + 0.5]),
            None => Rgb(self.scene.environment.radiance(&ray.dir)),
        };
        SampleResult {
            rgb,
            hit: walked.depth.is_finite(),
            depth: walked.depth,
            normal: normal.unwrap_or_else(Vec3::zeros),
            shaded: walked.shaded,
            albedo: Rgb::BLACK,
            albedo_normal: Vec3::zeros(),
        }
    }
}
