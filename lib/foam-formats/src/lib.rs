//! The versioned files between the stages. The only crate that knows arrow, parquet and
//! mcap. See `schemas/` for the schemas in readable form and the versioning policy.
//!
//! - [`bubbles`]: `foam.bubbles/1`, the simulation's frames, as Parquet and as MCAP.
//! - [`geometry`]: `foam.geometry/1`, one frame of flattened, culled render geometry.
//! - [`atomic`]: temp file → sync → rename, so no final-named file is ever partial.
//! - [`version`]: schema ids (`foam.bubbles/1`, `foam.geometry/1.1`) and the versioning
//!   policy: unknown columns and fields are ignored, a newer minor version reads with a
//!   warning, another major version is refused (exit code 3).
//! - [`table`]: columns declared once (name, type, optional since which minor version)
//!   and the Parquet helpers both formats read and write them with.

pub mod atomic;
pub mod bubbles;
mod error;
pub mod geometry;
mod guard;
pub mod meta;
mod pages;
pub mod table;
pub mod version;

pub use atomic::AtomicFile;
pub use error::{chain, FormatError};
pub use table::{Column, ColumnType, OptionalColumns, Values};
pub use version::{check_schema, Version};
