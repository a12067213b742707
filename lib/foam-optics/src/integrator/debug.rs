//! The debug views: what the decision found along a camera ray (`classify`) and the
//! normal it would shade with (`normals`).

use super::{SampleResult, Scene, Scratch};
use crate::decide::Shade;
use foam_core::{Ray, Vec3};

impl Scene<'_> {
    /// R, G, B = the ray met at least one Plateau border, film, separating film (walked to
    /// the first opaque object, without the weight cut-off).
    pub(super) fn trace_classify(&self, ray: &Ray, s: &mut Scratch) -> SampleResult {
        let mut rgb = [0.0; 3];
        let mut normal = None;
        let walked = self.walk_ray(ray, f64::INFINITY, f64::INFINITY, s, |ev, shade, _| {
            let channel = match shade {
                Shade::PlateauBorder(_) => 0,
                Shade::Film => 1,
                Shade::SeparatingFilm { .. } => 2,
                Shade::Nothing => return true,
            };
            rgb[channel] = 1.0;
            normal.get_or_insert(Self::shade_normal(ev, &shade));
            true
        });
        s.stats.object_hits += u64::from(walked.obj.is_some());
        walked.sample(rgb, normal)
    }

    /// The first shaded event's normal as `n * 0.5 + 0.5` (the outward sphere normal; a
    /// separating film's averaged normal); where no event is shaded before an opaque
    /// object, that object's normal (facing the camera); the environment where the ray
    /// meets nothing.
    pub(super) fn trace_normals(&self, ray: &Ray, s: &mut Scratch) -> SampleResult {
        let mut normal = None;
        let walked = self.walk_ray(ray, f64::INFINITY, f64::INFINITY, s, |ev, shade, _| {
            if shade.is_shaded() {
                normal = Some(Self::shade_normal(ev, &shade));
                return false;
            }
            true
        });
        s.stats.object_hits += u64::from(walked.obj.is_some());
        let normal = normal.or(walked.obj.map(|h| h.normal));
        let rgb = match normal {
            Some(n) => [n.x * 0.5 + 0.5, n.y * 0.5 + 0.5, n.z * 0.5 + 0.5],
            None => self.environment.radiance(&ray.dir),
        };
        SampleResult {
            rgb,
            hit: walked.depth.is_finite(),
            depth: walked.depth,
            normal: normal.unwrap_or_else(Vec3::zeros),
            shaded: walked.shaded,
        }
    }
}
