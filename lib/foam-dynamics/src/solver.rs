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
    pub neighbours: &'a Csr,
    pub diag: &'a [f64],
    pub k_v: f64,
}

impl System<'_> {
    /// `(A x)_i`.
    #[inline]
    pub fn apply_row(&self, x: &[Vec3], i: usize) -> Vec3 {
        let mut s = Vec3::zeros();
        for &j in self.neighbours.row(i) {
            s += x[j as usize];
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
        let b_norm2 = fold3(
            b.par_chunks(BLOCK)
                .map(|c| {
                    c.iter()
                        .fold([0.0; 3], |a, v| add3(a, [v.x * v.x, v.y * v.y, v.z * v.z]))
                })
                .collect(),
        );
        let b_norm = (b_norm2[0] + b_norm2[1] + b_norm2[2]).sqrt();
        if b_norm == 0.0 {
            x.iter_mut().for_each(|v| *v = Vec3::zeros());
            return SolveStats {
                iterations: 0,
                relative_residual: 0.0,
                converged: true,
            };
        }
        let limit2 = (params.tolerance * b_norm).powi(2);
        let diag = sys.diag;
        // r = b - A x; z = r / diag; rz = r·z; rr = r·r. p and q start at zero so that
        // the first iteration's beta = 0 gives p = z, q = A z.
        let xr: &[Vec3] = x;
        let parts: Vec<[f64; 6]> = self
            .r
            .par_chunks_mut(BLOCK)
            .zip(self.z.par_chunks_mut(BLOCK))
            .enumerate()
            .map(|(blk, (r, z))| {
                let mut acc = [0.0; 6];
                for (k, (rk, zk)) in r.iter_mut().zip(z.iter_mut()).enumerate() {
                    let i = blk * BLOCK + k;
                    *rk = b[i] - sys.apply_row(xr, i);
                    *zk = *rk / diag[i];
                    accumulate(&mut acc, rk, zk);
                }
                acc
            })
            .collect();
        self.p.iter_mut().for_each(|v| *v = Vec3::zeros());
        self.q.iter_mut().for_each(|v| *v = Vec3::zeros());
        let (mut rz, mut rr) = fold6(parts);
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
            // p update), with p·q.
            let z: &[Vec3] = &self.z;
            let pq = fold3(
                self.p
                    .par_chunks_mut(BLOCK)
                    .zip(self.q.par_chunks_mut(BLOCK))
                    .enumerate()
                    .map(|(blk, (p, q))| {
                        let mut acc = [0.0; 3];
                        for (k, (pk, qk)) in p.iter_mut().zip(q.iter_mut()).enumerate() {
                            let i = blk * BLOCK + k;
                            *pk = z[i] + beta.component_mul(pk);
                            *qk = sys.apply_row(z, i) + beta.component_mul(qk);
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
            let (p, q): (&[Vec3], &[Vec3]) = (&self.p, &self.q);
            let parts: Vec<[f64; 6]> = x
                .par_chunks_mut(BLOCK)
                .zip(self.r.par_chunks_mut(BLOCK))
                .zip(self.z.par_chunks_mut(BLOCK))
                .enumerate()
                .map(|(blk, ((x, r), z))| {
                    let mut acc = [0.0; 6];
                    for (k, ((xk, rk), zk)) in
                        x.iter_mut().zip(r.iter_mut()).zip(z.iter_mut()).enumerate()
                    {
                        let i = blk * BLOCK + k;
                        *xk += alpha.component_mul(&p[i]);
                        *rk -= alpha.component_mul(&q[i]);
                        *zk = *rk / diag[i];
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
