//! The far field as a scattering medium (docs/model.md §12): the cells of level of detail
//! ([`foam_core::FarField`]) become a heterogeneous medium whose coefficients come from the
//! transport mean free path `l*` that the physical model itself gives a foam
//! ([`crate::slab`]), traced by delta tracking (collisions) and ratio tracking
//! (transmittance), both unbiased.
//!
//! The medium stands for the light diffusion of the foam, not its single events: by the
//! similarity relation, a foam whose films and forward-scattering borders give the
//! transport mean free path `l*` diffuses light as a medium that scatters isotropically
//! with mean free path `l*`. So the scattering coefficient is `1 / l*`, written per cell
//! as `k(φ) Σd²/V`: `l*` scales with the bubbles' size and falls where they are packed
//! more densely, and `Σd²/V` carries both. `k` comes from the two foams the slab program
//! measured (a dry and a wet one, [`MEASURED`]), interpolated by the cell's gas volume
//! fraction `φ` (clamped outside them). Absorption: a path in the explicit foam absorbs
//! only at borders, by the border's albedo `a` each time, and meets borders at a rate `ρ`
//! per unit length; a path that diffuses over one `l*` meets `ρ l*` of them, so each
//! scattering of the medium takes the albedo `a^(ρ l*)`.

use foam_core::{Aabb, FarField, Ray, Rng, Vec3};
use std::collections::HashMap;
use std::f64::consts::PI;
use std::hash::{BuildHasherDefault, Hasher};

/// A foam whose light diffusion the slab program measured (`cargo run --release -p
/// foam-optics --example slab`): bubbles of radius `radius` (±10 %) on a jittered FCC
/// lattice of spacing 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeasuredFoam {
    pub name: &'static str,
    /// Mean radius over the lattice spacing.
    pub radius: f64,
    /// Its transport mean free path, in mean bubble diameters.
    pub l_star_over_d: f64,
    /// Plateau borders a straight line meets per lattice spacing
    /// ([`crate::slab::border_rate`]).
    pub borders_per_spacing: f64,
}

/// The two measured foams, in order of volume fraction: wet, then dry (docs/model.md §10
/// has their tables). Borders per spacing: `--only borders` of the slab program.
pub const MEASURED: [MeasuredFoam; 2] = [
    MeasuredFoam {
        name: "wet",
        radius: 0.52,
        l_star_over_d: 8.1,
        borders_per_spacing: 0.1757,
    },
    MeasuredFoam {
        name: "dry",
        radius: 0.62,
        l_star_over_d: 6.5,
        borders_per_spacing: 0.3190,
    },
];

/// The relative spread of the measured foams' radii (uniform, ±10 %).
const POLYDISPERSITY: f64 = 0.1;

impl MeasuredFoam {
    /// Gas volume fraction `Σ (π/6) d³ / V`: an FCC lattice of spacing 1 has `√2` sites per
    /// unit volume, and a radius uniform in `r (1 ± p)` has `<(1 + u)³> = 1 + p²`.
    pub fn volume_fraction(&self) -> f64 {
        let p = POLYDISPERSITY;
        std::f64::consts::SQRT_2 * PI / 6.0 * (2.0 * self.radius).powi(3) * (1.0 + p * p)
    }

    /// `Σ d² / V` (`<(1 + u)²> = 1 + p²/3`).
    pub fn area_density(&self) -> f64 {
        let p = POLYDISPERSITY;
        std::f64::consts::SQRT_2 * (2.0 * self.radius).powi(2) * (1.0 + p * p / 3.0)
    }

    /// `l*` in lattice spacings.
    pub fn l_star(&self) -> f64 {
        self.l_star_over_d * 2.0 * self.radius
    }

    /// The medium's scattering coefficient per unit `Σ d² / V`: `1 / (l* Σd²/V)`.
    pub fn scattering_per_area(&self) -> f64 {
        1.0 / (self.l_star() * self.area_density())
    }

    /// Borders a path meets while it diffuses over one `l*`.
    pub fn borders_per_l_star(&self) -> f64 {
        self.borders_per_spacing * self.l_star()
    }
}

/// The medium's coefficients for a gas volume fraction `phi`: (scattering per unit
/// `Σ d² / V`, borders per `l*`), linear in `phi` between the measured foams, constant
/// beyond them.
pub fn coefficients(phi: f64) -> (f64, f64) {
    let [wet, dry] = MEASURED;
    let s = ((phi - wet.volume_fraction()) / (dry.volume_fraction() - wet.volume_fraction()))
        .clamp(0.0, 1.0);
    let lerp = |a: f64, b: f64| a + (b - a) * s;
    (
        lerp(wet.scattering_per_area(), dry.scattering_per_area()),
        lerp(wet.borders_per_l_star(), dry.borders_per_l_star()),
    )
}

/// A real collision in the medium.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Collision {
    pub t: f64,
    /// The share of the path's weight that scattering there keeps, per channel.
    pub albedo: [f64; 3],
}

/// The far field's medium: per cell its scattering coefficient and albedo, at the cell's
/// centre; between centres the coefficient is interpolated trilinearly (no cell's edge
/// shows), and zero half a cell beyond the outermost centres.
#[derive(Clone, Debug)]
pub struct Medium {
    h: f64,
    index: CellIndex,
    sigma: Vec<f64>,
    albedo: Vec<[f64; 3]>,
    /// The largest coefficient: delta tracking's majorant (trilinear weights never exceed
    /// it).
    majorant: f64,
    /// The box the coefficient is not zero in.
    support: Aabb,
}

impl Medium {
    /// The medium of `far`, with the explicit foam's border albedo per channel. `None` for a
    /// far field without cells, or whose coefficients are not finite and positive (which a
    /// geometry file's reader refuses).
    pub fn new(far: &FarField, border_albedo: [f64; 3]) -> Option<Medium> {
        let h = far.cell_size;
        let first = far.cells.first()?;
        let (mut lo, mut hi) = (first.index, first.index);
        let mut sigma = Vec::with_capacity(far.cells.len());
        let mut albedo = Vec::with_capacity(far.cells.len());
        for c in &far.cells {
            for a in 0..3 {
                lo[a] = lo[a].min(c.index[a]);
                hi[a] = hi[a].max(c.index[a]);
            }
            let (k, borders) = coefficients(c.volume_fraction);
            sigma.push(k * c.area_density());
            albedo.push(border_albedo.map(|a| a.powf(borders)));
        }
        let corner = |i: [i32; 3], off: f64| {
            Vec3::new(i[0] as f64 + off, i[1] as f64 + off, i[2] as f64 + off) * h
        };
        let majorant = sigma.iter().copied().fold(0.0, f64::max);
        if !(majorant.is_finite() && sigma.iter().all(|&s| s > 0.0)) {
            return None;
        }
        Some(Medium {
            h,
            index: CellIndex::new(far, lo, hi),
            majorant,
            sigma,
            albedo,
            // Half a cell beyond the outermost cells' centres.
            support: Aabb {
                min: corner(lo, -0.5),
                max: corner(hi, 1.5),
            },
        })
    }

    /// The scattering coefficient at `p`, and the albedo of a collision there (the cells'
    /// albedos weighted by their share of the coefficient).
    pub fn at(&self, p: &Vec3) -> (f64, [f64; 3]) {
        let u = p / self.h - Vec3::repeat(0.5);
        let base = [u.x.floor(), u.y.floor(), u.z.floor()];
        let f = [u.x - base[0], u.y - base[1], u.z - base[2]];
        let (mut sigma, mut weighted) = (0.0, [0.0; 3]);
        'corners: for corner in 0..8 {
            let mut w = 1.0;
            let mut i = [0i32; 3];
            for a in 0..3 {
                let up = (corner >> a) & 1 == 1;
                // In i64, so the outermost cells' neighbours (and points far outside)
                // never wrap around to other cells.
                match i32::try_from(base[a] as i64 + i64::from(up)) {
                    Ok(k) => i[a] = k,
                    Err(_) => continue 'corners,
                }
                w *= if up { f[a] } else { 1.0 - f[a] };
            }
            if let Some(n) = self.index.get(i) {
                let s = w * self.sigma[n];
                sigma += s;
                for (w, a) in weighted.iter_mut().zip(self.albedo[n]) {
                    *w += s * a;
                }
            }
        }
        let albedo = if sigma > 0.0 {
            weighted.map(|x| x / sigma)
        } else {
            [1.0; 3]
        };
        (sigma, albedo)
    }

    /// Delta tracking (Woodcock): the first real collision along `ray` (unit direction)
    /// before `t_max`, or `None` when the path gets there without one. Tentative
    /// collisions come at the majorant's rate and are real with probability
    /// `σ(x) / majorant`.
    pub fn collide(&self, ray: &Ray, t_max: f64, rng: &mut Rng) -> Option<Collision> {
        let (mut t, t1) = self.support.ray_span(ray, t_max)?;
        loop {
            t += rng.exponential(self.majorant);
            if t >= t1 {
                return None;
            }
            let (sigma, albedo) = self.at(&ray.at(t));
            if rng.next_f64() * self.majorant < sigma {
                return Some(Collision { t, albedo });
            }
        }
    }

    /// Ratio tracking: an unbiased estimate of the transmittance `exp(-∫ σ)` along `ray`
    /// over `[0, t_max]`, the product of `1 - σ(x) / majorant` over tentative collisions.
    pub fn transmittance(&self, ray: &Ray, t_max: f64, rng: &mut Rng) -> f64 {
        let Some((mut t, t1)) = self.support.ray_span(ray, t_max) else {
            return 1.0;
        };
        let mut tr = 1.0;
        loop {
            t += rng.exponential(self.majorant);
            if t >= t1 {
                return tr;
            }
            // Rounding can put the interpolated coefficient a hair above the majorant.
            tr *= (1.0 - self.at(&ray.at(t)).0 / self.majorant).max(0.0);
        }
    }
}

/// Where each cell's coefficients are, by cell index: a dense table over the cells' box
/// when it holds no more than 8 times as many cells as there are (a foam block, a layer;
/// or 2^20 cells in all), a hash map otherwise (scattered far fields).
#[derive(Clone, Debug)]
enum CellIndex {
    Dense {
        lo: [i32; 3],
        dims: [usize; 3],
        /// The cell's position in the coefficients, `u32::MAX` where there is none.
        slot: Vec<u32>,
    },
    Sparse(HashMap<[i32; 3], u32, BuildHasherDefault<CellHasher>>),
}

impl CellIndex {
    fn new(far: &FarField, lo: [i32; 3], hi: [i32; 3]) -> CellIndex {
        let dims = std::array::from_fn(|a| (hi[a] as i64 - lo[a] as i64 + 1) as usize);
        let volume = dims.iter().try_fold(1usize, |v, &d| v.checked_mul(d));
        match volume {
            Some(v) if v <= 8 * far.cells.len().max(1 << 17) => {
                let mut slot = vec![u32::MAX; v];
                for (n, c) in far.cells.iter().enumerate() {
                    let at = Self::offset(lo, dims, c.index).expect("a cell of the box");
                    slot[at] = n as u32;
                }
                CellIndex::Dense { lo, dims, slot }
            }
            _ => CellIndex::Sparse(
                far.cells
                    .iter()
                    .enumerate()
                    .map(|(n, c)| (c.index, n as u32))
                    .collect(),
            ),
        }
    }

    fn offset(lo: [i32; 3], dims: [usize; 3], i: [i32; 3]) -> Option<usize> {
        let mut at = 0;
        for a in 0..3 {
            let k = usize::try_from(i[a] as i64 - lo[a] as i64).ok()?;
            if k >= dims[a] {
                return None;
            }
            at = at * dims[a] + k;
        }
        Some(at)
    }

    fn get(&self, i: [i32; 3]) -> Option<usize> {
        match self {
            CellIndex::Dense { lo, dims, slot } => Self::offset(*lo, *dims, i)
                .map(|at| slot[at])
                .filter(|&n| n != u32::MAX)
                .map(|n| n as usize),
            CellIndex::Sparse(map) => map.get(&i).map(|&n| n as usize),
        }
    }
}

/// The hash of a cell index for the medium's lookups, which run at every tentative
/// collision: a multiply-rotate mix (FxHash's) of the three coordinates, not the
/// DoS-resistant default, since the keys come from the geometry file, not from a network.
#[derive(Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    /// An `[i32; 3]` arrives here in one piece (after its length): mixed a coordinate (4
    /// bytes) at a time.
    fn write(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(4) {
            let mut b = [0u8; 4];
            b[..chunk.len()].copy_from_slice(chunk);
            self.write_u64(u32::from_le_bytes(b) as u64);
        }
    }

    fn write_usize(&mut self, x: usize) {
        self.write_u64(x as u64);
    }

    fn write_i32(&mut self, i: i32) {
        self.write_u64(i as u32 as u64);
    }

    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::FarCell;

    fn slab_far(phi: f64, d32: f64, h: f64, layers: i32) -> FarField {
        let mut cells = vec![];
        for i in -20..20 {
            for j in 0..layers {
                for k in -20..20 {
                    cells.push(FarCell {
                        index: [i, j, k],
                        bubbles: 10,
                        volume_fraction: phi,
                        sauter_diameter: d32,
                    });
                }
            }
        }
        cells.sort_by_key(|c| c.index);
        FarField {
            cell_size: h,
            cells,
        }
    }

    #[test]
    fn the_measured_foams_give_back_their_own_l_star() {
        for f in MEASURED {
            let (k, borders) = coefficients(f.volume_fraction());
            // A medium of that foam's volume fraction and area density scatters once per
            // l*, and takes ρ l* borders' albedo per scattering.
            let sigma = k * f.area_density();
            assert!((1.0 / sigma - f.l_star()).abs() < 1e-12, "{}", f.name);
            assert!((borders - f.borders_per_spacing * f.l_star()).abs() < 1e-12);
        }
        // The dry foam is the denser, and packs more scattering per bubble area.
        let [wet, dry] = MEASURED;
        assert!(dry.volume_fraction() > wet.volume_fraction());
        // Clamped outside.
        assert_eq!(coefficients(0.1), coefficients(wet.volume_fraction()));
        assert_eq!(coefficients(3.0), coefficients(dry.volume_fraction()));
    }

    #[test]
    fn inside_a_uniform_medium_the_coefficient_is_the_cells_and_ends_half_a_cell_out() {
        let far = slab_far(1.2, 0.1, 0.25, 8);
        let m = Medium::new(&far, [1.0; 3]).unwrap();
        let (k, _) = coefficients(1.2);
        let want = k * far.cells[0].area_density();
        let (s, a) = m.at(&Vec3::new(0.3, 1.0, -0.7));
        assert!((s - want).abs() < 1e-12 * want);
        assert_eq!(a, [1.0; 3]);
        // The top layer's centres are at 7.5 h: the coefficient is half at 8 h, and zero
        // from 8.5 h on.
        let top = 8.0 * 0.25;
        assert!((m.at(&Vec3::new(0.3, top, 0.1)).0 - want / 2.0).abs() < 1e-9 * want);
        assert_eq!(m.at(&Vec3::new(0.3, top + 0.126, 0.1)).0, 0.0);
    }

    /// Delta tracking's free paths in a uniform medium are exponential with the
    /// coefficient's mean, and ratio tracking's transmittance is `exp(-σ L)`, both
    /// across the interpolated boundary too (the integral of the trilinear ramp).
    #[test]
    fn tracking_follows_beer_lambert() {
        let far = slab_far(1.0, 0.2, 0.5, 10);
        let m = Medium::new(&far, [0.9, 0.8, 0.7]).unwrap();
        let sigma = m.at(&Vec3::new(0.0, 2.5, 0.0)).0;
        let mut rng = Rng::seed_from_u64(5);
        // Straight down from inside: free paths.
        let ray = Ray::new(Vec3::new(0.1, 4.0, 0.2), -Vec3::y());
        let n = 40_000;
        let mut sum = 0.0;
        let mut none = 0;
        for _ in 0..n {
            match m.collide(&ray, 1.0, &mut rng) {
                Some(c) => {
                    sum += c.t;
                    assert!(c.t < 1.0);
                }
                None => none += 1,
            }
        }
        // P(no collision within 1) = exp(-σ), the mean of a truncated exponential.
        let p = (-sigma).exp();
        let got = none as f64 / n as f64;
        assert!(
            (got - p).abs() < 4.0 * (p * (1.0 - p) / n as f64).sqrt(),
            "{got} {p}"
        );
        let mean = (1.0 / sigma - (1.0 / sigma + 1.0) * p) / (1.0 - p);
        let got_mean = sum / (n - none) as f64;
        assert!((got_mean - mean).abs() < 0.02 * mean, "{got_mean} {mean}");
        // Through the whole slab from above: the optical depth is σ times the thickness
        // (5) exactly, the ramps at the faces included.
        let through = Ray::new(Vec3::new(0.1, 9.0, 0.2), -Vec3::y());
        let t: f64 = (0..n)
            .map(|_| m.transmittance(&through, 20.0, &mut rng))
            .sum::<f64>()
            / n as f64;
        let want = (-sigma * 5.0).exp();
        assert!((t - want).abs() < 0.03 * want, "{t} {want}");
        // A ray that never meets the box keeps all.
        let past = Ray::new(Vec3::new(0.0, 20.0, 0.0), Vec3::x());
        assert_eq!(m.transmittance(&past, 100.0, &mut rng), 1.0);
        assert!(m.collide(&past, 100.0, &mut rng).is_none());
    }

    /// A far field scattered over a huge box is looked up by hash, a compact one by a
    /// dense table: the coefficients are the same.
    #[test]
    fn dense_and_sparse_lookups_agree() {
        let compact = slab_far(1.1, 0.1, 0.25, 4);
        let mut scattered = compact.clone();
        scattered.cells.push(FarCell {
            index: [5_000_000, 0, 0],
            bubbles: 1,
            volume_fraction: 1.1,
            sauter_diameter: 0.1,
        });
        let (a, b) = (
            Medium::new(&compact, [0.9; 3]).unwrap(),
            Medium::new(&scattered, [0.9; 3]).unwrap(),
        );
        assert!(matches!(a.index, CellIndex::Dense { .. }));
        assert!(matches!(b.index, CellIndex::Sparse(_)));
        let mut rng = Rng::seed_from_u64(2);
        for _ in 0..2000 {
            let p = Vec3::new(
                rng.uniform(-6.0, 6.0),
                rng.uniform(-0.5, 1.5),
                rng.uniform(-6.0, 6.0),
            );
            assert_eq!(a.at(&p), b.at(&p));
        }
    }
}
