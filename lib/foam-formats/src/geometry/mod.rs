//! `foam.geometry/1`: one frame of render geometry (a [`GeometryFrame`]) as a Parquet file.
//!
//! One row per bubble: the columns of [`COLUMNS`] (`id`, `x, y, z, radius` and `clip`,
//! the bubble's clipping planes as a list of structs `{px, py, pz, nx, ny, nz: f64,
//! object: u32}`: a point on the plane, its unit normal pointing to the kept side, and the
//! index of the object that made the cut), from 1.2 the optional `film_thickness_nm`
//! (f32, nm, per bubble), and from 1.4 the optional `neighbours` (list of i64 per bubble:
//! what its power cell's faces meet, [`NEIGHBOURS`]). The frame number and time, the objects as placed
//! at that time, provenance and the geometry stage's counters are JSON in the file's
//! key-value metadata under `foam`; the checksum of data and entry under `foam.checksum`.
//! zstd; the same frame gives the same bytes. `schemas/foam.geometry.md` is the readable
//! schema.
//!
//! - `check`: what a well-formed frame is (written and read);
//! - `encode`: the table and the file's bytes;
//! - `checksum`: the checksum over data and entry, in both of its places (1.0, 1.1);
//! - `decode`: reading, with every guard against damaged and foreign files.

mod check;
mod checksum;
mod decode;
mod encode;
#[cfg(test)]
mod tests;

use crate::error::FormatError;
use crate::table::{Column, ColumnType::*, OptionalColumns};
use foam_core::{FarCell, FarField, GeometryFrame, Shape};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The schema id this build reads (with every older minor version, and newer ones with a
/// warning), and the newest it writes. 1.1: the checksum moved from the end of the `foam`
/// entry's text to its own key ([`CHECKSUM_KEY`]). 1.2: the optional column
/// [`FILM_THICKNESS_NM`]. 1.3: the far field of level of detail, a sparse grid of cells in
/// the `foam` entry (`far_field`). 1.4: the optional column [`NEIGHBOURS`], the cell
/// network. 1.5: the optional column [`LIQUID_FRACTION`].
///
/// A file is written as the oldest minor version that has everything in it: 1.1 without
/// optional columns, otherwise the newest `since_minor` of the columns it has. So a frame
/// without the newer columns gives the very bytes (and checksum) a 1.1 writer gave it, and
/// readers of 1.1 read it without a warning.
pub const SCHEMA: &str = "foam.geometry/1.5";

/// The minor version that added the far field.
const FAR_FIELD_MINOR: u32 = 3;

/// The minor version of a file without optional columns: the first with the checksum
/// under its own key, which this build always writes.
const BASE_MINOR: u32 = 1;

/// The optional per-bubble column of film thicknesses, nm (float32, from 1.2), held by
/// [`GeometryFrame::film_thickness_nm`].
pub const FILM_THICKNESS_NM: &str = "film_thickness_nm";

/// The optional per-bubble column of the cell network (`list<int64>`, from 1.4): bubble
/// `i`'s power cell's faces that bound its gas (the cell within its ball), each named by
/// what lies across it: the other bubble's `id` (a film), `-1 - k` for scene object `k`,
/// [`OPEN`] for the open surface (the bubble's own ball). Sorted, each code once, and
/// symmetric (`j` lists `i` when `i` lists `j`); empty for a bubble whose cell is empty.
/// Not held by [`GeometryFrame`]: it travels in [`OptionalColumns`]
/// ([`OptionalColumns::get_lists`]), and the renderer does not read it.
pub const NEIGHBOURS: &str = "neighbours";

/// The optional per-bubble column of the foam's liquid fraction at the bubble (float32,
/// from 1.5), held by [`GeometryFrame::liquid_fraction`].
pub const LIQUID_FRACTION: &str = "liquid_fraction";

/// The code of the open-surface bound in [`NEIGHBOURS`].
pub const OPEN: i64 = i64::MIN;

/// The key of the JSON entry in the Parquet key-value metadata.
pub const META_KEY: &str = "foam";

/// The key of the checksum (from version 1.1).
pub const CHECKSUM_KEY: &str = "foam.checksum";

/// The fields of one `clip` list item, in order.
pub const CLIP_FIELDS: &[Column] = &[
    Column::required("px", Float64),
    Column::required("py", Float64),
    Column::required("pz", Float64),
    Column::required("nx", Float64),
    Column::required("ny", Float64),
    Column::required("nz", Float64),
    Column::required("object", UInt32),
];

/// The top-level columns, in file order: the one place they are declared (the Arrow
/// schema, the reader and the test of `schemas/foam.geometry.md` follow it). A new column
/// goes at the end as `Column::optional(name, type, minor)`, with the minor version of
/// [`SCHEMA`] that adds it; [`write_geometry_with_optional`] takes its values and
/// [`read_geometry_with_optional`] returns them.
pub const COLUMNS: &[Column] = &[
    Column::required("id", UInt64),
    Column::required("x", Float64),
    Column::required("y", Float64),
    Column::required("z", Float64),
    Column::required("radius", Float64),
    Column::required("clip", List(CLIP_FIELDS)),
    Column::optional(FILM_THICKNESS_NM, Float32, 2),
    Column::optional(NEIGHBOURS, ListInt64, 4),
    Column::optional(LIQUID_FRACTION, Float32, 5),
];

/// The optional columns that [`GeometryFrame`] holds as fields: written from the frame and
/// read into it, never passed in [`OptionalColumns`].
const FRAME_COLUMNS: &[&str] = &[FILM_THICKNESS_NM, LIQUID_FRACTION];

/// The schema id written for a file with the optional columns `present`, and a far field
/// or not: see [`SCHEMA`].
fn written_schema(present: &[&Column], far_field: bool) -> String {
    let (family, v) = crate::version::parse(SCHEMA).expect("this build's schema id is well-formed");
    let minor = present
        .iter()
        .filter_map(|c| c.since_minor)
        .chain(far_field.then_some(FAR_FIELD_MINOR))
        .fold(BASE_MINOR, u32::max);
    match minor {
        0 => format!("{family}/{}", v.major),
        m => format!("{family}/{}.{m}", v.major),
    }
}

/// Rows a reader accepts: a file claiming more is refused before anything is decoded.
pub const MAX_ROWS: u64 = 100_000_000;

/// Clipping planes a file may hold (the list column's 32-bit offsets).
pub const MAX_CLIPS: u64 = i32::MAX as u64;

/// Rows per Parquet row group.
const ROW_GROUP_ROWS: usize = 1 << 20;

/// Rows decoded per batch when reading.
const READ_BATCH_ROWS: usize = 1 << 16;

/// What a `foam.geometry/1` file says about itself besides the frame: who made it, from
/// what, and the geometry stage's counters.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GeometryMeta {
    /// The producing tool, e.g. `foam-geom 0.1.0` ([`crate::meta::producer`]).
    pub producer: String,
    /// Content hash of the simulation file the frame was read from.
    pub input_hash: String,
    /// The schema of that file, e.g. `foam.bubbles/1`.
    pub sim_schema: String,
    /// Content hash of the `view.toml` used for culling.
    pub view_hash: String,
    /// Counters of the geometry stage by name (`input`, `kept`, `culled_frustum`, ...),
    /// informational.
    pub stats: BTreeMap<String, u64>,
}

/// The `foam` entry as it is written (a 1.0 file also ends its text with the checksum
/// member, which is not a field here: see [`checksum`]).
#[derive(Serialize, Deserialize)]
struct Entry {
    schema: String,
    producer: String,
    frame: u32,
    time_s: f64,
    rows: u64,
    clips: u64,
    objects: Vec<ObjectEntry>,
    provenance: Provenance,
    #[serde(default)]
    stats: BTreeMap<String, u64>,
    /// From 1.3, only in a file with a far field.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    far_field: Option<FarFieldEntry>,
    /// How many of the file's first bytes (the magic and the row groups) the checksum
    /// covers.
    data_bytes: u64,
}

/// The far field as the `foam` entry holds it: the cells as columns of equal length
/// (`cells` of them), one per [`foam_core::FarCell`] field.
#[derive(Serialize, Deserialize)]
struct FarFieldEntry {
    cell_size: f64,
    cells: u64,
    i: Vec<i32>,
    j: Vec<i32>,
    k: Vec<i32>,
    bubbles: Vec<u32>,
    volume_fraction: Vec<f64>,
    sauter_diameter: Vec<f64>,
}

impl FarFieldEntry {
    fn new(f: &FarField) -> Self {
        let col = |k: usize| f.cells.iter().map(|c| c.index[k]).collect();
        FarFieldEntry {
            cell_size: f.cell_size,
            cells: f.cells.len() as u64,
            i: col(0),
            j: col(1),
            k: col(2),
            bubbles: f.cells.iter().map(|c| c.bubbles).collect(),
            volume_fraction: f.cells.iter().map(|c| c.volume_fraction).collect(),
            sauter_diameter: f.cells.iter().map(|c| c.sauter_diameter).collect(),
        }
    }

    /// The far field, or which column disagrees with `cells` in length.
    fn into_far_field(self) -> Result<FarField, String> {
        let n = self.cells as usize;
        for (name, len) in [
            ("i", self.i.len()),
            ("j", self.j.len()),
            ("k", self.k.len()),
            ("bubbles", self.bubbles.len()),
            ("volume_fraction", self.volume_fraction.len()),
            ("sauter_diameter", self.sauter_diameter.len()),
        ] {
            if len != n {
                return Err(format!(
                    "`far_field.{name}` has {len} values, `far_field.cells` says {n}"
                ));
            }
        }
        Ok(FarField {
            cell_size: self.cell_size,
            cells: (0..n)
                .map(|c| FarCell {
                    index: [self.i[c], self.j[c], self.k[c]],
                    bubbles: self.bubbles[c],
                    volume_fraction: self.volume_fraction[c],
                    sauter_diameter: self.sauter_diameter[c],
                })
                .collect(),
        })
    }
}

#[derive(Serialize, Deserialize)]
struct ObjectEntry {
    name: String,
    visible: bool,
    shape: Shape,
}

#[derive(Serialize, Deserialize)]
struct Provenance {
    input_hash: String,
    sim_schema: String,
    view_hash: String,
}

/// Writes one frame to `path` atomically (a temporary file, synced, renamed): zstd, one
/// row group per 2^20 rows, no timestamps, so the same frame and metadata give the same
/// bytes.
pub fn write_geometry(
    path: &Path,
    geom: &GeometryFrame,
    meta: &GeometryMeta,
) -> Result<(), FormatError> {
    write_geometry_with_optional(path, geom, meta, &OptionalColumns::new())
}

/// [`write_geometry`] with optional columns (declared in [`COLUMNS`], one value per row),
/// besides those the frame holds ([`GeometryFrame::film_thickness_nm`], which may not be
/// given here).
pub fn write_geometry_with_optional(
    path: &Path,
    geom: &GeometryFrame,
    meta: &GeometryMeta,
    extra: &OptionalColumns,
) -> Result<(), FormatError> {
    let bytes = encode::encode(path, COLUMNS, geom, meta, extra, &|_| {})?;
    crate::atomic::write_atomic(path, &bytes)
}

/// Reads a `foam.geometry/1` file of any minor version (a newer one with a warning).
/// Refuses, naming the file: another major version ([`FormatError::UnsupportedVersion`]),
/// a directory, an empty, truncated or non-Parquet file, a missing or malformed `foam`
/// entry, missing or mistyped columns, data that does not match its checksum, row or clip
/// counts that disagree with the entry, nulls, and geometry that is not well-formed
/// (non-finite or non-positive radii, normals not of unit length, clips naming no object,
/// ids not increasing, film thicknesses that are negative or not finite, `neighbours` lists
/// that are not sorted, repeat a code, name no row or object or the bubble itself, or are
/// not symmetric). Columns and keys this build does not know are ignored; a file without
/// `film_thickness_nm` (every file before 1.2) reads with
/// [`GeometryFrame::film_thickness_nm`] `None`.
pub fn read_geometry(path: &Path) -> Result<(GeometryFrame, GeometryMeta), FormatError> {
    read_geometry_with_optional(path).map(|(g, m, _)| (g, m))
}

/// [`read_geometry`], with the optional columns the file has besides those the frame holds
/// (a column it does not have is absent: `None` from [`OptionalColumns::get`]).
pub fn read_geometry_with_optional(
    path: &Path,
) -> Result<(GeometryFrame, GeometryMeta, OptionalColumns), FormatError> {
    decode::read(path, COLUMNS)
}
