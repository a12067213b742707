//! The massless velocity solve (MODEL.md §5) by Jacobi-preconditioned conjugate gradients.
//!
//! Row `i` of the paper's balance, multiplied by `w_i = max(|NB_i|, 1)`, gives the
//! symmetric matrix `A = diag(w_i (k_v [NB_i≠∅] + kof_i + k_air)) - k_v Adjacency`, strictly
//! diagonally dominant for `k_air > 0`, hence SPD. The three coordinates share `A` and are
//! solved together, each with its own CG scalars. Warm-started from the previous velocities.
//!
//! **Mixed precision.** Each solve starts in f64: the residual of the warm start
//! `r0 = b - A x0` (in the simulation the contact pass computes it, as it writes the rows:
//! [`WarmStart`]), and one preconditioned steepest-descent step along `z0 = r0 / diag`,
//! which is exact whenever the solution lies along `z0` (a lone bubble, a cluster in
//! equilibrium) and takes the largest part of the correction. CG then goes on from the
//! step's residual with its vectors (residual, direction, its product with `A`, the
//! correction) in f32, the vectors and the matrix each scaled by a power of two so that
//! they sit near 1 whatever the scene's units, and adds the correction to `x` in f64 when
//! it stops (a matrix whose entries lie some 1e38 apart does not fit f32: the solve then
//! goes on by f64 descent steps alone). One 16-byte lane group holds a bubble's three
//! coordinates, so a neighbour costs one load and a few packed operations, and the
//! iterations stream about half the bytes of an f64 solve. f32 rounding makes the
//! recurrence residual drift from the true `b - A x` (by about 1e-7 of its start), so
//! when the recurrence says converged the solver computes the true residual in f64 and
//! stops only if that meets the tolerance; otherwise it goes on from the f64 residual
//! (iterative refinement). Any tolerance down to f64 rounding is reachable, and the
//! residual reported is the true one.

use crate::par::{nan_max, Csr, BLOCK};
use foam_core::Vec3;
use rayon::prelude::*;
use std::ops::{Add, Mul, Sub};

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
            tolerance: foam_scene::defaults::SOLVER_TOLERANCE,
            max_iterations: foam_scene::defaults::SOLVER_MAX_ITERATIONS,
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveStats {
    pub iterations: u32,
    /// The largest coordinate residual norm over `|b|`, computed in f64 from the
    /// velocities returned (when not converged: the CG recurrence's estimate).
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
}

/// The residual `b - A x` of the `x` a solve starts from, with its norms. [`Solver::solve`]
/// computes it; a pass that already visits every row with `x` at hand (the contact pass,
/// which writes the rows) can fill it instead, through [`Solver::warm_start`], and save
/// the solve that pass: see [`Solver::solve_started`].
#[derive(Default)]
pub struct WarmStart {
    /// `b - A x`, row by row, exactly as `b_i - (diag_i x_i - k_v sum_j x_j)` (the sum in
    /// row order, from zero).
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

/// Reused buffers.
#[derive(Default)]
pub struct Solver {
    /// The f64 residual of a (re)start, and its norms.
    start: WarmStart,
    /// The f32 preconditioned residual `z = r / diag`, scaled. Stored instead of `r`
    /// because every neighbour's direction is rebuilt from it (see
    /// [`Solver::directions`]): `r = diag z` is needed only once a bubble.
    z: Vec<F4>,
    /// `1 / diag` and `diag` of the f32 system (the matrix times `mscale`, see
    /// [`Solver::descend_and_start`]).
    inv32: Vec<f32>,
    diag32: Vec<f32>,
    /// The search direction. Each iteration's first sweep gathers its neighbours' new
    /// `p` from `z` and the old `p` without storing it (other blocks still read the old);
    /// the second sweep, which gathers nothing, rebuilds it and overwrites the old.
    p: Vec<F4>,
    /// `A p / diag`: what `z` moves by along `p`.
    q: Vec<F4>,
    /// The f32 correction of one CG run, scaled, added to `x` (f64) at the run's end.
    d: Vec<F4>,
    /// `A z0` of the f64 descent step.
    q64: Vec<Vec3>,
    /// `diag_i - k_v |NB_i|` of the f32 system, the part of the diagonal the neighbour
    /// differences leave.
    c: Vec<f32>,
    /// The largest `|x_i|²` of `x` as the last pass that read or wrote all of it left it.
    x_max2: f64,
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

/// [`ratio`] per coordinate: the three CG scalars `alpha` or `beta`.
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
    /// `b - A x` in f64, and its norms; also sets `x_max2`. The residual is stored as the
    /// start's only when `STORE`: a check that passes needs just the norms.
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
        let norms = ResidualNorms::fold(parts);
        self.x_max2 = norms.x_max2;
        norms
    }

    /// `q64 = A z0` with `z0 = r64 / diag`, in f64; returns `r64·z0` and `z0·q64` per
    /// coordinate, and the largest diagonal entry.
    fn descent_direction(&mut self, sys: &System<'_>) -> ([[f64; 3]; 2], f64) {
        let r64: &[Vec3] = &self.start.residual;
        // SAFETY: as in `apply_row`; `r64` has `len()` entries (checked in `solve_started`).
        let z0 = |j: usize| unsafe { *r64.get_unchecked(j) * *sys.inv_diag.get_unchecked(j) };
        let parts: Vec<[f64; 7]> = self
            .q64
            .par_chunks_mut(BLOCK)
            .enumerate()
            .map(|(blk, q)| {
                crate::isa_run!({
                    let (mut rz, mut zq, mut diag_max) = ([0.0; 3], [0.0; 3], 0.0);
                    for (k, qk) in q.iter_mut().enumerate() {
                        let i = blk * BLOCK + k;
                        let zi = z0(i);
                        *qk = zi * sys.diag[i] - sys.gather(i, z0) * sys.k_v;
                        accumulate(&mut rz, r64[i], zi);
                        accumulate(&mut zq, zi, *qk);
                        diag_max = nan_max(diag_max, sys.diag[i]);
                    }
                    [rz[0], rz[1], rz[2], zq[0], zq[1], zq[2], diag_max]
                })
            })
            .collect();
        let diag_max = parts.iter().map(|p| p[6]).fold(0.0, nan_max);
        let s = fold(parts);
        ([[s[0], s[1], s[2]], [s[3], s[4], s[5]]], diag_max)
    }

    /// The f64 descent step `x += alpha z0`, `r1 = r64 - alpha q64`, then the start of
    /// CG from `r1` in f32: the residual `scale r1` (stored as `z`, divided by the
    /// diagonal), and the matrix times `mscale` (`mscale diag`, its reciprocal and
    /// `c = mscale (diag - k_v |NB_i|)`, see [`Solver::directions`]), so that both sit
    /// near 1 whatever the scene's units.
    /// Returns `r1·r1` and the scaled `r·z` per coordinate, and whether every
    /// coefficient fits f32 (normal and positive, `k_v` finite).
    fn descend_and_start(
        &mut self,
        sys: &System<'_>,
        x: &mut [Vec3],
        alpha: Vec3,
        scale: f64,
        mscale: f64,
    ) -> ([[f64; 3]; 2], bool) {
        let k_v = sys.k_v;
        let parts: Vec<([f64; 3], F4, f64, bool)> = x
            .par_chunks_mut(BLOCK)
            .zip(self.start.residual.par_chunks(BLOCK))
            .zip(self.q64.par_chunks(BLOCK))
            .zip(self.z.par_chunks_mut(BLOCK))
            .zip(self.inv32.par_chunks_mut(BLOCK))
            .zip(self.diag32.par_chunks_mut(BLOCK))
            .zip(self.c.par_chunks_mut(BLOCK))
            .enumerate()
            .map(|(blk, ((((((x, r64), q64), z), inv32), diag32), c))| {
                crate::isa_run!({
                    let (mut rr, mut rz, mut x_max2, mut fits) =
                        ([0.0; 3], F4::default(), 0.0, true);
                    let rows = x.iter_mut().zip(r64).zip(q64).zip(z).zip(inv32).zip(diag32);
                    for (k, ((((((xk, r64k), q64k), zk), ik), dk), ck)) in rows.zip(c).enumerate() {
                        let i = blk * BLOCK + k;
                        let inv = sys.inv_diag[i];
                        *xk += alpha.component_mul(&(*r64k * inv));
                        x_max2 = nan_max(x_max2, xk.norm_squared());
                        let r1 = r64k - alpha.component_mul(q64k);
                        accumulate(&mut rr, r1, r1);
                        let rk = F4::from_vec3(r1, scale);
                        *ik = (inv / mscale) as f32;
                        *dk = (sys.diag[i] * mscale) as f32;
                        *zk = rk * F4::splat(*ik);
                        // Positive in exact arithmetic (`w_i (kof_i + k_air)`); the floor keeps
                        // the f32 matrix definite where `k_air` is lost next to `k_v`.
                        let own = (sys.diag[i] - k_v * sys.neighbours.len(i) as f64)
                            .max(sys.diag[i] * OWN_DIAGONAL_FLOOR);
                        *ck = (own * mscale) as f32;
                        fits &= [*ik, *dk, *ck].iter().all(|v| v.is_normal() && *v > 0.0);
                        dot4(&mut rz, rk, *zk);
                    }
                    (rr, rz, x_max2, fits)
                })
            })
            .collect();
        self.x_max2 = parts.iter().map(|p| p.2).fold(0.0, nan_max);
        let fits = parts.iter().all(|p| p.3) && (k_v * mscale).is_finite();
        let rr = fold(parts.iter().map(|p| p.0).collect());
        let [rz] = fold4(parts.into_iter().map(|p| [p.1]).collect());
        ([rr, rz], fits)
    }

    /// One iteration's first sweep: `q = A p / diag` (of the matrix times `mscale`) for
    /// the new direction `p = z + beta p_old` (just `z` when `FIRST`), with `p·A p` per
    /// coordinate.
    /// `A p` is summed as
    /// `k_v sum_j (p_i - p_j) + c_i p_i`, which equals `diag_i p_i - k_v sum_j p_j` but
    /// adds small differences where `p` is smooth instead of cancelling large terms, so
    /// f32 rounds it far less. Every `p_j` is computed here exactly as [`Solver::update`]
    /// then stores it.
    fn directions<const FIRST: bool>(
        &mut self,
        sys: &System<'_>,
        beta: F4,
        mscale: f64,
    ) -> [f64; 3] {
        let (z, inv, p_old, c): (&[F4], &[f32], &[F4], &[f32]) =
            (&self.z, &self.inv32, &self.p, &self.c);
        let (nb, k_v) = (sys.neighbours, F4::splat((sys.k_v * mscale) as f32));
        let [pq] = fold4(
            self.q
                .par_chunks_mut(BLOCK)
                .enumerate()
                .map(|(blk, q)| {
                    crate::isa_run!({
                        // Slices copied into the block's frame, so that the compiler keeps
                        // them in registers across the stores below.
                        let (z, inv, p_old, c) = (z, inv, p_old, c);
                        // SAFETY: every caller passes `j` below `len()` (a row index, or a
                        // neighbour entry, below `neighbours.bound() <= len()` as `System::new`
                        // checks); `z` and `p_old` have `len()` entries (sized in `solve_started`).
                        let dir = |j: usize| unsafe {
                            if FIRST {
                                *z.get_unchecked(j)
                            } else {
                                *z.get_unchecked(j) + beta * *p_old.get_unchecked(j)
                            }
                        };
                        let mut acc = F4::default();
                        for (k, qk) in q.iter_mut().enumerate() {
                            let i = blk * BLOCK + k;
                            let pi = dir(i);
                            let mut d = F4::default();
                            for &j in nb.row(i) {
                                d = d + (pi - dir(j as usize));
                            }
                            let api = k_v * d + F4::splat(c[i]) * pi;
                            dot4(&mut acc, pi, api);
                            *qk = api * F4::splat(inv[i]);
                        }
                        [acc]
                    })
                })
                .collect(),
        );
        pq
    }

    /// One iteration's second sweep: the new direction `p = z + beta p` (`p = z` when
    /// `FIRST`), as [`Solver::directions`] computed it, stored; `d += alpha p` (`d = alpha
    /// p` when `FIRST`), `z -= alpha q`, with the new `r·z` and `r·r` per coordinate
    /// (`r = diag z`).
    fn update<const FIRST: bool>(&mut self, alpha: F4, beta: F4) -> [[f64; 3]; 2] {
        fold4(
            self.d
                .par_chunks_mut(BLOCK)
                .zip(self.z.par_chunks_mut(BLOCK))
                .zip(self.p.par_chunks_mut(BLOCK))
                .zip(self.q.par_chunks(BLOCK))
                .zip(self.diag32.par_chunks(BLOCK))
                .map(|((((d, z), p), q), diag)| {
                    crate::isa_run!({
                        let (mut rz, mut rr) = (F4::default(), F4::default());
                        let rows = d.iter_mut().zip(z).zip(p).zip(q).zip(diag);
                        for ((((dk, zk), pk), qk), &dg) in rows {
                            *pk = if FIRST { *zk } else { *zk + beta * *pk };
                            let step = alpha * *pk;
                            *dk = if FIRST { step } else { *dk + step };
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

    /// `x += unscale d`, in f64 (`unscale` undoes the scaling of the f32 system).
    fn apply_correction(&mut self, x: &mut [Vec3], unscale: f64) {
        self.x_max2 = x
            .par_chunks_mut(BLOCK)
            .zip(self.d.par_chunks(BLOCK))
            .map(|(x, d)| {
                crate::isa_run!({
                    let mut x_max2 = 0.0;
                    for (xk, dk) in x.iter_mut().zip(d) {
                        *xk += dk.to_vec3() * unscale;
                        x_max2 = nan_max(x_max2, xk.norm_squared());
                    }
                    x_max2
                })
            })
            .reduce(|| 0.0, nan_max);
    }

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
        self.q64.resize(n, Vec3::zeros());
        self.c.resize(n, 0.0);
        self.inv32.resize(n, 0.0);
        self.diag32.resize(n, 0.0);
        for v in [&mut self.z, &mut self.p, &mut self.q, &mut self.d] {
            v.resize(n, F4::default());
        }
        let ResidualNorms {
            bb,
            mut rr,
            mut big,
            x_max2,
        } = self.start.norms;
        self.x_max2 = x_max2;
        let b_norm = bb.sqrt();
        if b_norm == 0.0 {
            x.iter_mut().for_each(|v| *v = Vec3::zeros());
            return SolveStats {
                converged: true,
                ..SolveStats::default()
            };
        }
        let tol = params.tolerance * b_norm;
        let mut stats = SolveStats::default();
        loop {
            // `rr` is the true (f64) residual here.
            let worst = rr.iter().cloned().fold(0.0, nan_max).sqrt();
            stats.relative_residual = worst / b_norm;
            stats.converged = worst <= tol;
            if stats.converged || stats.iterations >= params.max_iterations || !worst.is_finite() {
                stats.max_norm = self.x_max2.sqrt();
                return stats;
            }
            stats.iterations += 1;
            let ([rz0, zq0], diag_max) = self.descent_direction(sys);
            let alpha = Vec3::from(ratios(rz0, zq0));
            let (scale, mscale) = (unit_scale(big), unit_scale(diag_max));
            let ([rr1, mut rz], fits) = self.descend_and_start(sys, x, alpha, scale, mscale);
            // CG in f32 unless the descent step alone converged (by its f64 recurrence;
            // checked below like any other) or the matrix does not fit f32 (coefficients
            // some 1e38 apart: then the solve goes on by f64 descent steps alone).
            let run = fits && !rr1.iter().all(|&v| v <= tol * tol);
            let tol2 = (tol * scale).powi(2);
            let unscale = mscale / scale;
            let mut beta = F4::default();
            let mut first = true;
            while run && stats.iterations < params.max_iterations {
                stats.iterations += 1;
                let pq = if first {
                    self.directions::<true>(sys, beta, mscale)
                } else {
                    self.directions::<false>(sys, beta, mscale)
                };
                let alpha = F4::scalars(ratios(rz, pq));
                let [rz_new, rr_new] = if first {
                    self.update::<true>(alpha, beta)
                } else {
                    self.update::<false>(alpha, beta)
                };
                first = false;
                beta = F4::scalars(ratios(rz_new, rz));
                rz = rz_new;
                let worst = rr_new.iter().cloned().fold(0.0, nan_max);
                if !worst.is_finite() {
                    // Leave the non-finite velocities for the caller to see.
                    self.apply_correction(x, unscale);
                    stats.relative_residual = worst.sqrt() / scale / b_norm;
                    stats.max_norm = self.x_max2.sqrt();
                    return stats;
                }
                if worst <= tol2 {
                    break;
                }
            }
            // The recurrence says converged: check in f64, and go on from there if not.
            if !first {
                self.apply_correction(x, unscale);
            }
            ResidualNorms { rr, big, .. } = self.true_residual::<false>(sys, b, x);
            let worst = rr.iter().cloned().fold(0.0, nan_max).sqrt();
            if worst > tol && worst.is_finite() && stats.iterations < params.max_iterations {
                stats.refinements += 1;
                ResidualNorms { rr, big, .. } = self.true_residual::<true>(sys, b, x);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::Rng;

    /// A random sparse SPD system of the solver's form: `n` unknowns, each joined to a
    /// few others, diagonal `w_i (k_v + k_air)`.
    fn system(n: usize, k_v: f64, k_air: f64, seed: u64) -> (Csr, Vec<f64>, Vec<f64>) {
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
        let mut nb = Csr::default();
        nb.build_with(n, &mut Vec::<()>::new(), |i, out| out.extend(&rows[i]));
        let diag: Vec<f64> = (0..n)
            .map(|i| rows[i].len().max(1) as f64 * (k_v + k_air))
            .collect();
        let inv = diag.iter().map(|d| 1.0 / d).collect();
        (nb, diag, inv)
    }

    fn true_relative_residual(sys: &System<'_>, b: &[Vec3], x: &[Vec3]) -> f64 {
        let worst = (0..3)
            .map(|c| {
                (0..b.len())
                    .map(|i| (b[i] - sys.apply_row(x, i))[c].powi(2))
                    .sum::<f64>()
            })
            .fold(0.0, f64::max);
        let bb: f64 = b.iter().map(|v| v.norm_squared()).sum();
        (worst / bb).sqrt()
    }

    fn rhs(n: usize, size: f64, seed: u64) -> Vec<Vec3> {
        let mut rng = Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| Vec3::new(rng.normal(), rng.normal() * 1e-3, rng.normal()) * size)
            .collect()
    }

    #[test]
    fn the_true_residual_meets_the_tolerance_at_any_scale_and_tolerance() {
        let n = 3 * BLOCK + 77;
        // k_air small next to k_v: a poorly conditioned system (kappa ~ 80).
        let (nb, diag, inv) = system(n, 0.8, 0.01, 5);
        let sys = System::new(&nb, &diag, &inv, 0.8);
        for (size, tol) in [(1.0, 1e-6), (1e30, 1e-6), (1e-30, 1e-8), (1.0, 1e-12)] {
            let b = rhs(n, size, 9);
            let mut x = vec![Vec3::zeros(); n];
            let st = Solver::default().solve(
                &sys,
                &b,
                &mut x,
                SolverParams {
                    tolerance: tol,
                    max_iterations: 10_000,
                },
            );
            let truth = true_relative_residual(&sys, &b, &x);
            assert!(st.converged, "size {size:e} tol {tol:e}: {st:?}");
            assert!(
                truth <= tol && truth <= st.relative_residual * (1.0 + 1e-9),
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
    fn every_foam_size_converges_whatever_its_last_block() {
        for n in [1, 2, 3, 5, 6, 7, 8, BLOCK - 1, BLOCK + 2, 2 * BLOCK + 3] {
            let (nb, diag, inv) = system(n, 0.8, 0.05, n as u64);
            let sys = System::new(&nb, &diag, &inv, 0.8);
            let b = rhs(n, 1.0, 3);
            let mut x = vec![Vec3::zeros(); n];
            let params = SolverParams {
                tolerance: 1e-10,
                max_iterations: 10_000,
            };
            let st = Solver::default().solve(&sys, &b, &mut x, params);
            let truth = true_relative_residual(&sys, &b, &x);
            assert!(
                st.converged && truth <= 1e-10,
                "n {n}: true {truth:e}, {st:?}"
            );
        }
    }

    #[test]
    fn coefficients_of_any_magnitude_converge_like_unit_ones() {
        let n = 2 * BLOCK + 5;
        let solve = |k_v: f64, k_air: f64, size: f64| {
            let (nb, diag, inv) = system(n, k_v, k_air, 8);
            let sys = System::new(&nb, &diag, &inv, k_v);
            let b = rhs(n, size, 4);
            let mut x = vec![Vec3::zeros(); n];
            let st = Solver::default().solve(&sys, &b, &mut x, SolverParams::default());
            (st, true_relative_residual(&sys, &b, &x))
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
        let (nb, mut diag, _) = system(n, 1.0, 0.5, 2);
        let mut rows: Vec<Vec<u32>> = (0..n)
            .map(|i| {
                nb.row(i)
                    .iter()
                    .copied()
                    .filter(|&j| j as usize != n - 1)
                    .collect()
            })
            .collect();
        rows[n - 1].clear();
        let mut lists = Csr::default();
        lists.build_with(n, &mut Vec::<()>::new(), |i, out| out.extend(&rows[i]));
        for i in 0..n {
            diag[i] = rows[i].len().max(1) as f64 * 1.5;
        }
        diag[n - 1] = 1e-39;
        let inv: Vec<f64> = diag.iter().map(|d| 1.0 / d).collect();
        let sys = System::new(&lists, &diag, &inv, 1.0);
        let b = rhs(n, 1.0, 6);
        let mut x = vec![Vec3::zeros(); n];
        let st = Solver::default().solve(&sys, &b, &mut x, SolverParams::default());
        let truth = true_relative_residual(&sys, &b, &x);
        let tolerance = SolverParams::default().tolerance;
        assert!(st.converged && truth <= tolerance, "{st:?}, true {truth:e}");
    }

    #[test]
    fn a_non_finite_right_hand_side_is_reported_not_converged() {
        let n = 700;
        let (nb, diag, inv) = system(n, 0.5, 0.5, 1);
        let sys = System::new(&nb, &diag, &inv, 0.5);
        let mut b = rhs(n, 1.0, 2);
        b[123].y = f64::NAN;
        let mut x = vec![Vec3::zeros(); n];
        let st = Solver::default().solve(&sys, &b, &mut x, SolverParams::default());
        assert!(!st.converged, "{st:?}");
    }

    #[test]
    fn an_iteration_limit_stops_the_solve_and_reports_the_true_residual() {
        let n = 2 * BLOCK;
        let (nb, diag, inv) = system(n, 0.8, 0.01, 7);
        let sys = System::new(&nb, &diag, &inv, 0.8);
        let b = rhs(n, 1.0, 3);
        for limit in [1, 2, 5] {
            let mut x = vec![Vec3::zeros(); n];
            let params = SolverParams {
                tolerance: 1e-9,
                max_iterations: limit,
            };
            let st = Solver::default().solve(&sys, &b, &mut x, params);
            assert!(!st.converged && st.iterations == limit, "{st:?}");
            let truth = true_relative_residual(&sys, &b, &x);
            assert!(
                (truth - st.relative_residual).abs() <= 1e-12 * truth,
                "limit {limit}: true {truth:e}, reported {st:?}"
            );
        }
    }

    #[test]
    fn a_warm_start_at_the_solution_needs_no_iteration() {
        let n = 700;
        let (nb, diag, inv) = system(n, 0.5, 0.5, 1);
        let sys = System::new(&nb, &diag, &inv, 0.5);
        let want: Vec<Vec3> = rhs(n, 1.0, 2);
        let b: Vec<Vec3> = (0..n).map(|i| sys.apply_row(&want, i)).collect();
        let mut x = want.clone();
        let st = Solver::default().solve(&sys, &b, &mut x, SolverParams::default());
        assert_eq!((st.iterations, st.converged), (0, true), "{st:?}");
        assert_eq!(x, want);
    }
}
