//! The position-only forces of docs/model.md §2–3, and from them the rows of the velocity
//! system of §5.
//!
//! Two passes. The first finds each bubble's overlapping neighbours `NB_i` among its
//! candidates; the second needs `|NB_j|` of every neighbour (for `c_nb`), sums the pair
//! forces and the object contacts `NO_i`, and writes the bubble's row of the velocity
//! system (its diagonal and right-hand side) without storing the forces in between, and
//! the residual of the solve's warm start there (saving the solver a pass over the rows).
//! Both are per-bubble maps, so the result does not depend on the thread count.

use crate::par::{Csr, BLOCK};
use crate::solver::{ResidualNorms, WarmStart};
use foam_core::{Shape, Vec3};
use rayon::prelude::*;

/// One scene object as the dynamics sees it at one instant.
#[derive(Clone, Debug)]
pub struct ObjectState {
    pub shape: Shape,
    pub velocity: Vec3,
    pub k_r: f64,
    pub k_a: f64,
    pub k_of: f64,
}

/// Bubble–bubble coefficients.
#[derive(Clone, Copy, Debug)]
pub struct PairCoefficients {
    pub k_r: f64,
    pub k_a: f64,
}

/// What one bubble's object contacts add to its row of the velocity system.
#[derive(Clone, Copy, Debug, Default)]
pub struct ObjectTerms {
    /// `|NO_i|`.
    pub contacts: u32,
    /// Object repulsion + attraction (the attraction needs `|NB_i|`).
    pub force: Vec3,
    /// `kof_i = (1/|NO_i|) sum_k k_of,k`.
    pub kof: f64,
    /// `f_i = (1/|NO_i|) sum_k k_of,k v^o_k`.
    pub friction_target: Vec3,
}

/// The force on a bubble of radius `ri` from one overlapping neighbour at distance `d`
/// along the unit direction `u` (towards the neighbour): repulsion plus attraction,
/// docs/model.md §2. Positive along `u` attracts.
/// This is the equation as docs/model.md writes it; the contact pass evaluates the same force
/// over `d` (`Pair::force_over_distance`), which needs fewer divisions.
#[inline]
pub fn pair_force_along(c: PairCoefficients, ri: f64, rj: f64, d: f64, c_nb: f64) -> f64 {
    let repulsion = c.k_r * (1.0 - d / (ri + rj));
    let c_dist = (d - ri.max(rj)) / ri.min(rj);
    c.k_a * c_nb * c_dist - repulsion
}

/// What the pair force needs of two radii, with their reciprocals (which the contact pass
/// computes once per bubble, to spare a division per pair).
struct Pair {
    /// The larger radius, and 1 / the smaller one (= the larger reciprocal).
    r_max: f64,
    inv_r_min: f64,
    inv_sum: f64,
}

impl Pair {
    #[inline(always)]
    fn new(ri: f64, rj: f64, inv_ri: f64, inv_rj: f64) -> Pair {
        // Radii are finite and positive: plain comparisons, not NaN-aware `max`.
        Pair {
            r_max: if ri > rj { ri } else { rj },
            inv_r_min: if inv_ri > inv_rj { inv_ri } else { inv_rj },
            inv_sum: 1.0 / (ri + rj),
        }
    }

    /// [`pair_force_along`] over `d`, given `1/d`: the factor of the offset vector
    /// `p_j - p_i` in the force. With `c_dist = (d - r_max) / r_min` and repulsion
    /// `k_r (1 - d / (ri + rj))`, dividing by `d` leaves one division (`1/d`) per pair.
    #[inline(always)]
    fn force_over_distance(&self, c: PairCoefficients, inv_d: f64, c_nb: f64) -> f64 {
        let attraction = c.k_a * c_nb * (1.0 - self.r_max * inv_d) * self.inv_r_min;
        let repulsion = c.k_r * (inv_d - self.inv_sum);
        attraction - repulsion
    }
}

/// The object contact forces on one bubble (docs/model.md §3) given `|NB_i|`.
#[inline]
pub fn object_terms(p: &Vec3, r: f64, neighbours: u32, objects: &[ObjectState]) -> ObjectTerms {
    // Attraction carries c^o_nb = 1 / (|NB_i| + |NO_i|), known only once every contact is
    // counted: sum repulsion and (attraction / c^o_nb) apart, then combine.
    let mut t = ObjectTerms::default();
    let mut repulsion = Vec3::zeros();
    let mut attraction = Vec3::zeros();
    for o in objects {
        o.shape.for_each_contact(p, r, |c| {
            let (s, n) = (c.distance, c.plane.normal);
            repulsion += n * (o.k_r * (r - s) / r);
            attraction -= n * (o.k_a * (2.0 * s - r) / r);
            t.contacts += 1;
            t.kof += o.k_of;
            t.friction_target += o.velocity * o.k_of;
        });
    }
    if t.contacts > 0 {
        let no = t.contacts as f64;
        t.force = repulsion + attraction / (neighbours as f64 + no);
        t.kof /= no;
        t.friction_target /= no;
    }
    t
}

/// `(pos[j], radius[j])`, unchecked: the contact passes' inner loops.
///
/// # Safety
/// `j` is below the length of both slices.
#[inline(always)]
unsafe fn bubble_at(pos: &[Vec3], radius: &[f64], j: u32) -> (Vec3, f64) {
    let j = j as usize;
    unsafe { (*pos.get_unchecked(j), *radius.get_unchecked(j)) }
}

/// The coefficients of the velocity system that are not per object (docs/model.md §4–5).
#[derive(Clone, Copy, Debug)]
pub struct SystemCoefficients {
    pub k_v: f64,
    pub k_air: f64,
    pub gravity: Vec3,
}

/// Per bubble, what the second pass needs of each neighbour: `1 / max(|NB_j|, 1)` (the
/// halves of `c_nb`) and `1 / r_j`, side by side for one cache line a neighbour.
#[derive(Clone, Copy, Debug, Default)]
struct Reciprocals {
    neighbours: f64,
    radius: f64,
}

/// Output of the contact passes for the whole foam: the neighbour lists and, row `i` of
/// the velocity system multiplied by `w_i = max(|NB_i|, 1)` (docs/model.md §5):
/// `diag_i v_i - k_v sum_{j in NB_i} v_j = rhs_i` with `diag_i = w_i (k_v [NB_i≠∅] + kof_i
/// + k_air)` and `rhs_i = w_i (F^ra_i + F^g + f_i)`.
#[derive(Default)]
pub struct Contacts {
    /// `NB_i` as rows of bubble indices.
    pub neighbours: Csr,
    /// `|NO_i|`.
    pub contacts: Vec<u32>,
    pub diag: Vec<f64>,
    /// `1 / diag`, the solver's Jacobi preconditioner.
    pub inv_diag: Vec<f64>,
    pub rhs: Vec<Vec3>,
    reciprocals: Vec<Reciprocals>,
}

impl Contacts {
    pub fn neighbour_count(&self, i: usize) -> u32 {
        self.neighbours.len(i) as u32
    }

    /// Recomputes everything for positions `pos` from the candidate pairs, and the
    /// residual of the velocity solve's warm start `x0` into `start` (the pass visits
    /// every row with its neighbours at hand: the solve needs no pass of its own for it).
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        pos: &[Vec3],
        radius: &[f64],
        candidates: &Csr,
        objects: &[ObjectState],
        pair: PairCoefficients,
        system: SystemCoefficients,
        x0: &[Vec3],
        start: &mut WarmStart,
    ) {
        let n = pos.len();
        assert!(
            radius.len() == n && x0.len() == n && candidates.rows() == n && candidates.bound() <= n,
            "contacts of inconsistent sizes"
        );
        // SAFETY (of every `at` below): every candidate, hence every neighbour, is below
        // `candidates.bound() <= n` (asserted above), the length of `pos` and `radius`.
        // Pass 1: overlapping neighbours, and the reciprocals pass 2 gathers.
        self.neighbours.build_with(
            n,
            &mut self.reciprocals,
            #[inline(always)]
            |i, out| {
                let at = |j| unsafe { bubble_at(pos, radius, j) };
                let (p, ri) = (pos[i], radius[i]);
                let first = out.len();
                let row = candidates.row(i);
                // Branch-free: write every candidate, keep it by advancing the end only when
                // it overlaps (in a dense foam about half do: a branch would mispredict often).
                out.resize(first + row.len(), 0);
                let slots = &mut out[first..];
                let mut end = 0;
                for &j in row {
                    let (pj, rj) = at(j);
                    let rr = ri + rj;
                    // SAFETY: `end` counts at most the candidates seen, fewer than the
                    // slots.
                    unsafe { *slots.get_unchecked_mut(end) = j };
                    end += usize::from((pj - p).norm_squared() < rr * rr);
                }
                out.truncate(first + end);
                Reciprocals {
                    neighbours: 1.0 / end.max(1) as f64,
                    radius: 1.0 / ri,
                }
            },
        );
        // Pass 2: pair forces (needing every neighbour's count), object contacts, and the
        // bubble's row of the velocity system.
        let (nb, rec) = (&self.neighbours, &self.reciprocals);
        for v in [&mut self.diag, &mut self.inv_diag] {
            v.resize(n, 0.0);
        }
        self.rhs.resize(n, Vec3::zeros());
        self.contacts.resize(n, 0);
        start.residual.resize(n, Vec3::zeros());
        let parts: Vec<ResidualNorms> = self
            .diag
            .par_chunks_mut(BLOCK)
            .zip(self.inv_diag.par_chunks_mut(BLOCK))
            .zip(self.rhs.par_chunks_mut(BLOCK))
            .zip(self.contacts.par_chunks_mut(BLOCK))
            .zip(start.residual.par_chunks_mut(BLOCK))
            .enumerate()
            .map(|(blk, ((((diag, inv), rhs), contacts), residual))| {
                crate::isa_run!({
                    let at = |j| unsafe { bubble_at(pos, radius, j) };
                    let mut norms = ResidualNorms::default();
                    let rows = diag
                        .iter_mut()
                        .zip(inv)
                        .zip(rhs)
                        .zip(contacts)
                        .zip(residual);
                    for (k, ((((d, inv), rhs), contacts), residual)) in rows.enumerate() {
                        let i = blk * BLOCK + k;
                        let (p, ri) = (pos[i], radius[i]);
                        let rec_i = rec[i];
                        let mut force = Vec3::zeros();
                        for &j in nb.row(i) {
                            let (pj, rj) = at(j);
                            // SAFETY: as for `at`; `rec` has `n` entries.
                            let rec_j = unsafe { *rec.get_unchecked(j as usize) };
                            let off = pj - p;
                            let dist = off.norm();
                            if dist == 0.0 {
                                continue; // coincident centres: no direction to push along
                            }
                            let c_nb = 0.5 * (rec_i.neighbours + rec_j.neighbours);
                            let pr = Pair::new(ri, rj, rec_i.radius, rec_j.radius);
                            force += off * pr.force_over_distance(pair, 1.0 / dist, c_nb);
                        }
                        // `sum_j x0_j` for the residual, in a loop of its own: in the one
                        // above it would push the force out of registers.
                        let mut x0_sum = Vec3::zeros();
                        for &j in nb.row(i) {
                            // SAFETY: as for `at`; `x0` has `n` entries.
                            x0_sum += unsafe { *x0.get_unchecked(j as usize) };
                        }
                        let count = nb.len(i);
                        let o = object_terms(&p, ri, count as u32, objects);
                        let (w, k_v) = if count > 0 {
                            (count as f64, system.k_v)
                        } else {
                            (1.0, 0.0)
                        };
                        *d = w * (k_v + o.kof + system.k_air);
                        *inv = 1.0 / *d;
                        *rhs = (force + o.force + system.gravity + o.friction_target) * w;
                        *contacts = o.contacts;
                        // `b_i - (A x0)_i`, as the solver computes it (see `WarmStart`).
                        *residual = *rhs - (x0[i] * *d - x0_sum * system.k_v);
                        norms.add_row(*rhs, *residual, x0[i]);
                    }
                    norms
                })
            })
            .collect();
        start.norms = ResidualNorms::fold(parts);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::CandidateList;
    use crate::solver::{Solver, SolverParams, System};
    use foam_core::Rng;

    #[test]
    fn the_contact_pass_computes_the_solves_warm_start_bit_for_bit() {
        // A random overlapping foam over several blocks, on a floor with friction, two
        // bubbles with coincident centres among them (no pair force, still neighbours).
        let mut rng = Rng::seed_from_u64(5);
        let n = 3 * BLOCK + 7;
        let mut pos: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.next_f64(), rng.next_f64() * 0.5, rng.next_f64()))
            .collect();
        pos[1] = pos[0];
        let radius: Vec<f64> = (0..n).map(|_| rng.uniform(0.04, 0.08)).collect();
        let x0: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.normal(), rng.normal(), rng.normal()))
            .collect();
        let floor = ObjectState {
            shape: Shape::Plane(foam_core::Plane {
                point: Vec3::zeros(),
                normal: Vec3::y(),
            }),
            velocity: Vec3::new(0.1, 0.0, 0.0),
            k_r: 2.0,
            k_a: 0.1,
            k_of: 0.5,
        };
        let mut candidates = CandidateList::default();
        candidates.build(&pos, &radius, 0.01);
        let system = SystemCoefficients {
            k_v: 0.5,
            k_air: 0.05,
            gravity: Vec3::new(0.0, -0.5, 0.0),
        };
        let mut contacts = Contacts::default();
        let mut fused = Solver::default();
        contacts.update(
            &pos,
            &radius,
            &candidates.pairs,
            &[floor],
            PairCoefficients { k_r: 1.0, k_a: 0.3 },
            system,
            &x0,
            fused.warm_start(),
        );
        assert!(contacts.neighbour_count(0) > 0 && contacts.contacts.iter().any(|&c| c > 0));
        let sys = System::new(
            &contacts.neighbours,
            &contacts.diag,
            &contacts.inv_diag,
            0.5,
        );
        let params = SolverParams::default();
        let (mut a, mut b) = (x0.clone(), x0.clone());
        let started = fused.solve_started(&sys, &contacts.rhs, &mut a, params);
        let solved = Solver::default().solve(&sys, &contacts.rhs, &mut b, params);
        assert!(solved.converged && solved.iterations > 1, "{solved:?}");
        assert_eq!(started, solved);
        assert!(a
            .iter()
            .zip(&b)
            .all(|(a, b)| a.map(f64::to_bits) == b.map(f64::to_bits)));
    }

    #[test]
    fn equal_pair_force_vanishes_at_the_predicted_distance() {
        // docs/model.md §2: d*/r = (k_r + k_a) / (k_a + k_r/2) for c_nb = 1.
        let c = PairCoefficients { k_r: 1.0, k_a: 0.3 };
        let r = 0.5;
        let d_star = r * (c.k_r + c.k_a) / (c.k_a + c.k_r / 2.0);
        assert!(pair_force_along(c, r, r, d_star, 1.0).abs() < 1e-14);
        assert!(
            pair_force_along(c, r, r, d_star * 0.99, 1.0) < 0.0,
            "closer: pushes apart"
        );
        assert!(
            pair_force_along(c, r, r, d_star * 1.01, 1.0) > 0.0,
            "farther: pulls together"
        );
    }

    #[test]
    fn the_contact_pass_form_of_the_pair_force_is_the_model_equation() {
        let c = PairCoefficients { k_r: 1.3, k_a: 0.4 };
        for (ri, rj, d, c_nb) in [
            (0.5, 0.5, 0.7, 1.0),
            (0.03, 0.05, 0.061, 0.25),
            (2.0, 0.1, 1.95, 0.6),
            (1.0, 1.0, 1e-9, 0.5),
        ] {
            let pair = Pair::new(ri, rj, 1.0 / ri, 1.0 / rj);
            let fast = d * pair.force_over_distance(c, 1.0 / d, c_nb);
            let model = pair_force_along(c, ri, rj, d, c_nb);
            assert!(
                (fast - model).abs() <= 1e-12 * model.abs().max(1.0),
                "{ri} {rj} {d}: {fast} vs {model}"
            );
        }
    }

    #[test]
    fn object_contact_mirrors_a_pair() {
        // A bubble at distance s from a plane feels what it would feel from its mirror image
        // at distance 2s (with the object's coefficients and c^o_nb for c_nb).
        let plane = Shape::Plane(foam_core::Plane {
            point: Vec3::zeros(),
            normal: Vec3::y(),
        });
        let o = ObjectState {
            shape: plane,
            velocity: Vec3::zeros(),
            k_r: 2.0,
            k_a: 0.4,
            k_of: 0.0,
        };
        let r = 1.0;
        let s = 0.8;
        let t = object_terms(&Vec3::new(0.0, s, 0.0), r, 0, &[o]);
        let mirror = pair_force_along(PairCoefficients { k_r: 2.0, k_a: 0.4 }, r, r, 2.0 * s, 1.0);
        // repulsion: k_r * delta / r = k_r * (1 - 2s/2r): the same as the mirror pair.
        assert!(
            (t.force.y + mirror).abs() < 1e-12,
            "{} vs {}",
            t.force.y,
            -mirror
        );
        assert_eq!(t.contacts, 1);
    }
}
