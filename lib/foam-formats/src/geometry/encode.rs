//! A geometry frame as a Parquet file's bytes: the table, the `foam` entry and the
//! checksum under its own key.

use super::check::{check_frame, check_neighbours};
use super::checksum::checksum;
use super::{
    written_schema, Entry, FarFieldEntry, GeometryMeta, ObjectEntry, Provenance, CHECKSUM_KEY,
    FILM_THICKNESS_NM, FRAME_COLUMNS, LIQUID_FRACTION, META_KEY, NEIGHBOURS, ROW_GROUP_ROWS,
    SCHEMA,
};
use crate::error::FormatError;
use crate::table::{self, Column, ColumnType, OptionalColumns};
use arrow_array::builder::OffsetBufferBuilder;
use arrow_array::{
    ArrayRef, Float64Array, ListArray, RecordBatch, StructArray, UInt32Array, UInt64Array,
};
use arrow_schema::SchemaRef;
use foam_core::{GeometryFrame, Plane};
use parquet::arrow::ArrowWriter;
use parquet::file::metadata::KeyValue;
use std::path::Path;
use std::sync::Arc;

fn f64s(it: impl Iterator<Item = f64>) -> ArrayRef {
    Arc::new(Float64Array::from_iter_values(it))
}

/// The `clip` column: a list of the planes of each row.
fn clips(g: &GeometryFrame, fields: &'static [Column]) -> ArrayRef {
    let planes = |k: fn(&Plane) -> f64| f64s(g.clip.iter().map(|c| k(&c.plane)));
    let item = |name: &str| -> ArrayRef {
        match name {
            "px" => planes(|p| p.point.x),
            "py" => planes(|p| p.point.y),
            "pz" => planes(|p| p.point.z),
            "nx" => planes(|p| p.normal.x),
            "ny" => planes(|p| p.normal.y),
            "nz" => planes(|p| p.normal.z),
            "object" => Arc::new(UInt32Array::from_iter_values(
                g.clip.iter().map(|c| c.object),
            )),
            _ => unreachable!("`{name}` is not a clip field of {SCHEMA}"),
        }
    };
    let values = StructArray::new(
        table::struct_fields(fields),
        fields.iter().map(|f| item(f.name)).collect(),
        None,
    );
    // check_frame bounds the offsets by MAX_CLIPS = i32::MAX.
    let mut offsets = OffsetBufferBuilder::<i32>::new(g.len());
    for w in g.clip_offsets.windows(2) {
        offsets.push_length((w[1] - w[0]) as usize);
    }
    Arc::new(ListArray::new(
        table::list_item(fields),
        offsets.finish(),
        Arc::new(values),
        None,
    ))
}

/// A required column of `g`.
fn required(g: &GeometryFrame, c: &'static Column) -> ArrayRef {
    match (c.name, c.ty) {
        ("id", _) => Arc::new(UInt64Array::from(g.id.clone())),
        ("x", _) => f64s(g.center.iter().map(|c| c.x)),
        ("y", _) => f64s(g.center.iter().map(|c| c.y)),
        ("z", _) => f64s(g.center.iter().map(|c| c.z)),
        ("radius", _) => Arc::new(Float64Array::from(g.radius.clone())),
        ("clip", ColumnType::List(fields)) => clips(g, fields),
        (name, _) => unreachable!("`{name}` is not a required column of {SCHEMA}"),
    }
}

/// The optional columns to write: `extra` and those the frame holds as fields.
fn with_frame_columns(
    g: &GeometryFrame,
    extra: &OptionalColumns,
) -> Result<OptionalColumns, String> {
    if let Some(name) = extra.names().find(|n| FRAME_COLUMNS.contains(n)) {
        return Err(format!(
            "`{name}` is given by the frame's own field, not as an extra column"
        ));
    }
    let mut all = extra.clone();
    if let Some(t) = &g.film_thickness_nm {
        all.insert(FILM_THICKNESS_NM, t.clone());
    }
    if let Some(e) = &g.liquid_fraction {
        all.insert(LIQUID_FRACTION, e.clone());
    }
    Ok(all)
}

fn batch(
    schema: &SchemaRef,
    declared: &'static [Column],
    g: &GeometryFrame,
    extra: &OptionalColumns,
) -> RecordBatch {
    let columns: Vec<ArrayRef> = declared
        .iter()
        .filter_map(|c| {
            if c.is_optional() {
                extra.array(c.name)
            } else {
                Some(required(g, c))
            }
        })
        .collect();
    RecordBatch::try_new(schema.clone(), columns).expect("columns match the schema by construction")
}

fn inconsistent(path: &Path, e: String) -> FormatError {
    FormatError::invalid(
        path,
        format!("cannot write an inconsistent geometry frame: {e}"),
    )
}

/// The file's bytes; `edit` may change the `foam` entry before its checksum is taken (for
/// tests that need a file written by a writer whose entry lies).
pub(super) fn encode(
    path: &Path,
    declared: &'static [Column],
    geom: &GeometryFrame,
    meta: &GeometryMeta,
    extra: &OptionalColumns,
    edit: &dyn Fn(&mut serde_json::Value),
) -> Result<Vec<u8>, FormatError> {
    check_frame(geom).map_err(|e| inconsistent(path, e))?;
    if let Some(l) = extra.get_lists(NEIGHBOURS) {
        check_neighbours(geom, l).map_err(|e| inconsistent(path, e))?;
    }
    encode_unchecked(path, declared, geom, meta, extra, edit)
}

/// [`encode`] without the check of the frame's values: for tests that need a file from a
/// writer that let bad values through, which the reader must refuse. The frame must still
/// be consistent (clip offsets, one value per row).
pub(super) fn encode_unchecked(
    path: &Path,
    declared: &'static [Column],
    geom: &GeometryFrame,
    meta: &GeometryMeta,
    extra: &OptionalColumns,
    edit: &dyn Fn(&mut serde_json::Value),
) -> Result<Vec<u8>, FormatError> {
    let inconsistent = |e: String| inconsistent(path, e);
    let extra = &with_frame_columns(geom, extra).map_err(inconsistent)?;
    let optional = extra.check(declared, geom.len()).map_err(inconsistent)?;
    let pq = |e: parquet::errors::ParquetError| {
        FormatError::invalid(path, format!("Parquet write failed ({e})"))
    };
    let schema = table::arrow_schema(declared, &optional);
    let props = table::writer_properties(
        format!("{} (parquet-rs)", crate::meta::producer("foam-formats")),
        ROW_GROUP_ROWS,
    );
    let mut w = ArrowWriter::try_new(Vec::new(), schema.clone(), Some(props)).map_err(pq)?;
    if !geom.is_empty() {
        w.write(&batch(&schema, declared, geom, extra))
            .map_err(pq)?;
    }
    w.flush().map_err(pq)?;
    w.sync()
        .map_err(|e| FormatError::io("cannot encode", path, e))?;
    let data = &w.inner()[..w.bytes_written()];
    let entry = Entry {
        schema: written_schema(&optional, geom.far_field.is_some()),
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
        far_field: geom.far_field.as_ref().map(FarFieldEntry::new),
        data_bytes: data.len() as u64,
    };
    let mut json = serde_json::to_value(&entry).map_err(|e| {
        FormatError::invalid(path, format!("cannot encode the `foam` metadata ({e})"))
    })?;
    edit(&mut json);
    let text = json.to_string();
    let sum = checksum(data, &text);
    w.append_key_value_metadata(KeyValue::new(META_KEY.to_string(), text));
    w.append_key_value_metadata(KeyValue::new(CHECKSUM_KEY.to_string(), sum));
    w.into_inner().map_err(pq)
}
