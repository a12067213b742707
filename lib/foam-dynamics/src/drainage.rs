//! Liquid drainage through a foam's Plateau borders along the vertical (docs/model.md §11,
//! "Drainage"): the foam drainage equation of Verbist, Weaire and Kraynik (1996), in its
//! channel-dominated form and in the node-dominated form of Koehler, Hilgenfeldt and Stone
//! (1999, 2000), on a column of cells; [`crate::liquid`] couples it to the simulation.
//!
//! In reduced units (ξ pointing down, τ time, α the border cross-section A over `x0²`) the
//! liquid flux through a horizontal plane is `F = αⁿ − ½ α^(n−3/2) ∂α/∂ξ` and
//! `∂α/∂τ + ∂F/∂ξ = 0`: gravity against the capillary suction of thin borders, both through
//! one mobility (`α²` for Poiseuille flow in rigid channels, `n = 2`; `α^(3/2)` for
//! dissipation in the nodes of mobile interfaces, `n = 3/2`). The capillary part is the
//! gradient of a potential, `½ α^(n−3/2) ∂α/∂ξ = ∂Φ/∂ξ` with `Φ = α^(n−½)/(2n−1)`, so a face
//! takes it as a difference of Φ, exactly.
//!
//! The column is finite volumes: a flux on every face, gravity upwind (from the cell
//! above), capillarity centred, and backward Euler in time with Newton's method on the
//! tridiagonal system. The cells are then updated from the converged face fluxes, so the
//! liquid in the column plus what left through the bottom minus what came in at the top
//! stays what it was to rounding, whatever the Newton residual. The scheme is monotone
//! (its Jacobian is an M-matrix), first order in space and time.

/// `C = √3 − π/2`: a Plateau border of wall radius r has cross-section `A = C r²` (the
/// gap between three touching discs of radius r).
pub const C: f64 = 0.161_254_480_773_980_6;

/// The dimensionless flow resistance f of a Plateau border with rigid walls (Verbist,
/// Weaire and Kraynik 1996 give about 50; it depends on the surfactant and is uncertain
/// by a factor of order 1).
pub const CHANNEL_RESISTANCE: f64 = 50.0;

/// Plateau-border length per volume of a Kelvin foam (truncated octahedra) of edge L,
/// in units of `1/L²`: each cell of volume `8√2 L³` owns a third of its 36 edges, so
/// `12 L / (8√2 L³) = 3/(2√2 L²)`.
pub const KELVIN_EDGE_DENSITY: f64 = 1.060_660_171_779_821_2;

/// Newton stops when no cell moved by more than this, relative to the column's largest α
/// (or 1, whichever is larger).
const NEWTON_TOL: f64 = 1e-12;
/// Newton iterations before a step is retried at half its length.
const MAX_NEWTON: u32 = 40;
/// Halvings of a step before [`Column::advance`] gives up.
const MAX_HALVINGS: u32 = 30;
/// Converged steps in a row after which a halved step is doubled again.
pub const CLEAN_BEFORE_DOUBLING: u32 = 4;

/// Where the dissipation of the flow through the liquid network lies, which sets the
/// mobility of the borders.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dissipation {
    /// Rigid interfaces (protein-stabilised films): Poiseuille flow along the borders,
    /// gravity flux `α²` (Verbist, Weaire and Kraynik 1996).
    Channel,
    /// Mobile interfaces (small surfactants): plug flow along the borders, dissipation in
    /// the nodes, gravity flux `α^(3/2)` (Koehler, Hilgenfeldt and Stone 1999, 2000).
    Node,
}

impl Dissipation {
    /// The exponent n of the gravity flux `αⁿ`.
    pub fn exponent(self) -> f64 {
        match self {
            Dissipation::Channel => 2.0,
            Dissipation::Node => 1.5,
        }
    }

    /// The gravity flux `αⁿ` (0 for α ≤ 0).
    pub fn gravity_flux(self, a: f64) -> f64 {
        let a = a.max(0.0);
        match self {
            Dissipation::Channel => a * a,
            Dissipation::Node => a * a.sqrt(),
        }
    }

    /// `dαⁿ/dα`: the speed at which a small change of α travels down.
    pub fn wave_speed(self, a: f64) -> f64 {
        let a = a.max(0.0);
        match self {
            Dissipation::Channel => 2.0 * a,
            Dissipation::Node => 1.5 * a.sqrt(),
        }
    }

    /// The capillary potential `Φ = α^(n−½)/(2n−1)`, whose gradient is the capillary
    /// flux `½ α^(n−3/2) ∂α/∂ξ`.
    pub fn potential(self, a: f64) -> f64 {
        let a = a.max(0.0);
        match self {
            Dissipation::Channel => a * a.sqrt() / 3.0,
            Dissipation::Node => 0.5 * a,
        }
    }

    /// `dΦ/dα = ½ α^(n−3/2)`: the capillary diffusivity.
    pub fn diffusivity(self, a: f64) -> f64 {
        match self {
            Dissipation::Channel => 0.5 * a.max(0.0).sqrt(),
            Dissipation::Node => 0.5,
        }
    }

    /// The α behind a forced-drainage front fed by the flux `q` at the top: `αⁿ = q`.
    pub fn wet_alpha(self, q: f64) -> f64 {
        q.max(0.0).powf(1.0 / self.exponent())
    }

    /// The speed of a forced-drainage front into dry foam fed by the flux `q`: by
    /// conservation `v = q / α` behind it, so `√q` (channel) or `q^(1/3)` (node).
    pub fn front_speed(self, q: f64) -> f64 {
        match self {
            Dissipation::Channel => q.max(0.0).sqrt(),
            Dissipation::Node => q.max(0.0).cbrt(),
        }
    }
}

/// The top of the column.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Top {
    /// A foam surface open to the air: no liquid crosses it.
    Open,
    /// Forced drainage: liquid poured on at this reduced flux (≥ 0).
    Inflow(f64),
}

/// The bottom of the column.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bottom {
    /// A closed floor: no liquid crosses it.
    Wall,
    /// The foam stands on its own liquid: α at the bottom face is held at this value
    /// (the wet limit, where bubbles stop touching), and liquid crossing that face is
    /// counted in [`Column::drained`] (negative when the pool is drawn up).
    Pool(f64),
}

/// Why a column could not be built or advanced.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum DrainageError {
    #[error("drainage column: needs at least one cell and a finite height > 0, got {cells} cells over {height}")]
    Shape { cells: usize, height: f64 },
    #[error("drainage column: cell {cell} has α = {value}; it must be finite and ≥ 0")]
    Alpha { cell: usize, value: f64 },
    #[error("drainage column: top inflow {0}; it must be finite and ≥ 0")]
    Inflow(f64),
    #[error("drainage column: pool α = {0}; it must be finite and ≥ 0")]
    Pool(f64),
    #[error("drainage column: cannot advance by {duration} in steps of {step}; both must be finite, the step > 0, the duration ≥ 0")]
    Step { duration: f64, step: f64 },
    #[error("drainage column: Newton's method did not converge at τ = {time} even with a step of {step}")]
    NoConvergence { time: f64, step: f64 },
}

/// What one [`Column::advance`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AdvanceStats {
    /// Backward Euler steps taken.
    pub steps: u64,
    /// Newton iterations over all steps, the tries that did not converge included.
    pub newton: u64,
    /// Tries that did not converge, each halving the step.
    pub halvings: u64,
}

/// A vertical column of foam in reduced units: `cells` equal cells from the top (ξ = 0)
/// down to ξ = `height`, each holding its mean α.
#[derive(Clone, Debug)]
pub struct Column {
    model: Dissipation,
    top: Top,
    bottom: Bottom,
    dxi: f64,
    time: f64,
    alpha: Vec<f64>,
    entered: f64,
    drained: f64,
    work: Work,
}

/// Newton's scratch: the iterate, the residual, the tridiagonal Jacobian, the face fluxes
/// and their derivatives.
#[derive(Clone, Debug, Default)]
struct Work {
    x: Vec<f64>,
    r: Vec<f64>,
    sub: Vec<f64>,
    diag: Vec<f64>,
    sup: Vec<f64>,
    /// The flux through face k (face k is the top of cell k; face `cells` the bottom).
    flux: Vec<f64>,
    /// `∂flux[k]/∂x[k−1]` (from the cell above) and `∂flux[k]/∂x[k]` (from the cell below).
    d_above: Vec<f64>,
    d_below: Vec<f64>,
}

fn check_top(top: Top) -> Result<(), DrainageError> {
    match top {
        Top::Inflow(q) if !(q.is_finite() && q >= 0.0) => Err(DrainageError::Inflow(q)),
        _ => Ok(()),
    }
}

fn check_bottom(bottom: Bottom) -> Result<(), DrainageError> {
    match bottom {
        Bottom::Pool(a) if !(a.is_finite() && a >= 0.0) => Err(DrainageError::Pool(a)),
        _ => Ok(()),
    }
}

impl Column {
    /// A column of height `height` whose cells, top first, hold `alpha`.
    pub fn new(
        model: Dissipation,
        height: f64,
        alpha: Vec<f64>,
        top: Top,
        bottom: Bottom,
    ) -> Result<Column, DrainageError> {
        let cells = alpha.len();
        if cells == 0 || !(height.is_finite() && height > 0.0) {
            return Err(DrainageError::Shape { cells, height });
        }
        if let Some((cell, &value)) = alpha
            .iter()
            .enumerate()
            .find(|(_, a)| !(a.is_finite() && **a >= 0.0))
        {
            return Err(DrainageError::Alpha { cell, value });
        }
        check_top(top)?;
        check_bottom(bottom)?;
        let n = cells;
        let work = Work {
            x: vec![0.0; n],
            r: vec![0.0; n],
            sub: vec![0.0; n],
            diag: vec![0.0; n],
            sup: vec![0.0; n],
            flux: vec![0.0; n + 1],
            d_above: vec![0.0; n + 1],
            d_below: vec![0.0; n + 1],
        };
        Ok(Column {
            model,
            top,
            bottom,
            dxi: height / cells as f64,
            time: 0.0,
            alpha,
            entered: 0.0,
            drained: 0.0,
            work,
        })
    }

    pub fn model(&self) -> Dissipation {
        self.model
    }

    pub fn top(&self) -> Top {
        self.top
    }

    pub fn bottom(&self) -> Bottom {
        self.bottom
    }

    /// Changes the top (e.g. stops the inflow of a pulse).
    pub fn set_top(&mut self, top: Top) -> Result<(), DrainageError> {
        check_top(top)?;
        self.top = top;
        Ok(())
    }

    /// The cells' α, top first (a dry cell may read a rounding below 0, see `update`).
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }

    /// The width of a cell, Δξ.
    pub fn cell_width(&self) -> f64 {
        self.dxi
    }

    /// The depth ξ of cell `i`'s centre.
    pub fn centre(&self, i: usize) -> f64 {
        (i as f64 + 0.5) * self.dxi
    }

    /// The reduced time τ since the column was built.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// The liquid in the column, `Σ α Δξ`.
    pub fn liquid(&self) -> f64 {
        self.alpha.iter().sum::<f64>() * self.dxi
    }

    /// The liquid that came in through the top so far.
    pub fn entered(&self) -> f64 {
        self.entered
    }

    /// The liquid that left through the bottom into the pool so far.
    pub fn drained(&self) -> f64 {
        self.drained
    }

    /// Advances by `duration` in equal backward Euler steps no longer than `step`. When
    /// Newton's method does not converge the step is halved, and it stays halved: it
    /// doubles again only after [`CLEAN_BEFORE_DOUBLING`] converged steps in a row and
    /// where the halves line up with the requested steps (so a run whose steps are too
    /// long for its fronts does not pay for the failed tries again on every step).
    pub fn advance(&mut self, duration: f64, step: f64) -> Result<AdvanceStats, DrainageError> {
        if !(duration.is_finite() && duration >= 0.0 && step.is_finite() && step > 0.0) {
            return Err(DrainageError::Step { duration, step });
        }
        let mut stats = AdvanceStats::default();
        let count = (duration / step).ceil() as u64;
        let h = duration / count as f64;
        // Progress through one requested step in units of its finest part.
        const WHOLE: u64 = 1 << MAX_HALVINGS;
        let (mut level, mut clean) = (0u32, 0u32);
        for _ in 0..count {
            let mut done = 0u64;
            while done < WHOLE {
                let span = WHOLE >> level;
                let part = h / (1u64 << level) as f64;
                let (converged, iterations) = self.solve(part);
                stats.newton += iterations as u64;
                if converged {
                    self.update(part);
                    stats.steps += 1;
                    done += span;
                    clean += 1;
                    if clean >= CLEAN_BEFORE_DOUBLING && level > 0 && done.is_multiple_of(2 * span)
                    {
                        level -= 1;
                        clean = 0;
                    }
                } else if level < MAX_HALVINGS {
                    stats.halvings += 1;
                    level += 1;
                    clean = 0;
                } else {
                    return Err(DrainageError::NoConvergence {
                        time: self.time,
                        step: part,
                    });
                }
            }
        }
        Ok(stats)
    }

    /// The face fluxes of the iterate `work.x`, and with `derivatives` their derivatives
    /// by the cells on either side.
    fn fluxes(&mut self, derivatives: bool) {
        let (m, dxi, n) = (self.model, self.dxi, self.alpha.len());
        let w = &mut self.work;
        w.flux[0] = match self.top {
            Top::Open => 0.0,
            Top::Inflow(q) => q,
        };
        w.d_above[0] = 0.0;
        w.d_below[0] = 0.0;
        for k in 1..n {
            let (up, down) = (w.x[k - 1], w.x[k]);
            w.flux[k] = m.gravity_flux(up) - (m.potential(down) - m.potential(up)) / dxi;
            if derivatives {
                w.d_above[k] = m.wave_speed(up) + m.diffusivity(up) / dxi;
                w.d_below[k] = -m.diffusivity(down) / dxi;
            }
        }
        let last = w.x[n - 1];
        // The pool's face lies half a cell below the last centre.
        (w.flux[n], w.d_above[n]) = match self.bottom {
            Bottom::Wall => (0.0, 0.0),
            Bottom::Pool(p) => (
                m.gravity_flux(last) - 2.0 * (m.potential(p) - m.potential(last)) / dxi,
                m.wave_speed(last) + 2.0 * m.diffusivity(last) / dxi,
            ),
        };
        w.d_below[n] = 0.0;
    }

    /// Newton's method for one backward Euler step of length `h`, from the column's α
    /// into `work.x` (each iterate kept ≥ 0): whether it converged, and the iterations it
    /// took.
    fn solve(&mut self, h: f64) -> (bool, u32) {
        let n = self.alpha.len();
        let dxi = self.dxi;
        self.work.x.copy_from_slice(&self.alpha);
        for iteration in 1..=MAX_NEWTON {
            self.fluxes(true);
            let w = &mut self.work;
            for i in 0..n {
                w.r[i] = (w.x[i] - self.alpha[i]) / h + (w.flux[i + 1] - w.flux[i]) / dxi;
                w.diag[i] = 1.0 / h + (w.d_above[i + 1] - w.d_below[i]) / dxi;
                w.sup[i] = w.d_below[i + 1] / dxi;
                w.sub[i] = -w.d_above[i] / dxi;
            }
            thomas(&w.sub, &mut w.diag, &w.sup, &mut w.r);
            let mut scale: f64 = 1.0;
            let mut moved: f64 = 0.0;
            for (x, d) in w.x.iter_mut().zip(&w.r) {
                let next = (*x - d).max(0.0);
                moved = moved.max((next - *x).abs());
                scale = scale.max(next);
                *x = next;
            }
            if !moved.is_finite() {
                return (false, iteration);
            }
            if moved <= NEWTON_TOL * scale {
                return (true, iteration);
            }
        }
        (false, MAX_NEWTON)
    }

    /// Moves the column on by `h` with the face fluxes of the converged iterate: each
    /// face's flux leaves one cell and enters the next. A cell the iterate held at 0 may
    /// end within the Newton tolerance below it; the fluxes read such a cell as dry.
    fn update(&mut self, h: f64) {
        self.fluxes(false);
        let w = &self.work;
        let c = h / self.dxi;
        for (i, a) in self.alpha.iter_mut().enumerate() {
            *a -= c * (w.flux[i + 1] - w.flux[i]);
        }
        self.entered += h * w.flux[0];
        self.drained += h * w.flux[self.alpha.len()];
        self.time += h;
    }
}

/// Solves the tridiagonal system (`sub[i]` left of `diag[i]`, `sup[i]` right of it) in
/// place: `rhs` becomes the solution, `diag` is overwritten. The Jacobian here is an
/// M-matrix with dominant diagonal, so elimination needs no pivoting.
fn thomas(sub: &[f64], diag: &mut [f64], sup: &[f64], rhs: &mut [f64]) {
    let n = diag.len();
    for i in 1..n {
        let f = sub[i] / diag[i - 1];
        diag[i] -= f * sup[i - 1];
        rhs[i] -= f * rhs[i - 1];
    }
    rhs[n - 1] /= diag[n - 1];
    for i in (0..n - 1).rev() {
        rhs[i] = (rhs[i] - sup[i] * rhs[i + 1]) / diag[i];
    }
}

/// The liquid's properties in SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Liquid {
    /// ρ, kg/m³.
    pub density: f64,
    /// γ, N/m.
    pub surface_tension: f64,
    /// η, Pa·s.
    pub viscosity: f64,
    /// g, m/s².
    pub gravity: f64,
}

impl Liquid {
    /// Water with a surfactant that halves its surface tension (γ = 35 mN/m).
    pub const SOAP_SOLUTION: Liquid = Liquid {
        density: 1000.0,
        surface_tension: 0.035,
        viscosity: 1e-3,
        gravity: 9.81,
    };
}

/// The reduced units of a column: α = A/`length`², ξ = x/`length`, τ = t/`time`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scales {
    /// x0 in metres.
    pub length: f64,
    /// t0 in seconds.
    pub time: f64,
}

impl Scales {
    /// The length at which capillarity and gravity balance, `x0² = √C γ/(ρg)`: with it the
    /// hydrostatic border, `γ√C/√A = ρg (height above a level)`, is `α = 1/(ξc − ξ)²`.
    fn capillary_length(l: &Liquid) -> f64 {
        (C.sqrt() * l.surface_tension / (l.density * l.gravity)).sqrt()
    }

    /// Channel-dominated drainage (`∂A/∂t + ∂/∂x [ρg A²/(fη) − (√C γ/(2fη)) √A ∂A/∂x] = 0`):
    /// `t0 = fη/(ρ g x0)`, f the border's flow resistance ([`CHANNEL_RESISTANCE`]).
    pub fn channel(l: &Liquid, resistance: f64) -> Scales {
        let length = Self::capillary_length(l);
        Scales {
            length,
            time: resistance * l.viscosity / (l.density * l.gravity * length),
        }
    }

    /// Node-dominated drainage (mean border velocity `√A L (ρg − ∂p/∂x)/(f_n η)` for edge
    /// length L): `t0 = f_n η/(ρ g L)`, f_n the node's dimensionless flow resistance
    /// (Koehler, Hilgenfeldt and Stone 2000 fit it to experiments; no default here).
    pub fn node(l: &Liquid, resistance: f64, edge_length: f64) -> Scales {
        Scales {
            length: Self::capillary_length(l),
            time: resistance * l.viscosity / (l.density * l.gravity * edge_length),
        }
    }

    /// A border cross-section in m² from α.
    pub fn area(&self, alpha: f64) -> f64 {
        alpha * self.length * self.length
    }

    /// α from a border cross-section in m².
    pub fn alpha(&self, area: f64) -> f64 {
        area / (self.length * self.length)
    }

    /// A reduced flux (α per τ across a plane) in m³/s along one border.
    pub fn flux_si(&self, q: f64) -> f64 {
        q * self.length.powi(3) / self.time
    }

    /// The reduced flux of a flux in m³/s along one border.
    pub fn flux(&self, q_si: f64) -> f64 {
        q_si * self.time / self.length.powi(3)
    }
}

/// The liquid fraction ε of a Kelvin foam of edge length L whose borders have
/// cross-section A: `ε = 3/(2√2) A/L²`, that is `ε ≈ 0.171 (r/L)²` with `A = C r²`
/// (Koehler, Hilgenfeldt and Stone 2000's δ_ε). The borders only: the nodes' own volume,
/// of order `(r/L)³`, is left out, so it holds for dry foam (ε up to a few %).
pub fn liquid_fraction(area: f64, edge_length: f64) -> f64 {
    KELVIN_EDGE_DENSITY * area / (edge_length * edge_length)
}

/// The border cross-section of a Kelvin foam of edge length L at liquid fraction ε: the
/// inverse of [`liquid_fraction`].
pub fn border_area(fraction: f64, edge_length: f64) -> f64 {
    fraction * edge_length * edge_length / KELVIN_EDGE_DENSITY
}
