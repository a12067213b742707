//! The reflectance of a soap film per RGB channel, averaged over the spectrum the channel
//! sees (docs/model.md §9, the film reflectance with `[foam] interference = true`).
//!
//! **Why.** [`crate::scatter::thin_film_rgb`] evaluates the Airy reflectance at one
//! wavelength per channel. That keeps a thin film's fringes saturated, but once the film is a few
//! wavelengths thick its reflectance swings between 0 and its peak many times across one
//! channel's band, and a single sample picks an arbitrary point of that swing: colours
//! alias, changing wildly with the thickness where a real film (or a camera) shows the
//! flat grey of the incoherent sum. Here a channel's value is the reflectance spectrum
//! weighted by the channel's sensitivity, which is what a sensor records.
//!
//! **The film.** A film of index `n` in air, `h` thick; light meets it at the angle θ and
//! travels inside at θ_t (sin θ = n sin θ_t). A face reflects the amplitude `r` (Fresnel,
//! separately for the s and p polarisations; the two faces give `r` and `-r`), so the
//! intensity reflected by one face is `a = r²`. One round trip inside delays a wave by the
//! phase δ = 4π n h cos θ_t / λ = 2π · 2 OPD / λ, with the optical path difference
//! OPD = n h cos θ_t. Summing the waves that leave after 0, 1, 2, … round trips (Airy)
//! gives the transmittance `T = (1 - a)² / (1 + a² - 2a cos δ)`, and `R = 1 - T`, since the
//! film absorbs nothing. The fraction is a Poisson kernel,
//! `1 / (1 - 2a cos δ + a²) = (1 + 2 Σ_{m≥1} a^m cos mδ) / (1 - a²)`, so
//!
//! `T = (1 - a)/(1 + a) · (1 + 2 Σ_{m≥1} a^m cos(m δ))`:
//!
//! a constant (the incoherent `1 - 2a/(1+a)`) plus harmonics of the fringe pattern whose
//! amplitude falls as `a^m`. `a` does not depend on λ (the index is taken as constant).
//!
//! **The channels.** The linear-sRGB sensitivity of channel `k` is
//! `w_k(λ) = Σ_j M_kj c̄_j(λ)`, with `M` the XYZ → linear-sRGB matrix of IEC 61966-2-1 and
//! `c̄ = (x̄, ȳ, z̄)` the CIE 1931 2° colour matching functions, here the multi-lobe
//! piecewise-Gaussian fit of Wyman, Sloan and Shirley (*Simple Analytic Approximations to
//! the CIE XYZ Color Matching Functions*, JCGT 2(2), 2013). Each `w_k` is divided by its
//! own integral over 360–830 nm, which white-balances the channels to the equal-energy
//! illuminant: a spectrally flat reflectance gives the same value in all three channels.
//! Averaging the series term by term,
//!
//! `R_k = ∫ w_k R dλ = 1 - (1 - a)/(1 + a) · (1 + 2 Σ_{m≥1} a^m C_k(2m · OPD))`,
//!
//! with `C_k(x) = ∫ w_k(λ) cos(2π x / λ) dλ`: the channel's coherence function (the cosine
//! transform of its band in wavenumber), which knows nothing of the film or the angle.
//! This is the idea of Belcour and Barla (*A Practical Extension to Microfacet Theory for
//! the Modeling of Varying Iridescence*, ACM TOG 36(4), 2017): filter the Airy series
//! against the sensor before rendering. They fit Gaussians to the sensitivities to get
//! `C_k` in closed form; here `C_k` is integrated numerically from the sensitivities
//! themselves, once per process, on a grid of `x` with [`COHERENCE_STEP_NM`] spacing,
//! and read back with linear interpolation.
//!
//! **How far the table goes (measured).** `C_k(0) = 1` by the normalisation. Up to
//! x = 2 µm `|C_k|` stays of order 1 (red's reaches 1.4: its negative lobe beats against
//! the positive one); the largest `|C_k|` over the next micrometre is 0.5 at 3 µm, 0.14 at
//! 4 µm, 0.03 at 6 µm and 6·10⁻³ at 8 µm: a channel's coherence length,
//! λ²/Δλ ≈ (550 nm)²/(100 nm) ≈ 3 µm. Beyond that the fit leaves a slow tail (2.6·10⁻³ at
//! 10 µm, 3·10⁻⁴ at 20 µm, 10⁻⁴ at 30 µm, 5·10⁻⁵ at 40 µm): each lobe of the fit changes
//! width at its peak, a jump in the second derivative whose transform decays only as a
//! power of `x`. The table stops at [`COHERENCE_MAX_NM`] = 40 µm, where
//! `|C_k| < 10⁻⁴` for good (a test checks this against direct integration out to
//! 100 µm), and `C_k` is 0 beyond: orders with `2m · OPD` past it are incoherent, and a
//! film with `2 n h cos θ_t` past it (about 15 µm of water at normal incidence) reflects
//! the incoherent `2a/(1+a)` per polarisation.
//!
//! **The series.** Terms are added while `a^m` exceeds [`SERIES_TOLERANCE`] and `2m · OPD`
//! lies in the table, at most [`MAX_ORDERS`] of them: a handful near normal incidence
//! (`a ≈ 0.02` for water). Near grazing incidence `a → 1` and the terms fall slowly; when
//! the sum stops before the table's end, the rest of the orders are added as a geometric
//! tail with the last `C_k` value, `C_k(2M · OPD) a^{M+1}/(1 - a)`, which is exact for a
//! vanishing film (every `C_k` is then 1, and `T = 1`, `R = 0` at any angle) and off by at
//! most `2 a^{M+1}/(1+a) · max|ΔC_k|` otherwise: under 10⁻³ except within 0.05° of
//! grazing on films under about 10 nm. The s and p results are averaged (unpolarised
//! light).
//!
//! **Accuracy.** Against direct integration of
//! [`crate::scatter::thin_film_reflectance`] over λ with the same weights, the difference
//! is at most 1.4·10⁻⁵ over the tests' films (0–12 µm, cos θ from 0.03 to 1, indices 1.33
//! and 1.5): the table's quadrature, its interpolation and its truncation together.
//!
//! **Cost.** Four or five orders of the sum a call near normal incidence, more toward
//! grazing; the table (40 001 nodes × 1 881 wavelengths) is built on the first call.
//! Timings: BENCHMARKS.md, Rendering.
//!
//! **Clamping.** The sRGB sensitivities have negative lobes (most, red's between about
//! 440 and 540 nm): the saturated spectra of interference lie partly outside the sRGB
//! gamut, and a channel can come out below 0 or, where the film reflects nearly
//! everything, above 1. [`film_reflectance_rgb`] clamps each channel into [0, 1], so a
//! film never reflects negative light nor more than arrives (and `1 - R` stays a valid
//! transmittance). The clamp is not small (measured on water films 0–3 µm): at normal
//! incidence red dips to -0.015 where green is 0.05 (films of about 450–500 nm), and
//! toward grazing incidence values reach -0.06 (cos θ = 0.15) and 1.12 (cos θ = 0.05).
//! The clamped colour is less saturated in that channel and its hue shifts a little.

use crate::scatter::{film_interface, FilmInterface};
use std::f64::consts::PI;
use std::sync::OnceLock;

/// The range of wavelengths the channels integrate over, nanometres (the CIE tables'
/// range; the fit is below 10⁻⁵ of its peak outside).
pub const LAMBDA_MIN_NM: f64 = 360.0;
pub const LAMBDA_MAX_NM: f64 = 830.0;

/// Spacing of the `C_k` table in `x` (nm). `C_k` oscillates with a period of at least
/// 360 nm, so linear interpolation is off by at most `Δx²/8 · (2π/360 nm)²·max∫|w_k|`,
/// under 7·10⁻⁵.
pub const COHERENCE_STEP_NM: f64 = 1.0;

/// Where the `C_k` table stops (nm): beyond it `|C_k| < 10⁻⁴` and it is taken as 0.
pub const COHERENCE_MAX_NM: f64 = 40_000.0;

/// The series stops once `a^m` is below this in both polarisations.
pub const SERIES_TOLERANCE: f64 = 1e-6;

/// The most orders of the series summed per polarisation (reached only near grazing
/// incidence on films of a few nanometres).
pub const MAX_ORDERS: usize = 2048;

/// The step of the trapezoidal rule that builds the table (nm): at 40 µm the integrand's
/// period at 400 nm is 4 nm, sixteen steps.
const TABLE_QUADRATURE_STEP_NM: f64 = 0.25;

/// The recurrence that builds the table restarts from an exact cosine this often, so its
/// rounding never accumulates over more than this many steps.
const RECURRENCE_RESTART: usize = 512;

/// XYZ → linear sRGB (IEC 61966-2-1), rows R, G, B.
const XYZ_TO_LINEAR_SRGB: [[f64; 3]; 3] = [
    [3.2406, -1.5372, -0.4986],
    [-0.9689, 1.8758, 0.0415],
    [0.0557, -0.2040, 1.0570],
];

/// One lobe of the Wyman–Sloan–Shirley fit: a Gaussian of peak 1 at `mu_nm` whose width
/// differs on each side, given as inverse standard deviations (the paper's listing).
fn lobe(lambda_nm: f64, mu_nm: f64, inv_sigma_below: f64, inv_sigma_above: f64) -> f64 {
    let t = (lambda_nm - mu_nm)
        * if lambda_nm < mu_nm {
            inv_sigma_below
        } else {
            inv_sigma_above
        };
    (-0.5 * t * t).exp()
}

/// The CIE 1931 2° colour matching functions `(x̄, ȳ, z̄)` at `lambda_nm`: the multi-lobe
/// fit of Wyman, Sloan and Shirley, JCGT 2(2), 2013 (within a few per cent of the
/// tables).
pub fn cie_xyz_1931(lambda_nm: f64) -> [f64; 3] {
    let l = lambda_nm;
    [
        0.362 * lobe(l, 442.0, 0.0624, 0.0374) + 1.056 * lobe(l, 599.8, 0.0264, 0.0323)
            - 0.065 * lobe(l, 501.1, 0.0490, 0.0382),
        0.821 * lobe(l, 568.8, 0.0213, 0.0247) + 0.286 * lobe(l, 530.9, 0.0613, 0.0322),
        1.217 * lobe(l, 437.0, 0.0845, 0.0278) + 0.681 * lobe(l, 459.0, 0.0385, 0.0725),
    ]
}

/// The linear-sRGB channel sensitivities at `lambda_nm`, not normalised: the
/// XYZ → linear-sRGB matrix applied to [`cie_xyz_1931`]. Negative in places.
pub fn channel_sensitivity(lambda_nm: f64) -> [f64; 3] {
    let c = cie_xyz_1931(lambda_nm);
    XYZ_TO_LINEAR_SRGB.map(|row| row[0] * c[0] + row[1] * c[1] + row[2] * c[2])
}

/// The channel weights `w_k(lambda_nm)`: [`channel_sensitivity`] with each channel divided
/// by its integral over [`LAMBDA_MIN_NM`]..[`LAMBDA_MAX_NM`] (equal-energy white balance:
/// each integrates to 1).
pub fn channel_weights(lambda_nm: f64) -> [f64; 3] {
    let integral = coherence_table().sensitivity_integral;
    let s = channel_sensitivity(lambda_nm);
    [0, 1, 2].map(|k| s[k] / integral[k])
}

/// `C_k(x)` tabulated at `x = j · COHERENCE_STEP_NM`, `j = 0..=COHERENCE_MAX_NM / step`.
struct CoherenceTable {
    values: Vec<[f32; 3]>,
    /// `∫ channel_sensitivity` by the table's quadrature, per channel.
    sensitivity_integral: [f64; 3],
}

fn coherence_table() -> &'static CoherenceTable {
    static TABLE: OnceLock<CoherenceTable> = OnceLock::new();
    TABLE.get_or_init(build_coherence_table)
}

/// Integrates `C_k(x_j) = ∫ w_k(λ) cos(2π x_j / λ) dλ` for every node `x_j` by the
/// trapezoidal rule in λ. For each λ the cosines along the `x` grid come from rotating
/// `(cos, sin)` by the fixed angle `2π Δx / λ`, restarted from an exact value every
/// [`RECURRENCE_RESTART`] nodes. Serial and in a fixed order: the same bytes every run.
fn build_coherence_table() -> CoherenceTable {
    let intervals = ((LAMBDA_MAX_NM - LAMBDA_MIN_NM) / TABLE_QUADRATURE_STEP_NM).round() as usize;
    let nodes = (COHERENCE_MAX_NM / COHERENCE_STEP_NM).round() as usize + 1;
    let mut sums = vec![[0.0f64; 3]; nodes];
    let mut integral = [0.0f64; 3];
    for i in 0..=intervals {
        let lambda = LAMBDA_MIN_NM + i as f64 * TABLE_QUADRATURE_STEP_NM;
        let end = if i == 0 || i == intervals { 0.5 } else { 1.0 };
        let s = channel_sensitivity(lambda).map(|v| v * end * TABLE_QUADRATURE_STEP_NM);
        for k in 0..3 {
            integral[k] += s[k];
        }
        let angle = 2.0 * PI * COHERENCE_STEP_NM / lambda;
        let (sin_step, cos_step) = angle.sin_cos();
        let (mut sin, mut cos) = (0.0f64, 1.0f64);
        for (j, sum) in sums.iter_mut().enumerate() {
            if j % RECURRENCE_RESTART == 0 {
                (sin, cos) = (angle * j as f64).sin_cos();
            }
            for k in 0..3 {
                sum[k] += s[k] * cos;
            }
            (sin, cos) = (
                sin * cos_step + cos * sin_step,
                cos * cos_step - sin * sin_step,
            );
        }
    }
    let values = sums
        .iter()
        .map(|c| [0, 1, 2].map(|k| (c[k] / integral[k]) as f32))
        .collect();
    CoherenceTable {
        values,
        sensitivity_integral: integral,
    }
}

/// `C_k(x)` by linear interpolation in the table, for `x_nm ≥ 0`; `None` at or beyond its
/// end (and for NaN), where it is taken as 0.
#[inline]
fn coherence_at(values: &[[f32; 3]], x_nm: f64) -> Option<[f64; 3]> {
    let u = x_nm * (1.0 / COHERENCE_STEP_NM);
    if u.is_nan() || u >= (values.len() - 1) as f64 {
        return None;
    }
    let j = u as usize;
    let (c0, c1) = (values[j], values[j + 1]);
    let f = u - j as f64;
    Some([0, 1, 2].map(|k| c0[k] as f64 + f * (c1[k] as f64 - c0[k] as f64)))
}

/// The channels' coherence functions `C_k(x) = ∫ w_k(λ) cos(2π x / λ) dλ` at the path
/// difference `x_nm` (nm, either sign): 1 at 0, 0 from [`COHERENCE_MAX_NM`] on.
pub fn channel_coherence(x_nm: f64) -> [f64; 3] {
    coherence_at(&coherence_table().values, x_nm.abs()).unwrap_or([0.0; 3])
}

/// The spectrally averaged reflectance of a film of index `ior` (at least 1) and thickness
/// `thickness_nm` in air, per linear-sRGB channel, for unpolarised light arriving at
/// `cos_theta` (either sign) to the normal; each channel clamped into [0, 1] (see the
/// module documentation). A table look-up per order of the series, no allocation once
/// the table is built (on the first call).
pub fn film_reflectance_rgb(cos_theta: f64, ior: f64, thickness_nm: f64) -> [f64; 3] {
    film_reflectance_rgb_unclamped(cos_theta, ior, thickness_nm).map(|r| r.clamp(0.0, 1.0))
}

/// [`film_reflectance_rgb`] before the clamp.
fn film_reflectance_rgb_unclamped(cos_theta: f64, ior: f64, thickness_nm: f64) -> [f64; 3] {
    let values = &coherence_table().values[..];
    let FilmInterface { cos_t, r_s, r_p } = film_interface(cos_theta, ior);
    // No interface at all (index 1 at grazing incidence gives 0/0): nothing reflected.
    let intensity = |r: f64| if r.is_finite() { (r * r).min(1.0) } else { 0.0 };
    let a = [intensity(r_s), intensity(r_p)];
    let order_step_nm = 2.0 * ior * thickness_nm.max(0.0) * cos_t;
    let mut power = [1.0f64; 2];
    let mut sums = [[0.0f64; 3]; 2];
    let mut last = [1.0f64; 3];
    let mut tail = true;
    for m in 1..=MAX_ORDERS {
        let Some(c) = coherence_at(values, m as f64 * order_step_nm) else {
            tail = false;
            break;
        };
        for p in 0..2 {
            power[p] *= a[p];
            for k in 0..3 {
                sums[p][k] += power[p] * c[k];
            }
        }
        last = c;
        if power[0].max(power[1]) < SERIES_TOLERANCE {
            break;
        }
    }
    let mut r = [0.0f64; 3];
    for p in 0..2 {
        let inv = 1.0 / (1.0 + a[p]);
        let direct = (1.0 - a[p]) * inv;
        // 2 Σ_{m>M} a^m C_M times the prefactor (1 - a)/(1 + a), finite at a = 1.
        let tail_weight = if tail {
            2.0 * power[p] * a[p] * inv
        } else {
            0.0
        };
        for k in 0..3 {
            let t = direct * (1.0 + 2.0 * sums[p][k]) + tail_weight * last[k];
            r[k] += 0.5 * (1.0 - t);
        }
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scatter;

    /// `∫ channel_sensitivity(λ) f(λ) dλ / ∫ channel_sensitivity` by the trapezoidal rule
    /// with `step_nm`: the direct spectral average the table must agree with.
    fn spectral_average(step_nm: f64, f: impl Fn(f64) -> f64) -> [f64; 3] {
        let intervals = ((LAMBDA_MAX_NM - LAMBDA_MIN_NM) / step_nm).round() as usize;
        let (mut num, mut den) = ([0.0f64; 3], [0.0f64; 3]);
        for i in 0..=intervals {
            let lambda =
                LAMBDA_MIN_NM + (LAMBDA_MAX_NM - LAMBDA_MIN_NM) * i as f64 / intervals as f64;
            let end = if i == 0 || i == intervals { 0.5 } else { 1.0 };
            let s = channel_sensitivity(lambda);
            let v = f(lambda);
            for k in 0..3 {
                num[k] += end * s[k] * v;
                den[k] += end * s[k];
            }
        }
        [0, 1, 2].map(|k| num[k] / den[k])
    }

    /// The thick-film limit: each polarisation's incoherent two-face sum `2a/(1+a)`,
    /// averaged.
    fn incoherent_by_polarisation(cos_theta: f64, ior: f64) -> f64 {
        let f = film_interface(cos_theta, ior);
        [f.r_s, f.r_p]
            .map(|r| 2.0 * r * r / (1.0 + r * r))
            .iter()
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn white_balance_and_coherence_at_zero() {
        assert_eq!(channel_coherence(0.0), [1.0; 3]);
        // Each weight integrates to 1, by a finer rule than the table's.
        let step = 0.01;
        let intervals = ((LAMBDA_MAX_NM - LAMBDA_MIN_NM) / step).round() as usize;
        let mut integral_of_weights = [0.0f64; 3];
        for i in 0..=intervals {
            let end = if i == 0 || i == intervals { 0.5 } else { 1.0 };
            let w = channel_weights(LAMBDA_MIN_NM + i as f64 * step);
            for k in 0..3 {
                integral_of_weights[k] += end * step * w[k];
            }
        }
        assert!(
            integral_of_weights.iter().all(|v| (v - 1.0).abs() < 1e-6),
            "{integral_of_weights:?}"
        );
        // ... and a flat spectrum is white: the same value in every channel, although the
        // unnormalised sensitivities integrate to different values (sRGB's white is D65).
        let flat = spectral_average(0.1, |_| 0.37);
        assert!(flat.iter().all(|v| (v - 0.37).abs() < 1e-12), "{flat:?}");
        let integral = coherence_table().sensitivity_integral;
        assert!(
            (integral[0] / integral[2] - 1.0).abs() > 0.1,
            "{integral:?}"
        );
        // sRGB's red is mostly x̄, blue mostly z̄: the weights peak where they should.
        let peak = |k: usize| {
            (360..=830)
                .max_by(|&a, &b| {
                    channel_weights(a as f64)[k].total_cmp(&channel_weights(b as f64)[k])
                })
                .unwrap()
        };
        assert!((600..=620).contains(&peak(0)), "red peak {}", peak(0));
        assert!((530..=560).contains(&peak(1)), "green peak {}", peak(1));
        assert!((440..=460).contains(&peak(2)), "blue peak {}", peak(2));
    }

    #[test]
    fn table_matches_direct_integration_of_the_coherence() {
        for x in [
            0.5, 137.3, 400.0, 1000.0, 2718.2, 5000.0, 12_345.6, 31_000.0, 39_999.5,
        ] {
            let table = channel_coherence(x);
            let direct = spectral_average(0.02, |l| (2.0 * PI * x / l).cos());
            for k in 0..3 {
                assert!(
                    (table[k] - direct[k]).abs() < 1e-4,
                    "x {x}: table {table:?} direct {direct:?}"
                );
            }
        }
        assert_eq!(channel_coherence(COHERENCE_MAX_NM), [0.0; 3]);
        assert_eq!(channel_coherence(-1000.0), channel_coherence(1000.0));
    }

    #[test]
    fn coherence_has_decayed_beyond_the_table() {
        // Sampled every 97 nm from the table's end to 100 µm (incommensurate with the
        // oscillation), integrated directly.
        let mut largest = 0.0f64;
        let mut x = COHERENCE_MAX_NM;
        while x < 100_000.0 {
            let c = spectral_average(0.05, |l| (2.0 * PI * x / l).cos());
            largest = c.iter().fold(largest, |m, v| m.max(v.abs()));
            x += 97.0;
        }
        eprintln!("beyond the table |C_k| reaches {largest:.1e}");
        assert!(largest < 1e-4, "|C_k| reaches {largest} beyond the table");
        // Well inside the coherence length it has not.
        assert!(channel_coherence(2000.0).iter().any(|v| v.abs() > 0.1));
    }

    #[test]
    fn black_film_reflects_nothing() {
        for cos in [1.0, 0.7, 0.2, 1e-3, 0.0, -0.5] {
            for ior in [1.0, 1.33, 2.5] {
                let r = film_reflectance_rgb_unclamped(cos, ior, 0.0);
                assert!(
                    r.iter().all(|v| v.abs() < 1e-12),
                    "cos {cos} ior {ior}: {r:?}"
                );
            }
        }
        // A film of index 1 is no film at all.
        assert!(film_reflectance_rgb(0.4, 1.0, 800.0)
            .iter()
            .all(|v| v.abs() < 1e-15));
    }

    #[test]
    fn thick_film_is_incoherent() {
        let h = 50_000.0;
        for cos in [1.0, 0.95, 0.9, 0.8, -1.0] {
            let expect = scatter::film_reflectance_at(cos, 1.33);
            let r = film_reflectance_rgb(cos, 1.33, h);
            assert!(
                r.iter().all(|v| (v - expect).abs() < 1e-3),
                "cos {cos}: {r:?} vs {expect}"
            );
        }
        // However thick.
        let expect = scatter::film_reflectance_at(1.0, 1.33);
        for h in [1e9, f64::INFINITY] {
            let r = film_reflectance_rgb(1.0, 1.33, h);
            assert!(r.iter().all(|v| (v - expect).abs() < 1e-4), "h {h}: {r:?}");
        }
        // At every angle, per polarisation (film_reflectance_at averages the faces'
        // reflectance over s and p before summing the two faces, which is off by up to
        // 0.012 at oblique incidence).
        for k in 0..=40 {
            let cos = k as f64 / 40.0;
            for ior in [1.33, 1.6] {
                let expect = incoherent_by_polarisation(cos, ior);
                let r = film_reflectance_rgb(cos, ior, h);
                assert!(
                    r.iter().all(|v| (v - expect).abs() < 1e-4),
                    "cos {cos}: {r:?} vs {expect}"
                );
            }
        }
    }

    #[test]
    fn matches_brute_force_spectral_integration() {
        let mut worst = 0.0f64;
        for ior in [1.33, 1.5] {
            for cos in [1.0, 0.95, 0.8, 0.6, 0.4, 0.25, 0.1, 0.03] {
                for h in [
                    0.0, 3.0, 10.0, 40.0, 100.0, 180.0, 250.0, 320.0, 400.0, 550.0, 700.0, 900.0,
                    1200.0, 1600.0, 2100.0, 3000.0, 6000.0, 12_000.0,
                ] {
                    let fast = film_reflectance_rgb_unclamped(cos, ior, h);
                    let brute =
                        spectral_average(0.02, |l| scatter::thin_film_reflectance(cos, ior, h, l));
                    for k in 0..3 {
                        let e = (fast[k] - brute[k]).abs();
                        worst = worst.max(e);
                        assert!(e < 1e-3, "ior {ior} cos {cos} h {h}: {fast:?} vs {brute:?}");
                    }
                }
            }
        }
        eprintln!("film_reflectance_rgb vs brute-force integration: worst {worst:.2e}");
    }

    #[test]
    fn thin_films_are_coloured_and_in_range() {
        let hue = |c: [f64; 3]| {
            let (r, g, b) = (c[0], c[1], c[2]);
            (3f64.sqrt() * (g - b)).atan2(2.0 * r - g - b).to_degrees()
        };
        // Normal incidence on water: 300 nm and 500 nm are the second- and third-order
        // greens of Newton's series, 350 nm a second-order orange.
        let a = film_reflectance_rgb(1.0, 1.33, 300.0);
        let b = film_reflectance_rgb(1.0, 1.33, 500.0);
        let c = film_reflectance_rgb(1.0, 1.33, 350.0);
        for v in [a, b, c] {
            let mean = v.iter().sum::<f64>() / 3.0;
            let spread = v.iter().fold(0.0f64, |m, x| m.max((x - mean).abs()));
            assert!(spread > 0.2 * mean, "coloured: {v:?}");
        }
        let hue_gap = |u: [f64; 3], v: [f64; 3]| {
            let d = (hue(u) - hue(v)).rem_euclid(360.0);
            d.min(360.0 - d)
        };
        assert!(hue_gap(a, b) > 10.0, "hues {} and {}", hue(a), hue(b));
        assert!(hue_gap(c, b) > 60.0, "hues {} and {}", hue(c), hue(b));
        let mut most_clamped = 0.0f64;
        for i in 0..=50 {
            let cos = i as f64 / 50.0;
            for h in (0..=3000).step_by(15) {
                let r = film_reflectance_rgb(cos, 1.33, h as f64);
                assert!(
                    r.iter().all(|v| (0.0..=1.0).contains(v)),
                    "cos {cos} h {h}: {r:?}"
                );
                let raw = film_reflectance_rgb_unclamped(cos, 1.33, h as f64);
                for (v, w) in raw.iter().zip(r) {
                    most_clamped = most_clamped.max((v - w).abs());
                    if cos >= 0.5 {
                        assert!((v - w).abs() < 0.04, "cos {cos} h {h}: {raw:?}");
                    }
                }
            }
        }
        eprintln!(
            "300 nm: {a:.4?}, 500 nm: {b:.4?}, 350 nm: {c:.4?}; \
             the clamp moved a value by at most {most_clamped:.2e}"
        );
        // The negative lobes matter (a colour outside the gamut) but stay bounded.
        assert!((0.01..0.15).contains(&most_clamped), "{most_clamped}");
    }

    #[test]
    fn cost_per_call() {
        let _ = coherence_table();
        let calls = 100_000;
        let time = |cos_of: &dyn Fn(usize) -> f64| {
            let start = std::time::Instant::now();
            let mut sum = 0.0;
            for i in 0..calls {
                let h = 100.0 + (i % 1009) as f64;
                let r = film_reflectance_rgb(std::hint::black_box(cos_of(i)), 1.33, h);
                sum += std::hint::black_box(r)[1];
            }
            assert!(sum.is_finite());
            start.elapsed().as_secs_f64() * 1e9 / calls as f64
        };
        let near_normal = time(&|i| 0.9 + 0.1 * (i % 997) as f64 / 997.0);
        let at_60_degrees = time(&|_| 0.5);
        let uniform = time(&|i| (i % 997) as f64 / 996.0);
        eprintln!(
            "film_reflectance_rgb, h 100..1100 nm: {near_normal:.0} ns per call near normal \
             incidence, {at_60_degrees:.0} ns at 60°, {uniform:.0} ns with cos θ uniform in [0, 1]"
        );
    }
}
