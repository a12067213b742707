//! A frame as the columns of a file and back, by the column table (`columns::COLUMNS`),
//! for both encodings: what a writer takes from a frame (and checks it gives), what a
//! reader puts into one, and what every frame of `foam.bubbles/1` is.

use super::columns::{
    check_together, BubbleColumn, Group, Held, FILM_THICKNESS_NM, LIQUID_FRACTION, SCHEMA,
};
use crate::error::FormatError;
use crate::table::{OptionalColumns, Values};
use foam_core::{BubbleFrame, Vec3};
use std::path::Path;

/// The declared optional columns a writer is created with, by name, in declaration order.
pub(super) fn optional_columns(
    path: &Path,
    declared: &'static [BubbleColumn],
    names: &[&str],
) -> Result<Vec<&'static BubbleColumn>, FormatError> {
    if let Some(n) = names
        .iter()
        .find(|n| !declared.iter().any(|c| c.name == **n && c.is_optional()))
    {
        return Err(FormatError::invalid(
            path,
            format!("`{n}` is not an optional column of {SCHEMA}"),
        ));
    }
    let optional: Vec<&'static BubbleColumn> = declared
        .iter()
        .filter(|c| names.contains(&c.name))
        .collect();
    check_together(declared, &optional)
        .map_err(|e| FormatError::invalid(path, format!("cannot create a file that {e}")))?;
    Ok(optional)
}

/// The values of every column a writer writes of frame `f`, by position in `declared`
/// (`None` for the optional columns it was not created with, `optional`): from the frame,
/// or from `extra` for the columns the frame does not hold. Checks first that the frame
/// gives what the writer was created with ([`check_given`]), then that every column has
/// one value per row, and film thicknesses finite and >= 0 when `check_values`.
pub(super) fn frame_values(
    declared: &'static [BubbleColumn],
    optional: &[&'static BubbleColumn],
    f: &BubbleFrame,
    extra: &OptionalColumns,
    check_values: bool,
) -> Result<Vec<Option<Values>>, String> {
    check_given(declared, optional, f, extra)?;
    let values: Vec<Option<Values>> = declared
        .iter()
        .map(|c| {
            if c.is_optional() && !optional.iter().any(|o| o.name == c.name) {
                return None;
            }
            match c.held {
                Held::PerFrame(p) => Some(p.values(f)),
                Held::PerRow(field) => field.values(f),
                Held::Extra => extra.values(c.name).cloned(),
            }
        })
        .collect();
    let n = f.len();
    for (c, v) in declared.iter().zip(&values) {
        if let Some(len) = v.as_ref().map(Values::len).filter(|&len| len != n) {
            return Err(format!(
                "frame {}: column `{}` has {len} values for {n} rows",
                f.frame, c.name
            ));
        }
    }
    if check_values {
        check_films(f).map_err(|e| format!("frame {}: {e}", f.frame))?;
    }
    Ok(values)
}

/// Checks that a frame gives what its writer was created with: each group of the columns
/// the frame holds ([`Group`]) in the frame when `optional` has its columns, and not
/// otherwise (its values would be lost); the other optional columns in `extra`, which may
/// not name the frame's own.
fn check_given(
    declared: &'static [BubbleColumn],
    optional: &[&'static BubbleColumn],
    f: &BubbleFrame,
    extra: &OptionalColumns,
) -> Result<(), String> {
    let held = |name: &str| declared.iter().find(|c| c.name == name)?.group();
    if let Some((name, g)) = extra.names().find_map(|n| Some((n, held(n)?))) {
        return Err(format!(
            "frame {}: `{name}` is given by the frame's own field `{}`, not as an extra column",
            f.frame,
            g.field()
        ));
    }
    for g in Group::of(declared) {
        let (noun, field) = (g.noun(), g.field());
        match (optional.iter().any(|c| c.group() == Some(g)), g.in_frame(f)) {
            (true, false) => {
                return Err(format!(
                "frame {}: the file was created with the {noun} columns, the frame has no {field}",
                f.frame
            ))
            }
            (false, true) => {
                return Err(format!(
                "frame {}: the frame has {field}, the file was created without the {noun} columns",
                f.frame
            ))
            }
            _ => {}
        }
    }
    let given = extra.check(declared, f.len())?;
    let expected: Vec<&BubbleColumn> = optional
        .iter()
        .copied()
        .filter(|c| c.held == Held::Extra)
        .collect();
    if given != expected {
        let names = |v: &[&BubbleColumn]| v.iter().map(|c| c.name).collect::<Vec<_>>();
        return Err(format!(
            "frame {}: optional columns {:?} given, the file was created with {:?}",
            f.frame,
            names(&given),
            names(&expected)
        ));
    }
    Ok(())
}

/// A frame from decoded columns (`columns[k]`: the values of `declared[k]`, `None` where
/// the file has none; readers do not decode the columns held once per frame, which come
/// as `frame` and `time_s`): the per-row ones go into the frame, the others into the
/// [`OptionalColumns`]. Every required column must be there, every column must hold one
/// value per id, and the columns of a group come together.
pub(super) fn assemble(
    declared: &[BubbleColumn],
    frame: u32,
    time_s: f64,
    columns: Vec<Option<Values>>,
) -> Result<(BubbleFrame, OptionalColumns), String> {
    let present: Vec<(&BubbleColumn, Values)> = declared
        .iter()
        .zip(columns)
        .filter_map(|(c, v)| Some((c, v?)))
        .collect();
    if let Some(c) = declared
        .iter()
        .filter(|c| c.per_row() && !c.is_optional())
        .find(|c| !present.iter().any(|(p, _)| p.name == c.name))
    {
        return Err(format!("column `{}` missing", c.name));
    }
    let n = present.first().map_or(0, |(_, v)| v.len());
    if let Some((c, v)) = present.iter().find(|(_, v)| v.len() != n) {
        return Err(format!(
            "columns of unequal length: `{}` has {} values for {n} ids",
            c.name,
            v.len()
        ));
    }
    let optional: Vec<&BubbleColumn> = present
        .iter()
        .map(|(c, _)| *c)
        .filter(|c| c.is_optional())
        .collect();
    check_together(declared, &optional)?;
    let mut f = BubbleFrame {
        films: None,
        liquid_fraction: None,
        frame,
        time_s,
        id: vec![],
        pos: vec![Vec3::zeros(); n],
        radius: vec![],
        vel: vec![Vec3::zeros(); n],
        neighbours: vec![],
        contacts: vec![],
    };
    let mut extra = OptionalColumns::new();
    for (c, v) in present {
        match c.held {
            Held::PerRow(field) => field
                .put(&mut f, v)
                .ok_or_else(|| format!("column `{}` of another type", c.name))?,
            Held::Extra => extra.insert_values(c.name, v),
            // The frame's own, from the frame index or the message's scalar fields.
            Held::PerFrame(_) => {}
        }
    }
    Ok((f, extra))
}

/// What every frame of `foam.bubbles/1` is (schemas/foam.bubbles.md): rows sorted by
/// strictly increasing id, finite centres and velocities, finite radii > 0, and from 1.1
/// film thicknesses, where the file has them, finite and >= 0. A file that
/// is not is damaged (Parquet pages carry no checksum) and is refused here, naming it,
/// instead of failing later in a stage that blames its own output.
pub(super) fn check_frame(f: &BubbleFrame) -> Result<(), String> {
    for i in 0..f.len() {
        if i > 0 && f.id[i] <= f.id[i - 1] {
            return Err(format!(
                "ids not strictly increasing at row {i} ({} then {})",
                f.id[i - 1],
                f.id[i]
            ));
        }
        let (p, v, r) = (f.pos[i], f.vel[i], f.radius[i]);
        if !(p.iter().all(|c| c.is_finite()) && v.iter().all(|c| c.is_finite())) {
            return Err(format!("row {i} (id {}) is not finite", f.id[i]));
        }
        if !(r.is_finite() && r > 0.0) {
            return Err(format!("row {i} (id {}) has radius {r}", f.id[i]));
        }
    }
    check_films(f)
}

/// Checks a frame's film thicknesses and liquid fractions: finite and >= 0 (the frame's
/// columns hold one value per row).
fn check_films(f: &BubbleFrame) -> Result<(), String> {
    if let Some(e) = &f.liquid_fraction {
        if let Some(k) = e.iter().position(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(format!(
                "column `{LIQUID_FRACTION}`, row {k} (id {}): {}, expected a finite liquid fraction >= 0",
                f.id[k], e[k]
            ));
        }
    }
    let Some(c) = &f.films else {
        return Ok(());
    };
    if let Some(k) = c
        .thickness_nm
        .iter()
        .position(|v| !(v.is_finite() && *v >= 0.0))
    {
        return Err(format!(
            "column `{FILM_THICKNESS_NM}`, row {k} (id {}): {} nm, expected a finite thickness >= 0",
            f.id[k], c.thickness_nm[k]
        ));
    }
    Ok(())
}
