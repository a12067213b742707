//! The massless velocity solve (docs/model.md §5) by Jacobi-preconditioned conjugate
//! gradients.
//!
//! Row `i` of the paper's balance, multiplied by `w_i = max(|NB_i|, 1)`, gives the
//! symmetric matrix `A = diag(w_i (k_v [NB_i≠∅] + kof_i + k_air)) - k_v Adjacency`, strictly
//! diagonally dominant for `k_air > 0`, hence SPD. The three coordinates share `A` and are
//! solved together, each with its own CG scalars. Warm-started from the previous velocities.
//!
//! **The method in textbook names.** Preconditioned CG with `M = diag(A)`: from
//! `r = b - A x`, `z = M⁻¹ r`, `p = z`, each iteration takes `α = r·z / p·Ap`,
//! `x += α p`, `r -= α Ap`, `z = M⁻¹ r`, `β = r·z (new) / r·z (old)`, `p = z + β p`.
//! Here `x` is the velocities (f64, the caller's array), and a solve runs in cycles of
//! four steps, one function each:
//!
//! 1. **start** ([`Solver::solve`], or the contact pass through [`Solver::warm_start`]):
//!    `r = b - A x` in f64, stored in [`WarmStart::residual`].
//! 2. **descent step** (`descent_step`, f64): one preconditioned steepest-descent step,
//!    `x += α z0`, `r -= α A z0` with `z0 = M⁻¹ r` (`A z0` stored as `az0`). It is exact
//!    whenever the solution lies along `z0` (a lone bubble, a cluster in equilibrium) and
//!    takes the largest part of the correction. The same pass starts the f32 CG from the
//!    new `r`: its `z` and the f32 matrix (`Matrix32`).
//! 3. **CG iterations** (`cg_iterations`, f32; skipped when the descent step's recurrence
//!    already meets the tolerance), two sweeps each: `directions` forms `p = z + β p`
//!    and `Ap`, stores `M⁻¹ Ap` (`minv_ap`) and sums `p·Ap`; `update` stores `p`, adds
//!    `α p` to the run's correction `dx` (the textbook `x`, from zero), takes
//!    `z -= α M⁻¹ Ap` (which is `r -= α Ap`; `r = diag z` is not stored) and sums `r·z`
//!    and `r·r`. They stop when the recurrence's `r·r` meets the tolerance, and
//!    `x += dx` in f64.
//! 4. **check and refine** (`check_and_refine`, f64): the true residual `b - A x`. The
//!    solve stops if it meets the tolerance; else it is stored as the next cycle's start.
//!
//! **Mixed precision.** The f32 vectors and matrix are each scaled by a power of two
//! (`Scaling`) so that they sit near 1 whatever the scene's units (a matrix whose entries
//! lie some 1e38 apart does not fit f32: the solve then goes on by f64 descent steps
//! alone). One 16-byte lane group holds a bubble's three coordinates, so a neighbour
//! costs one load and a few packed operations, and the iterations stream about half the
//! bytes of an f64 solve. f32 rounding makes the recurrence residual drift from the true
//! `b - A x` (by about 1e-7 of its start): step 4 decides, and a next cycle from the f64
//! residual is iterative refinement. Any tolerance down to f64 rounding is reachable,
//! and the residual reported is always the true one.

use crate::par::{nan_max, Csr, BLOCK};
use foam_core::Vec3;
use rayon::prelude::*;
use std::ops::{Add, Mul, Sub};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverParams {
    /// Stop when every coordinate's residual is below `tolerance * |b|` (|b| over all
    /// three coordinates).
    pub tolerance: f64,
    /// The most iterations of a solve, the f64 descent steps counted as one each.
    pub max_iterations: u32,
}

impl Default for SolverParams {
    fn default() -> Self {
        SolverParams {
            tolerance: foam_scene::defaults::SOLVER_TOLERANCE,
            max_iterations: foam_scene::defaults::SOLVER_MAX_ITERATIONS,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    /// Iterations run: f64 descent steps and f32 CG iterations, one each.
    pub iterations: u32,
    /// The largest coordinate norm of the true residual `b - A x`, computed in f64 from
    /// the velocities returned, over `|b|`; converged or not (NaN or infinite where the
    /// velocities or `b` are not finite).
    pub relative_residual: f64,
    pub converged: bool,
    /// The largest `|x_i|` of the solution returned (NaN if any entry is), so that callers
    /// need no pass of their own for it.
    pub max_norm: f64,
    /// How many times the f64 check found the true residual above the tolerance, and the
    /// solve went on from it (see the module documentation).
    pub refinements: u32,
}

/// What a pass computing a residual `r = b - A x` row by row sums along: `|b|²`,
/// `r·r` per coordinate, the largest `|r_i|` component and the largest `|x_i|²` (NaN if
/// any is). Summed per block of [`BLOCK`] rows, then over the blocks in order, so that
/// every pass that computes it gives the same bits.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ResidualNorms {
    bb: f64,
    rr: [f64; 3],
    big: f64,
    x_max2: f64,
}

impl ResidualNorms {
    /// Adds row `i`: its right-hand side, residual and unknown.
    #[inline(always)]
    pub fn add_row(&mut self, b: Vec3, r: Vec3, x: Vec3) {
        accumulate(&mut self.rr, r, r);
        self.bb += b.norm_squared();
        self.big = self.big.max(r.amax());
        self.x_max2 = nan_max(self.x_max2, x.norm_squared());
    }

    /// The sums over the blocks' partials, in block order.
    pub fn fold(parts: impl IntoIterator<Item = ResidualNorms>) -> ResidualNorms {
        parts
            .into_iter()
            .fold(ResidualNorms::default(), |a, p| ResidualNorms {
                bb: a.bb + p.bb,
                rr: add3(a.rr, p.rr),
                big: nan_max(a.big, p.big),
                x_max2: nan_max(a.x_max2, p.x_max2),
            })
    }

    /// The largest coordinate norm of the residual (NaN if any is).
    fn worst(&self) -> f64 {
        self.rr.iter().cloned().fold(0.0, nan_max).sqrt()
    }
}

/// The residual `b - A x` of the `x` a solve starts from, with its norms. [`Solver::solve`]
/// computes it; a pass that already visits every row with `x` at hand (the contact pass,
/// which writes the rows) can fill it instead, through [`Solver::warm_start`], and save
/// the solve that pass: see [`Solver::solve_started`].
#[derive(Default)]
pub struct WarmStart {
    /// `r = b - A x`, row by row, exactly as `b_i - (diag_i x_i - k_v sum_j x_j)` (the sum
    /// in row order, from zero).
    pub residual: Vec<Vec3>,
    /// Of `b`, the residual and `x`, summed per [`BLOCK`] rows.
    pub norms: ResidualNorms,
}

/// Three f32 coordinates and a zero pad, 16-byte aligned: one SSE register a bubble.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(16))]
struct F4([f32; 4]);

impl F4 {
    #[inline(always)]
    fn from_vec3(v: Vec3, scale: f64) -> F4 {
        F4([
            (v.x * scale) as f32,
            (v.y * scale) as f32,
            (v.z * scale) as f32,
            0.0,
        ])
    }
    #[inline(always)]
    fn to_vec3(self) -> Vec3 {
        Vec3::new(self.0[0] as f64, self.0[1] as f64, self.0[2] as f64)
    }
    #[inline(always)]
    fn map2(self, o: F4, f: impl Fn(f32, f32) -> f32) -> F4 {
        F4([
            f(self.0[0], o.0[0]),
            f(self.0[1], o.0[1]),
            f(self.0[2], o.0[2]),
            f(self.0[3], o.0[3]),
        ])
    }
    #[inline(always)]
    fn splat(x: f32) -> F4 {
        F4([x; 4])
    }
    /// Per-coordinate scalars as lanes, with a zero pad.
    fn scalars(v: [f64; 3]) -> F4 {
        F4([v[0] as f32, v[1] as f32, v[2] as f32, 0.0])
    }
}

impl Add for F4 {
    type Output = F4;
    #[inline(always)]
    fn add(self, o: F4) -> F4 {
        self.map2(o, |a, b| a + b)
    }
}
impl Sub for F4 {
    type Output = F4;
    #[inline(always)]
    fn sub(self, o: F4) -> F4 {
        self.map2(o, |a, b| a - b)
    }
}
impl Mul for F4 {
    type Output = F4;
    #[inline(always)]
    fn mul(self, o: F4) -> F4 {
        self.map2(o, |a, b| a * b)
    }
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
    /// preconditioner `M⁻¹`, applied by multiplying.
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

    /// `sum_{j in row i} value(j)`, for `value` defined on [`System::len`] entries and `i`
    /// below it: the solver's inner loop.
    #[inline(always)]
    fn gather(&self, i: usize, value: impl Fn(usize) -> Vec3) -> Vec3 {
        let mut s = Vec3::zeros();
        for &j in self.neighbours.row(i) {
            s += value(j as usize);
        }
        s
    }

    /// `(A x)_i` in f64.
    #[inline(always)]
    fn apply_row(&self, x: &[Vec3], i: usize) -> Vec3 {
        // SAFETY: every entry is below `neighbours.bound() <= len()` (checked in `new`),
        // and every caller passes `x` of `len()` entries (checked in `solve_started`).
        let s = self.gather(i, |j| unsafe { *x.get_unchecked(j) });
        x[i] * self.diag[i] - s * self.k_v
    }
}

/// The f32 matrix of a CG run: `A` times `Scaling::mscale`, written by the descent step.
#[derive(Default)]
struct Matrix32 {
    diag: Vec<f32>,
    /// `1 / diag`: `M⁻¹`.
    inv_diag: Vec<f32>,
    /// `diag_i - k_v |NB_i|`, the bubble's own damping: the part of the diagonal that the
    /// neighbour differences of [`Cg32::directions`] leave (at least
    /// [`OWN_DIAGONAL_FLOOR`] of the diagonal).
    own: Vec<f32>,
    /// The off-diagonal coefficient `k_v`, scaled like the rest.
    k_v: f32,
}

/// The f32 vectors of a CG run, scaled by `Scaling::scale` (as the residual is).
#[derive(Default)]
struct Cg32 {
    /// `z = M⁻¹ r`. Stored instead of `r`, because every neighbour's direction is rebuilt
    /// from it (see [`Cg32::directions`]): `r = diag z` is needed only once a bubble.
    z: Vec<F4>,
    /// The search direction `p`. Each iteration's first sweep gathers its neighbours' new
    /// `p` from `z` and the old `p` without storing it (other blocks still read the old);
    /// the second sweep, which gathers nothing, rebuilds it and overwrites the old.
    p: Vec<F4>,
    /// `M⁻¹ Ap`: what `z` moves by along `p`.
    minv_ap: Vec<F4>,
    /// The run's correction to `x` (the textbook CG's `x`, from zero), added to the f64
    /// `x` at the run's end.
    dx: Vec<F4>,
}

/// The powers of two a CG run is scaled by: `scale` brings the residual near 1, `mscale`
/// the matrix. The f32 system is `(mscale A) dx = scale r`, so `x += dx mscale / scale`.
#[derive(Clone, Copy)]
struct Scaling {
    scale: f64,
    mscale: f64,
}

impl Scaling {
    fn unscale(self) -> f64 {
        self.mscale / self.scale
    }
}

/// What the descent step leaves for the f32 CG run.
struct Descent {
    /// `r·r` per coordinate after the step, by its f64 recurrence.
    rr: [f64; 3],
    /// `r·z` per coordinate of the scaled f32 system, CG's first numerator.
    rz: [f64; 3],
    /// Whether every coefficient of the f32 matrix fits f32 (normal and positive, `k_v`
    /// finite).
    fits: bool,
    scaling: Scaling,
}

/// Reused buffers (see the module documentation for the names).
#[derive(Default)]
pub struct Solver {
    /// f64 `r` of a (re)start, and its norms.
    start: WarmStart,
    /// f64 `A z0` of the descent step.
    az0: Vec<Vec3>,
    matrix: Matrix32,
    cg: Cg32,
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

/// [`ratio`] per coordinate: the three CG scalars `α` or `β`.
fn ratios(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [ratio(a[0], b[0]), ratio(a[1], b[1]), ratio(a[2], b[2])]
}

/// Adds `a·b` per coordinate into `acc`.
#[inline(always)]
fn accumulate(acc: &mut [f64; 3], a: Vec3, b: Vec3) {
    acc[0] += a.x * b.x;
    acc[1] += a.y * b.y;
    acc[2] += a.z * b.z;
}

/// Ordered sum of per-block partials.
fn fold<const N: usize>(parts: Vec<[f64; N]>) -> [f64; N] {
    parts.into_iter().fold([0.0; N], |mut a, p| {
        a.iter_mut().zip(p).for_each(|(a, p)| *a += p);
        a
    })
}

/// The smallest part of a diagonal entry the f32 iterations give the bubble's own
/// damping (`kof_i + k_air`), so that their matrix stays definite when that part is lost to
/// rounding next to `k_v` (`k_air / k_v` below about 1e-12): such a system's condition
/// number is beyond f64's reach anyway, and the f64 check still decides convergence.
const OWN_DIAGONAL_FLOOR: f64 = 1.0 / (1u64 << 40) as f64;

/// The power of two nearest `1 / m` (1 for `m` = 0 or not finite), so that scaling by it
/// is exact and brings values of size `m` near 1.
fn unit_scale(m: f64) -> f64 {
    if m > 0.0 && m.is_finite() {
        let e = (-m.log2().round()).clamp(-1000.0, 1000.0) as i32;
        2f64.powi(e)
    } else {
        1.0
    }
}

/// Per-block partial sums of `a ⊙ b` in f32 (the vectors are scaled near 1; the blocks'
/// partials are added in f64).
#[inline(always)]
fn dot4(acc: &mut F4, a: F4, b: F4) {
    *acc = *acc + a * b;
}

fn widen(a: F4) -> [f64; 3] {
    [a.0[0] as f64, a.0[1] as f64, a.0[2] as f64]
}

/// Ordered f64 sum of per-block f32 partials, per coordinate.
fn fold4<const N: usize>(parts: Vec<[F4; N]>) -> [[f64; 3]; N] {
    parts.into_iter().fold([[0.0; 3]; N], |mut acc, p| {
        for (a, p) in acc.iter_mut().zip(p) {
            *a = add3(*a, widen(p));
        }
        acc
    })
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
        assert!(
            b.len() == sys.len() && x.len() == sys.len(),
            "velocity system of inconsistent sizes"
        );
        self.start.residual.resize(b.len(), Vec3::zeros());
        self.start.norms = self.true_residual::<true>(sys, b, x);
        self.solve_started(sys, b, x, params)
    }

    /// Where a pass computes the start of the next solve for it (see
    /// [`Solver::solve_started`]).
    pub fn warm_start(&mut self) -> &mut WarmStart {
        &mut self.start
    }

    /// [`Solver::solve`] from the residual and norms left in [`Solver::warm_start`], which
    /// the caller computed for these `sys`, `b` and `x` as its documentation says: the
    /// same bits as `solve` then.
    ///
    /// # Panics
    /// If the sizes disagree (a bug in the caller).
    pub fn solve_started(
        &mut self,
        sys: &System<'_>,
        b: &[Vec3],
        x: &mut [Vec3],
        params: SolverParams,
    ) -> SolveStats {
        let n = b.len();
        assert!(
            n == sys.len() && x.len() == sys.len() && self.start.residual.len() == n,
            "velocity system of inconsistent sizes"
        );
        self.resize(n);
        let b_norm = self.start.norms.bb.sqrt();
        if b_norm == 0.0 {
            x.iter_mut().for_each(|v| *v = Vec3::zeros());
            return SolveStats {
                converged: true,
                ..SolveStats::default()
            };
        }
        let tol = params.tolerance * b_norm;
        let mut stats = SolveStats::default();
        // The norms of the true residual of `x`, as the start or the last check left them.
        let mut norms = self.start.norms;
        loop {
            let worst = norms.worst();
            stats.relative_residual = worst / b_norm;
            stats.converged = worst <= tol;
            if stats.converged || stats.iterations >= params.max_iterations || !worst.is_finite() {
                stats.max_norm = norms.x_max2.sqrt();
                return stats;
            }
            // A cycle (see the module documentation). Step 2, one iteration:
            stats.iterations += 1;
            let descent = self.descent_step(sys, x, norms.big);
            // Step 3, unless the descent step alone converged (by its f64 recurrence; step 4
            // checks it like any other) or the matrix does not fit f32:
            if descent.fits && !descent.rr.iter().all(|&v| v <= tol * tol) {
                let limit = params.max_iterations;
                if self.cg_iterations(sys, &descent, tol, &mut stats.iterations, limit) > 0 {
                    self.apply_correction(x, descent.scaling.unscale());
                }
            }
            // Step 4:
            let refine = stats.iterations < params.max_iterations;
            norms = self.check_and_refine(sys, b, x, tol, refine, &mut stats.refinements);
        }
    }

    fn resize(&mut self, n: usize) {
        self.az0.resize(n, Vec3::zeros());
        let m = &mut self.matrix;
        for v in [&mut m.diag, &mut m.inv_diag, &mut m.own] {
            v.resize(n, 0.0);
        }
        let cg = &mut self.cg;
        for v in [&mut cg.z, &mut cg.p, &mut cg.minv_ap, &mut cg.dx] {
            v.resize(n, F4::default());
        }
    }

    /// `b - A x` in f64, and its norms. The residual is stored as the start's `r` only
    /// when `STORE`: a check that passes needs just the norms.
    fn true_residual<const STORE: bool>(
        &mut self,
        sys: &System<'_>,
        b: &[Vec3],
        x: &[Vec3],
    ) -> ResidualNorms {
        let parts: Vec<ResidualNorms> = self
            .start
            .residual
            .par_chunks_mut(BLOCK)
            .zip(b.par_chunks(BLOCK))
            .enumerate()
            .map(|(blk, (r, b))| {
                crate::isa_run!({
                    let mut norms = ResidualNorms::default();
                    for (k, (rk, bk)) in r.iter_mut().zip(b).enumerate() {
                        let i = blk * BLOCK + k;
                        let ri = bk - sys.apply_row(x, i);
                        if STORE {
                            *rk = ri;
                        }
                        norms.add_row(*bk, ri, x[i]);
                    }
                    norms
                })
            })
            .collect();
        ResidualNorms::fold(parts)
    }

    /// Step 4 of a cycle: the true residual of `x` after the cycle. If it misses `tol`
    /// (and is finite, and `refine` allows another cycle), it is stored as the next
    /// cycle's start and counted in `refinements`.
    fn check_and_refine(
        &mut self,
        sys: &System<'_>,
        b: &[Vec3],
        x: &[Vec3],
        tol: f64,
        refine: bool,
        refinements: &mut u32,
    ) -> ResidualNorms {
        let norms = self.true_residual::<false>(sys, b, x);
        let worst = norms.worst();
        if worst > tol && worst.is_finite() && refine {
            *refinements += 1;
            return self.true_residual::<true>(sys, b, x);
        }
        norms
    }

    /// Step 2 of a cycle: the f64 descent step from the start's `r`, `big` its largest
    /// component, and the start of the f32 CG from the step's residual.
    fn descent_step(&mut self, sys: &System<'_>, x: &mut [Vec3], big: f64) -> Descent {
        let ([rz0, zaz0], diag_max) = self.descent_direction(sys);
        let alpha = Vec3::from(ratios(rz0, zaz0));
        let scaling = Scaling {
            scale: unit_scale(big),
            mscale: unit_scale(diag_max),
        };
        self.descend_and_start_cg(sys, x, alpha, scaling)
    }

    /// `az0 = A z0` with `z0 = M⁻¹ r`, in f64; returns `r·z0` and `z0·A z0` per
    /// coordinate (`α = r·z0 / z0·A z0`), and the largest diagonal entry.
    fn descent_direction(&mut self, sys: &System<'_>) -> ([[f64; 3]; 2], f64) {
        let r: &[Vec3] = &self.start.residual;
        // SAFETY: as in `apply_row`; `r` has `len()` entries (checked in `solve_started`).
        let z0 = |j: usize| unsafe { *r.get_unchecked(j) * *sys.inv_diag.get_unchecked(j) };
        let parts: Vec<[f64; 7]> = self
            .az0
            .par_chunks_mut(BLOCK)
            .enumerate()
            .map(|(blk, az0)| {
                crate::isa_run!({
                    let (mut rz, mut zaz, mut diag_max) = ([0.0; 3], [0.0; 3], 0.0);
                    for (k, az0k) in az0.iter_mut().enumerate() {
                        let i = blk * BLOCK + k;
                        let zi = z0(i);
                        *az0k = zi * sys.diag[i] - sys.gather(i, z0) * sys.k_v;
                        accumulate(&mut rz, r[i], zi);
                        accumulate(&mut zaz, zi, *az0k);
                        diag_max = nan_max(diag_max, sys.diag[i]);
                    }
                    [rz[0], rz[1], rz[2], zaz[0], zaz[1], zaz[2], diag_max]
                })
            })
            .collect();
        let diag_max = parts.iter().map(|p| p[6]).fold(0.0, nan_max);
        let s = fold(parts);
        ([[s[0], s[1], s[2]], [s[3], s[4], s[5]]], diag_max)
    }

    /// One pass: the f64 step `x += α z0`, `r -= α A z0` (the new `r` not stored), and the
    /// f32 CG's start from that `r`: `z = M⁻¹ r` of the scaled system, and the f32 matrix.
    fn descend_and_start_cg(
        &mut self,
        sys: &System<'_>,
        x: &mut [Vec3],
        alpha: Vec3,
        scaling: Scaling,
    ) -> Descent {
        let Scaling { scale, mscale } = scaling;
        let k_v = sys.k_v;
        let m = &mut self.matrix;
        let parts: Vec<([f64; 3], F4, bool)> = x
            .par_chunks_mut(BLOCK)
            .zip(self.start.residual.par_chunks(BLOCK))
            .zip(self.az0.par_chunks(BLOCK))
            .zip(self.cg.z.par_chunks_mut(BLOCK))
            .zip(m.inv_diag.par_chunks_mut(BLOCK))
            .zip(m.diag.par_chunks_mut(BLOCK))
            .zip(m.own.par_chunks_mut(BLOCK))
            .enumerate()
            .map(|(blk, ((((((x, r), az0), z), inv32), diag32), own32))| {
                crate::isa_run!({
                    let (mut rr, mut rz, mut fits) = ([0.0; 3], F4::default(), true);
                    let rows = x.iter_mut().zip(r).zip(az0).zip(z).zip(inv32).zip(diag32);
                    for (k, ((((((xk, rk), az0k), zk), ik), dk), ok)) in rows.zip(own32).enumerate()
                    {
                        let i = blk * BLOCK + k;
                        let inv = sys.inv_diag[i];
                        *xk += alpha.component_mul(&(*rk * inv));
                        let r1 = rk - alpha.component_mul(az0k);
                        accumulate(&mut rr, r1, r1);
                        let r32 = F4::from_vec3(r1, scale);
                        *ik = (inv / mscale) as f32;
                        *dk = (sys.diag[i] * mscale) as f32;
                        *zk = r32 * F4::splat(*ik);
                        // Positive in exact arithmetic (`w_i (kof_i + k_air)`); the floor keeps
                        // the f32 matrix definite where `k_air` is lost next to `k_v`.
                        let own = (sys.diag[i] - k_v * sys.neighbours.len(i) as f64)
                            .max(sys.diag[i] * OWN_DIAGONAL_FLOOR);
                        *ok = (own * mscale) as f32;
                        fits &= [*ik, *dk, *ok].iter().all(|v| v.is_normal() && *v > 0.0);
                        dot4(&mut rz, r32, *zk);
                    }
                    (rr, rz, fits)
                })
            })
            .collect();
        m.k_v = (k_v * mscale) as f32;
        let fits = parts.iter().all(|p| p.2) && (k_v * mscale).is_finite();
        let rr = fold(parts.iter().map(|p| p.0).collect());
        let [rz] = fold4(parts.into_iter().map(|p| [p.1]).collect());
        Descent {
            rr,
            rz,
            fits,
            scaling,
        }
    }

    /// Step 3 of a cycle: CG in f32 from the descent step's residual, until the
    /// recurrence's residual meets `tol` or is not finite, or `iterations` reaches
    /// `limit`. Returns how many iterations it ran (each also counted in `iterations`).
    fn cg_iterations(
        &mut self,
        sys: &System<'_>,
        descent: &Descent,
        tol: f64,
        iterations: &mut u32,
        limit: u32,
    ) -> u32 {
        let (m, cg, nb) = (&self.matrix, &mut self.cg, sys.neighbours);
        let tol2 = (tol * descent.scaling.scale).powi(2);
        let mut rz = descent.rz;
        let mut beta = F4::default();
        let mut run = 0;
        while *iterations < limit {
            *iterations += 1;
            let first = run == 0;
            run += 1;
            let p_ap = if first {
                cg.directions::<true>(m, nb, beta)
            } else {
                cg.directions::<false>(m, nb, beta)
            };
            let alpha = F4::scalars(ratios(rz, p_ap));
            let [rz_new, rr] = if first {
                cg.update::<true>(m, alpha, beta)
            } else {
                cg.update::<false>(m, alpha, beta)
            };
            beta = F4::scalars(ratios(rz_new, rz));
            rz = rz_new;
            let worst = rr.iter().cloned().fold(0.0, nan_max);
            // Not finite: the f64 check measures what became of `x`.
            if worst <= tol2 || !worst.is_finite() {
                break;
            }
        }
        run
    }

    /// `x += dx` in f64, undoing the f32 system's scaling.
    fn apply_correction(&self, x: &mut [Vec3], unscale: f64) {
        x.par_chunks_mut(BLOCK)
            .zip(self.cg.dx.par_chunks(BLOCK))
            .for_each(|(x, dx)| {
                crate::isa_run!({
                    for (xk, dxk) in x.iter_mut().zip(dx) {
                        *xk += dxk.to_vec3() * unscale;
                    }
                })
            });
    }
}

impl Cg32 {
    /// An iteration's first sweep: `p = z + β p_old` (just `z` when `FIRST`), `Ap`
    /// stored as `minv_ap = M⁻¹ Ap`; returns `p·Ap` per coordinate.
    ///
    /// `Ap` is summed as `k_v sum_j (p_i - p_j) + own_i p_i`, which equals
    /// `diag_i p_i - k_v sum_j p_j` but adds small differences where `p` is smooth
    /// instead of cancelling large terms, so f32 rounds it far less. Every `p_j` is
    /// computed here exactly as [`Cg32::update`] then stores it.
    fn directions<const FIRST: bool>(&mut self, m: &Matrix32, nb: &Csr, beta: F4) -> [f64; 3] {
        let (z, p_old, own, inv) = (&self.z[..], &self.p[..], &m.own[..], &m.inv_diag[..]);
        let k_v = F4::splat(m.k_v);
        let [p_ap] = fold4(
            self.minv_ap
                .par_chunks_mut(BLOCK)
                .enumerate()
                .map(|(blk, minv_ap)| {
                    crate::isa_run!({
                        // SAFETY: every caller passes `j` below `len()` (a row index, or a
                        // neighbour entry, below `neighbours.bound() <= len()` as
                        // `System::new` checks); `z` and `p_old` have `len()` entries
                        // (sized in `solve_started`).
                        let p = |j: usize| unsafe {
                            if FIRST {
                                *z.get_unchecked(j)
                            } else {
                                *z.get_unchecked(j) + beta * *p_old.get_unchecked(j)
                            }
                        };
                        let mut acc = F4::default();
                        for (k, out) in minv_ap.iter_mut().enumerate() {
                            let i = blk * BLOCK + k;
                            let pi = p(i);
                            let mut diff = F4::default();
                            for &j in nb.row(i) {
                                diff = diff + (pi - p(j as usize));
                            }
                            let api = k_v * diff + F4::splat(own[i]) * pi;
                            dot4(&mut acc, pi, api);
                            *out = api * F4::splat(inv[i]);
                        }
                        [acc]
                    })
                })
                .collect(),
        );
        p_ap
    }

    /// An iteration's second sweep: `p = z + β p` (`p = z` when `FIRST`), as
    /// [`Cg32::directions`] computed it, stored; `dx += α p` (`dx = α p` when `FIRST`),
    /// `z -= α M⁻¹ Ap`; returns the new `r·z` and `r·r` per coordinate (`r = diag z`).
    fn update<const FIRST: bool>(&mut self, m: &Matrix32, alpha: F4, beta: F4) -> [[f64; 3]; 2] {
        fold4(
            self.dx
                .par_chunks_mut(BLOCK)
                .zip(self.z.par_chunks_mut(BLOCK))
                .zip(self.p.par_chunks_mut(BLOCK))
                .zip(self.minv_ap.par_chunks(BLOCK))
                .zip(m.diag.par_chunks(BLOCK))
                .map(|((((dx, z), p), minv_ap), diag)| {
                    crate::isa_run!({
                        let (mut rz, mut rr) = (F4::default(), F4::default());
                        let rows = dx.iter_mut().zip(z).zip(p).zip(minv_ap).zip(diag);
                        for ((((dxk, zk), pk), qk), &dg) in rows {
                            *pk = if FIRST { *zk } else { *zk + beta * *pk };
                            let step = alpha * *pk;
                            *dxk = if FIRST { step } else { *dxk + step };
                            *zk = *zk - alpha * *qk;
                            let rk = *zk * F4::splat(dg);
                            dot4(&mut rz, rk, *zk);
                            dot4(&mut rr, rk, rk);
                        }
                        [rz, rr]
                    })
                })
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::Rng;

    /// A random sparse SPD system of the solver's form: `n` unknowns, each joined to a
    /// few others (`rows`, symmetric), diagonal `w_i (k_v + k_air + own(i))` with
    /// `w_i = max(|row_i|, 1)`.
    struct TestSystem {
        rows: Vec<Vec<u32>>,
        csr: Csr,
        diag: Vec<f64>,
        inv: Vec<f64>,
        k_v: f64,
    }

    impl TestSystem {
        fn new(n: usize, k_v: f64, k_air: f64, seed: u64, own: impl Fn(usize) -> f64) -> Self {
            let mut rng = Rng::seed_from_u64(seed);
            let mut rows = vec![Vec::new(); n];
            for i in 0..n {
                for _ in 0..3 {
                    let j = rng.below(n as u64) as usize;
                    if j != i && !rows[i].contains(&(j as u32)) {
                        rows[i].push(j as u32);
                        rows[j].push(i as u32);
                    }
                }
            }
            Self::from_rows(rows, k_v, |i, w| w * (k_v + k_air + own(i)))
        }

        fn from_rows(rows: Vec<Vec<u32>>, k_v: f64, diag: impl Fn(usize, f64) -> f64) -> Self {
            let mut csr = Csr::default();
            csr.build_with(rows.len(), &mut Vec::<()>::new(), |i, out| {
                out.extend(&rows[i])
            });
            let diag: Vec<f64> = (0..rows.len())
                .map(|i| diag(i, rows[i].len().max(1) as f64))
                .collect();
            let inv = diag.iter().map(|d| 1.0 / d).collect();
            TestSystem {
                rows,
                csr,
                diag,
                inv,
                k_v,
            }
        }

        fn sys(&self) -> System<'_> {
            System::new(&self.csr, &self.diag, &self.inv, self.k_v)
        }

        /// `A v` for one coordinate, from the rows (not the solver's code).
        fn apply(&self, v: &[f64]) -> Vec<f64> {
            (0..v.len())
                .map(|i| {
                    let sum: f64 = self.rows[i].iter().map(|&j| v[j as usize]).sum();
                    self.diag[i] * v[i] - self.k_v * sum
                })
                .collect()
        }

        /// Gershgorin's lower bound on the smallest eigenvalue: `min_i (diag_i - k_v |row_i|)`.
        fn lambda_min(&self) -> f64 {
            (0..self.rows.len())
                .map(|i| self.diag[i] - self.k_v * self.rows[i].len() as f64)
                .fold(f64::INFINITY, f64::min)
        }
    }

    fn coordinate(v: &[Vec3], c: usize) -> Vec<f64> {
        v.iter().map(|v| v[c]).collect()
    }

    fn dot(u: &[f64], v: &[f64]) -> f64 {
        u.iter().zip(v).map(|(a, b)| a * b).sum()
    }

    fn norm(v: &[f64]) -> f64 {
        dot(v, v).sqrt()
    }

    /// Textbook Jacobi-preconditioned CG in f64 for one coordinate, from `x = 0`, until the
    /// recurrence's residual is below `tol |b|`.
    fn reference_pcg(s: &TestSystem, b: &[f64], tol: f64) -> Vec<f64> {
        let n = b.len();
        let mut x = vec![0.0; n];
        let mut r = b.to_vec();
        let mut z: Vec<f64> = r.iter().zip(&s.diag).map(|(r, d)| r / d).collect();
        let mut p = z.clone();
        let mut rz = dot(&r, &z);
        for _ in 0..10 * n + 100 {
            if norm(&r) <= tol * norm(b) {
                return x;
            }
            let ap = s.apply(&p);
            let alpha = rz / dot(&p, &ap);
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * ap[i];
                z[i] = r[i] / s.diag[i];
            }
            let rz_new = dot(&r, &z);
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        panic!("the reference CG did not converge");
    }

    /// The largest coordinate residual of `x` over `|b|`, by the test's own product.
    fn true_relative_residual(s: &TestSystem, b: &[Vec3], x: &[Vec3]) -> f64 {
        let worst = (0..3)
            .map(|c| {
                let ax = s.apply(&coordinate(x, c));
                let r: Vec<f64> = coordinate(b, c)
                    .iter()
                    .zip(ax)
                    .map(|(b, a)| b - a)
                    .collect();
                norm(&r)
            })
            .fold(0.0, f64::max);
        let bb: f64 = b.iter().map(|v| v.norm_squared()).sum();
        worst / bb.sqrt()
    }

    /// Solves `s` with `solver` to `tol` and compares the solution with the reference's,
    /// coordinate by coordinate, within what the tolerances imply: the two solutions'
    /// residuals are at most `tol |b|` (the solver's promise) and the reference's true
    /// one, so they differ by at most their sum over the smallest eigenvalue.
    fn assert_solves_like_the_reference(
        solver: &mut Solver,
        s: &TestSystem,
        b: &[Vec3],
        tol: f64,
        what: &str,
    ) -> SolveStats {
        let n = b.len();
        let mut x = vec![Vec3::zeros(); n];
        let params = SolverParams {
            tolerance: tol,
            max_iterations: 10_000,
        };
        let st = solver.solve(&s.sys(), b, &mut x, params);
        let b_norm = b.iter().map(|v| v.norm_squared()).sum::<f64>().sqrt();
        let truth = true_relative_residual(s, b, &x);
        assert!(
            st.converged && truth <= tol * (1.0 + 1e-6),
            "{what}: true residual {truth:e}, {st:?}"
        );
        let lambda_min = s.lambda_min();
        assert!(lambda_min > 0.0, "{what}: not diagonally dominant");
        for c in 0..3 {
            let bc = coordinate(b, c);
            let want = reference_pcg(s, &bc, 1e-14);
            let ref_residual: Vec<f64> =
                bc.iter().zip(s.apply(&want)).map(|(b, a)| b - a).collect();
            let bound = (tol * b_norm + norm(&ref_residual)) / lambda_min;
            let got = coordinate(&x, c);
            let err: Vec<f64> = got.iter().zip(&want).map(|(g, w)| g - w).collect();
            assert!(
                norm(&err) <= bound,
                "{what}, coordinate {c}: |x - x_ref| = {:e} > {bound:e} (|x_ref| {:e})",
                norm(&err),
                norm(&want)
            );
        }
        st
    }

    fn rhs(n: usize, size: f64, seed: u64) -> Vec<Vec3> {
        let mut rng = Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| Vec3::new(rng.normal(), rng.normal() * 1e-3, rng.normal()) * size)
            .collect()
    }

    #[test]
    fn solutions_match_a_textbook_f64_cg_at_every_last_block_size() {
        // One solver for all sizes, growing and shrinking: no stale buffer may leak.
        let mut solver = Solver::default();
        let sizes = (1..=9)
            .chain(BLOCK..2 * BLOCK)
            .chain([3 * BLOCK + 1, 5, 2 * BLOCK]);
        for n in sizes {
            let s = TestSystem::new(n, 0.8, 0.05, n as u64, |_| 0.0);
            let b = rhs(n, 1.0, 3 + n as u64);
            assert_solves_like_the_reference(&mut solver, &s, &b, 1e-10, &format!("n {n}"));
        }
    }

    #[test]
    fn solutions_match_a_textbook_f64_cg_on_ill_scaled_systems() {
        let n = 2 * BLOCK + 37;
        let mut solver = Solver::default();
        // Object friction over twelve decades on a third of the bubbles, `k_air` 300 times
        // below `k_v`, all at the scale of 1e-7, the right-hand side at 1e25.
        let own = |i: usize| {
            let mut rng = Rng::seed_from_u64(i as u64);
            if i.is_multiple_of(3) {
                3e-7 * 10f64.powf(rng.uniform(-6.0, 6.0))
            } else {
                0.0
            }
        };
        let s = TestSystem::new(n, 3e-7, 1e-9, 17, own);
        let b = rhs(n, 1e25, 5);
        for tol in [1e-5, 1e-8, 1e-11] {
            let st = assert_solves_like_the_reference(&mut solver, &s, &b, tol, "ill-scaled");
            assert!(st.iterations > 2, "{st:?}");
        }
        // And a poorly conditioned one at unit scale (kappa ~ 160), to a tolerance f32 alone
        // cannot reach.
        let s = TestSystem::new(n, 0.8, 0.01, 5, |_| 0.0);
        let b = rhs(n, 1.0, 9);
        let st = assert_solves_like_the_reference(&mut solver, &s, &b, 1e-12, "kappa 160");
        assert!(st.refinements > 0, "{st:?}");
    }

    #[test]
    fn the_true_residual_meets_the_tolerance_at_any_scale_and_tolerance() {
        let n = 3 * BLOCK + 77;
        // k_air small next to k_v: a poorly conditioned system (kappa ~ 80).
        let s = TestSystem::new(n, 0.8, 0.01, 5, |_| 0.0);
        for (size, tol) in [(1.0, 1e-6), (1e30, 1e-6), (1e-30, 1e-8), (1.0, 1e-12)] {
            let b = rhs(n, size, 9);
            let mut x = vec![Vec3::zeros(); n];
            let st = Solver::default().solve(
                &s.sys(),
                &b,
                &mut x,
                SolverParams {
                    tolerance: tol,
                    max_iterations: 10_000,
                },
            );
            let truth = true_relative_residual(&s, &b, &x);
            assert!(st.converged, "size {size:e} tol {tol:e}: {st:?}");
            assert!(
                truth <= tol && (truth - st.relative_residual).abs() <= 1e-14 + 1e-6 * truth,
                "size {size:e} tol {tol:e}: true {truth:e}, reported {st:?}"
            );
            if tol < 1e-9 {
                assert!(st.refinements > 0, "f32 alone cannot reach {tol:e}: {st:?}");
            }
            let max_norm = x.iter().map(|v| v.norm()).fold(0.0, f64::max);
            assert_eq!(st.max_norm, max_norm, "size {size:e} tol {tol:e}");
        }
    }

    #[test]
    fn coefficients_of_any_magnitude_converge_like_unit_ones() {
        let n = 2 * BLOCK + 5;
        let solve = |k_v: f64, k_air: f64, size: f64| {
            let s = TestSystem::new(n, k_v, k_air, 8, |_| 0.0);
            let b = rhs(n, size, 4);
            let mut x = vec![Vec3::zeros(); n];
            let st = Solver::default().solve(&s.sys(), &b, &mut x, SolverParams::default());
            (st, true_relative_residual(&s, &b, &x))
        };
        let (unit, _) = solve(0.8, 0.01, 1.0);
        // Beyond f32's range, both ways; the f32 iterations see the matrix scaled near 1.
        for (k_v, k_air, size) in [
            (8e39, 1e38, 1e40),
            (8e-41, 1e-42, 1e-40),
            (0.8e200, 0.01e200, 1e-100),
        ] {
            let (st, truth) = solve(k_v, k_air, size);
            assert!(
                st.converged && truth <= SolverParams::default().tolerance,
                "k_v {k_v:e}: {st:?}, true {truth:e}"
            );
            assert!(
                st.iterations <= unit.iterations + 2,
                "k_v {k_v:e}: {st:?} against {unit:?} at unit scale"
            );
        }
    }

    #[test]
    fn a_matrix_beyond_f32_range_is_solved_by_f64_steps() {
        // Linked rows with k_v = 1, and one bubble alone with a diagonal of 1e-39 (its
        // 1/diag overflows f32 even after scaling).
        let n = 300;
        let linked = TestSystem::new(n, 1.0, 0.5, 2, |_| 0.0);
        let mut rows: Vec<Vec<u32>> = (0..n)
            .map(|i| {
                linked.rows[i]
                    .iter()
                    .copied()
                    .filter(|&j| j as usize != n - 1)
                    .collect()
            })
            .collect();
        rows[n - 1].clear();
        let s = TestSystem::from_rows(rows, 1.0, |i, w| if i == n - 1 { 1e-39 } else { w * 1.5 });
        let b = rhs(n, 1.0, 6);
        let mut x = vec![Vec3::zeros(); n];
        let st = Solver::default().solve(&s.sys(), &b, &mut x, SolverParams::default());
        let truth = true_relative_residual(&s, &b, &x);
        let tolerance = SolverParams::default().tolerance;
        assert!(st.converged && truth <= tolerance, "{st:?}, true {truth:e}");
    }

    #[test]
    fn a_non_finite_right_hand_side_is_reported_not_converged() {
        let n = 700;
        let s = TestSystem::new(n, 0.5, 0.5, 1, |_| 0.0);
        let mut b = rhs(n, 1.0, 2);
        b[123].y = f64::NAN;
        let mut x = vec![Vec3::zeros(); n];
        let st = Solver::default().solve(&s.sys(), &b, &mut x, SolverParams::default());
        assert!(!st.converged && st.relative_residual.is_nan(), "{st:?}");
    }

    #[test]
    fn an_iteration_limit_stops_the_solve_and_reports_the_true_residual() {
        // Every limit up to convergence stops the solve there: in the descent step, in the
        // f32 iterations, and in the cycles after a refinement (a tolerance f32 alone
        // cannot reach). The residual reported is that of the velocities returned.
        let n = 2 * BLOCK;
        let s = TestSystem::new(n, 0.8, 0.01, 7, |_| 0.0);
        let b = rhs(n, 1.0, 3);
        let tolerance = 1e-12;
        let mut refined = 0;
        for limit in 1.. {
            let mut x = vec![Vec3::zeros(); n];
            let params = SolverParams {
                tolerance,
                max_iterations: limit,
            };
            let st = Solver::default().solve(&s.sys(), &b, &mut x, params);
            let truth = true_relative_residual(&s, &b, &x);
            assert!(
                (truth - st.relative_residual).abs() <= 1e-14 + 1e-6 * truth,
                "limit {limit}: true {truth:e}, reported {st:?}"
            );
            if st.converged {
                assert!(refined > 0 && limit > 5, "limit {limit}: {st:?}");
                break;
            }
            assert_eq!(st.iterations, limit, "{st:?}");
            refined += st.refinements;
        }
    }

    #[test]
    fn a_warm_start_at_the_solution_needs_no_iteration() {
        let n = 700;
        let s = TestSystem::new(n, 0.5, 0.5, 1, |_| 0.0);
        let sys = s.sys();
        let want: Vec<Vec3> = rhs(n, 1.0, 2);
        let b: Vec<Vec3> = (0..n).map(|i| sys.apply_row(&want, i)).collect();
        let mut x = want.clone();
        let st = Solver::default().solve(&sys, &b, &mut x, SolverParams::default());
        assert_eq!((st.iterations, st.converged), (0, true), "{st:?}");
        assert_eq!(x, want);
    }
}
