//! What a well-formed geometry frame is: checked before writing and after reading.

use super::{FILM_THICKNESS_NM, LIQUID_FRACTION, MAX_CLIPS, NEIGHBOURS, OPEN};
use crate::table::Int64Lists;
use foam_core::{FarField, GeometryFrame, Vec3};

/// Checks that a frame is internally consistent (what [`GeometryFrame::clips`] relies on)
/// and well-formed (finite values, positive radii, unit normals, clips naming objects,
/// film thicknesses finite and >= 0, one per row).
pub fn check_frame(g: &GeometryFrame) -> Result<(), String> {
    if let Some(f) = &g.far_field {
        check_far_field(f)?;
    }
    let n = g.id.len();
    if g.center.len() != n || g.radius.len() != n {
        return Err(format!(
            "columns of unequal length (id {n}, center {}, radius {})",
            g.center.len(),
            g.radius.len()
        ));
    }
    let per_row = [
        (FILM_THICKNESS_NM, &g.film_thickness_nm, " nm", "thickness"),
        (LIQUID_FRACTION, &g.liquid_fraction, "", "liquid fraction"),
    ];
    for (name, values, unit, what) in per_row {
        let Some(t) = values else { continue };
        if t.len() != n {
            return Err(format!(
                "column `{name}` has {} values for {n} rows",
                t.len()
            ));
        }
        if let Some(k) = t.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(format!(
                "column `{name}`, row {k} (bubble {}): {}{unit}, expected a finite {what} >= 0",
                g.id[k], t[k]
            ));
        }
    }
    if g.clip_offsets.len() != n + 1 || g.clip_offsets[0] != 0 {
        return Err(format!(
            "clip_offsets must have {} entries starting at 0",
            n + 1
        ));
    }
    if g.clip_offsets.windows(2).any(|w| w[0] > w[1]) {
        return Err("clip_offsets decrease".into());
    }
    if g.clip_offsets[n] as usize != g.clip.len() {
        return Err(format!(
            "clip_offsets end at {}, there are {} clips",
            g.clip_offsets[n],
            g.clip.len()
        ));
    }
    if g.clip.len() as u64 > MAX_CLIPS {
        return Err(format!(
            "{} clipping planes, at most {MAX_CLIPS} fit",
            g.clip.len()
        ));
    }
    if let Some(c) = g.clip.iter().find(|c| c.object as usize >= g.objects.len()) {
        return Err(format!(
            "a clip names object {}, there are {}",
            c.object,
            g.objects.len()
        ));
    }
    let finite = |v: &Vec3| v.iter().all(|x| x.is_finite());
    if let Some(i) =
        (0..n).find(|&i| !(finite(&g.center[i]) && g.radius[i].is_finite() && g.radius[i] > 0.0))
    {
        return Err(format!(
            "bubble {} has a non-finite centre or a radius that is not positive and finite",
            g.id[i]
        ));
    }
    let unit = |v: &Vec3| (v.norm() - 1.0).abs() < 1e-9;
    if let Some(k) = g
        .clip
        .iter()
        .position(|c| !finite(&c.plane.point) || !unit(&c.plane.normal))
    {
        return Err(format!(
            "clipping plane {k} has a non-finite point or a normal that is not of unit length"
        ));
    }
    if let Some(w) = g.id.windows(2).find(|w| w[0] >= w[1]) {
        return Err(format!(
            "ids not strictly increasing ({} then {})",
            w[0], w[1]
        ));
    }
    Ok(())
}

/// The largest `Σd²/h²` a far-field cell may have.
const MAX_CELL_AREA: f64 = 1e6;

/// A far field is well-formed: a finite positive cell size, cells in strictly increasing
/// index order, each with at least one bubble, a finite positive volume fraction and Sauter
/// diameter, and a bubble surface per cell the medium can track through
/// ([`MAX_CELL_AREA`]).
fn check_far_field(f: &FarField) -> Result<(), String> {
    if !(f.cell_size.is_finite() && f.cell_size > 0.0) {
        return Err(format!(
            "`far_field.cell_size` is {}, expected a finite length > 0",
            f.cell_size
        ));
    }
    if let Some(w) = f.cells.windows(2).position(|w| w[0].index >= w[1].index) {
        return Err(format!(
            "`far_field` cell {} ({:?}) does not come after cell {w} ({:?}): cells are \
             sorted by index, each once",
            w + 1,
            f.cells[w + 1].index,
            f.cells[w].index
        ));
    }
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if let Some((c, cell)) = f.cells.iter().enumerate().find(|(_, c)| {
        c.bubbles == 0 || !positive(c.volume_fraction) || !positive(c.sauter_diameter)
    }) {
        return Err(format!(
            "`far_field` cell {c} ({:?}): {} bubbles, volume fraction {}, Sauter diameter {}; \
             expected at least one bubble and a finite volume fraction and diameter > 0",
            cell.index, cell.bubbles, cell.volume_fraction, cell.sauter_diameter
        ));
    }
    // Σd²/h²: the bubbles' surface per cell face, what the medium's coefficient over a
    // cell scales with; beyond this a frame is not a foam, and tracking would crawl.
    if let Some((c, cell)) = f.cells.iter().enumerate().find(|(_, c)| {
        let s = c.area_density() * f.cell_size;
        !(s.is_finite() && s > 0.0 && s <= MAX_CELL_AREA)
    }) {
        return Err(format!(
            "`far_field` cell {c} ({:?}): volume fraction {:?} and Sauter diameter {:?} give \
             Σd²/h² = {:?}, expected a finite value in (0, {MAX_CELL_AREA}] (no more than a \
             million bubbles the cell's own size)",
            cell.index,
            cell.volume_fraction,
            cell.sauter_diameter,
            cell.area_density() * f.cell_size
        ));
    }
    Ok(())
}

/// Checks the cell network's lists ([`super::NEIGHBOURS`]) against the frame: one list per
/// row, each sorted with each code once, every code naming another row's bubble, an object
/// of the frame or [`OPEN`], and symmetric (a row that lists bubble `j` is listed by `j`).
/// It does not recompute the cells: whether the lists are the power cells' is the writer's
/// (and the tests') business.
pub fn check_neighbours(g: &GeometryFrame, l: &Int64Lists) -> Result<(), String> {
    let n = g.id.len();
    if l.len() != n || !l.is_consistent() {
        return Err(format!(
            "column `{NEIGHBOURS}` has {} lists for {n} rows, or list offsets that do not \
             hold together",
            l.len()
        ));
    }
    let objects = g.objects.len() as u64;
    let row_of = |code: i64| g.id.binary_search(&(code as u64)).ok();
    for i in 0..n {
        let list = l.row(i);
        let at = |what: String| {
            format!(
                "column `{NEIGHBOURS}`, row {i} (bubble {}): {what}",
                g.id[i]
            )
        };
        if let Some(w) = list.windows(2).find(|w| w[0] >= w[1]) {
            return Err(at(format!(
                "{} then {}, expected each code once in increasing order",
                w[0], w[1]
            )));
        }
        for &code in list {
            if code == OPEN {
                continue;
            }
            if code < 0 {
                if (-1 - code) as u64 >= objects {
                    return Err(at(format!(
                        "code {code} names object {}, there are {objects}",
                        -1 - code
                    )));
                }
                continue;
            }
            if code as u64 == g.id[i] {
                return Err(at("lists itself".into()));
            }
            let Some(j) = row_of(code) else {
                return Err(at(format!("lists bubble {code}, which is no row")));
            };
            if l.row(j).binary_search(&(g.id[i] as i64)).is_err() {
                return Err(at(format!(
                    "lists bubble {code}, whose list does not list it back (the lists are \
                     symmetric)"
                )));
            }
        }
    }
    Ok(())
}
