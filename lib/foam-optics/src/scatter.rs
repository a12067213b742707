//! Pure scattering math, separate from the shading models and from the integrator that
//! walks a ray (pbrt-v4's `scattering.h`): mirror reflection, refraction, the dielectric
//! Fresnel reflectance, and the two reflectances of a soap film (incoherent two-face sum
//! and coherent thin-film interference at one wavelength) with the Fresnel coefficients of
//! its faces, which `spectral` shares.

use foam_core::Vec3;

/// Mirror reflection of the propagation direction `d` about the unit normal `n` (either
/// orientation of `n` gives the same result).
pub fn reflect(d: &Vec3, n: &Vec3) -> Vec3 {
    d - n * (2.0 * d.dot(n))
}

/// Refraction of the propagation direction `d` (unit) through an interface with unit
/// normal `n` (either side) and relative index `eta = n_t / n_i` seen from the side `d`
/// comes from. `None` on total internal reflection.
pub fn refract(d: &Vec3, n: &Vec3, eta: f64) -> Option<Vec3> {
    // Orient the normal against the incoming direction.
    let (n, cos_i) = if d.dot(n) < 0.0 {
        (*n, -d.dot(n))
    } else {
        (-n, d.dot(n))
    };
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some(d / eta + n * (cos_i / eta - cos_t))
}

/// Unpolarised Fresnel reflectance of a dielectric interface.
///
/// `cos_theta_i` is the cosine between the incident direction (pointing away from the
/// surface, towards where the light comes from) and the normal; `eta = n_t / n_i` for light
/// arriving from the side the normal points to. When `cos_theta_i < 0` the light arrives
/// from the other side: the indices are flipped (pbrt's convention). Returns 1 on total
/// internal reflection.
pub fn fresnel_dielectric(cos_theta_i: f64, eta: f64) -> f64 {
    let (cos_i, eta) = if cos_theta_i < 0.0 {
        (-cos_theta_i, 1.0 / eta)
    } else {
        (cos_theta_i, eta)
    };
    let cos_i = cos_i.min(1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let r_par = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_par * r_par + r_perp * r_perp)
}

/// Reflectance of a film with two faces from the single-interface reflectance `r`,
/// summing all inter-reflections incoherently: `R + T²R + T²R³ + ... = 2R / (1 + R)` with
/// `T = 1 - R` (docs/model.md §9 choice). The film's transmittance is `1 -` this: a film absorbs
/// nothing.
pub fn film_reflectance(r: f64) -> f64 {
    2.0 * r / (1.0 + r)
}

/// The film reflectance used by the foam shader without interference: the two-face sum of
/// [`fresnel_dielectric`] for a film of index `ior` in air, at `cos_theta` (either sign:
/// both faces of a film are alike).
pub fn film_reflectance_at(cos_theta: f64, ior: f64) -> f64 {
    film_reflectance(fresnel_dielectric(cos_theta.abs(), ior))
}

/// The wavelengths (nm) that stand for the R, G and B channels in [`thin_film_rgb`]: the
/// CIE 1931 RGB primaries. One wavelength per channel is a **choice** that keeps the
/// colours saturated; a spectral integration would soften them.
pub const RGB_WAVELENGTHS_NM: [f64; 3] = [700.0, 546.1, 435.8];

/// Coherent reflectance of a film of index `ior` and thickness `thickness_nm` in air at
/// wavelength `lambda_nm`, for light arriving at `cos_theta` (either sign) to the normal:
/// the Airy sum for each polarisation, averaged. With `r` the interface's amplitude
/// reflection coefficient and `delta = 4 pi n d cos(theta_t) / lambda` the round-trip
/// phase, `R = 2 r² (1 - cos delta) / (1 - 2 r² cos delta + r⁴)`; the film absorbs nothing,
/// so `T = 1 - R`. A film much thinner than the wavelength reflects nothing (the black
/// film of a bursting bubble); averaged over `delta` this is [`film_reflectance`].
pub fn thin_film_reflectance(cos_theta: f64, ior: f64, thickness_nm: f64, lambda_nm: f64) -> f64 {
    let FilmInterface { cos_t, r_s, r_p } = film_interface(cos_theta, ior);
    let delta = 4.0 * std::f64::consts::PI * ior * thickness_nm * cos_t / lambda_nm;
    let c = delta.cos();
    let airy = |r: f64| {
        let r2 = r * r;
        2.0 * r2 * (1.0 - c) / (1.0 - 2.0 * r2 * c + r2 * r2)
    };
    0.5 * (airy(r_s) + airy(r_p))
}

/// The faces of a film of index `ior` (at least 1) in air, for light arriving from the
/// air: what the coherent film reflectances ([`thin_film_reflectance`] and
/// `spectral::film_reflectance_rgb`) share.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FilmInterface {
    /// Cosine of the refracted angle inside the film.
    pub cos_t: f64,
    /// Fresnel amplitude reflection coefficient of one face, s (perpendicular) polarisation.
    pub r_s: f64,
    /// The same for p (parallel) polarisation.
    pub r_p: f64,
}

/// [`FilmInterface`] at `cos_theta` (either sign: both faces of a film are alike). The two
/// faces reflect with amplitudes `r` and `-r`, so each polarisation's Airy sum needs only
/// `r²`.
pub fn film_interface(cos_theta: f64, ior: f64) -> FilmInterface {
    let cos_i = cos_theta.abs().min(1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (ior * ior);
    let cos_t = (1.0 - sin2_t).sqrt();
    FilmInterface {
        cos_t,
        r_s: (cos_i - ior * cos_t) / (cos_i + ior * cos_t),
        r_p: (ior * cos_i - cos_t) / (ior * cos_i + cos_t),
    }
}

/// A film's reflectance summing its inter-reflections incoherently **per polarisation**
/// (`2R/(1+R)` for s and for p, then averaged): the exact thick-film limit of the Airy sum
/// (its average over the phase), which the physically based model uses. The paper's
/// shader's [`film_reflectance_at`] averages the polarisations first; the two agree at
/// normal incidence and differ by about 0.01 towards grazing.
pub fn film_reflectance_polarised(cos_theta: f64, ior: f64) -> f64 {
    let f = film_interface(cos_theta, ior);
    let (a_s, a_p) = (f.r_s * f.r_s, f.r_p * f.r_p);
    0.5 * (film_reflectance(a_s) + film_reflectance(a_p))
}

/// [`thin_film_reflectance`] at the three [`RGB_WAVELENGTHS_NM`].
pub fn thin_film_rgb(cos_theta: f64, ior: f64, thickness_nm: f64) -> [f64; 3] {
    RGB_WAVELENGTHS_NM.map(|l| thin_film_reflectance(cos_theta, ior, thickness_nm, l))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_values_for_water() {
        let r = fresnel_dielectric(1.0, 1.33);
        let expect = (0.33f64 / 2.33).powi(2);
        assert!((r - expect).abs() < 1e-12, "{r} vs {expect}");
        assert!((r - 0.02006).abs() < 1e-5);
        let f = film_reflectance(r);
        assert!((f - 2.0 * expect / (1.0 + expect)).abs() < 1e-12);
        assert!((f - 0.03933).abs() < 1e-4, "{f}");
    }

    #[test]
    fn reflectance_plus_transmittance_is_one_and_in_range() {
        for k in 0..=100 {
            let c = k as f64 / 100.0;
            for ior in [1.0, 1.2, 1.33, 2.0] {
                let r = film_reflectance_at(c, ior);
                let t = 1.0 - r;
                assert!((0.0..=1.0).contains(&r) && (0.0..=1.0).contains(&t));
                assert!((r + t - 1.0).abs() < 1e-15);
                // The film reflects more than one face, less than a mirror.
                assert!(r >= fresnel_dielectric(c, ior) - 1e-15);
            }
        }
        assert_eq!(film_reflectance_at(0.7, 1.0), 0.0, "index 1: no interface");
    }

    #[test]
    fn grazing_limit_is_total_reflection() {
        assert!((fresnel_dielectric(0.0, 1.33) - 1.0).abs() < 1e-12);
        assert!(fresnel_dielectric(1e-6, 1.33) > 0.999);
        assert!(film_reflectance_at(1e-6, 1.33) > 0.999);
        // Reflectance grows toward grazing.
        assert!(fresnel_dielectric(0.2, 1.33) > fresnel_dielectric(0.8, 1.33));
    }

    #[test]
    fn indices_flip_from_the_inside() {
        // From inside water at normal incidence: the same value.
        assert!((fresnel_dielectric(-1.0, 1.33) - fresnel_dielectric(1.0, 1.33)).abs() < 1e-15);
        // Beyond the critical angle (sin > 1/1.33): total internal reflection.
        let cos = (1.0f64 - 0.8 * 0.8).sqrt();
        assert_eq!(fresnel_dielectric(-cos, 1.33), 1.0);
        // Outside at the same angle: partial.
        assert!(fresnel_dielectric(cos, 1.33) < 0.1);
    }

    #[test]
    fn the_polarised_incoherent_film_is_the_phase_average_of_the_airy_sum() {
        for cos in [1.0, 0.7, 0.3, 0.1] {
            let lambda = 550.0;
            let f = film_interface(cos, 1.33);
            let period = lambda / (2.0 * 1.33 * f.cos_t);
            let n = 4000;
            let mean = (0..n)
                .map(|k| {
                    let h = 3000.0 + period * (k as f64 + 0.5) / n as f64;
                    thin_film_reflectance(cos, 1.33, h, lambda)
                })
                .sum::<f64>()
                / n as f64;
            let got = film_reflectance_polarised(cos, 1.33);
            assert!((mean - got).abs() < 1e-6, "cos {cos}: {mean} vs {got}");
        }
        let normal = film_reflectance_polarised(1.0, 1.33);
        assert!((normal - film_reflectance_at(1.0, 1.33)).abs() < 1e-15);
    }

    #[test]
    fn reflect_and_refract() {
        let d = Vec3::new(1.0, -1.0, 0.0).normalize();
        let r = reflect(&d, &Vec3::y());
        assert!((r - Vec3::new(1.0, 1.0, 0.0).normalize()).norm() < 1e-15);
        assert_eq!(reflect(&d, &-Vec3::y()), r);
        // Snell: sin_t = sin_i / eta.
        let t = refract(&d, &Vec3::y(), 1.33).unwrap();
        assert!((t.norm() - 1.0).abs() < 1e-12);
        assert!((t.x - d.x / 1.33).abs() < 1e-12 && t.y < 0.0);
        // Out of water at 60 degrees: total internal reflection.
        let d = Vec3::new(60f64.to_radians().sin(), 60f64.to_radians().cos(), 0.0);
        assert!(refract(&d, &-Vec3::y(), 1.0 / 1.33).is_none());
    }

    #[test]
    fn airy_values_for_a_water_film() {
        // Quarter-wave film at normal incidence: the peak 4R/(1+R)² with R = (0.33/2.33)².
        let lambda = 550.0;
        let peak = thin_film_reflectance(1.0, 1.33, lambda / (4.0 * 1.33), lambda);
        assert!((peak - 0.0771).abs() < 5e-5, "{peak}");
        // The black film: R vanishes with the thickness, quadratically (R ≈ R₁δ²/(1-R₁)² for
        // a small round-trip phase δ).
        assert_eq!(thin_film_reflectance(1.0, 1.33, 0.0, lambda), 0.0);
        let r1 = fresnel_dielectric(1.0, 1.33);
        let mut previous = 0.0;
        for h in [0.01, 0.1, 1.0, 5.0, 20.0] {
            let r = thin_film_reflectance(1.0, 1.33, h, lambda);
            let delta = 4.0 * std::f64::consts::PI * 1.33 * h / lambda;
            let small_phase = r1 * delta * delta / (1.0 - r1).powi(2);
            assert!(r > previous, "R grows with h from 0: {r} at {h} nm");
            if h <= 1.0 {
                assert!((r / small_phase - 1.0).abs() < 1e-3, "{r} vs {small_phase}");
            }
            previous = r;
        }
        assert!(thin_film_reflectance(1.0, 1.33, 0.1, lambda) < 1e-5);
        // Averaged over one period of the phase: the incoherent 2R/(1+R) = 0.0393.
        let period = lambda / (2.0 * 1.33);
        let n = 1000;
        let mean = (0..n)
            .map(|k| thin_film_reflectance(1.0, 1.33, period * (k as f64 + 0.5) / n as f64, lambda))
            .sum::<f64>()
            / n as f64;
        assert!((mean - 0.0393).abs() < 5e-5, "{mean}");
    }

    #[test]
    fn thin_film_limits() {
        // Vanishing thickness: no reflection (destructive interference, the black film).
        assert!(thin_film_rgb(1.0, 1.33, 0.0)
            .iter()
            .all(|r| r.abs() < 1e-15));
        // Averaged over a full phase period it is the incoherent two-face sum.
        let lambda = 550.0;
        let period = lambda / (2.0 * 1.33);
        let n = 4000;
        let mean = (0..n)
            .map(|k| {
                thin_film_reflectance(
                    1.0,
                    1.33,
                    3000.0 + period * (k as f64 + 0.5) / n as f64,
                    lambda,
                )
            })
            .sum::<f64>()
            / n as f64;
        let incoherent = film_reflectance_at(1.0, 1.33);
        assert!((mean - incoherent).abs() < 1e-6, "{mean} vs {incoherent}");
        // Quarter-wave film: the maximum, 4R/(1+R)².
        let r = fresnel_dielectric(1.0, 1.33);
        let peak = thin_film_reflectance(1.0, 1.33, lambda / (4.0 * 1.33), lambda);
        assert!((peak - 4.0 * r / (1.0 + r).powi(2)).abs() < 1e-12);
        // Energy: within [0, 1] at every angle.
        for k in 0..=50 {
            for d in [100.0, 333.0, 500.0, 1200.0] {
                let rgb = thin_film_rgb(k as f64 / 50.0, 1.33, d);
                assert!(rgb.iter().all(|r| (0.0..=1.0).contains(r)), "{rgb:?}");
            }
        }
    }
}
