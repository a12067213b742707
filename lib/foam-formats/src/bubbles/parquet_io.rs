//! The Parquet encoding of `foam.bubbles/1`.

use super::columns::{check_together, BubbleColumn, COLUMNS};
use super::entry::{check_entry_schema, BubblesMeta, FrameInfo, MAX_ROWS_PER_FRAME};
use super::frame::{assemble, frame_values, optional_columns};
use crate::atomic::AtomicFile;
use crate::error::{chain, FormatError};
use crate::table::{self, FileColumns, OptionalColumns, Values};
use arrow_array::{ArrayRef, RecordBatch};
use arrow_schema::SchemaRef;
use foam_core::BubbleFrame;
use parquet::arrow::arrow_reader::{ArrowReaderMetadata, ParquetRecordBatchReaderBuilder};
use parquet::arrow::ArrowWriter;
use parquet::file::metadata::KeyValue;
use parquet::file::reader::{ChunkReader, Length};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// The Arrow schema of a file with the required columns only.
#[cfg(test)]
pub fn schema() -> SchemaRef {
    table::arrow_schema(COLUMNS, &[])
}

fn batch(schema: &SchemaRef, columns: Vec<Option<Values>>) -> RecordBatch {
    let arrays: Vec<ArrayRef> = columns.iter().flatten().map(Values::to_array).collect();
    RecordBatch::try_new(schema.clone(), arrays).expect("columns match the schema by construction")
}

/// Streams frames into a Parquet file under a temporary name; [`finish`](Self::finish)
/// puts it in place.
pub struct ParquetFrameWriter {
    path: PathBuf,
    writer: ArrowWriter<AtomicFile>,
    declared: &'static [BubbleColumn],
    optional: Vec<&'static BubbleColumn>,
    schema: SchemaRef,
    /// Whether frames' film thicknesses are checked (finite, >= 0) before they are written;
    /// off only in tests that need a file the reader must refuse.
    pub(super) check_values: bool,
}

fn pq_err(path: &Path, e: parquet::errors::ParquetError) -> FormatError {
    FormatError::invalid(path, format!("Parquet write failed ({})", chain(&e)))
}

impl ParquetFrameWriter {
    /// A file with the required columns.
    pub fn create(path: &Path) -> Result<Self, FormatError> {
        Self::create_with_optional(path, &[])
    }

    /// A file with the required columns and the optional columns named in `optional`
    /// (declared in [`COLUMNS`]); every frame must then give their values
    /// ([`write_frame_with_optional`](Self::write_frame_with_optional)). The film columns
    /// ([`super::FILM_COLUMNS`], all three or none) come from each frame's
    /// [`BubbleFrame::films`], which must then be `Some`, one value per row; a file created
    /// without them refuses a frame with films.
    pub fn create_with_optional(path: &Path, optional: &[&str]) -> Result<Self, FormatError> {
        Self::create_as(path, COLUMNS, optional)
    }

    pub(crate) fn create_as(
        path: &Path,
        declared: &'static [BubbleColumn],
        optional: &[&str],
    ) -> Result<Self, FormatError> {
        let optional = optional_columns(path, declared, optional)?;
        let schema = table::arrow_schema(declared, &optional);
        let file = AtomicFile::create(path)?;
        let props = table::writer_properties(crate::meta::producer("foam-formats"), usize::MAX);
        let writer =
            ArrowWriter::try_new(file, schema.clone(), Some(props)).map_err(|e| pq_err(path, e))?;
        Ok(ParquetFrameWriter {
            path: path.to_path_buf(),
            writer,
            declared,
            optional,
            schema,
            check_values: true,
        })
    }

    /// Appends one frame as its own row group (nothing for an empty frame).
    pub fn write_frame(&mut self, f: &BubbleFrame) -> Result<(), FormatError> {
        self.write_frame_with_optional(f, &OptionalColumns::new())
    }

    /// Appends one frame with the values of the file's optional columns.
    pub fn write_frame_with_optional(
        &mut self,
        f: &BubbleFrame,
        extra: &OptionalColumns,
    ) -> Result<(), FormatError> {
        let columns = frame_values(self.declared, &self.optional, f, extra, self.check_values)
            .map_err(|e| FormatError::invalid(&self.path, e))?;
        if f.is_empty() {
            return Ok(());
        }
        self.writer
            .write(&batch(&self.schema, columns))
            .map_err(|e| pq_err(&self.path, e))?;
        self.writer.flush().map_err(|e| pq_err(&self.path, e))
    }

    /// Writes the metadata and footer and renames the file into place — at `dest`, which
    /// is the final path for a complete run or a `.partial` name for one that stopped.
    /// `meta.schema` may not be older than the file's columns need
    /// ([`written_schema`](super::written_schema)).
    pub fn finish(mut self, meta: &BubblesMeta, dest: &Path) -> Result<(), FormatError> {
        check_entry_schema(&self.path, meta, &self.optional)?;
        let json = serde_json::to_string(meta).expect("metadata serialises");
        self.writer
            .append_key_value_metadata(KeyValue::new("foam".to_string(), json));
        let file = self
            .writer
            .into_inner()
            .map_err(|e| pq_err(&self.path, e))?;
        file.commit_as(dest)
    }
}

pub struct Reader {
    declared: &'static [BubbleColumn],
    /// The declared columns the file has.
    columns: FileColumns<BubbleColumn>,
    /// Row group of each frame (`None` for empty frames).
    row_group: Vec<Option<usize>>,
    pub bytes_read: Arc<AtomicU64>,
    /// The footer, parsed once at open and reused for every frame.
    metadata: ArrowReaderMetadata,
}

/// A file that counts the bytes Parquet reads from it, so tests (and curious users) can
/// see that reading one frame reads one row group, not the file.
struct CountingFile {
    file: std::fs::File,
    count: Arc<AtomicU64>,
}

struct CountingRead<R> {
    inner: R,
    count: Arc<AtomicU64>,
}

impl<R: Read> Read for CountingRead<R> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.inner.read(buf)?;
        self.count.fetch_add(n as u64, Ordering::Relaxed);
        Ok(n)
    }
}

impl Length for CountingFile {
    fn len(&self) -> u64 {
        self.file.len()
    }
}

impl ChunkReader for CountingFile {
    type T = CountingRead<<std::fs::File as ChunkReader>::T>;
    fn get_read(&self, start: u64) -> parquet::errors::Result<Self::T> {
        Ok(CountingRead {
            inner: self.file.get_read(start)?,
            count: self.count.clone(),
        })
    }
    fn get_bytes(&self, start: u64, length: usize) -> parquet::errors::Result<bytes::Bytes> {
        let b = self.file.get_bytes(start, length)?;
        self.count.fetch_add(b.len() as u64, Ordering::Relaxed);
        Ok(b)
    }
}

/// Opens the file and parses its footer once.
fn open_builder(
    path: &Path,
    count: &Arc<AtomicU64>,
) -> Result<
    (
        ParquetRecordBatchReaderBuilder<CountingFile>,
        ArrowReaderMetadata,
    ),
    FormatError,
> {
    let file = std::fs::File::open(path).map_err(|e| FormatError::io("cannot open", path, e))?;
    let input = CountingFile {
        file,
        count: count.clone(),
    };
    let metadata = ArrowReaderMetadata::load(&input, Default::default())
        .map_err(|e| FormatError::invalid(path, format!("not a readable Parquet file ({e})")))?;
    Ok((
        ParquetRecordBatchReaderBuilder::new_with_metadata(input, metadata.clone()),
        metadata,
    ))
}

impl Reader {
    pub fn open(
        path: &Path,
        declared: &'static [BubbleColumn],
    ) -> Result<(BubblesMeta, Reader), FormatError> {
        let bytes_read = Arc::new(AtomicU64::new(0));
        let (b, metadata) = open_builder(path, &bytes_read)?;
        let md = b.metadata();
        let json = table::key_value(md, "foam").ok_or_else(|| {
            FormatError::invalid(
                path,
                "Parquet file without the `foam` metadata entry: not a foam.bubbles/1 file",
            )
        })?;
        let (meta, version) = BubblesMeta::from_json(path, json)?;
        let columns = table::match_columns(b.schema(), declared, version.minor)
            .map_err(|e| FormatError::invalid(path, e))?;
        check_together(declared, &columns.optional).map_err(|e| FormatError::invalid(path, e))?;
        let mut row_group = Vec::with_capacity(meta.frames.len());
        let mut next = 0usize;
        let first = meta.frames.first().map_or(0, |f| f.frame as usize);
        for (k, f) in meta.frames.iter().enumerate() {
            if f.frame as usize != first + k {
                return Err(FormatError::invalid(
                    path,
                    format!("frame index out of order at entry {k}"),
                ));
            }
            if f.rows == 0 {
                row_group.push(None);
                continue;
            }
            if next >= md.num_row_groups() {
                return Err(FormatError::invalid(
                    path,
                    "fewer row groups than frames: truncated?",
                ));
            }
            let rows = table::group_rows(md, next).map_err(|e| FormatError::invalid(path, e))?;
            if rows != f.rows || f.rows > MAX_ROWS_PER_FRAME {
                return Err(FormatError::invalid(
                    path,
                    format!(
                        "row group {next} holds {rows} rows, the frame index says {}",
                        f.rows
                    ),
                ));
            }
            row_group.push(Some(next));
            next += 1;
        }
        if next != md.num_row_groups() {
            return Err(FormatError::invalid(path, "more row groups than frames"));
        }
        Ok((
            meta,
            Reader {
                declared,
                columns,
                row_group,
                bytes_read,
                metadata,
            },
        ))
    }

    /// Reads the frame at position `index` of the frame index.
    pub fn read_frame(
        &self,
        path: &Path,
        index: usize,
        info: &FrameInfo,
    ) -> Result<(BubbleFrame, OptionalColumns), FormatError> {
        let Some(rg) = self.row_group[index] else {
            let columns = self.empty_columns();
            return assemble(self.declared, info.frame, info.time_s, columns)
                .map_err(|e| FormatError::invalid(path, e));
        };
        let bad = |e: String| FormatError::invalid(path, format!("frame {}: {e}", info.frame));
        let file =
            std::fs::File::open(path).map_err(|e| FormatError::io("cannot open", path, e))?;
        // The page headers of the columns to decode first: a damaged one must not make the
        // decoder reserve what it claims (the check reads them once more, from the page
        // cache; it is not counted in `bytes_read`). Columns this build does not know are
        // neither checked nor decoded.
        let md = self.metadata.metadata();
        let leaves = self.columns.leaves(md);
        crate::pages::check_pages(&file, md, [rg], Some(&leaves))
            .map_err(|e| bad(format!("damaged Parquet file: {e}")))?;
        let input = CountingFile {
            file,
            count: self.bytes_read.clone(),
        };
        let reader =
            ParquetRecordBatchReaderBuilder::new_with_metadata(input, self.metadata.clone())
                .with_row_groups(vec![rg])
                .with_projection(self.columns.mask(md))
                .with_batch_size(info.rows as usize)
                .build()
                .map_err(|e| bad(e.to_string()))?;
        let mut columns = self.empty_columns();
        for batch in reader {
            let batch = batch.map_err(|e| bad(format!("cannot decode ({e})")))?;
            for (c, v) in self.declared.iter().zip(columns.iter_mut()) {
                if let Some(v) = v {
                    let a = batch
                        .column_by_name(c.name)
                        .ok_or_else(|| bad(format!("column `{}` missing", c.name)))?;
                    v.extend_from(a.as_ref(), c.name).map_err(bad)?;
                }
            }
        }
        assemble(self.declared, info.frame, info.time_s, columns).map_err(bad)
    }

    /// Empty values for each per-bubble column the file has (`frame` and `time_s` come
    /// from the frame index).
    fn empty_columns(&self) -> Vec<Option<Values>> {
        self.declared
            .iter()
            .map(|c| {
                let has =
                    !c.is_optional() || self.columns.optional.iter().any(|o| o.name == c.name);
                (c.per_row() && has).then(|| Values::empty(c.ty)).flatten()
            })
            .collect()
    }
}
