//! `foam.geometry/1`: one frame of render geometry (a [`GeometryFrame`]) as a Parquet file.
//!
//! One row per bubble: `id` (u64), `x, y, z, radius` (f64) and `clip`, the bubble's
//! clipping planes as a list of structs `{px, py, pz, nx, ny, nz: f64, object: u32}` (a
//! point on the plane, its unit normal pointing to the kept side, and the index of the
//! object that made the cut). The frame number and time, the objects as placed at that
//! time, provenance and the geometry stage's counters are JSON in the file's key-value
//! metadata under `foam`. zstd; the same frame gives the same bytes.
//! `schemas/foam.geometry.md` is the readable schema.

use crate::{check_schema, FormatError};
use arrow_array::builder::OffsetBufferBuilder;
use arrow_array::{
    Array, ArrayRef, Float64Array, ListArray, RecordBatch, StructArray, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, Fields, Schema, SchemaRef};
use foam_core::{Clip, GeomObject, GeometryFrame, Plane, Shape, Vec3};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

pub const SCHEMA: &str = "foam.geometry/1";

/// The key of the JSON entry in the Parquet key-value metadata.
pub const META_KEY: &str = "foam";

/// The top-level columns, in file order.
pub const COLUMNS: [&str; 6] = ["id", "x", "y", "z", "radius", "clip"];

/// The fields of one `clip` list item, in order.
pub const CLIP_FIELDS: [&str; 7] = ["px", "py", "pz", "nx", "ny", "nz", "object"];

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

/// The `foam` entry as it is written.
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
    /// How many of the file's first bytes (the magic and the row groups) the checksum
    /// covers (see [`checksum`]).
    data_bytes: u64,
}

/// The last member of the `foam` entry: `,"checksum":"sha256:<hex>"}`.
const CHECKSUM_KEY: &str = ",\"checksum\":\"";

/// The file's checksum: [`crate::meta::content_hash`] of its first `data_bytes` bytes
/// followed by the `foam` entry's text without its final `checksum` member. It covers all
/// the data and all the entry, so a damaged file is refused before anything is decoded.
fn checksum(data: &[u8], entry_without_checksum: &str) -> String {
    let mut all = Vec::with_capacity(data.len() + entry_without_checksum.len());
    all.extend_from_slice(data);
    all.extend_from_slice(entry_without_checksum.as_bytes());
    crate::meta::content_hash(&all)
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

fn clip_fields() -> Fields {
    Fields::from(
        CLIP_FIELDS
            .iter()
            .map(|&n| {
                Field::new(
                    n,
                    if n == "object" {
                        DataType::UInt32
                    } else {
                        DataType::Float64
                    },
                    false,
                )
            })
            .collect::<Vec<_>>(),
    )
}

fn clip_item() -> Arc<Field> {
    Arc::new(Field::new_list_field(
        DataType::Struct(clip_fields()),
        false,
    ))
}

/// The Arrow schema of the table.
pub fn schema() -> SchemaRef {
    let f = |n: &str| Field::new(n, DataType::Float64, false);
    Arc::new(Schema::new(vec![
        Field::new("id", DataType::UInt64, false),
        f("x"),
        f("y"),
        f("z"),
        f("radius"),
        Field::new("clip", DataType::List(clip_item()), false),
    ]))
}

/// Checks that a frame is internally consistent (what [`GeometryFrame::clips`] relies on)
/// and well-formed (finite values, positive radii, unit normals, clips naming objects).
fn check_frame(g: &GeometryFrame) -> Result<(), String> {
    let n = g.id.len();
    if g.center.len() != n || g.radius.len() != n {
        return Err(format!(
            "columns of unequal length (id {n}, center {}, radius {})",
            g.center.len(),
            g.radius.len()
        ));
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

fn batch(g: &GeometryFrame) -> RecordBatch {
    let f64s = |it: &mut dyn Iterator<Item = f64>| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(it))
    };
    let planes = |k: fn(&Plane) -> f64| f64s(&mut g.clip.iter().map(|c| k(&c.plane)));
    let values = StructArray::new(
        clip_fields(),
        vec![
            planes(|p| p.point.x),
            planes(|p| p.point.y),
            planes(|p| p.point.z),
            planes(|p| p.normal.x),
            planes(|p| p.normal.y),
            planes(|p| p.normal.z),
            Arc::new(UInt32Array::from_iter_values(
                g.clip.iter().map(|c| c.object),
            )),
        ],
        None,
    );
    // check_frame bounds the offsets by MAX_CLIPS = i32::MAX.
    let mut offsets = OffsetBufferBuilder::<i32>::new(g.len());
    for w in g.clip_offsets.windows(2) {
        offsets.push_length((w[1] - w[0]) as usize);
    }
    let list = ListArray::new(clip_item(), offsets.finish(), Arc::new(values), None);
    let columns: Vec<ArrayRef> = vec![
        Arc::new(UInt64Array::from(g.id.clone())),
        f64s(&mut g.center.iter().map(|c| c.x)),
        f64s(&mut g.center.iter().map(|c| c.y)),
        f64s(&mut g.center.iter().map(|c| c.z)),
        Arc::new(Float64Array::from(g.radius.clone())),
        Arc::new(list),
    ];
    RecordBatch::try_new(schema(), columns).expect("columns match the schema by construction")
}

/// Writes one frame to `path` atomically (a temporary file, synced, renamed): zstd, one
/// row group per 2^20 rows, no timestamps, so the same frame and metadata give the same
/// bytes.
pub fn write_geometry(
    path: &Path,
    geom: &GeometryFrame,
    meta: &GeometryMeta,
) -> Result<(), FormatError> {
    let bytes = encode(path, geom, meta, &|_| {})?;
    crate::atomic::write_atomic(path, &bytes)
}

/// The file's bytes; `edit` may change the `foam` entry after its checksum is taken (for
/// tests that need a file whose entry lies).
fn encode(
    path: &Path,
    geom: &GeometryFrame,
    meta: &GeometryMeta,
    edit: &dyn Fn(&mut serde_json::Value),
) -> Result<Vec<u8>, FormatError> {
    check_frame(geom).map_err(|e| {
        FormatError::invalid(
            path,
            format!("cannot write an inconsistent geometry frame: {e}"),
        )
    })?;
    let pq = |e: parquet::errors::ParquetError| {
        FormatError::invalid(path, format!("Parquet write failed ({e})"))
    };
    let props = WriterProperties::builder()
        .set_compression(Compression::ZSTD(
            ZstdLevel::try_new(3).expect("valid level"),
        ))
        .set_created_by(format!(
            "{} (parquet-rs)",
            crate::meta::producer("foam-formats")
        ))
        .set_max_row_group_row_count(Some(ROW_GROUP_ROWS))
        .build();
    let mut w = ArrowWriter::try_new(Vec::new(), schema(), Some(props)).map_err(pq)?;
    if !geom.is_empty() {
        w.write(&batch(geom)).map_err(pq)?;
    }
    w.flush().map_err(pq)?;
    w.sync()
        .map_err(|e| FormatError::io("cannot encode", path, e))?;
    let data = &w.inner()[..w.bytes_written()];
    let entry = Entry {
        schema: SCHEMA.to_string(),
        producer: meta.producer.clone(),
        frame: geom.frame,
        time_s: geom.time_s,
        rows: geom.len() as u64,
        clips: geom.clip.len() as u64,
        objects: geom
            .objects
            .iter()
            .map(|o| ObjectEntry {
                name: o.name.clone(),
                visible: o.visible,
                shape: o.shape.clone(),
            })
            .collect(),
        provenance: Provenance {
            input_hash: meta.input_hash.clone(),
            sim_schema: meta.sim_schema.clone(),
            view_hash: meta.view_hash.clone(),
        },
        stats: meta.stats.clone(),
        data_bytes: data.len() as u64,
    };
    let mut json = serde_json::to_value(&entry).map_err(|e| {
        FormatError::invalid(path, format!("cannot encode the `foam` metadata ({e})"))
    })?;
    edit(&mut json);
    let text = json.to_string();
    let sum = checksum(data, &text);
    let body = text.strip_suffix('}').expect("a JSON object ends with }");
    w.append_key_value_metadata(KeyValue::new(
        META_KEY.to_string(),
        format!("{body}{CHECKSUM_KEY}{sum}\"}}"),
    ));
    w.into_inner().map_err(pq)
}

/// Runs a Parquet decoding step, turning a panic inside the decoder (parquet-rs panics on
/// some malformed inputs) into an error ([`crate::guard::catch`], which also keeps the
/// caught panic from being printed). The checksum catches damage to the data before
/// decoding; this is the backstop for damage to the footer.
fn guarded<T>(
    path: &Path,
    step: &str,
    f: impl FnOnce() -> Result<T, String>,
) -> Result<T, FormatError> {
    crate::guard::catch(path, step, || {
        f().map_err(|e| FormatError::invalid(path, format!("{step} ({e})")))
    })
}

/// Reads a `foam.geometry/1` file. Refuses, naming the file: another major version
/// ([`FormatError::UnsupportedVersion`]), a directory, an empty, truncated or non-Parquet
/// file, a missing or malformed `foam` entry, other columns, data that does not match its
/// checksum, row or clip counts that disagree with the entry, and geometry that is not
/// well-formed (non-finite or non-positive radii, normals not of unit length, clips naming
/// no object, ids not increasing).
pub fn read_geometry(path: &Path) -> Result<(GeometryFrame, GeometryMeta), FormatError> {
    if path.is_dir() {
        return Err(FormatError::invalid(
            path,
            format!("is a directory, expected a {SCHEMA} Parquet file"),
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| FormatError::io("cannot read", path, e))?;
    if bytes.is_empty() {
        return Err(FormatError::invalid(
            path,
            format!("empty file, expected {SCHEMA} (Parquet)"),
        ));
    }
    if !bytes.starts_with(b"PAR1") {
        return Err(FormatError::invalid(
            path,
            format!("not a Parquet file, expected {SCHEMA}"),
        ));
    }
    if bytes.len() < 12 || !bytes.ends_with(b"PAR1") {
        return Err(FormatError::invalid(
            path,
            "Parquet file without its footer: truncated?",
        ));
    }
    let bytes = bytes::Bytes::from(bytes);
    let builder = guarded(path, "not a readable Parquet file", || {
        ParquetRecordBatchReaderBuilder::try_new(bytes.clone()).map_err(|e| e.to_string())
    })?;
    let md = builder.metadata().clone();
    let json = md
        .file_metadata()
        .key_value_metadata()
        .and_then(|kv| kv.iter().find(|k| k.key == META_KEY))
        .and_then(|k| k.value.clone())
        .ok_or_else(|| {
            FormatError::invalid(
                path,
                format!(
                    "Parquet file without the `{META_KEY}` metadata entry: not a {SCHEMA} file"
                ),
            )
        })?;
    let entry = parse_entry(path, &json)?;
    let data = usize::try_from(entry.data_bytes)
        .ok()
        .and_then(|n| bytes.get(..n))
        .filter(|d| d.len() + 8 <= bytes.len());
    let sum = json
        .rfind(CHECKSUM_KEY)
        .map(|at| (&json[..at], &json[at + CHECKSUM_KEY.len()..]));
    let ok = match (data, sum) {
        (Some(data), Some((head, tail))) => {
            tail.strip_suffix("\"}") == Some(checksum(data, &format!("{head}}}")).as_str())
        }
        _ => false,
    };
    if !ok {
        return Err(FormatError::invalid(
            path,
            "the file does not match its checksum: it is damaged or was altered",
        ));
    }
    check_columns(builder.schema()).map_err(|e| FormatError::invalid(path, e))?;
    if entry.rows > MAX_ROWS || entry.clips > MAX_CLIPS {
        return Err(FormatError::invalid(
            path,
            format!(
                "the `{META_KEY}` entry claims {} rows and {} clips, more than a reader accepts",
                entry.rows, entry.clips
            ),
        ));
    }
    let file_rows = md.file_metadata().num_rows();
    let group_rows: i64 = md.row_groups().iter().map(|rg| rg.num_rows()).sum();
    if file_rows != entry.rows as i64 || group_rows != entry.rows as i64 {
        return Err(FormatError::invalid(
            path,
            format!("the file holds {file_rows} rows ({group_rows} in its row groups), its `{META_KEY}` entry says {}: truncated or altered?", entry.rows),
        ));
    }
    let rows = entry.rows as usize;
    let reserve = rows.min(READ_BATCH_ROWS * 16);
    let mut g = GeometryFrame {
        frame: entry.frame,
        time_s: entry.time_s,
        id: Vec::with_capacity(reserve),
        center: Vec::with_capacity(reserve),
        radius: Vec::with_capacity(reserve),
        clip_offsets: Vec::with_capacity(reserve + 1),
        clip: Vec::with_capacity((entry.clips as usize).min(READ_BATCH_ROWS * 16)),
        objects: entry
            .objects
            .into_iter()
            .map(|o| GeomObject {
                name: o.name,
                shape: o.shape,
                visible: o.visible,
            })
            .collect(),
    };
    g.clip_offsets.push(0);
    let clips = entry.clips;
    guarded(path, "cannot decode", || {
        let reader = builder
            .with_batch_size(READ_BATCH_ROWS)
            .build()
            .map_err(|e| e.to_string())?;
        for batch in reader {
            let batch = batch.map_err(|e| e.to_string())?;
            append(&mut g, &batch, clips).map_err(|e| format!("row {}: {e}", g.id.len()))?;
        }
        Ok(())
    })?;
    if g.id.len() != rows || g.clip.len() as u64 != entry.clips {
        return Err(FormatError::invalid(
            path,
            format!(
                "decoded {} rows and {} clips, the `{META_KEY}` entry says {} and {}",
                g.id.len(),
                g.clip.len(),
                entry.rows,
                entry.clips
            ),
        ));
    }
    check_frame(&g).map_err(|e| FormatError::invalid(path, format!("malformed geometry: {e}")))?;
    let meta = GeometryMeta {
        producer: entry.producer,
        input_hash: entry.provenance.input_hash,
        sim_schema: entry.provenance.sim_schema,
        view_hash: entry.provenance.view_hash,
        stats: entry.stats,
    };
    Ok((g, meta))
}

fn parse_entry(path: &Path, json: &str) -> Result<Entry, FormatError> {
    let v: serde_json::Value = serde_json::from_str(json).map_err(|e| {
        FormatError::invalid(
            path,
            format!("the `{META_KEY}` metadata is not valid JSON ({e})"),
        )
    })?;
    let schema = v.get("schema").and_then(|s| s.as_str()).unwrap_or("");
    check_schema(path, schema, SCHEMA)?;
    serde_json::from_value(v).map_err(|e| {
        FormatError::invalid(
            path,
            format!("the `{META_KEY}` metadata does not match {SCHEMA} ({e})"),
        )
    })
}

/// The file's columns must be ours, by name and type (list item names may differ: other
/// writers call it `element`).
fn check_columns(s: &SchemaRef) -> Result<(), String> {
    let names: Vec<&str> = s.fields().iter().map(|f| f.name().as_str()).collect();
    if names != COLUMNS {
        return Err(format!("columns are {names:?}, expected {COLUMNS:?}"));
    }
    for (f, w) in s.fields().iter().zip(schema().fields()) {
        let ok = match (f.data_type(), w.data_type()) {
            (DataType::List(a), DataType::List(b)) => a.data_type() == b.data_type(),
            (a, b) => a == b,
        };
        if !ok {
            return Err(format!(
                "column `{}` is {}, expected {}",
                f.name(),
                f.data_type(),
                w.data_type()
            ));
        }
    }
    Ok(())
}

fn column<'a, T: 'static>(
    cols: &'a [ArrayRef],
    names: &[&str],
    name: &str,
) -> Result<&'a T, String> {
    names
        .iter()
        .position(|n| *n == name)
        .and_then(|i| cols[i].as_any().downcast_ref::<T>())
        .ok_or_else(|| format!("column `{name}` missing or of the wrong type"))
}

fn append(g: &mut GeometryFrame, b: &RecordBatch, max_clips: u64) -> Result<(), String> {
    let cols = b.columns();
    let f64c = |n: &str| column::<Float64Array>(cols, &COLUMNS, n);
    let (x, y, z, r) = (f64c("x")?, f64c("y")?, f64c("z")?, f64c("radius")?);
    let id = column::<UInt64Array>(cols, &COLUMNS, "id")?;
    let list = column::<ListArray>(cols, &COLUMNS, "clip")?;
    let items = list
        .values()
        .as_any()
        .downcast_ref::<StructArray>()
        .ok_or("`clip` items are not structs")?;
    let icols = items.columns();
    let names: Vec<&str> = items.column_names();
    let pf = |n: &str| column::<Float64Array>(icols, &names, n);
    let (px, py, pz, nx, ny, nz) = (
        pf("px")?,
        pf("py")?,
        pf("pz")?,
        pf("nx")?,
        pf("ny")?,
        pf("nz")?,
    );
    let obj = column::<UInt32Array>(icols, &names, "object")?;
    let nulls = [
        x.null_count(),
        y.null_count(),
        z.null_count(),
        r.null_count(),
        id.null_count(),
        list.null_count(),
        items.null_count(),
    ];
    let item_nulls = [
        px.null_count(),
        py.null_count(),
        pz.null_count(),
        nx.null_count(),
        ny.null_count(),
        nz.null_count(),
        obj.null_count(),
    ];
    if nulls.iter().chain(&item_nulls).any(|&n| n > 0) {
        return Err("null values in a non-nullable column".into());
    }
    let offsets = list.value_offsets();
    let rows = b.num_rows();
    if offsets.len() != rows + 1
        || offsets[0] < 0
        || offsets.windows(2).any(|w| w[0] > w[1])
        || offsets[rows] as usize > items.len()
    {
        return Err("`clip` list offsets are malformed".into());
    }
    let added = (offsets[rows] - offsets[0]) as u64;
    if g.clip.len() as u64 + added > max_clips {
        return Err(format!(
            "more clips than the `{META_KEY}` entry's {max_clips}"
        ));
    }
    for i in 0..rows {
        g.id.push(id.value(i));
        g.center.push(Vec3::new(x.value(i), y.value(i), z.value(i)));
        g.radius.push(r.value(i));
        for k in offsets[i] as usize..offsets[i + 1] as usize {
            let point = Vec3::new(px.value(k), py.value(k), pz.value(k));
            let normal = Vec3::new(nx.value(k), ny.value(k), nz.value(k));
            g.clip.push(Clip {
                plane: Plane { point, normal },
                object: obj.value(k),
            });
        }
        g.clip_offsets.push(g.clip.len() as u32);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::Face;

    fn frame() -> GeometryFrame {
        let up = Plane {
            point: Vec3::new(0.1, 0.0, -0.3),
            normal: Vec3::y(),
        };
        let s = (1.0f64 / 3.0).sqrt();
        GeometryFrame {
            frame: 42,
            time_s: 42.0 / 24.0,
            id: vec![2, 3, 10, 11],
            center: vec![
                Vec3::new(0.1, 0.02, 0.3),
                Vec3::new(-0.7, 0.5, 1e-300),
                Vec3::new(1.0 / 3.0, 2.0, -5.5),
                Vec3::new(0.0, 0.0, 0.0),
            ],
            radius: vec![0.03, 0.1, std::f64::consts::PI, 0.2],
            clip_offsets: vec![0, 1, 1, 3, 3],
            clip: vec![
                Clip {
                    plane: up,
                    object: 0,
                },
                Clip {
                    plane: Plane {
                        point: Vec3::new(0.1, 0.2, 0.3),
                        normal: Vec3::new(s, -s, s),
                    },
                    object: 1,
                },
                Clip {
                    plane: Plane {
                        point: Vec3::new(-0.0, 7.0, 1.0 / 7.0),
                        normal: -Vec3::z(),
                    },
                    object: 2,
                },
            ],
            objects: vec![
                GeomObject {
                    name: "floor".into(),
                    shape: Shape::Plane(up),
                    visible: true,
                },
                GeomObject {
                    name: "rock".into(),
                    shape: Shape::Sphere {
                        center: Vec3::new(0.1, 0.2, 0.3 + 1e-9),
                        radius: 0.15,
                    },
                    visible: false,
                },
                GeomObject {
                    name: "tank ✓".into(),
                    shape: Shape::Box {
                        min: Vec3::new(-1.0, -0.5, -1.0),
                        max: Vec3::new(1.0, 2.0, 1.0),
                        open: vec![Face::PosY],
                    },
                    visible: true,
                },
                GeomObject {
                    name: "glass".into(),
                    shape: Shape::Convex {
                        planes: vec![up, up],
                    },
                    visible: true,
                },
            ],
        }
    }

    fn meta() -> GeometryMeta {
        GeometryMeta {
            producer: crate::meta::producer("foam-geom"),
            input_hash: crate::meta::content_hash(b"sim"),
            sim_schema: "foam.bubbles/1".into(),
            view_hash: crate::meta::content_hash(b"view"),
            stats: [("input".to_string(), 9u64), ("kept".to_string(), 4)]
                .into_iter()
                .collect(),
        }
    }

    #[test]
    fn round_trip_and_same_bytes_twice() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (
            dir.path().join("0042.parquet"),
            dir.path().join("again.parquet"),
        );
        let g = frame();
        write_geometry(&a, &g, &meta()).unwrap();
        write_geometry(&b, &g, &meta()).unwrap();
        let (back, m) = read_geometry(&a).unwrap();
        assert_eq!(back, g);
        assert_eq!(m, meta());
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        // Only the final files are left.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
        // An empty frame too.
        let empty = GeometryFrame {
            clip_offsets: vec![0],
            objects: g.objects.clone(),
            ..Default::default()
        };
        write_geometry(&a, &empty, &meta()).unwrap();
        assert_eq!(read_geometry(&a).unwrap().0, empty);
    }

    /// schemas/foam.geometry.md lists the columns, the clip fields and the `foam` keys the
    /// writer writes, with their types.
    #[test]
    fn the_schema_page_matches_the_writer() {
        let doc = include_str!("../../../schemas/foam.geometry.md");
        let rows: Vec<(String, String)> = doc
            .lines()
            .filter(|l| l.starts_with("| `"))
            .map(|l| {
                let c: Vec<_> = l.split('|').map(str::trim).collect();
                (c[1].to_string(), c[2].to_string())
            })
            .collect();
        let ty = |d: &DataType| match d {
            DataType::List(_) => "list\\<struct\\>".to_string(),
            d => d.to_string().to_lowercase(),
        };
        let mut written: Vec<(String, String)> = schema()
            .fields()
            .iter()
            .map(|f| (format!("`{}`", f.name()), ty(f.data_type())))
            .collect();
        written.extend(
            clip_fields()
                .iter()
                .map(|f| (format!("`{}`", f.name()), ty(f.data_type()))),
        );
        assert_eq!(rows[..written.len()], written[..]);
        // Every key of the `foam` entry is described.
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("keys.parquet");
        let b = encode(&p, &frame(), &meta(), &|_| {}).unwrap();
        let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(b)).unwrap();
        let kv = b.metadata().file_metadata().key_value_metadata().unwrap();
        let json = kv
            .iter()
            .find(|k| k.key == META_KEY)
            .unwrap()
            .value
            .clone()
            .unwrap();
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let keys = &rows[written.len()..];
        for k in v.as_object().unwrap().keys() {
            assert!(
                keys.iter()
                    .any(|(name, _)| name.split(", ").any(|n| n == format!("`{k}`"))),
                "key `{k}` is not in the page"
            );
        }
    }

    #[test]
    fn large_frames_span_row_groups_and_batches() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("big.parquet");
        let mut g = frame();
        let n = ROW_GROUP_ROWS + 3 * READ_BATCH_ROWS / 2;
        g.id = (0..n as u64).collect();
        g.center = (0..n)
            .map(|i| Vec3::new(i as f64, 0.5, -(i as f64)))
            .collect();
        g.radius = vec![0.01; n];
        g.clip = (0..n / 3)
            .map(|i| Clip {
                plane: Plane {
                    point: Vec3::new(i as f64, 0.0, 0.0),
                    normal: Vec3::y(),
                },
                object: 0,
            })
            .collect();
        g.clip_offsets = (0..=n).map(|i| (i / 3).min(n / 3) as u32).collect();
        write_geometry(&p, &g, &meta()).unwrap();
        assert_eq!(read_geometry(&p).unwrap().0, g);
    }

    #[test]
    fn another_major_version_is_refused_with_exit_code_3() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("v2.parquet");
        let bump = |v: &mut serde_json::Value| v["schema"] = "foam.geometry/2".into();
        std::fs::write(&p, encode(&p, &frame(), &meta(), &bump).unwrap()).unwrap();
        let e = read_geometry(&p).unwrap_err();
        assert_eq!(e.exit_code(), 3, "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("foam.geometry/2")
                && msg.contains("foam.geometry/1")
                && msg.contains("v2.parquet"),
            "{msg}"
        );
        // Another family altogether is not a version question.
        let other = |v: &mut serde_json::Value| v["schema"] = "foam.bubbles/1".into();
        std::fs::write(&p, encode(&p, &frame(), &meta(), &other).unwrap()).unwrap();
        let e = read_geometry(&p).unwrap_err();
        assert_eq!(e.exit_code(), 1, "{e}");
        assert!(e.to_string().contains("not a foam.geometry/1 file"), "{e}");
    }

    fn refused(p: &Path, what: &str) {
        match read_geometry(p) {
            Ok(_) => panic!("{what}: read as valid"),
            Err(e) => {
                assert_eq!(e.exit_code(), 1, "{what}: {e}");
                assert!(
                    e.to_string().contains(&p.display().to_string()),
                    "{what}: the error names the file: {e}"
                );
            }
        }
    }

    #[test]
    fn garbage_is_refused_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.parquet");
        refused(dir.path(), "a directory");
        refused(&dir.path().join("missing.parquet"), "a missing file");
        std::fs::write(&p, b"").unwrap();
        refused(&p, "an empty file");
        std::fs::write(&p, b"format = \"foam.view/1\"\n").unwrap();
        refused(&p, "a text file");
        std::fs::write(&p, b"PAR1 and then nothing PAR1").unwrap();
        refused(&p, "a fake Parquet file");
        // Truncated anywhere, and bytes flipped: an error, never a panic.
        let good = dir.path().join("good.parquet");
        write_geometry(&good, &frame(), &meta()).unwrap();
        let bytes = std::fs::read(&good).unwrap();
        for cut in (0..bytes.len()).step_by(7) {
            std::fs::write(&p, &bytes[..cut]).unwrap();
            refused(&p, &format!("truncated at {cut}"));
        }
        // Any flipped bit: refused, or (only past the checksummed data, in parts of the
        // footer the reader does not use: statistics, the embedded Arrow schema) read back
        // unchanged; never different data. (parquet-rs panics on some damaged footers: the
        // reader turns that into an error, and the panic is not printed.)
        let data_bytes = {
            let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(bytes.clone()))
                .unwrap();
            let kv = b.metadata().file_metadata().key_value_metadata().unwrap();
            let json = kv
                .iter()
                .find(|k| k.key == META_KEY)
                .unwrap()
                .value
                .clone()
                .unwrap();
            serde_json::from_str::<serde_json::Value>(&json).unwrap()["data_bytes"]
                .as_u64()
                .unwrap() as usize
        };
        assert!(
            data_bytes > 100 && data_bytes < bytes.len(),
            "{data_bytes} of {} bytes are data",
            bytes.len()
        );
        let mut rng = foam_core::Rng::seed_from_u64(3);
        for k in 0..bytes.len() {
            let mut b = bytes.clone();
            b[k] ^= 1 << rng.below(8);
            std::fs::write(&p, &b).unwrap();
            if let Ok(back) = read_geometry(&p) {
                assert_eq!(
                    back,
                    (frame(), meta()),
                    "flip at byte {k} read as other data"
                );
                assert!(
                    k >= data_bytes,
                    "a flip in the data at byte {k} went unnoticed"
                );
            }
        }
        // A Parquet file that is not ours: no `foam` entry, or other columns.
        let batch = RecordBatch::try_new(
            Arc::new(Schema::new(vec![Field::new("id", DataType::UInt64, false)])),
            vec![Arc::new(UInt64Array::from(vec![1u64, 2]))],
        )
        .unwrap();
        let mut w =
            ArrowWriter::try_new(std::fs::File::create(&p).unwrap(), batch.schema(), None).unwrap();
        w.write(&batch).unwrap();
        w.close().unwrap();
        refused(&p, "no foam entry");
        let entry = serde_json::to_string(&serde_json::json!({
            "schema": SCHEMA, "producer": "x", "frame": 0, "time_s": 0.0, "rows": 2, "clips": 0, "objects": [],
            "provenance": {"input_hash": "", "sim_schema": "", "view_hash": ""}, "data_bytes": 4
        }))
        .unwrap();
        let mut w =
            ArrowWriter::try_new(std::fs::File::create(&p).unwrap(), batch.schema(), None).unwrap();
        w.write(&batch).unwrap();
        w.append_key_value_metadata(KeyValue::new(META_KEY.into(), entry));
        w.close().unwrap();
        refused(&p, "other columns");
    }

    #[test]
    fn entries_that_disagree_with_the_table_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("lies.parquet");
        let g = frame();
        let rewrite = |edit: &dyn Fn(&mut serde_json::Value)| {
            std::fs::write(&p, encode(&p, &g, &meta(), edit).unwrap()).unwrap()
        };
        rewrite(&|v| v["rows"] = 5.into());
        refused(&p, "more rows claimed");
        rewrite(&|v| v["rows"] = (MAX_ROWS + 1).into());
        refused(&p, "absurd row count");
        rewrite(&|v| v["clips"] = 2.into());
        refused(&p, "fewer clips claimed");
        rewrite(&|v| v["objects"].as_array_mut().unwrap().truncate(2));
        refused(&p, "a clip naming a missing object");
        rewrite(&|v| v["time_s"] = "soon".into());
        refused(&p, "a malformed entry");
        rewrite(&|v| v["data_bytes"] = 5.into());
        refused(&p, "a checksum over other bytes");
        rewrite(&|v| v["data_bytes"] = u64::MAX.into());
        refused(&p, "a checksum over more bytes than the file has");
        rewrite(&|v| {
            v.as_object_mut()
                .unwrap()
                .insert("added_in_1_1".into(), 1.into());
        });
        assert_eq!(
            read_geometry(&p).unwrap().0,
            g,
            "unknown keys are a compatible addition"
        );
    }

    #[test]
    fn inconsistent_frames_are_not_written() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("x.parquet");
        let mut g = frame();
        g.clip_offsets[2] = 9;
        assert!(write_geometry(&p, &g, &meta()).is_err());
        let mut g = frame();
        g.center[1].y = f64::NAN;
        let e = write_geometry(&p, &g, &meta()).unwrap_err();
        assert!(
            e.to_string().contains("bubble 3 has a non-finite centre"),
            "{e}"
        );
        let mut g = frame();
        g.clip[1].plane.normal *= 2.0;
        assert!(write_geometry(&p, &g, &meta()).is_err());
        assert!(!p.exists());
    }
}
