//! The massless velocity solve (MODEL.md §5) by Jacobi-preconditioned conjugate gradients.
//!
//! Row `i` of the paper's balance, multiplied by `w_i = max(|NB_i|, 1)`, gives the
//! symmetric matrix `A = diag(w_i (k_v [NB_i≠∅] + kof_i + k_air)) - k_v Adjacency`, strictly
//! diagonally dominant for `k_air > 0`, hence SPD. The three coordinates share `A` and are
//! solved together, each with its own CG scalars. Warm-started from the previous velocities.

use crate::par::{Csr, BLOCK};
use foam_core::Vec3;
use rayon::prelude::*;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverParams {
    /// Stop when every coordinate's residual is below `tolerance * |b|` (|b| over all
    /// three coordinates).
    pub tolerance: f64,
    pub max_iterations: u32,
}

impl Default for SolverParams {
    fn default() -> Self {
        SolverParams {
            tolerance: 1e-6,
            max_iterations: 1000,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    pub iterations: u32,
    /// Largest coordinate residual norm over `|b|`, from the CG recurrence.
    pub relative_residual: f64,
    pub converged: bool,
}

/// The linear system of one step: `A v = b`.
pub struct System<'a> {
    neighbours: &'a Csr,
    diag: &'a [f64],
    inv_diag: &'a [f64],
    k_v: f64,
}

impl<'a> System<'a> {
    /// `A = diag - k_v Adjacency(neighbours)`; `inv_diag = 1 / diag` is the Jacobi
    /// preconditioner, applied by multiplying.
    ///
    /// # Panics
    /// If the arrays do not all have one entry per row of `neighbours`, or a row names a
    /// bubble beyond them (a bug in the caller, not bad input).
    pub fn new(neighbours: &'a Csr, diag: &'a [f64], inv_diag: &'a [f64], k_v: f64) -> Self {
        let n = neighbours.rows();
        assert!(
            diag.len() == n && inv_diag.len() == n && neighbours.bound() <= n,
            "velocity system of inconsistent sizes"
        );
        System {
            neighbours,
            diag,
            inv_diag,
            k_v,
        }
    }

    /// The number of unknowns (bubbles).
    pub fn len(&self) -> usize {
        self.diag.len()
    }
    pub fn is_empty(&self) -> bool {
        self.diag.is_empty()
    }

    /// `(A x)_i`, for `x` of [`System::len`] entries and `i` below it.
    #[inline(always)]
    fn apply_row(&self, x: &[Vec3], i: usize) -> Vec3 {
        debug_assert_eq!(x.len(), self.len());
        let mut s = Vec3::zeros();
        for &j in self.neighbours.row(i) {
            // SAFETY: every entry is below `neighbours.bound() <= len()` (checked in
            // `new`), and every caller passes `x` of `len()` entries (checked in `solve`).
            // This gather is the solver's inner loop.
            s += unsafe { *x.get_unchecked(j as usize) };
        }
        x[i] * self.diag[i] - s * self.k_v
    }
}

/// Reused buffers.
#[derive(Default)]
pub struct Solver {
    r: Vec<Vec3>,
    z: Vec<Vec3>,
    p: Vec<Vec3>,
    q: Vec<Vec3>,
}

fn add3(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn ratio(a: f64, b: f64) -> f64 {
    if b != 0.0 && b.is_finite() {
        a / b
    } else {
        0.0
    }
}

/// Adds r·z and r·r, per coordinate, into `acc`.
#[inline]
fn accumulate(acc: &mut [f64; 6], r: &Vec3, z: &Vec3) {
    acc[0] += r.x * z.x;
    acc[1] += r.y * z.y;
    acc[2] += r.z * z.z;
    acc[3] += r.x * r.x;
    acc[4] += r.y * r.y;
    acc[5] += r.z * r.z;
}

/// Ordered sum of per-block (r·z, r·r) partials.
fn fold6(parts: Vec<[f64; 6]>) -> ([f64; 3], [f64; 3]) {
    parts.into_iter().fold(([0.0; 3], [0.0; 3]), |(a, b), p| {
        (add3(a, [p[0], p[1], p[2]]), add3(b, [p[3], p[4], p[5]]))
    })
}

/// Ordered sum of per-block partials.
fn fold3(parts: Vec<[f64; 3]>) -> [f64; 3] {
    parts.into_iter().fold([0.0; 3], add3)
}

impl Solver {
    /// Solves `A x = b` in place, starting from the `x` given.
    pub fn solve(
        &mut self,
        sys: &System<'_>,
        b: &[Vec3],
        x: &mut [Vec3],
        params: SolverParams,
    ) -> SolveStats {
        let n = b.len();
        for v in [&mut self.r, &mut self.z, &mut self.p, &mut self.q] {
            v.resize(n, Vec3::zeros());
        }
        assert!(
            b.len() == sys.len() && x.len() == sys.len(),
            "velocity system of inconsistent sizes"
        );
        let inv_diag = sys.inv_diag;
        // One sweep: r = b - A x; z = r / diag; r·z and r·r per coordinate; |b|².
        let xr: &[Vec3] = x;
        let parts: Vec<([f64; 6], f64)> = self
            .r
            .par_chunks_mut(BLOCK)
            .zip(self.z.par_chunks_mut(BLOCK))
            .zip(b.par_chunks(BLOCK))
            .zip(inv_diag.par_chunks(BLOCK))
            .enumerate()
            .map(|(blk, (((r, z), b), inv))| {
                let mut acc = [0.0; 6];
                let mut bb = 0.0;
                let rows = r.iter_mut().zip(z.iter_mut()).zip(b).zip(inv);
                for (k, (((rk, zk), bk), &invk)) in rows.enumerate() {
                    *rk = bk - sys.apply_row(xr, blk * BLOCK + k);
                    *zk = *rk * invk;
                    accumulate(&mut acc, rk, zk);
                    bb += bk.norm_squared();
                }
                (acc, bb)
            })
            .collect();
        let b_norm = parts.iter().map(|p| p.1).sum::<f64>().sqrt();
        if b_norm == 0.0 {
            x.iter_mut().for_each(|v| *v = Vec3::zeros());
            return SolveStats {
                iterations: 0,
                relative_residual: 0.0,
                converged: true,
            };
        }
        let limit2 = (params.tolerance * b_norm).powi(2);
        let (mut rz, mut rr) = fold6(parts.into_iter().map(|p| p.0).collect());
        let mut beta = Vec3::zeros();
        let mut it = 0;
        loop {
            let worst = rr.iter().cloned().fold(0.0, f64::max);
            if worst <= limit2 || it >= params.max_iterations || !worst.is_finite() {
                return SolveStats {
                    iterations: it,
                    relative_residual: worst.sqrt() / b_norm,
                    converged: worst <= limit2,
                };
            }
            it += 1;
            // Pass 1: p = z + beta p and q = A p = A z + beta q (one sweep, no separate
            // p update), with p·q. The first iteration (beta = 0) sets p = z, q = A z
            // without reading the stale p and q.
            let first = it == 1;
            let z: &[Vec3] = &self.z;
            let pq = fold3(
                self.p
                    .par_chunks_mut(BLOCK)
                    .zip(self.q.par_chunks_mut(BLOCK))
                    .zip(z.par_chunks(BLOCK))
                    .enumerate()
                    .map(|(blk, ((p, q), zb))| {
                        let mut acc = [0.0; 3];
                        let rows = p.iter_mut().zip(q.iter_mut()).zip(zb);
                        for (k, ((pk, qk), zk)) in rows.enumerate() {
                            let az = sys.apply_row(z, blk * BLOCK + k);
                            if first {
                                *pk = *zk;
                                *qk = az;
                            } else {
                                *pk = zk + beta.component_mul(pk);
                                *qk = az + beta.component_mul(qk);
                            }
                            let d = pk.component_mul(qk);
                            acc = add3(acc, [d.x, d.y, d.z]);
                        }
                        acc
                    })
                    .collect(),
            );
            let alpha = Vec3::new(
                ratio(rz[0], pq[0]),
                ratio(rz[1], pq[1]),
                ratio(rz[2], pq[2]),
            );
            // Pass 2: x += alpha p; r -= alpha q; z = r / diag; new r·z and r·r.
            let parts: Vec<[f64; 6]> = x
                .par_chunks_mut(BLOCK)
                .zip(self.r.par_chunks_mut(BLOCK))
                .zip(self.z.par_chunks_mut(BLOCK))
                .zip(self.p.par_chunks(BLOCK))
                .zip(self.q.par_chunks(BLOCK))
                .zip(inv_diag.par_chunks(BLOCK))
                .map(|(((((x, r), z), p), q), inv)| {
                    let mut acc = [0.0; 6];
                    let rows = x.iter_mut().zip(r.iter_mut()).zip(z.iter_mut());
                    for ((((xk, rk), zk), (pk, qk)), &invk) in rows.zip(p.iter().zip(q)).zip(inv) {
                        *xk += alpha.component_mul(pk);
                        *rk -= alpha.component_mul(qk);
                        *zk = *rk * invk;
                        accumulate(&mut acc, rk, zk);
                    }
                    acc
                })
                .collect();
            let (rz_new, rr_new) = fold6(parts);
            beta = Vec3::new(
                ratio(rz_new[0], rz[0]),
                ratio(rz_new[1], rz[1]),
                ratio(rz_new[2], rz[2]),
            );
            rz = rz_new;
            rr = rr_new;
        }
    }
}
