//! Bubbles for a `file` source: any Parquet table with columns `x, y, z, radius` (and
//! optionally `frame`, `vx, vy, vz`), such as a frame of an earlier run or a packing made
//! elsewhere. Numeric columns may be any float or integer type.

use crate::error::FormatError;
use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, Float64Type, Int32Type, Int64Type, UInt32Type, UInt64Type};
use arrow_array::{Array, RecordBatch};
use arrow_schema::DataType;
use foam_core::Vec3;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use std::path::Path;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SeedTable {
    pub pos: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub vel: Vec<Vec3>,
    /// The frame taken, when the table has a `frame` column.
    pub frame: Option<u64>,
}

/// Rows a seed table may hold.
pub const MAX_SEED_ROWS: i64 = 50_000_000;

fn is_number(t: &DataType) -> bool {
    matches!(
        t,
        DataType::Float64
            | DataType::Float32
            | DataType::Int64
            | DataType::Int32
            | DataType::UInt64
            | DataType::UInt32
    )
}

fn numbers(b: &RecordBatch, name: &str) -> Result<Option<Vec<f64>>, String> {
    let Some(c) = b.column_by_name(name) else {
        return Ok(None);
    };
    if c.null_count() > 0 {
        return Err(format!("column `{name}` has null values"));
    }
    let v: Vec<f64> = match c.data_type() {
        DataType::Float64 => c
            .as_primitive::<Float64Type>()
            .values()
            .iter()
            .copied()
            .collect(),
        DataType::Float32 => c
            .as_primitive::<Float32Type>()
            .values()
            .iter()
            .map(|&x| x as f64)
            .collect(),
        DataType::Int64 => c
            .as_primitive::<Int64Type>()
            .values()
            .iter()
            .map(|&x| x as f64)
            .collect(),
        DataType::Int32 => c
            .as_primitive::<Int32Type>()
            .values()
            .iter()
            .map(|&x| x as f64)
            .collect(),
        DataType::UInt64 => c
            .as_primitive::<UInt64Type>()
            .values()
            .iter()
            .map(|&x| x as f64)
            .collect(),
        DataType::UInt32 => c
            .as_primitive::<UInt32Type>()
            .values()
            .iter()
            .map(|&x| x as f64)
            .collect(),
        t => return Err(format!("column `{name}` is {t}, expected a number type")),
    };
    Ok(Some(v))
}

/// Reads a seed table. With a `frame` column, takes the rows of `frame` (default: the
/// largest frame present); without one, `frame` must be `None`.
///
/// A damaged file is an error naming it, never a panic (parquet-rs panics on some damaged
/// footers and pages: the decoding runs under `guard::catch`).
pub fn read_seed_table(path: &Path, frame: Option<u64>) -> Result<SeedTable, FormatError> {
    if path.is_dir() {
        return Err(FormatError::invalid(
            path,
            "is a directory, expected a Parquet table of bubbles",
        ));
    }
    crate::guard::catch(path, "not a readable Parquet table", || {
        read_seed_unguarded(path, frame)
    })
}

fn read_seed_unguarded(path: &Path, frame: Option<u64>) -> Result<SeedTable, FormatError> {
    let bad = |what: String| FormatError::invalid(path, what);
    let file = std::fs::File::open(path)
        .map_err(|e| FormatError::io("cannot open the source file", path, e))?;
    let b = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| bad(format!("not a readable Parquet file ({e})")))?;
    if b.metadata().file_metadata().num_rows() > MAX_SEED_ROWS {
        return Err(bad(format!("holds more than {MAX_SEED_ROWS} rows")));
    }
    let names: Vec<String> = b
        .schema()
        .fields()
        .iter()
        .map(|f| f.name().clone())
        .collect();
    for need in ["x", "y", "z", "radius"] {
        if !names.iter().any(|n| n == need) {
            return Err(bad(format!(
                "has no `{need}` column (columns: {}); a source table needs x, y, z, radius",
                names.join(", ")
            )));
        }
    }
    let has_frame = names.iter().any(|n| n == "frame");
    if frame.is_some() && !has_frame {
        return Err(bad(
            "the scene asks for a `frame` but the table has no `frame` column".into(),
        ));
    }
    // Only the columns used are decoded, and only after their types and page headers
    // are checked (a damaged page header must not make the decoder reserve gigabytes).
    const USED: [&str; 8] = ["x", "y", "z", "radius", "frame", "vx", "vy", "vz"];
    for f in b.schema().fields() {
        if USED.contains(&f.name().as_str()) && !is_number(f.data_type()) {
            return Err(bad(format!(
                "column `{}` is {}, expected a number type",
                f.name(),
                f.data_type()
            )));
        }
    }
    let md = b.metadata().clone();
    let descr = md.file_metadata().schema_descr();
    let leaves: Vec<usize> = (0..descr.num_columns())
        .filter(|&i| {
            let p = descr.column(i).path().parts().to_vec();
            p.len() == 1 && USED.contains(&p[0].as_str())
        })
        .collect();
    let check = std::fs::File::open(path)
        .map_err(|e| FormatError::io("cannot open the source file", path, e))?;
    crate::pages::check_pages(&check, &md, 0..md.num_row_groups(), Some(&leaves))
        .map_err(|e| bad(format!("damaged Parquet table: {e}")))?;
    let mask = parquet::arrow::ProjectionMask::leaves(descr, leaves);
    let reader = b
        .with_projection(mask)
        .build()
        .map_err(|e| bad(e.to_string()))?;
    let mut rows: Vec<(u64, Vec3, f64, Vec3)> = vec![];
    for batch in reader {
        let batch = batch.map_err(|e| bad(format!("cannot decode ({e})")))?;
        let get = |n: &str| numbers(&batch, n).map_err(&bad);
        let (x, y, z, r) = (
            get("x")?.unwrap_or_default(),
            get("y")?.unwrap_or_default(),
            get("z")?.unwrap_or_default(),
            get("radius")?.unwrap_or_default(),
        );
        let fr = get("frame")?;
        let (vx, vy, vz) = (get("vx")?, get("vy")?, get("vz")?);
        for i in 0..batch.num_rows() {
            let v = match (&vx, &vy, &vz) {
                (Some(a), Some(b), Some(c)) => Vec3::new(a[i], b[i], c[i]),
                _ => Vec3::zeros(),
            };
            let f = fr.as_ref().map(|f| f[i] as u64).unwrap_or(0);
            rows.push((f, Vec3::new(x[i], y[i], z[i]), r[i], v));
        }
    }
    let chosen = if has_frame {
        let want = match frame {
            Some(f) => f,
            None => rows.iter().map(|r| r.0).max().unwrap_or(0),
        };
        if !rows.iter().any(|r| r.0 == want) {
            return Err(bad(format!("has no rows for frame {want}")));
        }
        Some(want)
    } else {
        None
    };
    let mut t = SeedTable {
        frame: chosen,
        ..Default::default()
    };
    for (f, p, r, v) in rows {
        if chosen.is_none_or(|c| c == f) {
            t.pos.push(p);
            t.radius.push(r);
            t.vel.push(v);
        }
    }
    Ok(t)
}
