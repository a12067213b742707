//! The foam's liquid (docs/model.md §11, "Drainage"): the liquid fraction ε on a
//! [`drainage::Column`] that spans the foam's height along the liquid's gravity and moves
//! with it, coupled to the bubbles.
//!
//! The liquid lives on a vertical column, not on the bubbles: drainage is a flow along
//! gravity through a network far finer than any change across the foam, so one column
//! solves it exactly where its analytic solutions hold (fronts, capillary profiles), its
//! cost does not grow with the bubble count, and its accuracy is set by its cells, not by
//! how the bubbles happen to be stacked. The column's ends follow the foam's lowest and
//! highest bubble surface each frame, stretching every cell with them and keeping the
//! liquid each holds, so liquid is conserved to rounding whatever the bubbles do (when the
//! top collapses the liquid of the burst bubbles stays in the foam below). Each bubble
//! reads ε at its centre's height.
//!
//! Between the column's ε and the border cross-section A the solver works in, the foam is
//! taken as Kelvin cells of the bubbles' mean volume (edge length L): `ε = K A / L²`
//! ([`drainage::liquid_fraction`]).

use crate::drainage::{self, Bottom, Column, Dissipation, DrainageError, Scales, Top, C};
use foam_core::Vec3;
use foam_scene::defaults::MAX_LIQUID_FRACTION;
use foam_scene::{Drainage, DrainageBottom, DrainageModel, Liquid};
use std::f64::consts::SQRT_2;

/// The liquid fraction a border is read at, at least, for its capillary pressure (which
/// grows without bound as a border dries).
const DRIEST: f64 = 1e-9;

/// The shortest backward Euler step of the column moves a change of ε by this many cells
/// (the step first-order accuracy asks of a moving front).
const COURANT: f64 = 2.0;
/// A step that changed no cell by more than this share of the wettest cell's α is
/// doubled; one that changed some cell by more than [`BUSY`] is halved, down to the
/// shortest. The next frame starts from the last step. A draining foam settles, and its
/// calm hours then cost a step or two a frame.
const CALM: f64 = 1e-3;
const BUSY: f64 = 1e-2;

/// The liquid of a foam between frames: part of the simulation's state.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FoamLiquid {
    /// ε of each cell of the column, top first (a dry cell may read a rounding below 0).
    pub fraction: Vec<f64>,
    /// The column's lower and upper end along the liquid's up direction, scene units.
    pub bottom: f64,
    pub top: f64,
    /// The liquid that left through the bottom into the pool, and that was poured on at
    /// the top, since the start: metres (m³ per m² of the foam's horizontal section).
    pub drained_m: f64,
    pub entered_m: f64,
    /// The length of the last backward Euler step, seconds, where the next frame's steps
    /// start (0: at the shortest).
    #[serde(default)]
    pub step_s: f64,
}

/// The foam's lowest and highest bubble surface along `up`; `None` without bubbles.
pub fn extent(up: Vec3, pos: &[Vec3], radius: &[f64]) -> Option<(f64, f64)> {
    let mut span: Option<(f64, f64)> = None;
    for (p, &r) in pos.iter().zip(radius) {
        let h = p.dot(&up);
        let (lo, hi) = span.get_or_insert((h - r, h + r));
        *lo = lo.min(h - r);
        *hi = hi.max(h + r);
    }
    span
}

/// The edge length, scene units, of the Kelvin cell (volume `8√2 L³`) of the bubbles'
/// mean volume.
pub fn edge_length(radius: &[f64]) -> f64 {
    let mean = radius.iter().map(|&r| crate::aging::volume(r)).sum::<f64>() / radius.len() as f64;
    (mean / (8.0 * SQRT_2)).cbrt()
}

impl FoamLiquid {
    /// A column of `cells` equal cells over `extent`, all at the initial liquid fraction.
    pub fn new(d: &Drainage, (bottom, top): (f64, f64)) -> FoamLiquid {
        FoamLiquid {
            fraction: vec![d.initial_liquid_fraction; d.cells as usize],
            bottom,
            top,
            drained_m: 0.0,
            entered_m: 0.0,
            step_s: 0.0,
        }
    }

    /// The liquid the column holds, metres (ε integrated over its height).
    pub fn held_m(&self, liquid: &Liquid) -> f64 {
        let dz = (self.top - self.bottom) * liquid.length_unit_m / self.fraction.len() as f64;
        self.fraction.iter().sum::<f64>() * dz
    }

    /// Moves the ends to `extent`, each cell stretched with them and keeping its liquid.
    fn follow(&mut self, (bottom, top): (f64, f64)) {
        let (old, new) = (self.top - self.bottom, top - bottom);
        if old != new && new > 0.0 {
            let stretch = old / new;
            for e in &mut self.fraction {
                *e *= stretch;
            }
        }
        (self.bottom, self.top) = (bottom, top);
    }

    /// Drains for `dt` seconds after moving the column to the foam's `extent`; `edge`
    /// is the foam's Kelvin edge length ([`edge_length`]), scene units.
    pub fn drain(
        &mut self,
        d: &Drainage,
        liquid: &Liquid,
        extent: (f64, f64),
        edge: f64,
        dt: f64,
    ) -> Result<(), DrainageError> {
        self.follow(extent);
        let height_m = (self.top - self.bottom) * liquid.length_unit_m;
        if !(height_m > 0.0 && dt > 0.0) {
            return Ok(());
        }
        let edge_m = edge * liquid.length_unit_m;
        let props = drainage::Liquid {
            density: liquid.density_kg_m3,
            surface_tension: liquid.surface_tension_n_m,
            viscosity: liquid.viscosity_pa_s,
            gravity: liquid.gravity(),
        };
        let (model, scales) = match d.model {
            DrainageModel::Node => (
                Dissipation::Node,
                Scales::node(&props, d.resistance, edge_m),
            ),
            _ => (Dissipation::Channel, Scales::channel(&props, d.resistance)),
        };
        // α per unit ε, and the reduced flux per m/s of liquid poured on.
        let k = scales.alpha(drainage::border_area(1.0, edge_m));
        let per_m_s = k * scales.time / scales.length;
        let top = if d.inflow_m_s > 0.0 {
            Top::Inflow(d.inflow_m_s * per_m_s)
        } else {
            Top::Open
        };
        let bottom = match d.bottom {
            DrainageBottom::Pool => Bottom::Pool(MAX_LIQUID_FRACTION * k),
            DrainageBottom::Wall => Bottom::Wall,
        };
        let alpha: Vec<f64> = self.fraction.iter().map(|e| e.max(0.0) * k).collect();
        let mut column = Column::new(model, height_m / scales.length, alpha, top, bottom)?;
        let wettest = column.alpha().iter().fold(0.0, |m: f64, &a| m.max(a));
        let fastest = model.wave_speed(wettest.max(MAX_LIQUID_FRACTION * k));
        let shortest = COURANT * column.cell_width() / fastest;
        let (mut left, mut step) = (dt / scales.time, (self.step_s / scales.time).max(shortest));
        let mut before = column.alpha().to_vec();
        while left > 0.0 {
            let h = step.min(left);
            column.advance(h, h)?;
            left -= h;
            let now = column.alpha();
            let scale = now.iter().fold(f64::MIN_POSITIVE, |m, &a| m.max(a));
            let change = now
                .iter()
                .zip(&before)
                .fold(0.0, |m: f64, (a, b)| m.max((a - b).abs()))
                / scale;
            before.copy_from_slice(now);
            if change < CALM {
                step *= 2.0;
            } else if change > BUSY {
                step = (0.5 * step).max(shortest);
            }
        }
        self.step_s = step * scales.time;
        // The cells read as dry below 0 were given to the solver as 0: what they held
        // stays theirs.
        for (e, a) in self.fraction.iter_mut().zip(column.alpha()) {
            *e = e.min(0.0) + a / k;
        }
        self.drained_m += column.drained() * scales.length / k;
        self.entered_m += column.entered() * scales.length / k;
        Ok(())
    }

    /// ε at height `h` along the up direction (scene units): linear between the cells'
    /// centres, the end cells' value beyond them, never below 0.
    pub fn fraction_at(&self, h: f64) -> f64 {
        let n = self.fraction.len();
        let dz = (self.top - self.bottom) / n as f64;
        if dz.is_nan() || dz <= 0.0 {
            return self.fraction[0].max(0.0);
        }
        // Position in cell-centre units from the top cell's centre.
        let s = ((self.top - h) / dz - 0.5).clamp(0.0, (n - 1) as f64);
        let i = (s.floor() as usize).min(n.saturating_sub(2));
        let t = s - i as f64;
        let e = if n == 1 {
            self.fraction[0]
        } else {
            self.fraction[i] * (1.0 - t) + self.fraction[i + 1] * t
        };
        e.max(0.0)
    }

    /// The capillary pressure of the borders at height `h`, Pa: `γ √C / √A`, with the
    /// borders' cross-section A from ε there and the Kelvin edge `edge` (scene units).
    pub fn suction_pa(&self, liquid: &Liquid, edge: f64, h: f64) -> f64 {
        let edge_m = edge * liquid.length_unit_m;
        let area = drainage::border_area(self.fraction_at(h).max(DRIEST), edge_m);
        liquid.surface_tension_n_m * C.sqrt() / area.sqrt()
    }
}
