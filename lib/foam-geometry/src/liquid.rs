//! The foam's liquid: its cells rounded by a radius `r` (docs/model.md §13, "Liquid").
//!
//! **The construction.** Each bubble's gas is its cell `P` opened by the ball `rB`: `P`
//! shrunk by `r` and grown back by `r`, `(P ⊖ rB) ⊕ rB`, the union of the balls of radius
//! `r` inside it. What the rounding removes is liquid: along every edge a prism whose
//! cross-section lies between the edge's wedge and the arc of radius `r` tangent to both of
//! its faces (a Plateau border), and at every vertex a node. The gas still touches each
//! face on a flat part; a film is where both bubbles' gas touches their shared face, so
//! it is the same seen from either side, and the borders meet it tangentially. `r → 0` is
//! the dry foam; as `r` grows the cells round off into balls.
//!
//! **The volume, exactly.** The erosion `Q = P ⊖ rB` of a convex polytope is the
//! intersection of its face half-spaces each moved inward by `r` (computed with
//! [`Polytope::cut`]), and the opening's volume is Steiner's formula
//! `V(Q ⊕ rB) = V(Q) + A(Q) r + r² Σ_e L_e (π − θ_e) / 2 + 4/3 π r³`, over `Q`'s edges
//! `e` of length `L_e` and interior dihedral angle `θ_e`: the slab over each face, the
//! cylinder wedge of angle `π − θ_e` along each edge, and the vertices' sphere sectors,
//! whose exterior solid angles sum to a whole sphere.
//!
//! **A cell's largest rounding.** Once `r` passes a cell's inradius its erosion is empty
//! and so would be its gas. A cell is rounded by `min(r, its inradius)` instead: past it,
//! the bubble stays its largest inscribed ball, the wet limit of that cell. So the liquid
//! fraction grows continuously with `r` up to the largest inradius, where every cell is a
//! ball ([`Liquid::max_fraction`]). The inradius is found by bisection on whether the
//! erosion is empty, to [`RADIUS_TOLERANCE`] of the cell's size.
//!
//! **Interior cells only.** The liquid fraction of a frame is the liquid of the cells
//! bounded by films alone (no object face, no [`OPEN`](crate::cells::OPEN) face, not
//! [`Cell::open`]) over their volume. An outer bubble's surface to the air is a film, not liquid, and its gas
//! (cell ∩ ball) is no polytope; a cell against an object would need the object's own
//! wetting. Each interior face is a power plane, taken exactly as the cells were cut by
//! it: its normal points to the neighbour's centre, at the cells module's power offset.
//!
//! Deterministic: cells are rounded in fixed blocks of [`BLOCK`] interior cells in
//! parallel, each block's sum taken in row order and the blocks' sums in block order, so
//! the fractions do not depend on the thread count.

use crate::cells::polytope::{edges, Cut, Polytope};
use crate::cells::{power_offset, Cell, Cells, TOLERANCE};
use crate::BLOCK;
use foam_core::{GeometryFrame, Vec3};
use rayon::prelude::*;
use std::f64::consts::PI;

/// The radii's tolerance: a cell's inradius to this times its size (the half-side of its
/// bounding cube around its centre), [`Liquid::radius`] to this times the largest
/// inradius.
pub const RADIUS_TOLERANCE: f64 = 1e-10;

/// Why a liquid fraction has no rounding radius, or a frame's cells no liquid.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LiquidError {
    #[error("liquid fraction {fraction}: must be a finite number >= 0")]
    BadFraction { fraction: f64 },
    #[error(
        "liquid fraction {fraction} is beyond the largest these cells reach, {max} (every interior cell rounded to its largest inscribed ball)"
    )]
    Unreachable { fraction: f64, max: f64 },
    #[error("no interior cell (bounded by films only): the liquid fraction is undefined")]
    NoInteriorCells,
    #[error("cell of bubble {id}: its face against bubble {across}, which is not in the frame")]
    UnknownNeighbour { id: u64, across: i64 },
}

/// The volume of the convex polytope `normals[f]·x <= offsets[f]` (unit normals) opened by
/// the ball of radius `r >= 0`, or `None` when its erosion is empty (thinner than
/// [`TOLERANCE`] `· half`). The polytope must lie in the cube of half-side `half` around
/// the origin. `poly` is left holding the erosion, its faces tagged by plane index.
pub fn opening_volume(
    normals: &[Vec3],
    offsets: &[f64],
    half: f64,
    r: f64,
    poly: &mut Polytope,
) -> Option<f64> {
    // Twice the cube, so that no face of it survives the cuts.
    poly.reset_cube(2.0 * half, -1);
    for (f, (n, off)) in normals.iter().zip(offsets).enumerate() {
        if poly.cut(n, off - r, f as i64, TOLERANCE * half) == Cut::Emptied {
            return None;
        }
    }
    let faces = poly.across.len();
    assert!(
        poly.across.iter().all(|&c| c >= 0),
        "the planes do not bound a polytope within the cube of half-side {half}"
    );
    let area: f64 = (0..faces).map(|f| poly.area_vector(f).norm()).sum();
    // The angle between an edge's two faces' outward normals is π − θ.
    let poly = &*poly;
    let mut border = 0.0;
    for (a, b, f, g) in edges(faces, |f| poly.face(f)) {
        let (nf, ng) = (
            normals[poly.across[f] as usize],
            normals[poly.across[g] as usize],
        );
        let turn = nf.cross(&ng).norm().atan2(nf.dot(&ng));
        let length = (poly.verts[a as usize] - poly.verts[b as usize]).norm();
        border += length * turn / 2.0;
    }
    Some(poly.volume() + area * r + border * r * r + 4.0 / 3.0 * PI * r * r * r)
}

/// One interior cell, ready to be rounded: its face planes around its bubble's centre.
#[derive(Clone, Debug, PartialEq)]
pub struct RoundCell {
    /// The bubble's row in the frame.
    pub row: usize,
    /// The bubble's centre, the origin of the planes.
    pub origin: Vec3,
    /// Half-side of a cube around the origin that holds the cell.
    pub half: f64,
    /// The cell's volume.
    pub volume: f64,
    /// The largest rounding radius with a non-empty erosion (to [`RADIUS_TOLERANCE`]).
    pub inradius: f64,
    /// The gas at the inradius: the cell rounded as far as it goes.
    pub gas_at_inradius: f64,
    /// Its planes are `normals[planes.0..planes.1]`, `offsets[planes.0..planes.1]` of
    /// the [`Liquid`].
    planes: (usize, usize),
}

/// The interior cells of a frame and their liquid as a function of the rounding radius.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Liquid {
    /// The interior cells, in row order.
    pub cells: Vec<RoundCell>,
    normals: Vec<Vec3>,
    offsets: Vec<f64>,
    /// Their total volume, summed as [`Liquid::fraction`] sums.
    pub volume: f64,
    /// The largest inradius: from there on every cell is a ball.
    pub max_radius: f64,
    /// The liquid fraction at [`Liquid::max_radius`].
    pub max_fraction: f64,
}

/// Whether a cell is bounded by films only, and lies within its ball.
pub fn is_interior(cell: &Cell) -> bool {
    !cell.is_empty() && !cell.open && cell.across.iter().all(|&c| c >= 0)
}

impl Liquid {
    /// The interior cells of `cells`, the power cells of `g`'s rows
    /// ([`crate::cells::power_cells`]), with their inradii.
    pub fn new(g: &GeometryFrame, cells: &Cells) -> Result<Liquid, LiquidError> {
        assert_eq!(g.len(), cells.cells.len(), "cells of another frame");
        let interior: Vec<usize> = (0..g.len())
            .filter(|&i| is_interior(&cells.cells[i]))
            .collect();
        let blocks: Vec<Result<Vec<Prepared>, LiquidError>> = interior
            .par_chunks(BLOCK)
            .map(|rows| {
                let mut poly = Polytope::default();
                rows.iter()
                    .map(|&i| prepare(g, i, &cells.cells[i], &mut poly))
                    .collect()
            })
            .collect();
        let mut liquid = Liquid::default();
        for block in blocks {
            for (mut cell, normals, offsets) in block? {
                let start = liquid.normals.len();
                liquid.normals.extend(normals);
                liquid.offsets.extend(offsets);
                cell.planes = (start, liquid.normals.len());
                liquid.max_radius = liquid.max_radius.max(cell.inradius);
                liquid.cells.push(cell);
            }
        }
        liquid.volume = liquid.block_sums(|k, _| liquid.cells[k].volume);
        liquid.max_fraction = liquid.fraction(liquid.max_radius);
        Ok(liquid)
    }

    /// Cell `k`'s face planes (unit normals, offsets) around its origin.
    pub fn planes(&self, k: usize) -> (&[Vec3], &[f64]) {
        let (a, b) = self.cells[k].planes;
        (&self.normals[a..b], &self.offsets[a..b])
    }

    /// Cell `k`'s liquid at rounding radius `r >= 0`: its volume less its gas, the cell
    /// opened by `min(r, inradius)`.
    pub fn cell_liquid(&self, k: usize, r: f64, poly: &mut Polytope) -> f64 {
        assert!(r >= 0.0, "rounding radius {r}");
        let c = &self.cells[k];
        if r >= c.inradius {
            return c.volume - c.gas_at_inradius;
        }
        let (normals, offsets) = self.planes(k);
        // Below the inradius the erosion is not empty (but within the tolerance the
        // bisection left, where the cell is as good as rounded to its inradius).
        let gas = opening_volume(normals, offsets, c.half, r, poly).unwrap_or(c.gas_at_inradius);
        c.volume - gas
    }

    /// The liquid fraction at rounding radius `r >= 0`: the interior cells' liquid over
    /// their volume (0 without interior cells).
    pub fn fraction(&self, r: f64) -> f64 {
        if self.cells.is_empty() {
            return 0.0;
        }
        self.block_sums(|k, poly| self.cell_liquid(k, r, poly)) / self.volume
    }

    /// The rounding radius that gives liquid fraction `fraction`: a root bracketed on
    /// [`Liquid::fraction`] (which grows with `r`) to [`RADIUS_TOLERANCE`] times
    /// [`Liquid::max_radius`], the upper end of the last bracket, whose fraction is at
    /// least `fraction`.
    pub fn radius(&self, fraction: f64) -> Result<f64, LiquidError> {
        if !(fraction.is_finite() && fraction >= 0.0) {
            return Err(LiquidError::BadFraction { fraction });
        }
        if self.cells.is_empty() {
            return Err(LiquidError::NoInteriorCells);
        }
        if fraction > self.max_fraction {
            return Err(LiquidError::Unreachable {
                fraction,
                max: self.max_fraction,
            });
        }
        if fraction == 0.0 {
            return Ok(0.0);
        }
        // Regula falsi with the Illinois rule (an end kept twice in a row has its value
        // halved, so that both ends close in), bisecting where a step would not land
        // inside the bracket.
        let (mut lo, mut hi) = (0.0, self.max_radius);
        let (mut f_lo, mut f_hi) = (-fraction, self.max_fraction - fraction);
        let mut kept_hi = None;
        while hi - lo > RADIUS_TOLERANCE * self.max_radius {
            let mut x = lo + (hi - lo) * (f_lo / (f_lo - f_hi));
            if !(x > lo && x < hi) {
                x = 0.5 * (lo + hi);
            }
            let f = self.fraction(x) - fraction;
            if f == 0.0 {
                return Ok(x);
            }
            if f < 0.0 {
                (lo, f_lo) = (x, f);
                if kept_hi == Some(true) {
                    f_hi *= 0.5;
                }
                kept_hi = Some(true);
            } else {
                (hi, f_hi) = (x, f);
                if kept_hi == Some(false) {
                    f_lo *= 0.5;
                }
                kept_hi = Some(false);
            }
        }
        Ok(hi)
    }

    /// The sum of `f(k, scratch)` over the cells `k`: per block of [`BLOCK`] in row
    /// order, in parallel, and the blocks' sums in block order.
    fn block_sums(&self, f: impl Fn(usize, &mut Polytope) -> f64 + Sync) -> f64 {
        let sums: Vec<f64> = (0..self.cells.len().div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let mut poly = Polytope::default();
                (b * BLOCK..((b + 1) * BLOCK).min(self.cells.len()))
                    .map(|k| f(k, &mut poly))
                    .sum()
            })
            .collect();
        sums.iter().sum()
    }
}

/// A cell with its planes' normals and offsets, before they join the [`Liquid`]'s.
type Prepared = (RoundCell, Vec<Vec3>, Vec<f64>);

/// Interior cell `i`'s planes, and its inradius by bisection on the erosion's emptiness.
fn prepare(
    g: &GeometryFrame,
    i: usize,
    cell: &Cell,
    poly: &mut Polytope,
) -> Result<Prepared, LiquidError> {
    let c = g.center[i];
    let mut normals = Vec::with_capacity(cell.faces());
    let mut offsets = Vec::with_capacity(cell.faces());
    for &across in &cell.across {
        // Rows are sorted by id.
        let Ok(j) = g.id.binary_search(&(across as u64)) else {
            return Err(LiquidError::UnknownNeighbour {
                id: g.id[i],
                across,
            });
        };
        let d = g.center[j] - c;
        let len = d.norm();
        normals.push(d / len);
        offsets.push(power_offset(len, g.radius[i], g.radius[j]));
    }
    let half = cell
        .vertices
        .iter()
        .fold(0.0f64, |m, v| m.max((v - c).amax()));
    // The erosion by `lo` is not empty (at 0 it is the cell), by `hi` it is, unless the
    // cell fills its cube.
    let (mut lo, mut gas) = (0.0, cell.volume);
    let mut hi = half;
    if let Some(v) = opening_volume(&normals, &offsets, half, hi, poly) {
        (lo, gas) = (hi, v);
    }
    while hi - lo > RADIUS_TOLERANCE * half {
        let mid = 0.5 * (lo + hi);
        match opening_volume(&normals, &offsets, half, mid, poly) {
            Some(v) => (lo, gas) = (mid, v),
            None => hi = mid,
        }
    }
    let round = RoundCell {
        row: i,
        origin: c,
        half,
        volume: cell.volume,
        inradius: lo,
        gas_at_inradius: gas,
        planes: (0, 0),
    };
    Ok((round, normals, offsets))
}
