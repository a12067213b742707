//! Ray optics through one Plateau border, the liquid prism where three films meet
//! (docs/model.md §10), and the phase function the physically based model derives from it.
//!
//! The border's cross-section is the region between three mutually tangent circles of
//! radius `a` (the bubbles' surfaces seen along the border): a concave triangle whose
//! three cusps, `a` apart, are where the films leave it. Along its axis the border is
//! straight. A ray arrives in the gas of one bubble, meets an arc and is reflected or
//! refracted by Fresnel's law; inside the liquid it is reflected (often totally) until
//! it refracts out into a bubble. The liquid absorbs along the way by Beer–Lambert.
//!
//! A border inside a foam points every way and bends, and the events of a ray say little
//! about its axis, so the model uses the prism's scattering **averaged over the border's
//! orientation**: for rays that meet a randomly oriented border (orientation weighted by
//! the border's projected area), the distribution of the cosine of the scattering angle.
//! That is a phase function like a medium's: tabulated in [`BINS`] bins of `cos θ`,
//! normalised, sampled and evaluated exactly (so next-event estimation can use it), and
//! energy conserving by construction. Absorption enters as a per-channel albedo: the mean
//! of `exp(-σ ℓ)` over the prism paths, `ℓ` the path length in liquid.

use crate::scatter::{fresnel_dielectric, reflect, refract};
use foam_core::{Rng, Vec3};

/// Bins of the tabulated phase function, uniform in `cos θ` over `[-1, 1]`.
pub const BINS: usize = 256;

/// Rays traced through the prism to build the table: the table's relative noise per bin is
/// about `sqrt(BINS / PRISM_RAYS)`, a few per cent, which a phase function used over
/// thousands of scatterings averages away.
pub const PRISM_RAYS: usize = 200_000;

/// Internal reflections after which a ray still in the liquid is taken to leave along
/// its current direction (into the film at a cusp, where the walls close in). Rare: see
/// the test `almost_every_ray_leaves_the_prism_by_refraction`.
const MAX_BOUNCES: usize = 256;

/// The circle centres of the cross-section for `a = 1`: an equilateral triangle of side 2
/// centred on the axis (cusps at distance `1/√3` from it), counter-clockwise.
const CENTRES: [[f64; 2]; 3] = [
    [0.0, 1.154_700_538_379_251_5],
    [-1.0, -0.577_350_269_189_625_7],
    [1.0, -0.577_350_269_189_625_7],
];
const CUSP_RADIUS: f64 = 0.577_350_269_189_625_7;

/// One ray's passage through the prism (axis `z`, circles of radius 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Passage {
    /// The direction it leaves in (unit).
    pub out: Vec3,
    /// Path length in liquid, in units of the circles' radius `a`.
    pub liquid_length: f64,
    /// Reflections inside the liquid.
    pub bounces: usize,
    /// It was still inside after `MAX_BOUNCES` (256) internal reflections.
    pub trapped: bool,
}

fn inside_circle(p: &Vec3, k: usize) -> bool {
    let (dx, dy) = (p.x - CENTRES[k][0], p.y - CENTRES[k][1]);
    dx * dx + dy * dy < 1.0
}

/// The ray `p + t w` (in the cross-section's coordinates; `z` is along the axis) against
/// circle `k`: its two roots, `None` when the line misses it.
fn circle_roots(p: &Vec3, w: &Vec3, k: usize) -> Option<(f64, f64)> {
    let (dx, dy) = (p.x - CENTRES[k][0], p.y - CENTRES[k][1]);
    let a = w.x * w.x + w.y * w.y;
    if a < 1e-24 {
        return None;
    }
    let b = dx * w.x + dy * w.y;
    let c = dx * dx + dy * dy - 1.0;
    let disc = b * b - a * c;
    if disc <= 0.0 {
        return None;
    }
    let s = disc.sqrt();
    Some(((-b - s) / a, (-b + s) / a))
}

/// Is a point of the cross-section in the liquid: outside the three circles and inside
/// the triangle of their centres?
fn in_liquid(p: &Vec3) -> bool {
    if (0..3).any(|k| inside_circle(p, k)) {
        return false;
    }
    // Inside the triangle: left of each edge (the centres run counter-clockwise).
    (0..3).all(|k| {
        let (a, b) = (CENTRES[k], CENTRES[(k + 1) % 3]);
        (b[0] - a[0]) * (p.y - a[1]) - (b[1] - a[1]) * (p.x - a[0]) >= 0.0
    })
}

/// The unit normal of circle `k` at `p`, pointing out of the circle (into the liquid).
fn arc_normal(p: &Vec3, k: usize) -> Vec3 {
    Vec3::new(p.x - CENTRES[k][0], p.y - CENTRES[k][1], 0.0).normalize()
}

/// Traces one ray of direction `w` (unit, not along the axis) that arrives at impact
/// parameter `s` (signed offset from the axis, perpendicular to `w`'s transverse part)
/// through a prism of liquid of index `ior`. `None` when that line misses the liquid.
pub fn pass(w: &Vec3, s: f64, ior: f64, rng: &mut Rng) -> Option<Passage> {
    let wt = (w.x * w.x + w.y * w.y).sqrt();
    if wt < 1e-12 {
        return None;
    }
    let (ux, uy) = (w.x / wt, w.y / wt);
    // Start well outside the circles (they reach 1/√3·2 + 1 from the axis).
    let start = Vec3::new(-ux * 4.0 / wt - uy * s, -uy * 4.0 / wt + ux * s, 0.0);
    // Entry into the liquid: the nearest exit from a circle that lands in the liquid.
    let mut entry: Option<(f64, usize)> = None;
    for k in 0..3 {
        if let Some((_, t1)) = circle_roots(&start, w, k) {
            let p = start + w * t1;
            // Nudge past the arc to test the side it leads to.
            if t1 > 0.0 && in_liquid(&(p + w * 1e-9)) && entry.is_none_or(|(t, _)| t1 < t) {
                entry = Some((t1, k));
            }
        }
    }
    let (t_in, k_in) = entry?;
    let mut p = start + w * t_in;
    let mut dir = *w;
    // Outside, at the arc: reflect off the liquid or refract into it.
    let n = arc_normal(&p, k_in);
    let cos_out = -dir.dot(&n); // the arc normal points into the liquid, against the ray
    if rng.next_f64() < fresnel_dielectric(cos_out.abs(), ior) {
        return Some(Passage {
            out: reflect(&dir, &n),
            liquid_length: 0.0,
            bounces: 0,
            trapped: false,
        });
    }
    dir = refract(&dir, &n, ior).unwrap_or_else(|| reflect(&dir, &n));
    let mut length = 0.0;
    for bounce in 0..MAX_BOUNCES {
        // Next arc: the nearest entry into a circle ahead.
        let mut next: Option<(f64, usize)> = None;
        for k in 0..3 {
            if let Some((t0, _)) = circle_roots(&p, &dir, k) {
                if t0 > 1e-12 && next.is_none_or(|(t, _)| t0 < t) {
                    next = Some((t0, k));
                }
            }
        }
        let Some((t, k)) = next else {
            // Leaving along the axis or through a cusp: into the films.
            return Some(Passage {
                out: dir,
                liquid_length: length,
                bounces: bounce,
                trapped: false,
            });
        };
        length += t;
        p += dir * t;
        let n = arc_normal(&p, k);
        // From the liquid (the side n points to) into the gas: eta = 1 / ior.
        let cos_i = -dir.dot(&n);
        if rng.next_f64() < fresnel_dielectric(cos_i.abs(), 1.0 / ior) {
            dir = reflect(&dir, &n);
        } else {
            let out = refract(&dir, &n, 1.0 / ior).unwrap_or_else(|| reflect(&dir, &n));
            return Some(Passage {
                out,
                liquid_length: length,
                bounces: bounce,
                trapped: false,
            });
        }
    }
    Some(Passage {
        out: dir,
        liquid_length: length,
        bounces: MAX_BOUNCES,
        trapped: true,
    })
}

/// A unit vector uniform on the sphere.
pub fn uniform_sphere(rng: &mut Rng) -> Vec3 {
    let z = rng.uniform(-1.0, 1.0);
    let phi = rng.uniform(0.0, std::f64::consts::TAU);
    let s = (1.0 - z * z).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z)
}

/// Samples a ray meeting a randomly oriented border: the direction relative to the axis
/// weighted by the projected area (`∝ sin` of its angle to the axis) and a uniform impact
/// parameter across the cross-section's bounding circle; lines that miss the liquid are
/// drawn again.
pub fn sample_passage(ior: f64, rng: &mut Rng) -> (Vec3, Passage) {
    loop {
        let w = uniform_sphere(rng);
        let sin = (w.x * w.x + w.y * w.y).sqrt();
        if rng.next_f64() >= sin {
            continue;
        }
        let s = rng.uniform(-CUSP_RADIUS, CUSP_RADIUS);
        if let Some(p) = pass(&w, s, ior, rng) {
            return (w, p);
        }
    }
}

/// The orientation-averaged phase function of a Plateau border and its single-scattering
/// albedo (module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct BorderPhase {
    /// Probability of each `cos θ` bin (sums to 1).
    prob: Vec<f64>,
    /// Cumulative probability at each bin's upper edge.
    cdf: Vec<f64>,
    /// Mean of `exp(-σ_k ℓ)` over the prism paths, per colour channel.
    pub albedo: [f64; 3],
    /// Mean cosine of the scattering angle (the asymmetry `g`).
    pub mean_cosine: f64,
    /// Mean path length in liquid, in units of the circles' radius.
    pub mean_liquid_length: f64,
}

impl BorderPhase {
    /// Traces [`PRISM_RAYS`] rays through a prism of index `ior` whose circles have radius
    /// `radius` (scene units), in liquid absorbing `absorption` per scene unit. Seeded: the
    /// same inputs give the same table.
    pub fn from_prism(ior: f64, radius: f64, absorption: [f64; 3]) -> Self {
        Self::with_rays(ior, radius, absorption, PRISM_RAYS)
    }

    pub fn with_rays(ior: f64, radius: f64, absorption: [f64; 3], rays: usize) -> Self {
        let mut rng = Rng::seed_from_u64(0x5eed_b0de_u64 ^ ior.to_bits());
        let mut count = vec![0u64; BINS];
        let mut albedo = [0.0; 3];
        let (mut cos_sum, mut len_sum) = (0.0, 0.0);
        for _ in 0..rays {
            let (w, p) = sample_passage(ior, &mut rng);
            let mu = w.dot(&p.out).clamp(-1.0, 1.0);
            count[bin_of(mu)] += 1;
            cos_sum += mu;
            len_sum += p.liquid_length;
            for (a, s) in albedo.iter_mut().zip(absorption) {
                *a += (-s * p.liquid_length * radius).exp();
            }
        }
        let n = rays as f64;
        let prob: Vec<f64> = count.iter().map(|&c| c as f64 / n).collect();
        let mut cdf = Vec::with_capacity(BINS);
        let mut acc = 0.0;
        for p in &prob {
            acc += p;
            cdf.push(acc);
        }
        *cdf.last_mut().expect("BINS > 0") = 1.0;
        BorderPhase {
            prob,
            cdf,
            albedo: albedo.map(|a| a / n),
            mean_cosine: cos_sum / n,
            mean_liquid_length: len_sum / n,
        }
    }

    /// Share of the light scattered forwards (`cos θ > 0`).
    pub fn forward_share(&self) -> f64 {
        self.prob[BINS / 2..].iter().sum()
    }

    /// Phase function value (per steradian) for scattering by `cos θ = mu`.
    pub fn eval(&self, mu: f64) -> f64 {
        let dmu = 2.0 / BINS as f64;
        self.prob[bin_of(mu)] / (dmu * std::f64::consts::TAU)
    }

    /// A new direction for light travelling along `w` (unit), with its `cos θ` drawn from
    /// the table (uniform within the bin) and a uniform azimuth.
    pub fn sample(&self, w: &Vec3, u1: f64, u2: f64, u3: f64) -> Vec3 {
        let k = self.cdf.partition_point(|&c| c <= u1).min(BINS - 1);
        let dmu = 2.0 / BINS as f64;
        let mu = (-1.0 + (k as f64 + u2) * dmu).clamp(-1.0, 1.0);
        around(w, mu, u3 * std::f64::consts::TAU)
    }
}

fn bin_of(mu: f64) -> usize {
    (((mu + 1.0) * 0.5 * BINS as f64) as usize).min(BINS - 1)
}

/// The unit vector at `cos θ = mu` from `w` (unit), at azimuth `phi` in a frame around it.
pub fn around(w: &Vec3, mu: f64, phi: f64) -> Vec3 {
    let (t, b) = orthonormal_basis(w);
    let s = (1.0 - mu * mu).max(0.0).sqrt();
    (t * (s * phi.cos()) + b * (s * phi.sin()) + w * mu).normalize()
}

/// Two unit vectors that make a right-handed orthonormal frame with unit `n` (Duff et al.
/// 2017, "Building an orthonormal basis, revisited").
pub fn orthonormal_basis(n: &Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cross_section_is_the_concave_triangle() {
        // The axis is in the liquid; a cusp's neighbourhood towards the axis too; the
        // circles' insides and the outside beyond a cusp are not.
        assert!(in_liquid(&Vec3::zeros()));
        assert!(in_liquid(&Vec3::new(0.0, -CUSP_RADIUS * 0.99, 0.0)));
        assert!(!in_liquid(&Vec3::new(0.0, -CUSP_RADIUS * 1.01, 0.0)));
        assert!(!in_liquid(&Vec3::new(0.0, 1.0, 0.0)));
        // Inscribed radius 2/√3 − 1.
        let r_in = 2.0 / 3f64.sqrt() - 1.0;
        assert!(in_liquid(&Vec3::new(0.0, -r_in * 0.999, 0.0)));
        assert!(!in_liquid(&Vec3::new(0.0, r_in * 1.001, 0.0)));
    }

    #[test]
    fn a_ray_through_the_axis_refracts_in_and_out_by_snell() {
        // Index 1: no refraction, no reflection: straight through, along the chord of
        // liquid between the two lower circles, at height y = -0.3.
        let mut rng = Rng::seed_from_u64(1);
        let w = Vec3::x();
        let p = pass(&w, -0.3, 1.0, &mut rng).unwrap();
        assert!((p.out - w).norm() < 1e-12, "{:?}", p.out);
        let dy = CUSP_RADIUS - 0.3;
        let want = 2.0 * (1.0 - (1.0 - dy * dy).sqrt());
        assert!((p.liquid_length - want).abs() < 1e-9, "{}", p.liquid_length);
        // Above the upper cusps (y = 1/(2√3)) the line stays in gas: a miss.
        assert!(pass(&w, 0.5, 1.0, &mut rng).is_none());
        // The axial component is kept on the way out (the cone of the paper's model).
        let w = Vec3::new(0.3, -0.8, 0.52).normalize();
        for _ in 0..200 {
            let p = pass(&w, 0.05, 1.33, &mut rng).unwrap();
            assert!((p.out.z - w.z).abs() < 1e-9, "{} vs {}", p.out.z, w.z);
            assert!((p.out.norm() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn almost_every_ray_leaves_the_prism_by_refraction() {
        let mut rng = Rng::seed_from_u64(2);
        let n = 20_000;
        let trapped = (0..n)
            .filter(|_| sample_passage(1.33, &mut rng).1.trapped)
            .count();
        assert!(trapped * 1000 < n, "{trapped} of {n} trapped");
    }

    #[test]
    fn the_phase_function_is_normalised_and_samples_its_own_density() {
        let ph = BorderPhase::with_rays(1.33, 1.0, [0.0; 3], 50_000);
        // ∫ p dω = Σ p(bin) · 2π Δμ = 1.
        let dmu = 2.0 / BINS as f64;
        let total: f64 = (0..BINS)
            .map(|k| ph.eval(-1.0 + (k as f64 + 0.5) * dmu) * std::f64::consts::TAU * dmu)
            .sum();
        assert!((total - 1.0).abs() < 1e-12, "{total}");
        assert_eq!(ph.albedo, [1.0; 3], "no absorption, no loss");
        // Sampled cosines follow the table: their mean is the table's mean cosine.
        let mut rng = Rng::seed_from_u64(9);
        let w = Vec3::new(0.2, 0.3, -0.9).normalize();
        let n = 200_000;
        let mean = (0..n)
            .map(|_| {
                let d = ph.sample(&w, rng.next_f64(), rng.next_f64(), rng.next_f64());
                assert!((d.norm() - 1.0).abs() < 1e-9);
                d.dot(&w)
            })
            .sum::<f64>()
            / n as f64;
        assert!(
            (mean - ph.mean_cosine).abs() < 0.01,
            "{mean} vs {}",
            ph.mean_cosine
        );
    }

    #[test]
    fn absorption_lowers_the_albedo_by_beer_lambert_on_the_liquid_path() {
        let clear = BorderPhase::with_rays(1.33, 1.0, [0.0; 3], 20_000);
        let ph = BorderPhase::with_rays(1.33, 1.0, [0.0, 0.5, 5.0], 20_000);
        assert_eq!(ph.albedo[0], 1.0);
        assert!(ph.albedo[1] < 1.0 && ph.albedo[2] < ph.albedo[1]);
        // Jensen: mean of exp(−σℓ) ≥ exp(−σ mean ℓ).
        assert!(ph.albedo[1] >= (-0.5 * clear.mean_liquid_length).exp() - 1e-12);
        // Twice the size, half the absorption coefficient: the same optical depth.
        let big = BorderPhase::with_rays(1.33, 2.0, [0.0, 0.25, 2.5], 20_000);
        for k in 0..3 {
            assert!((big.albedo[k] - ph.albedo[k]).abs() < 1e-12);
        }
    }

    #[test]
    fn the_basis_is_orthonormal() {
        let mut rng = Rng::seed_from_u64(4);
        for _ in 0..1000 {
            let n = uniform_sphere(&mut rng);
            let (t, b) = orthonormal_basis(&n);
            assert!((t.norm() - 1.0).abs() < 1e-9 && (b.norm() - 1.0).abs() < 1e-9);
            assert!(t.dot(&n).abs() < 1e-9 && b.dot(&n).abs() < 1e-9 && t.dot(&b).abs() < 1e-9);
            let d = around(&n, 0.3, 1.0);
            assert!((d.dot(&n) - 0.3).abs() < 1e-9);
        }
    }
}
