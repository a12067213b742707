//! The foam's cell network: each kept bubble's power (Laguerre, radical) cell, the points
//! `x` with `|x - c_i|² - R_i² <= |x - c_j|² - R_j²` for every other bubble `j`. Between
//! two bubbles the cells meet on their power plane, which for two overlapping spheres is
//! the plane of the circle where they meet: the film between them.
//!
//! **The model.** A bubble's gas is its cell intersected with its own ball. This is exact
//! bookkeeping of the sphere model: a point of `ball_i ∩ cell_j` has
//! `pow_j <= pow_i < 0`, so it lies in `ball_j` too; the union of the cells ∩ balls is the
//! union of the balls, partitioned by power planes. Every bubble's gas is closed; an outer
//! bubble's surface to the air is its spherical cap, and inside a dense foam whose cells
//! lie within their balls nothing changes.
//!
//! **What is computed** per bubble ([`Cell`]) is the polytope, before the ball bound: its
//! vertices, its faces as vertex cycles (counter-clockwise seen from outside) each tagged
//! with what lies across it, their areas and the volume. The codes ([`Cell::across`]):
//! - the other bubble's id, for a face on the power plane between two bubbles;
//! - `-1 - k` ([`object_code`]) for a face against scene object `k`: the bubble's own cuts
//!   ([`GeometryFrame::clips`], what [`crate::flatten`] found where its ball meets an
//!   object) clip its cell. Only its own: a cell may reach through an object beyond its
//!   ball, where it is no gas;
//! - [`OPEN`] for the open-surface bound, the ball. The computation starts from the cube
//!   of half-side `reach · R_i` around the bubble's centre ([`REACH`] radii by default),
//!   which holds the ball; where the power planes leave the cell unbounded (a surface
//!   bubble with no neighbour on some side) faces of that cube remain, entirely outside
//!   the ball, and they are tagged [`OPEN`] too.
//!
//! A cell's neighbour list ([`Cell::neighbours`]) holds what its gas meets: the codes of
//! the faces that come within its ball, and [`OPEN`] exactly when the ball cuts the
//! polytope (some vertex lies outside it, [`Cell::open`]). A film lies in both bubbles'
//! balls, so the lists are symmetric; a face that misses the ball bounds no gas (its
//! half-space is redundant within the ball), so the gas is rebuilt exactly from the list:
//! the intersection of the listed half-spaces, and of the ball where [`OPEN`] is listed.
//! Without [`OPEN`] the polytope lies in the ball and every face is listed.
//! [`rebuild_cells`] does that from a file's lists; [`films()`] makes each film a polygon.
//!
//! **Method** (as voro++): each cell on its own, from the cube, cut by the bubble's object
//! clips and then by the power planes of the other bubbles taken from a uniform grid in
//! shells of increasing distance, nearest planes first within a shell, until the security
//! radius: a bubble `j` at distance `D` can cut only when its plane's distance
//! `(D² + R_i² - R_j²) / 2D` is below the cell's farthest vertex `ρ`, so only while
//! `D < ρ + sqrt(ρ² - R_i² + R_max²)`. Cells are computed in fixed blocks of
//! [`crate::BLOCK`] rows in parallel and joined in row order: the result does not depend
//! on the thread count.
//!
//! **Tolerance.** A cut treats a vertex within [`TOLERANCE`] `· ρ` of its plane (`ρ` the
//! cell's farthest vertex from its centre, before the cut) as lying on it ([`polytope`]):
//! it is neither moved nor duplicated, no sliver face is made, and a plane that only
//! touches the cell at vertices, an edge or a face (a lattice's next shell, say) is no
//! face of it. Of several planes through the same face (exact ties) the first in the
//! order above tags it. A vertex counts as outside the ball when it is farther than the
//! same tolerance beyond the radius.
//!
//! **Degenerate inputs.** Two bubbles with the same centre have no power plane: an error
//! naming both ids ([`CellError::CoincidentCentres`]; not raised for a bubble whose own
//! object cuts leave nothing, whose cell is empty before any neighbour is looked at). A
//! bubble whose cell is empty within its start cube (a small bubble mostly inside a big
//! one, or a cell squeezed thinner than the tolerance) gets an empty [`Cell`] (no
//! vertices, no faces, volume 0, not [`Cell::open`]) and is counted in [`Cells::empty`];
//! other cells do not list it (but for exact ties, where a face on several coincident
//! planes keeps the first tag). Centres and radii must be finite, radii positive
//! ([`CellError::BadSphere`]).

pub mod films;
mod grid;
pub mod polytope;
mod rebuild;

pub use films::{films, Films, ARC_SEGMENTS};
pub use rebuild::rebuild_cells;

use crate::BLOCK;
use foam_core::{Clip, GeometryFrame, Vec3};
use grid::Grid;
use polytope::{Cut, Polytope};
use rayon::prelude::*;

/// The code of the open-surface bound (the bubble's ball) and of the start cube's faces.
pub const OPEN: i64 = i64::MIN;

/// The default half-side of the start cube, in the bubble's radii.
pub const REACH: f64 = 1.5;

/// Relative distance below which a vertex lies on a cutting plane (times the cell's
/// farthest vertex from its centre).
pub const TOLERANCE: f64 = 1e-10;

/// The code of a face against scene object `k` (its index in
/// [`GeometryFrame::objects`]).
pub fn object_code(k: u32) -> i64 {
    -1 - k as i64
}

/// Why the cells could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CellError {
    #[error("bubbles {a} and {b} have the same centre: no power plane between them")]
    CoincidentCentres { a: u64, b: u64 },
    #[error("bubble {id}: centre or radius not finite, or radius not positive")]
    BadSphere { id: u64 },
    #[error("bubble {id}: ids beyond 2^63 - 1 cannot tag faces")]
    IdTooLarge { id: u64 },
    #[error("cell reach {reach}: must be finite and above 1 (the cube must hold the ball)")]
    BadReach { reach: f64 },
    #[error("{lists} neighbour lists for {rows} bubbles")]
    ListCount { lists: usize, rows: usize },
    #[error(
        "bubble {id}: its neighbour list names {code}, which is neither another bubble of \
         the frame, an object the bubble is clipped by, nor the open surface"
    )]
    BadNeighbour { id: u64, code: i64 },
}

/// One bubble's power cell (before the ball bound; see the module doc).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cell {
    pub vertices: Vec<Vec3>,
    /// Face `f`'s vertex cycle is `face_vertices[face_start[f]..face_start[f + 1]]`
    /// (`face_start` is empty for an empty cell).
    pub face_start: Vec<u32>,
    pub face_vertices: Vec<u32>,
    /// Per face: what lies across it (a bubble id, [`object_code`], or [`OPEN`]).
    pub across: Vec<i64>,
    /// Per face: its area.
    pub area: Vec<f64>,
    pub volume: f64,
    /// The ball cuts the polytope (a vertex lies outside it).
    pub open: bool,
    /// What the bubble's gas (cell ∩ ball) meets, sorted: the distinct codes of the faces
    /// that come within the ball (its films and cuts), and [`OPEN`] when `open`.
    pub neighbours: Vec<i64>,
}

impl Cell {
    pub fn is_empty(&self) -> bool {
        self.across.is_empty()
    }
    pub fn faces(&self) -> usize {
        self.across.len()
    }
    /// Face `f`'s vertex indices.
    pub fn face(&self, f: usize) -> &[u32] {
        &self.face_vertices[self.face_start[f] as usize..self.face_start[f + 1] as usize]
    }
}

/// The cells of a frame's bubbles, in its row order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cells {
    pub cells: Vec<Cell>,
    /// Bubbles whose cell is empty.
    pub empty: usize,
}

/// The power cells of the frame's bubbles, each started from the cube of [`REACH`] radii.
pub fn power_cells(g: &GeometryFrame) -> Result<Cells, CellError> {
    power_cells_with(g, REACH)
}

/// The power cells, each started from the cube of half-side `reach` times its radius
/// (above 1; a cell bounded within it comes out whole).
pub fn power_cells_with(g: &GeometryFrame, reach: f64) -> Result<Cells, CellError> {
    if !(reach.is_finite() && reach > 1.0) {
        return Err(CellError::BadReach { reach });
    }
    check_spheres(g)?;
    let n = g.len();
    let r_max = g.radius.iter().fold(0.0f64, |m, &r| m.max(r));
    let r_mean = g.radius.iter().sum::<f64>() / n.max(1) as f64;
    let grid = Grid::new(&g.center, &g.radius, 2.0 * r_mean);
    in_blocks(n, |work: &mut Work, i| work.cell(g, &grid, r_max, reach, i))
}

/// The cells of rows `0..n`, each made by `cell` with a block's scratch space: fixed
/// blocks of [`BLOCK`] rows in parallel, joined in row order (the first error in row
/// order wins), so the result does not depend on the thread count.
fn in_blocks<W: Default>(
    n: usize,
    cell: impl Fn(&mut W, usize) -> Result<Cell, CellError> + Sync,
) -> Result<Cells, CellError> {
    let blocks: Vec<Result<Vec<Cell>, CellError>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut work = W::default();
            (b * BLOCK..((b + 1) * BLOCK).min(n))
                .map(|i| cell(&mut work, i))
                .collect()
        })
        .collect();
    let mut cells = Vec::with_capacity(n);
    for b in blocks {
        cells.extend(b?);
    }
    let empty = cells.iter().filter(|c| c.is_empty()).count();
    Ok(Cells { cells, empty })
}

/// Centres and radii finite, radii positive, ids fit a face's code.
fn check_spheres(g: &GeometryFrame) -> Result<(), CellError> {
    for i in 0..g.len() {
        let (c, r, id) = (g.center[i], g.radius[i], g.id[i]);
        if !(c.iter().all(|x| x.is_finite()) && r.is_finite() && r > 0.0) {
            return Err(CellError::BadSphere { id });
        }
        if id > i64::MAX as u64 {
            return Err(CellError::IdTooLarge { id });
        }
    }
    Ok(())
}

/// A bubble's cut against an object as the half-space `n·x <= off` around its centre `c`
/// (`n` unit): the cut keeps the side its normal points to.
fn clip_half_space(clip: &Clip, c: &Vec3) -> (Vec3, f64) {
    let len = clip.plane.normal.norm();
    (
        -clip.plane.normal / len,
        clip.plane.signed_distance(c) / len,
    )
}

/// The distance from bubble `i`'s centre to its power plane with bubble `j`, whose centre
/// is `len` away: `(D² + R_i² - R_j²) / 2D`, the difference of squares factored.
pub(crate) fn power_offset(len: f64, r_i: f64, r_j: f64) -> f64 {
    0.5 * (len + (r_i - r_j) * (r_i + r_j) / len)
}

/// Cuts `poly` by `n·x <= off` with the tolerance of the cell's size `rho`, which follows
/// the cell as it shrinks; false when nothing is left.
fn cut(poly: &mut Polytope, n: &Vec3, off: f64, code: i64, rho: &mut f64) -> bool {
    match poly.cut(n, off, code, TOLERANCE * *rho) {
        Cut::Missed => true,
        Cut::Cut => {
            *rho = poly.max_norm2().sqrt();
            true
        }
        Cut::Emptied => false,
    }
}

/// A power plane waiting its turn: `n·x <= off` in the cell's frame.
#[derive(Clone, Copy)]
struct Candidate {
    off: f64,
    row: u32,
    normal: Vec3,
}

/// One block's scratch space.
#[derive(Default)]
struct Work {
    poly: Polytope,
    shell: Vec<Candidate>,
}

impl Work {
    /// Bubble `i`'s cell, computed in coordinates around its centre.
    fn cell(
        &mut self,
        g: &GeometryFrame,
        grid: &Grid,
        r_max: f64,
        reach: f64,
        i: usize,
    ) -> Result<Cell, CellError> {
        let (c, r) = (g.center[i], g.radius[i]);
        let poly = &mut self.poly;
        poly.reset_cube(reach * r, OPEN);
        // The bubble's cuts against objects keep the side their normal points to.
        // The tolerance follows the cell's size as it shrinks.
        let mut rho = poly.max_norm2().sqrt();
        for clip in g.clips(i) {
            let (n, off) = clip_half_space(clip, &c);
            if !cut(poly, &n, off, object_code(clip.object), &mut rho) {
                return Ok(Cell::default());
            }
        }
        let home = grid.cell_of(&c);
        for k in 0..=grid.max_shell() {
            // Every centre of this shell is at least (k - 1) h away.
            let reach_d = rho + (rho * rho - r * r + r_max * r_max).sqrt();
            if k >= 1 && (k - 1) as f64 * grid.h >= reach_d {
                break;
            }
            self.shell.clear();
            let mut coincident = None;
            grid.for_each_in_shell(home, k, |j, cj, rj| {
                if j as usize == i {
                    return;
                }
                let d = cj - c;
                let d2 = d.norm_squared();
                if d2 == 0.0 {
                    coincident.get_or_insert(j as usize);
                    return;
                }
                if d2 >= reach_d * reach_d {
                    return;
                }
                let len = d2.sqrt();
                self.shell.push(Candidate {
                    off: power_offset(len, r, rj),
                    row: j,
                    normal: d / len,
                });
            });
            if let Some(j) = coincident {
                let (a, b) = (g.id[i].min(g.id[j]), g.id[i].max(g.id[j]));
                return Err(CellError::CoincidentCentres { a, b });
            }
            self.shell
                .sort_unstable_by(|a, b| a.off.total_cmp(&b.off).then(a.row.cmp(&b.row)));
            for cand in &self.shell {
                if cand.off >= rho {
                    continue;
                }
                let code = g.id[cand.row as usize] as i64;
                if !cut(poly, &cand.normal, cand.off, code, &mut rho) {
                    return Ok(Cell::default());
                }
            }
        }
        Ok(finish(poly, &c, r, TOLERANCE * rho))
    }
}

/// The computed polytope as a [`Cell`] in global coordinates.
fn finish(poly: &Polytope, c: &Vec3, r: f64, tol: f64) -> Cell {
    let faces = poly.across.len();
    let area: Vec<f64> = (0..faces).map(|f| poly.area_vector(f).norm()).collect();
    let open = poly.verts.iter().any(|v| v.norm() > r + tol);
    // A face that misses the ball bounds no gas: its half-space is redundant for the
    // cell ∩ ball (a point of the ball beyond it would join the gas through the face).
    let mut neighbours: Vec<i64> = (0..faces)
        .filter(|&f| poly.across[f] != OPEN && poly.face_meets_ball(f, r + tol))
        .map(|f| poly.across[f])
        .collect();
    if open {
        neighbours.push(OPEN);
    }
    neighbours.sort_unstable();
    neighbours.dedup();
    Cell {
        vertices: poly.verts.iter().map(|v| c + v).collect(),
        face_start: poly.face_start.clone(),
        face_vertices: poly.face_verts.clone(),
        across: poly.across.clone(),
        area,
        volume: poly.volume(),
        open,
        neighbours,
    }
}
