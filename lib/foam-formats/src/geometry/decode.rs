//! Reading a geometry file, in the order that keeps a damaged one from being trusted:
//! the footer (under the panic guard), the `foam` entry and its version, the checksum over
//! data and entry, the columns by name and type, the row counts, and only then the
//! decoding of the columns this build knows (under the guard again), with null checks on
//! each, and the frame's own check.

use super::check::{check_frame, check_neighbours};
use super::checksum;
use super::{
    Entry, FarFieldEntry, GeometryMeta, CHECKSUM_KEY, FILM_THICKNESS_NM, LIQUID_FRACTION,
    MAX_CLIPS, MAX_ROWS, META_KEY, NEIGHBOURS, READ_BATCH_ROWS, SCHEMA,
};
use crate::error::FormatError;
use crate::table::{self, column, Column, OptionalColumns};
use crate::version::{check_schema, Version};
use arrow_array::{
    Array, Float64Array, ListArray, RecordBatch, StructArray, UInt32Array, UInt64Array,
};
use foam_core::{Clip, GeomObject, GeometryFrame, Plane, Vec3};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use serde::Deserialize;
use std::path::Path;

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

fn parse_entry(path: &Path, json: &str) -> Result<(Entry, Version), FormatError> {
    let mut v: serde_json::Value = serde_json::from_str(json).map_err(|e| {
        FormatError::invalid(
            path,
            format!("the `{META_KEY}` metadata is not valid JSON ({e})"),
        )
    })?;
    let schema = v.get("schema").and_then(|s| s.as_str()).unwrap_or("");
    let version = check_schema(path, schema, SCHEMA)?;
    // The far field on its own (taken out, so it is decoded once), so that a malformed one
    // (a missing column, a value of another type, a non-finite number, which JSON writes
    // as null) is named as such.
    let far_field = match v.as_object_mut().and_then(|o| o.remove("far_field")) {
        Some(f) => Some(FarFieldEntry::deserialize(f).map_err(|e| {
            FormatError::invalid(
                path,
                format!("the `{META_KEY}` entry's `far_field` does not match {SCHEMA} ({e})"),
            )
        })?),
        None => None,
    };
    let mut entry: Entry = serde_json::from_value(v).map_err(|e| {
        FormatError::invalid(
            path,
            format!("the `{META_KEY}` metadata does not match {SCHEMA} ({e})"),
        )
    })?;
    entry.far_field = far_field;
    Ok((entry, version))
}

pub(super) fn read(
    path: &Path,
    declared: &'static [Column],
) -> Result<(GeometryFrame, GeometryMeta, OptionalColumns), FormatError> {
    let bad = |what: String| FormatError::invalid(path, what);
    if path.is_dir() {
        return Err(bad(format!(
            "is a directory, expected a {SCHEMA} Parquet file"
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| FormatError::io("cannot read", path, e))?;
    if bytes.is_empty() {
        return Err(bad(format!("empty file, expected {SCHEMA} (Parquet)")));
    }
    if !bytes.starts_with(b"PAR1") {
        return Err(bad(format!("not a Parquet file, expected {SCHEMA}")));
    }
    if bytes.len() < 12 || !bytes.ends_with(b"PAR1") {
        return Err(bad("Parquet file without its footer: truncated?".into()));
    }
    let bytes = bytes::Bytes::from(bytes);
    let builder = guarded(path, "not a readable Parquet file", || {
        ParquetRecordBatchReaderBuilder::try_new(bytes.clone()).map_err(|e| e.to_string())
    })?;
    let md = builder.metadata().clone();
    let json = table::key_value(&md, META_KEY).ok_or_else(|| {
        bad(format!(
            "Parquet file without the `{META_KEY}` metadata entry: not a {SCHEMA} file"
        ))
    })?;
    let (entry, version) = parse_entry(path, json)?;
    let data = usize::try_from(entry.data_bytes)
        .ok()
        .and_then(|n| bytes.get(..n))
        .filter(|d| d.len() + 8 <= bytes.len());
    if !checksum::matches(
        version.minor,
        data,
        json,
        table::key_value(&md, CHECKSUM_KEY),
    ) {
        return Err(bad(
            "the file does not match its checksum: it is damaged or was altered".into(),
        ));
    }
    let columns = table::match_columns(builder.schema(), declared, version.minor).map_err(bad)?;
    if entry.clips > MAX_CLIPS {
        return Err(bad(format!(
            "the `{META_KEY}` entry claims {} clips, more than a reader accepts",
            entry.clips
        )));
    }
    table::check_total_rows(&md, entry.rows, MAX_ROWS)
        .map_err(|e| bad(format!("the `{META_KEY}` entry and the footer: {e}")))?;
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
        film_thickness_nm: None,
        liquid_fraction: None,
        far_field: entry
            .far_field
            .map(|f| f.into_far_field())
            .transpose()
            .map_err(|e| bad(format!("the `{META_KEY}` entry: {e}")))?,
    };
    g.clip_offsets.push(0);
    let mut extra = columns.empty_optional();
    let clips = entry.clips;
    guarded(path, "cannot decode", || {
        let reader = builder
            .with_projection(columns.mask(&md))
            .with_batch_size(READ_BATCH_ROWS)
            .build()
            .map_err(|e| e.to_string())?;
        for batch in reader {
            let batch = batch.map_err(|e| e.to_string())?;
            let at = g.id.len();
            append(&mut g, &batch, clips).map_err(|e| format!("row {at}: {e}"))?;
            table::append_optional(&mut extra, |n| batch.column_by_name(n).cloned())
                .map_err(|e| format!("row {at}: {e}"))?;
        }
        Ok(())
    })?;
    if g.id.len() != rows || g.clip.len() as u64 != entry.clips {
        return Err(bad(format!(
            "decoded {} rows and {} clips, the `{META_KEY}` entry says {} and {}",
            g.id.len(),
            g.clip.len(),
            entry.rows,
            entry.clips
        )));
    }
    // The columns the frame holds leave the extra ones; check_frame checks their values.
    g.film_thickness_nm = extra.take::<f32>(FILM_THICKNESS_NM);
    g.liquid_fraction = extra.take::<f32>(LIQUID_FRACTION);
    check_frame(&g).map_err(|e| bad(format!("malformed geometry: {e}")))?;
    if let Some(l) = extra.get_lists(NEIGHBOURS) {
        check_neighbours(&g, l).map_err(|e| bad(format!("malformed cell network: {e}")))?;
    }
    let meta = GeometryMeta {
        producer: entry.producer,
        input_hash: entry.provenance.input_hash,
        sim_schema: entry.provenance.sim_schema,
        view_hash: entry.provenance.view_hash,
        stats: entry.stats,
    };
    Ok((g, meta, extra))
}

/// Appends a decoded batch's rows and clips; every column and clip field read is checked
/// for nulls.
fn append(g: &mut GeometryFrame, b: &RecordBatch, max_clips: u64) -> Result<(), String> {
    let f64c = |n: &str| column::<Float64Array>(b.column_by_name(n), n);
    let (x, y, z, r) = (f64c("x")?, f64c("y")?, f64c("z")?, f64c("radius")?);
    let id = column::<UInt64Array>(b.column_by_name("id"), "id")?;
    let list = column::<ListArray>(b.column_by_name("clip"), "clip")?;
    let items = list
        .values()
        .as_any()
        .downcast_ref::<StructArray>()
        .ok_or("`clip` items are not structs")?;
    if items.null_count() > 0 {
        return Err("`clip` has null items".into());
    }
    let field = |n: &str| items.column_by_name(n);
    let pf = |n: &str| column::<Float64Array>(field(n), &format!("clip.{n}"));
    let (px, py, pz, nx, ny, nz) = (
        pf("px")?,
        pf("py")?,
        pf("pz")?,
        pf("nx")?,
        pf("ny")?,
        pf("nz")?,
    );
    let obj = column::<UInt32Array>(field("object"), "clip.object")?;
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
