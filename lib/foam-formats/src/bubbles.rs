//! `foam.bubbles/1`: every frame of a simulation, as one logical table in two encodings.
//!
//! - Parquet ([`ParquetFrameWriter`]): one row group per non-empty frame, zstd, a `foam`
//!   key-value entry holding [`BubblesMeta`] as JSON.
//! - MCAP ([`McapFrameWriter`]): per frame a `foam.BubbleFrame` protobuf message on
//!   `/bubbles` and a `foxglove.SceneUpdate` of spheres on `/foam/scene`, log time =
//!   simulation time; the same JSON as a `foam` metadata record.
//!
//! [`BubblesWriter`] writes a run's frames to either or both; [`BubblesReader`] reads
//! either, one frame at a time, touching only that frame's row group or chunk. The
//! columns are declared once, in [`COLUMNS`], with where a frame keeps each one. From 1.1
//! a file may carry the film columns ([`FILM_COLUMNS`]), held by [`BubbleFrame::films`]; a
//! file without them (every 1.0 file) reads with `films: None`.
//! `schemas/foam.bubbles.md` is the readable schema.
//!
//! This module only gathers its parts, none of which imports it:
//! - `columns`: the column table and the schema ids written;
//! - `frame`: a frame as a file's columns and back, and what a frame is;
//! - `entry`: the `foam` entry and the frame index;
//! - `parquet_io`, `mcap_io` (with [`frame_msg`] and [`proto`]): the two encodings;
//! - `reader`, `writer`: either encoding, or both;
//! - `seed`: the bubbles of a `file` source.
//!
//! [`BubbleFrame::films`]: foam_core::BubbleFrame::films

mod columns;
mod entry;
mod frame;
pub mod frame_msg;
mod mcap_io;
mod parquet_io;
pub mod proto;
mod reader;
mod seed;
#[cfg(test)]
mod tests;
mod writer;

pub use columns::{
    film_columns, frame_columns, written_schema, BubbleColumn, Field, Group, Held, PerFrame,
    COLUMNS, FILM_COLUMNS, FILM_THICKNESS_NM, LIQUID_FRACTION, PARENT_A, PARENT_B, SCHEMA,
};
pub use entry::{BubblesMeta, FrameInfo, MAX_FRAMES, MAX_ROWS_PER_FRAME};
pub use mcap_io::McapFrameWriter;
pub use parquet_io::ParquetFrameWriter;
pub use reader::{resolve_sim_path, sniff, BubblesReader, Encoding};
pub use seed::{read_seed_table, SeedTable};
pub use writer::BubblesWriter;
