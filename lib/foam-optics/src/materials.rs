//! What light does in the physically based model (docs/model.md §10) where the decision
//! ([`crate::decide`]) found liquid, kept apart from the integrator that follows the paths
//! (as pbrt keeps its BSDFs apart from its integrators):
//!
//! - a **film** is a thin dielectric sheet: light is reflected in the mirror direction or
//!   goes straight on, by the film's reflectance (the incoherent two-face sum per
//!   polarisation, or the spectrally averaged Airy reflectance when interference is on);
//!   it absorbs nothing;
//! - a **Plateau border** scatters by the phase function of a liquid prism
//!   ([`crate::prism`]), and absorbs by its albedo;
//! - an **opaque object** is Lambertian.

use crate::color::Rgb;
use crate::prism::{around, BorderPhase};
use crate::scatter::film_reflectance_polarised;
use foam_core::Vec3;
use foam_scene::{PhysicalParams, ShadingParams};

/// The physical model's scattering, built once per frame.
#[derive(Clone, Debug)]
pub struct Materials {
    ior: f64,
    interference: bool,
    /// The Plateau borders' phase function and albedo.
    pub border: BorderPhase,
}

impl Materials {
    /// The border prism's circles have the radius `plateau_width`: its cusps, where the
    /// films leave it, are then `plateau_width` apart, the width the decision gives a
    /// border (docs/model.md §10).
    pub fn new(foam: &ShadingParams, physical: &PhysicalParams) -> Self {
        Materials {
            ior: foam.ior,
            interference: foam.interference,
            border: BorderPhase::from_prism(foam.ior, foam.plateau_width, physical.absorption),
        }
    }

    /// A film's reflectance per colour channel for light at `cos_theta` (either sign) to
    /// its normal; the film transmits the rest.
    pub fn film_reflectance(&self, cos_theta: f64, thickness_nm: f64) -> Rgb {
        if self.interference {
            Rgb(crate::spectral::film_reflectance_rgb(
                cos_theta,
                self.ior,
                thickness_nm,
            ))
        } else {
            Rgb::splat(film_reflectance_polarised(cos_theta, self.ior))
        }
    }
}

/// Chooses between a film's reflection and its transmission with `u` uniform in `[0, 1)`:
/// reflection with probability `P` = the mean of the channels' reflectances `r`. Returns
/// whether it reflects and the factor the path's weight takes (`r / P` or `(1 - r) /
/// (1 - P)` per channel), so the expected weight is exactly `r` and `1 - r`: no light is
/// lost or made. With a grey film the factor is 1.
pub fn sample_film(r: &Rgb, u: f64) -> (bool, Rgb) {
    let p = r.mean();
    if u < p {
        (true, *r / p)
    } else {
        (false, (Rgb::WHITE - *r) / (1.0 - p))
    }
}

/// A direction drawn from the cosine-weighted hemisphere around `n` (unit), for a
/// Lambertian surface: its density `cos θ / π` cancels the BRDF `albedo / π` times the
/// cosine, so the path's weight takes just the albedo.
pub fn sample_lambert(n: &Vec3, u1: f64, u2: f64) -> Vec3 {
    around(n, u1.sqrt(), u2 * std::f64::consts::TAU)
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::Rng;

    #[test]
    fn the_film_choice_keeps_the_expected_weight() {
        let r = Rgb([0.02, 0.08, 0.2]);
        let mut rng = Rng::seed_from_u64(7);
        let (mut refl, mut trans) = (Rgb::BLACK, Rgb::BLACK);
        let n = 400_000;
        for _ in 0..n {
            let (is_r, f) = sample_film(&r, rng.next_f64());
            let acc = if is_r { &mut refl } else { &mut trans };
            *acc += f / n as f64;
        }
        for k in 0..3 {
            assert!((refl[k] - r[k]).abs() < 3e-3, "{refl:?}");
            assert!((trans[k] - (1.0 - r[k])).abs() < 3e-3, "{trans:?}");
        }
        // A grey film: the weight is untouched either way.
        let (_, f) = sample_film(&Rgb::splat(0.04), 0.01);
        assert_eq!(f, Rgb::WHITE);
        let (_, f) = sample_film(&Rgb::splat(0.04), 0.9);
        assert_eq!(f, Rgb::WHITE);
    }

    #[test]
    fn lambert_samples_are_cosine_distributed() {
        let n = Vec3::new(0.3, 0.9, -0.2).normalize();
        let mut rng = Rng::seed_from_u64(8);
        let count = 200_000;
        let mean_cos = (0..count)
            .map(|_| {
                let d = sample_lambert(&n, rng.next_f64(), rng.next_f64());
                assert!(d.dot(&n) >= -1e-12);
                d.dot(&n)
            })
            .sum::<f64>()
            / count as f64;
        // E[cos θ] under the density cos θ / π is 2/3.
        assert!((mean_cos - 2.0 / 3.0).abs() < 3e-3, "{mean_cos}");
    }
}
