//! Foam that ages (docs/model.md §11): gas diffusion between bubbles (coarsening), film
//! drainage, and thickness-driven rupture, which bursts surface bubbles and merges inner
//! ones (coalescence).
//!
//! Aging runs once a frame, after the frame's mechanical substeps, with the centres held
//! where the mechanics left them (operator splitting: gas moves over seconds, bubbles
//! settle within a few substeps). Gas exchange takes its own steps within the frame;
//! every exchange between two bubbles is one flux subtracted from one and added to the
//! other, so a closed foam keeps its gas to rounding.

use crate::par::{Csr, BLOCK};
use foam_core::{Shape, Vec3};
use foam_scene::{Aging, AgingModel, Films, Liquid};
use rayon::prelude::*;
use std::f64::consts::PI;

/// The largest relative change of a bubble's volume in one gas-exchange step.
pub const MAX_VOLUME_CHANGE: f64 = 0.02;

/// The most gas-exchange steps in one frame: below this step bubbles may change by more
/// than [`MAX_VOLUME_CHANGE`] (the flux limit still keeps every volume at or above 0).
pub const MAX_STEPS_PER_FRAME: u32 = 512;
/// Two bubbles share a film while their spheres overlap. For the surface test, bubbles
/// count as neighbours up to this factor of the touching distance.
const NEAR: f64 = 1.1;
/// A bubble has a side open to the air when some cone of this half-angle around a
/// direction from its centre holds no neighbour's centre and no object (60°: wider than
/// any gap between the neighbours of a packed bubble, narrower than a free surface).
const OPEN_CONE_COS: f64 = 0.5;
/// The volume of a sphere of radius `r`.
pub fn volume(r: f64) -> f64 {
    4.0 / 3.0 * PI * r * r * r
}

/// The radius of a sphere of volume `v`.
pub fn radius_of(v: f64) -> f64 {
    (0.75 * v / PI).cbrt()
}

/// The area of the film between two spheres of radii `a` and `b` whose centres are `d`
/// apart: the disc of their intersection circle; 0 when they do not overlap, the smaller
/// sphere's great disc when one holds the other.
pub fn film_area(a: f64, b: f64, d: f64) -> f64 {
    if d >= a + b {
        return 0.0;
    }
    if d <= (a - b).abs() {
        return PI * a.min(b).powi(2);
    }
    let x = (d * d + a * a - b * b) / (2.0 * d);
    PI * (a * a - x * x).max(0.0)
}

/// Laplace–Young: the pressure of a bubble of radius `r` (two surfaces).
pub fn pressure(a: &Aging, r: f64) -> f64 {
    a.ambient_pressure + 4.0 * a.surface_tension / r
}

/// Lemlich's mean radius `R21 = Σ R² / Σ R` of the living bubbles.
pub fn r21(radius: &[f64], alive: &[bool]) -> f64 {
    let (s2, s1) = radius
        .iter()
        .zip(alive)
        .filter(|(_, &a)| a)
        .fold((0.0, 0.0), |(s2, s1), (&r, _)| (s2 + r * r, s1 + r));
    s2 / s1
}

/// Counters of one frame's aging.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Report {
    /// Bubbles that shrank below `min_radius`.
    pub dissolved: u64,
    /// Inner films that ruptured, each merging two bubbles into one.
    pub merged: u64,
    /// Outer films that ruptured, each bursting its bubble.
    pub burst: u64,
    /// Gas lost with dissolving bubbles.
    pub gas_dissolved: f64,
    /// Gas that left through films facing the air (`exposed`).
    pub gas_vented: f64,
    /// Gas of the bubbles that burst.
    pub gas_burst: f64,
}

/// The foam as aging sees it: arrays in the simulation's order, and which rows live.
pub struct Foam<'a> {
    pub pos: &'a [Vec3],
    pub radius: &'a mut [f64],
    pub alive: &'a mut [bool],
    /// Candidate neighbours (both directions), built for these positions and radii.
    pub pairs: &'a Csr,
    pub objects: &'a [Shape],
}

/// The fraction of a bubble's surface (centre `p`, radius `r`) that faces the air: 0
/// unless some 60° cone from its centre holds no neighbour (`(centre, radius)` of the
/// bubbles near it) and no object; then the fraction of directions that no neighbour's
/// sphere (as seen from the centre) and no object's half-space covers.
pub fn open_fraction(
    p: Vec3,
    r: f64,
    neighbours: impl Iterator<Item = (Vec3, f64)>,
    objects: &[Shape],
) -> f64 {
    // (direction, cosine of the covered cone's half-angle)
    let mut blockers: Vec<(Vec3, f64)> = Vec::new();
    for (c, rj) in neighbours {
        let off = c - p;
        let d = off.norm();
        if d < NEAR * (r + rj) && d > 0.0 {
            let sin = (rj / d).min(1.0);
            blockers.push((off / d, (1.0 - sin * sin).sqrt()));
        }
    }
    for shape in objects {
        shape.for_each_contact(&p, NEAR * r, |c| blockers.push((-c.plane.normal, 0.0)));
    }
    let dirs = directions();
    let open_side = dirs
        .iter()
        .any(|u| blockers.iter().all(|(n, _)| u.dot(n) <= OPEN_CONE_COS));
    if !open_side {
        return 0.0;
    }
    let open = dirs
        .iter()
        .filter(|u| blockers.iter().all(|(n, cos)| u.dot(n) <= *cos))
        .count();
    open as f64 / dirs.len() as f64
}

/// The rows of bubble `i`'s living candidates, itself left out.
fn living_neighbours<'a>(foam: &'a Foam<'_>, i: usize) -> impl Iterator<Item = usize> + 'a {
    let alive: &'a [bool] = foam.alive;
    foam.pairs
        .row(i)
        .iter()
        .map(|&j| j as usize)
        .filter(move |&j| j != i && alive[j])
}

/// [`open_fraction`] of bubble `i` of `foam`, its candidates as neighbours.
fn open_fraction_of(foam: &Foam<'_>, i: usize) -> f64 {
    let near = living_neighbours(foam, i).map(|j| (foam.pos[j], foam.radius[j]));
    open_fraction(foam.pos[i], foam.radius[i], near, foam.objects)
}

/// 64 directions spread evenly over the sphere (a Fibonacci lattice).
fn directions() -> &'static [Vec3] {
    use std::sync::OnceLock;
    static DIRS: OnceLock<Vec<Vec3>> = OnceLock::new();
    DIRS.get_or_init(|| {
        let n = 64;
        let golden = PI * (3.0 - 5f64.sqrt());
        (0..n)
            .map(|k| {
                let z = 1.0 - (2 * k + 1) as f64 / n as f64;
                let s = (1.0 - z * z).sqrt();
                let phi = golden * k as f64;
                Vec3::new(s * phi.cos(), z, s * phi.sin())
            })
            .collect()
    })
}

/// What one gas-exchange step reads: the law's constants, the foam, each bubble's
/// pressure, and the fraction of each bubble's surface that faces the air (empty unless
/// `aging.exposed`).
struct Exchange<'a, 'f> {
    aging: &'a Aging,
    foam: &'a Foam<'f>,
    p: &'a [f64],
    exposure: &'a [f64],
}

impl<'a, 'f> Exchange<'a, 'f> {
    /// The gas flowing from bubble `i` to bubble `j` per unit time through their film
    /// (diffusion): exactly the negative of the flow from `j` to `i`, so each pair's
    /// exchange conserves gas in floating point too.
    fn flux(&self, i: usize, j: usize) -> f64 {
        let foam = self.foam;
        let (ri, rj) = (foam.radius[i], foam.radius[j]);
        let d2 = (foam.pos[j] - foam.pos[i]).norm_squared();
        if d2 >= (ri + rj) * (ri + rj) {
            return 0.0; // no film
        }
        // The film's area from the pair in one order, whichever bubble asks.
        let (a, b) = if (ri, i) < (rj, j) {
            (ri, rj)
        } else {
            (rj, ri)
        };
        self.aging.permeability * film_area(a, b, d2.sqrt()) * (self.p[i] - self.p[j])
    }

    /// Each living neighbour `j` of bubble `i` with the [`flux`](Self::flux) from `i` to
    /// it, in the candidate list's order.
    fn flows(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + use<'_, 'a, 'f> {
        living_neighbours(self.foam, i).map(move |j| (j, self.flux(i, j)))
    }

    /// Gas bubble `i` loses to the air per unit time through its films that face it.
    fn vent(&self, i: usize) -> f64 {
        let (aging, r) = (self.aging, self.foam.radius[i]);
        match self.exposure.get(i) {
            Some(&f) if f > 0.0 => {
                aging.permeability
                    * f
                    * 4.0
                    * PI
                    * r
                    * r
                    * (pressure(aging, r) - aging.ambient_pressure)
            }
            _ => 0.0,
        }
    }
}

/// A law of gas exchange (docs/model.md §11), all of it in one `impl`.
trait Law {
    /// Per bubble, its net gain of gas per unit time and what it gives away (to other
    /// bubbles and the air).
    fn rates(ex: &Exchange<'_, '_>) -> Vec<(f64, f64)>;
    /// The volume changes of a step of `h` in which bubble `i` gives only `share[i]` of
    /// its outflow (some bubble would give more gas than it has), each of its flows
    /// scaled alike, so that what one bubble loses another gains.
    fn shared_changes(
        ex: &Exchange<'_, '_>,
        rate: &[(f64, f64)],
        share: &[f64],
        h: f64,
    ) -> Vec<f64>;
}

/// Lemlich's mean field: every bubble exchanges gas with the foam as a whole,
/// `dV/dt = 4πR² K (1/R21 − 1/R)`, whose gains and losses cancel exactly in Σ.
struct Lemlich;

impl Law for Lemlich {
    fn rates(ex: &Exchange<'_, '_>) -> Vec<(f64, f64)> {
        let (aging, foam) = (ex.aging, ex.foam);
        let r21 = r21(foam.radius, foam.alive);
        (0..foam.radius.len())
            .map(|i| {
                if !foam.alive[i] {
                    return (0.0, 0.0);
                }
                let r = foam.radius[i];
                let rate = 4.0 * PI * r * r * aging.rate * (1.0 / r21 - 1.0 / r);
                (rate, (-rate).max(0.0))
            })
            .collect()
    }

    /// Losers give their share into one pool, which gainers split in proportion to their
    /// gain.
    fn shared_changes(
        _: &Exchange<'_, '_>,
        rate: &[(f64, f64)],
        share: &[f64],
        h: f64,
    ) -> Vec<f64> {
        let n = rate.len();
        let given: f64 = (0..n).map(|i| share[i] * rate[i].1).sum();
        let wanted: f64 = rate.iter().map(|&(net, _)| net.max(0.0)).sum();
        let scale = if wanted > 0.0 { given / wanted } else { 0.0 };
        (0..n)
            .map(|i| h * (rate[i].0.max(0.0) * scale - share[i] * rate[i].1))
            .collect()
    }
}

/// Diffusion through the films between touching bubbles, driven by their difference of
/// pressure, and through the films that face the air. Each bubble's rates come from its
/// own row: in parallel, and the same for any thread count.
struct Diffusion;

impl Law for Diffusion {
    fn rates(ex: &Exchange<'_, '_>) -> Vec<(f64, f64)> {
        (0..ex.foam.radius.len())
            .into_par_iter()
            .with_min_len(BLOCK)
            .map(|i| {
                if !ex.foam.alive[i] {
                    return (0.0, 0.0);
                }
                let vented = ex.vent(i);
                let (mut net, mut out) = (-vented, vented);
                for (_, f) in ex.flows(i) {
                    net -= f;
                    out += f.max(0.0);
                }
                (net, out)
            })
            .collect()
    }

    /// Each flow scaled by the share of the bubble it leaves.
    fn shared_changes(ex: &Exchange<'_, '_>, _: &[(f64, f64)], share: &[f64], h: f64) -> Vec<f64> {
        (0..share.len())
            .into_par_iter()
            .with_min_len(BLOCK)
            .map(|i| {
                if !ex.foam.alive[i] {
                    return 0.0;
                }
                let mut dv = -h * share[i] * ex.vent(i);
                for (j, f) in ex.flows(i) {
                    dv -= h * f * if f > 0.0 { share[i] } else { share[j] };
                }
                dv
            })
            .collect()
    }
}

/// Exchanges gas for `dt` by `aging`'s law, in steps that change no bubble of at least a
/// quarter of the mean radius by more than [`MAX_VOLUME_CHANGE`]. Bubbles that shrink
/// below `min_radius` are marked dead (their remaining gas is lost, counted in `report`).
pub fn exchange_gas(aging: &Aging, foam: &mut Foam<'_>, dt: f64, report: &mut Report) {
    match aging.model {
        AgingModel::None => {}
        AgingModel::Lemlich => exchange::<Lemlich>(aging, foam, dt, report),
        AgingModel::Diffusion => exchange::<Diffusion>(aging, foam, dt, report),
    }
}

/// [`exchange_gas`] by the law `L`.
fn exchange<L: Law>(aging: &Aging, foam: &mut Foam<'_>, dt: f64, report: &mut Report) {
    let n = foam.radius.len();
    let mut vol: Vec<f64> = foam.radius.iter().map(|&r| volume(r)).collect();
    let v_min = volume(aging.min_radius);
    let exposure: Vec<f64> = if aging.exposed {
        let foam = &*foam;
        (0..n)
            .into_par_iter()
            .with_min_len(BLOCK)
            .map(|i| {
                if foam.alive[i] {
                    open_fraction_of(foam, i)
                } else {
                    0.0
                }
            })
            .collect()
    } else {
        vec![]
    };
    let (mut t, mut steps) = (0.0, 0);
    while t < dt && foam.alive.iter().any(|&a| a) {
        let p: Vec<f64> = foam
            .radius
            .par_iter()
            .with_min_len(BLOCK)
            .map(|&r| pressure(aging, r))
            .collect();
        let ex = Exchange {
            aging,
            foam: &*foam,
            p: &p,
            exposure: &exposure,
        };
        let rate = L::rates(&ex);
        // Smaller bubbles shrink ever faster as they vanish: they would set steps without
        // end, and their gas is a small part of the foam's.
        let (count, sum) = (0..n)
            .filter(|&i| foam.alive[i])
            .fold((0usize, 0.0), |(c, s), i| (c + 1, s + foam.radius[i]));
        let v_small = volume(0.25 * sum / count as f64).max(v_min);
        let mut h = dt - t;
        for i in 0..n {
            if foam.alive[i] && rate[i].0 != 0.0 && vol[i] >= v_small {
                h = h.min(MAX_VOLUME_CHANGE * vol[i] / rate[i].0.abs());
            }
        }
        h = h.max(dt / MAX_STEPS_PER_FRAME as f64).min(dt - t);
        let dv = changes::<L>(&ex, &vol, &rate, h, report);
        let alive = &*foam.alive;
        vol.par_iter_mut()
            .zip(foam.radius.par_iter_mut())
            .enumerate()
            .with_min_len(BLOCK)
            .for_each(|(i, (v, r))| {
                if alive[i] {
                    *v = (*v + dv[i]).max(0.0);
                    if *v >= v_min {
                        *r = radius_of(*v);
                    }
                }
            });
        for (v, alive) in vol.iter_mut().zip(foam.alive.iter_mut()) {
            if *alive && *v < v_min {
                *alive = false;
                report.dissolved += 1;
                report.gas_dissolved += *v;
                *v = 0.0;
            }
        }
        t += h;
        steps += 1;
        if steps >= MAX_STEPS_PER_FRAME {
            t = dt; // the floor on `h` makes this the last step
        }
    }
}

/// The volume changes of one explicit step of `h` by the law `L`. A bubble whose outflow
/// would take more gas than it has gives what it has ([`Law::shared_changes`]).
fn changes<L: Law>(
    ex: &Exchange<'_, '_>,
    vol: &[f64],
    rate: &[(f64, f64)],
    h: f64,
    report: &mut Report,
) -> Vec<f64> {
    let n = vol.len();
    // The share of each bubble's outflow it can give (1 unless overdrawn).
    let share: Vec<f64> = (0..n)
        .map(|i| {
            let (net, out) = rate[i];
            let available = vol[i] + h * (net + out); // net + out: what flows in
            if ex.foam.alive[i] && out > 0.0 && h * out > available {
                (available / (h * out)).max(0.0)
            } else {
                1.0
            }
        })
        .collect();
    let overdrawn = share.iter().any(|&s| s < 1.0);
    report.gas_vented += (0..n).map(|i| h * share[i] * ex.vent(i)).sum::<f64>();
    if !overdrawn {
        return rate.iter().map(|&(net, _)| h * net).collect();
    }
    L::shared_changes(ex, rate, &share, h)
}

/// The suction on each living bubble's films without a drainage model, Pa: the
/// hydrostatic drainage profile, growing with height above the foam's lowest point,
/// `ΔP = capillary_pressure + ρ g z` (0 for the others).
pub fn hydrostatic_suction(
    films: &Films,
    liquid: &Liquid,
    pos: &[Vec3],
    radius: &[f64],
    alive: &[bool],
) -> Vec<f64> {
    let up = liquid.up();
    let base = (0..pos.len())
        .filter(|&i| alive[i])
        .map(|i| pos[i].dot(&up) - radius[i])
        .fold(f64::INFINITY, f64::min);
    let (unit, g) = (liquid.length_unit_m, liquid.gravity());
    (0..pos.len())
        .map(|i| {
            if !alive[i] {
                return 0.0;
            }
            let height_m = (pos[i].dot(&up) - base) * unit;
            films.capillary_pressure_pa + liquid.density_kg_m3 * g * height_m
        })
        .collect()
}

/// Thins every living bubble's films for `dt` by Reynolds' law for a film between rigid
/// interfaces, `−dh/dt = 2 h³ ΔP / (3 η R_f²)`, integrated exactly for a constant suction
/// `ΔP = suction[i]` over the step: `h ← h [1 + 4 ΔP h² dt / (3 η R_f²)]^{-1/2}`. The
/// film radius `R_f` is the bubble's radius.
pub fn thin_films(
    liquid: &Liquid,
    suction: &[f64],
    radius: &[f64],
    alive: &[bool],
    thickness_nm: &mut [f64],
    dt: f64,
) {
    let unit = liquid.length_unit_m;
    for i in 0..radius.len() {
        if !alive[i] {
            continue;
        }
        let h_m = thickness_nm[i] * 1e-9;
        let rf = radius[i] * unit;
        let k = 4.0 * suction[i] * h_m * h_m * dt / (3.0 * liquid.viscosity_pa_s * rf * rf);
        thickness_nm[i] /= (1.0 + k).sqrt();
    }
}

/// Whether two spheres are near enough to share a film, for rupture and the surface test.
pub fn near(a: Vec3, ra: f64, b: Vec3, rb: f64) -> bool {
    (a - b).norm() < NEAR * (ra + rb)
}

/// A bubble made by coalescence: two bubbles whose shared film ruptured.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coalesced {
    /// The rows of the two bubbles (each an index into the arrays given to
    /// [`rupture_films`], or into its merged list after them).
    pub parents: [usize; 2],
    pub pos: Vec3,
    pub radius: f64,
    pub vel: Vec3,
    pub thickness_nm: f64,
}

/// The foam's bubbles for [`rupture_films`].
pub struct Rupturing<'a> {
    pub pos: &'a [Vec3],
    pub radius: &'a [f64],
    pub vel: &'a [Vec3],
    pub id: &'a [u64],
    pub thickness_nm: &'a [f64],
    pub alive: &'a mut Vec<bool>,
    pub pairs: &'a Csr,
    pub objects: &'a [Shape],
}

/// Ruptures every film thinner than `critical_nm`, thinnest first (ties by id). A bubble's
/// films are as thin as its thickness: a thin bubble with a side open to the air (or no
/// neighbour at all) bursts; one inside the foam loses the film it shares with its
/// thinnest neighbour, and the two merge: volumes add, the new bubble sits at the
/// volume-weighted centre with the volume-weighted velocity and keeps the thicker
/// parent's films. A merged bubble still below `critical_nm` ruptures again, so no film
/// thinner than that is left. Returns the merged bubbles in the order made; row
/// `n + k` (`n` the rows given) is the `k`-th of them, and `alive` grows to cover them.
pub fn rupture_films(foam: Rupturing<'_>, critical_nm: f64, report: &mut Report) -> Vec<Coalesced> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let n = foam.pos.len();
    let mut merged: Vec<Coalesced> = Vec::new();
    // Films are non-negative, so their bit patterns order as the numbers do.
    let mut queue: BinaryHeap<Reverse<(u64, u64, usize)>> = (0..n)
        .filter(|&i| foam.alive[i] && foam.thickness_nm[i] < critical_nm)
        .map(|i| Reverse((foam.thickness_nm[i].to_bits(), foam.id[i], i)))
        .collect();
    if queue.is_empty() {
        return merged;
    }
    // Rows past `n` are merged bubbles: their id is not known yet, so they order after
    // every given row of the same thickness, by creation.
    let pos = |k: usize, m: &[Coalesced]| if k < n { foam.pos[k] } else { m[k - n].pos };
    let rad = |k: usize, m: &[Coalesced]| {
        if k < n {
            foam.radius[k]
        } else {
            m[k - n].radius
        }
    };
    let vel = |k: usize, m: &[Coalesced]| if k < n { foam.vel[k] } else { m[k - n].vel };
    let thick = |k: usize, m: &[Coalesced]| {
        if k < n {
            foam.thickness_nm[k]
        } else {
            m[k - n].thickness_nm
        }
    };
    let order = |k: usize| {
        if k < n {
            foam.id[k]
        } else {
            u64::MAX - (k - n) as u64
        }
    };
    let mut adjacency: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            foam.pairs
                .row(i)
                .iter()
                .map(|&j| j as usize)
                .filter(|&j| {
                    j != i && near(foam.pos[i], foam.radius[i], foam.pos[j], foam.radius[j])
                })
                .collect()
        })
        .collect();
    let alive = foam.alive;
    while let Some(Reverse((_, _, i))) = queue.pop() {
        if !alive[i] {
            continue;
        }
        adjacency[i].retain(|&j| alive[j]);
        let nbrs = adjacency[i].clone();
        let around = nbrs.iter().map(|&j| (pos(j, &merged), rad(j, &merged)));
        let open = nbrs.is_empty()
            || open_fraction(pos(i, &merged), rad(i, &merged), around, foam.objects) > 0.0;
        if open {
            alive[i] = false;
            report.burst += 1;
            report.gas_burst += volume(rad(i, &merged));
            continue;
        }
        let j = *nbrs
            .iter()
            .min_by(|&&a, &&b| {
                thick(a, &merged)
                    .total_cmp(&thick(b, &merged))
                    .then(order(a).cmp(&order(b)))
            })
            .expect("an inner bubble has a neighbour");
        let (vi, vj) = (volume(rad(i, &merged)), volume(rad(j, &merged)));
        let v = vi + vj;
        let c = Coalesced {
            parents: [i, j],
            pos: (pos(i, &merged) * vi + pos(j, &merged) * vj) / v,
            radius: radius_of(v),
            vel: (vel(i, &merged) * vi + vel(j, &merged) * vj) / v,
            thickness_nm: thick(i, &merged).max(thick(j, &merged)),
        };
        alive[i] = false;
        alive[j] = false;
        report.merged += 1;
        let k = n + merged.len();
        let mut around: Vec<usize> = adjacency[i]
            .iter()
            .chain(&adjacency[j])
            .copied()
            .filter(|&x| alive[x])
            .collect();
        around.sort_unstable();
        around.dedup();
        merged.push(c);
        around.retain(|&x| near(c.pos, c.radius, pos(x, &merged), rad(x, &merged)));
        for &x in &around {
            adjacency[x].push(k);
        }
        adjacency.push(around);
        alive.push(true);
        if c.thickness_nm < critical_nm {
            queue.push(Reverse((c.thickness_nm.to_bits(), order(k), k)));
        }
    }
    merged
}
