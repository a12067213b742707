//! The `foam` entry ([`BubblesMeta`]): schema id, provenance and the frame index, as JSON
//! in the Parquet key-value metadata and in an MCAP metadata record.

use super::columns::{schema_of, BubbleColumn, SCHEMA};
use crate::error::FormatError;
use crate::version::{check_schema, Version};
use foam_core::BubbleFrame;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Frames a reader accepts in one file, and rows in one frame: a header claiming more is
/// refused before anything is allocated.
pub const MAX_FRAMES: usize = 10_000_000;
pub const MAX_ROWS_PER_FRAME: u64 = 100_000_000;

/// One frame's place in the file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameInfo {
    pub frame: u32,
    pub time_s: f64,
    pub rows: u64,
}

impl FrameInfo {
    /// The index entry of a frame.
    pub fn of(f: &BubbleFrame) -> FrameInfo {
        FrameInfo {
            frame: f.frame,
            time_s: f.time_s,
            rows: f.len() as u64,
        }
    }
}

/// The `foam` entry: schema version and provenance.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BubblesMeta {
    pub schema: String,
    pub producer: String,
    /// Content hash of the scene text (and of any file sources, in source order).
    pub input_hash: String,
    /// Integrator steps taken over the whole run.
    pub substeps: u64,
    /// False for a `.partial` file of a run that stopped early.
    pub complete: bool,
    /// Why the run stopped early, for partial files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The scene file's name as given, and its whole text: the next stage needs nothing else.
    pub scene_file: String,
    pub scene: String,
    pub frames: Vec<FrameInfo>,
    /// Run counters (solver iterations, neighbour rebuilds, ...), informational.
    #[serde(default)]
    pub stats: serde_json::Value,
}

impl BubblesMeta {
    /// Parses the `foam` entry; returns it with the file's schema version.
    pub(super) fn from_json(
        path: &Path,
        json: &str,
    ) -> Result<(BubblesMeta, Version), FormatError> {
        let v: serde_json::Value = serde_json::from_str(json).map_err(|e| {
            FormatError::invalid(path, format!("the `foam` metadata is not valid JSON ({e})"))
        })?;
        let schema = v.get("schema").and_then(|s| s.as_str()).unwrap_or("");
        let version = check_schema(path, schema, SCHEMA)?;
        let meta: BubblesMeta = serde_json::from_value(v).map_err(|e| {
            FormatError::invalid(
                path,
                format!("the `foam` metadata does not match {SCHEMA} ({e})"),
            )
        })?;
        if meta.frames.len() > MAX_FRAMES || meta.frames.iter().any(|f| f.rows > MAX_ROWS_PER_FRAME)
        {
            return Err(FormatError::invalid(
                path,
                "the `foam` metadata claims more frames or rows than a reader accepts",
            ));
        }
        Ok((meta, version))
    }
}

/// Refuses a `foam` entry whose schema id is older than the columns a writer wrote need
/// (readers of that version would ignore them): same family and major version, lower minor.
pub(super) fn check_entry_schema(
    path: &Path,
    meta: &BubblesMeta,
    optional: &[&BubbleColumn],
) -> Result<(), FormatError> {
    let need = schema_of(optional);
    let (family, ours) = crate::version::parse(&need).expect("well-formed");
    match crate::version::parse(&meta.schema) {
        Some((f, v)) if f == family && v.major == ours.major && v.minor < ours.minor => {
            Err(FormatError::invalid(
                path,
                format!(
                    "the `foam` entry names \"{}\", but the file has columns of \"{need}\" ({}): it must name \"{need}\"",
                    meta.schema,
                    optional.iter().map(|c| c.name).collect::<Vec<_>>().join(", ")
                ),
            ))
        }
        _ => Ok(()),
    }
}
