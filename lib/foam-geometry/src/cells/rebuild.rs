//! The cells rebuilt from their neighbour lists ([`Cell::neighbours`], a geometry file's
//! `neighbours` column), as the module doc says they can be: each cell is the start cube
//! cut by the half-spaces of its listed faces only (the bubble's own clips against the
//! listed objects, in their order, then the power planes of the listed bubbles, nearest
//! first), with the same plane equations and tolerance as [`super::power_cells`]. Where
//! [`OPEN`] is not listed the result is the power cell itself; where it is, the result
//! holds the power cell and equals it within the ball (the faces it lacks miss the ball),
//! which is where the gas is.

use super::{
    check_spheres, clip_half_space, cut, finish, in_blocks, object_code, power_offset, Cell,
    CellError, Cells, OPEN, REACH,
};
use foam_core::{GeometryFrame, Vec3};

use super::polytope::Polytope;

/// The cells of the frame's rows rebuilt from `lists` (one per row, each as
/// [`Cell::neighbours`]: bubble ids, [`object_code`]s, [`OPEN`]), each started from the
/// cube of [`REACH`] radii. An empty list gives an empty cell. Errors: a list count other
/// than the row count, a code that names no other bubble of the frame, an object code
/// without a clip of the bubble against that object, two listed bubbles with the same
/// centre, and what [`super::power_cells`] refuses.
pub fn rebuild_cells(g: &GeometryFrame, lists: &[&[i64]]) -> Result<Cells, CellError> {
    if lists.len() != g.len() {
        return Err(CellError::ListCount {
            lists: lists.len(),
            rows: g.len(),
        });
    }
    check_spheres(g)?;
    in_blocks(g.len(), |work: &mut Rebuild, i| work.cell(g, lists[i], i))
}

/// One block's scratch space.
#[derive(Default)]
struct Rebuild {
    poly: Polytope,
    /// The listed bubbles' power planes: (offset, row, unit normal).
    planes: Vec<(f64, usize, Vec3)>,
}

impl Rebuild {
    fn cell(&mut self, g: &GeometryFrame, list: &[i64], i: usize) -> Result<Cell, CellError> {
        let (c, r, id) = (g.center[i], g.radius[i], g.id[i]);
        let bad = |code| CellError::BadNeighbour { id, code };
        self.planes.clear();
        for &code in list {
            if code == OPEN {
                continue;
            }
            if code < 0 {
                if !g.clips(i).iter().any(|k| object_code(k.object) == code) {
                    return Err(bad(code));
                }
                continue;
            }
            let j =
                g.id.binary_search(&(code as u64))
                    .ok()
                    .filter(|&j| j != i)
                    .ok_or_else(|| bad(code))?;
            let d = g.center[j] - c;
            let len = d.norm();
            if len == 0.0 {
                let (a, b) = (id.min(g.id[j]), id.max(g.id[j]));
                return Err(CellError::CoincidentCentres { a, b });
            }
            self.planes
                .push((power_offset(len, r, g.radius[j]), j, d / len));
        }
        if list.is_empty() {
            return Ok(Cell::default());
        }
        self.planes
            .sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let poly = &mut self.poly;
        poly.reset_cube(REACH * r, OPEN);
        let mut rho = poly.max_norm2().sqrt();
        for clip in g.clips(i) {
            let code = object_code(clip.object);
            if !list.contains(&code) {
                continue;
            }
            let (n, off) = clip_half_space(clip, &c);
            if !cut(poly, &n, off, code, &mut rho) {
                return Ok(Cell::default());
            }
        }
        for &(off, j, n) in &self.planes {
            if !cut(poly, &n, off, g.id[j] as i64, &mut rho) {
                return Ok(Cell::default());
            }
        }
        Ok(finish(poly, &c, r, super::TOLERANCE * rho))
    }
}
