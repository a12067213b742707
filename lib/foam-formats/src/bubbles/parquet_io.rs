//! The Parquet encoding of `foam.bubbles/1`.

use super::{BubblesMeta, FrameInfo, COLUMNS, MAX_ROWS_PER_FRAME};
use crate::{AtomicFile, FormatError};
use arrow_array::{Array, ArrayRef, Float64Array, RecordBatch, UInt32Array, UInt64Array};
use arrow_schema::{DataType, Field, Schema, SchemaRef};
use foam_core::{BubbleFrame, Vec3};
use parquet::arrow::arrow_reader::{ArrowReaderMetadata, ParquetRecordBatchReaderBuilder};
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::reader::{ChunkReader, Length};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

pub fn schema() -> SchemaRef {
    let t = |i: usize| match COLUMNS[i] {
        "frame" | "neighbours" | "contacts" => DataType::UInt32,
        "id" => DataType::UInt64,
        _ => DataType::Float64,
    };
    Arc::new(Schema::new(
        (0..COLUMNS.len())
            .map(|i| Field::new(COLUMNS[i], t(i), false))
            .collect::<Vec<_>>(),
    ))
}

fn batch(f: &BubbleFrame) -> RecordBatch {
    let n = f.len();
    let col = |k: usize| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(f.pos.iter().map(|p| p[k])))
    };
    let vcol = |k: usize| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(f.vel.iter().map(|p| p[k])))
    };
    let columns: Vec<ArrayRef> = vec![
        Arc::new(UInt32Array::from(vec![f.frame; n])),
        Arc::new(Float64Array::from(vec![f.time_s; n])),
        Arc::new(UInt64Array::from(f.id.clone())),
        col(0),
        col(1),
        col(2),
        Arc::new(Float64Array::from(f.radius.clone())),
        vcol(0),
        vcol(1),
        vcol(2),
        Arc::new(UInt32Array::from(f.neighbours.clone())),
        Arc::new(UInt32Array::from(f.contacts.clone())),
    ];
    RecordBatch::try_new(schema(), columns).expect("columns match the schema by construction")
}

/// Streams frames into a Parquet file under a temporary name; [`finish`](Self::finish)
/// puts it in place.
pub struct ParquetFrameWriter {
    path: PathBuf,
    writer: ArrowWriter<AtomicFile>,
}

fn pq_err(path: &Path, e: parquet::errors::ParquetError) -> FormatError {
    FormatError::invalid(path, format!("Parquet write failed ({})", crate::chain(&e)))
}

impl ParquetFrameWriter {
    pub fn create(path: &Path) -> Result<Self, FormatError> {
        let file = AtomicFile::create(path)?;
        let props = WriterProperties::builder()
            .set_compression(Compression::ZSTD(
                ZstdLevel::try_new(3).expect("valid level"),
            ))
            .set_created_by(crate::meta::producer("foam-formats"))
            .set_max_row_group_row_count(Some(usize::MAX))
            .build();
        let writer =
            ArrowWriter::try_new(file, schema(), Some(props)).map_err(|e| pq_err(path, e))?;
        Ok(ParquetFrameWriter {
            path: path.to_path_buf(),
            writer,
        })
    }

    /// Appends one frame as its own row group (nothing for an empty frame).
    pub fn write_frame(&mut self, f: &BubbleFrame) -> Result<(), FormatError> {
        if f.is_empty() {
            return Ok(());
        }
        self.writer
            .write(&batch(f))
            .map_err(|e| pq_err(&self.path, e))?;
        self.writer.flush().map_err(|e| pq_err(&self.path, e))
    }

    /// Writes the metadata and footer and renames the file into place — at `dest`, which
    /// is the final path for a complete run or a `.partial` name for one that stopped.
    pub fn finish(mut self, meta: &BubblesMeta, dest: &Path) -> Result<(), FormatError> {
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
    pub fn open(path: &Path) -> Result<(BubblesMeta, Reader), FormatError> {
        let bytes_read = Arc::new(AtomicU64::new(0));
        let (b, metadata) = open_builder(path, &bytes_read)?;
        let md = b.metadata();
        let json = md
            .file_metadata()
            .key_value_metadata()
            .and_then(|kv| kv.iter().find(|k| k.key == "foam"))
            .and_then(|k| k.value.clone())
            .ok_or_else(|| {
                FormatError::invalid(
                    path,
                    "Parquet file without the `foam` metadata entry: not a foam.bubbles/1 file",
                )
            })?;
        let meta = BubblesMeta::from_json(path, &json)?;
        let names: Vec<&str> = b
            .schema()
            .fields()
            .iter()
            .map(|f| f.name().as_str())
            .collect();
        if names != COLUMNS {
            return Err(FormatError::invalid(
                path,
                format!("columns are {names:?}, expected {COLUMNS:?}"),
            ));
        }
        let want = schema();
        for (f, w) in b.schema().fields().iter().zip(want.fields()) {
            if f.data_type() != w.data_type() {
                return Err(FormatError::invalid(
                    path,
                    format!(
                        "column `{}` is {}, expected {}",
                        f.name(),
                        f.data_type(),
                        w.data_type()
                    ),
                ));
            }
        }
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
            let rg = md.row_groups().get(next).ok_or_else(|| {
                FormatError::invalid(path, "fewer row groups than frames: truncated?")
            })?;
            if rg.num_rows() as u64 != f.rows || f.rows > MAX_ROWS_PER_FRAME {
                return Err(FormatError::invalid(
                    path,
                    format!(
                        "row group {next} holds {} rows, the frame index says {}",
                        rg.num_rows(),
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
    ) -> Result<BubbleFrame, FormatError> {
        let empty = BubbleFrame {
            frame: info.frame,
            time_s: info.time_s,
            ..Default::default()
        };
        let Some(rg) = self.row_group[index] else {
            return Ok(empty);
        };
        let bad = |e: String| FormatError::invalid(path, format!("frame {}: {e}", info.frame));
        let file =
            std::fs::File::open(path).map_err(|e| FormatError::io("cannot open", path, e))?;
        // The page headers first: a damaged one must not make the decoder reserve what it
        // claims (the check reads the row group once more, from the page cache; it is not
        // counted in `bytes_read`).
        crate::pages::check_pages(&file, self.metadata.metadata(), [rg], None)
            .map_err(|e| bad(format!("damaged Parquet file: {e}")))?;
        let input = CountingFile {
            file,
            count: self.bytes_read.clone(),
        };
        let reader =
            ParquetRecordBatchReaderBuilder::new_with_metadata(input, self.metadata.clone())
                .with_row_groups(vec![rg])
                .with_batch_size(info.rows as usize)
                .build()
                .map_err(|e| bad(e.to_string()))?;
        let mut f = empty;
        for batch in reader {
            let batch = batch.map_err(|e| bad(format!("cannot decode ({e})")))?;
            append(&mut f, &batch).map_err(bad)?;
        }
        Ok(f)
    }
}

fn column<'a, T: 'static>(b: &'a RecordBatch, name: &str) -> Result<&'a T, String> {
    b.column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| format!("column `{name}` missing or of the wrong type"))
}

fn append(f: &mut BubbleFrame, b: &RecordBatch) -> Result<(), String> {
    let f64c = |n: &str| column::<Float64Array>(b, n);
    let (x, y, z) = (f64c("x")?, f64c("y")?, f64c("z")?);
    let (vx, vy, vz) = (f64c("vx")?, f64c("vy")?, f64c("vz")?);
    let r = f64c("radius")?;
    let id = column::<UInt64Array>(b, "id")?;
    let nb = column::<UInt32Array>(b, "neighbours")?;
    let co = column::<UInt32Array>(b, "contacts")?;
    if [
        x.null_count(),
        y.null_count(),
        z.null_count(),
        r.null_count(),
        id.null_count(),
    ]
    .iter()
    .any(|&n| n > 0)
    {
        return Err("null values in a non-nullable column".into());
    }
    for i in 0..b.num_rows() {
        f.id.push(id.value(i));
        f.pos.push(Vec3::new(x.value(i), y.value(i), z.value(i)));
        f.radius.push(r.value(i));
        f.vel.push(Vec3::new(vx.value(i), vy.value(i), vz.value(i)));
        f.neighbours.push(nb.value(i));
        f.contacts.push(co.value(i));
    }
    Ok(())
}
