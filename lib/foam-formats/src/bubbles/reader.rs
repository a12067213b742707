//! [`BubblesReader`]: either encoding, one frame at a time, touching only that frame's row
//! group or chunk.

use super::columns::{BubbleColumn, COLUMNS, SCHEMA};
use super::entry::BubblesMeta;
use super::frame::check_frame;
use super::{mcap_io, parquet_io};
use crate::error::FormatError;
use crate::table::OptionalColumns;
use foam_core::BubbleFrame;
use std::path::{Path, PathBuf};

/// Which encoding a file is, by its first bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Parquet,
    Mcap,
}

impl Encoding {
    fn extension(self) -> &'static str {
        match self {
            Encoding::Parquet => "parquet",
            Encoding::Mcap => "mcap",
        }
    }
    /// The file of this encoding in a run's folder `dir`: `bubbles.parquet`,
    /// `bubbles.mcap`.
    pub fn run_file(self, dir: &Path) -> PathBuf {
        dir.join(format!("bubbles.{}", self.extension()))
    }
    /// Where a run that stopped early keeps its frames: `bubbles.partial.parquet`,
    /// `bubbles.partial.mcap`.
    pub fn partial_file(self, dir: &Path) -> PathBuf {
        dir.join(format!("bubbles.partial.{}", self.extension()))
    }
}

pub fn sniff(path: &Path) -> Result<Encoding, FormatError> {
    use std::io::Read;
    if path.is_dir() {
        return Err(FormatError::invalid(
            path,
            "is a directory, expected a bubbles.parquet or bubbles.mcap file",
        ));
    }
    let mut f = std::fs::File::open(path).map_err(|e| FormatError::io("cannot open", path, e))?;
    let mut head = [0u8; 8];
    let n = f
        .read(&mut head)
        .map_err(|e| FormatError::io("cannot read", path, e))?;
    if n >= 4 && &head[..4] == b"PAR1" {
        Ok(Encoding::Parquet)
    } else if n >= 8 && head == *b"\x89MCAP0\r\n" {
        Ok(Encoding::Mcap)
    } else if n == 0 {
        Err(FormatError::invalid(
            path,
            "empty file, expected foam.bubbles/1 (Parquet or MCAP)",
        ))
    } else {
        Err(FormatError::invalid(
            path,
            "neither Parquet nor MCAP, expected foam.bubbles/1",
        ))
    }
}

/// Resolves `--sim DIR|FILE`: a folder means its `bubbles.parquet`, else `bubbles.mcap`.
pub fn resolve_sim_path(p: &Path) -> Result<PathBuf, FormatError> {
    if p.is_dir() {
        for e in [Encoding::Parquet, Encoding::Mcap] {
            let f = e.run_file(p);
            if f.is_file() {
                return Ok(f);
            }
        }
        return Err(FormatError::invalid(
            p,
            "folder holds neither bubbles.parquet nor bubbles.mcap",
        ));
    }
    if !p.exists() {
        return Err(FormatError::io(
            "cannot open",
            p,
            std::io::Error::from(std::io::ErrorKind::NotFound),
        ));
    }
    Ok(p.to_path_buf())
}

/// A `foam.bubbles/1` file open for reading frames.
pub struct BubblesReader {
    path: PathBuf,
    meta: BubblesMeta,
    inner: Inner,
}

enum Inner {
    Parquet(parquet_io::Reader),
    Mcap(Box<mcap_io::Reader>),
}

impl BubblesReader {
    /// Opens a file of either encoding; reads only its metadata. A damaged file is an
    /// error naming it, never a panic (the decoders run under `guard::catch`); so is a file
    /// with some of the film columns but not all three.
    pub fn open(path: &Path) -> Result<BubblesReader, FormatError> {
        Self::open_as(path, COLUMNS)
    }

    /// Opens a file as one of a schema with the columns `declared`.
    pub(crate) fn open_as(
        path: &Path,
        declared: &'static [BubbleColumn],
    ) -> Result<BubblesReader, FormatError> {
        let encoding = sniff(path)?;
        let (meta, inner) =
            crate::guard::catch(path, "not a readable foam.bubbles/1 file", || {
                Ok(match encoding {
                    Encoding::Parquet => {
                        let (m, r) = parquet_io::Reader::open(path, declared)?;
                        (m, Inner::Parquet(r))
                    }
                    Encoding::Mcap => {
                        let (m, r) = mcap_io::Reader::open(path, declared)?;
                        (m, Inner::Mcap(Box::new(r)))
                    }
                })
            })?;
        Ok(BubblesReader {
            path: path.to_path_buf(),
            meta,
            inner,
        })
    }

    pub fn meta(&self) -> &BubblesMeta {
        &self.meta
    }
    pub fn path(&self) -> &Path {
        &self.path
    }
    pub fn frame_count(&self) -> u32 {
        self.meta.frames.len() as u32
    }

    /// Bytes of the file read so far (metadata, and the row groups or chunks of the frames
    /// read): reading one frame of a long run reads a small part of the file.
    pub fn bytes_read(&self) -> u64 {
        use std::sync::atomic::Ordering::Relaxed;
        match &self.inner {
            Inner::Parquet(r) => r.bytes_read.load(Relaxed),
            Inner::Mcap(r) => r.bytes_read.load(Relaxed),
        }
    }

    /// The first frame the file holds (0 for a whole run; checkpoint segments start later).
    pub fn first_frame(&self) -> u32 {
        self.meta.frames.first().map_or(0, |f| f.frame)
    }

    /// Reads one frame (by frame number).
    pub fn read_frame(&self, frame: u32) -> Result<BubbleFrame, FormatError> {
        self.read_frame_with_optional(frame).map(|(f, _)| f)
    }

    /// Reads one frame and its optional columns: those the file has (each with one value
    /// per row) besides the film columns, which go to [`BubbleFrame::films`] (`None` for a
    /// file without them); a column the file does not have is absent (`None` from
    /// [`OptionalColumns::get`]).
    pub fn read_frame_with_optional(
        &self,
        frame: u32,
    ) -> Result<(BubbleFrame, OptionalColumns), FormatError> {
        let first = self.first_frame();
        let info = frame
            .checked_sub(first)
            .and_then(|k| self.meta.frames.get(k as usize))
            .filter(|f| f.frame == frame)
            .ok_or_else(|| {
                FormatError::invalid(
                    &self.path,
                    format!(
                        "has no frame {frame} (frames {first}..{})",
                        first as usize + self.meta.frames.len()
                    ),
                )
            })?;
        let (f, extra) = crate::guard::catch(
            &self.path,
            &format!("frame {frame}: cannot decode"),
            || match &self.inner {
                Inner::Parquet(r) => r.read_frame(&self.path, (frame - first) as usize, info),
                Inner::Mcap(r) => r.read_frame(&self.path, info),
            },
        )?;
        if f.len() as u64 != info.rows {
            return Err(FormatError::invalid(
                &self.path,
                format!(
                    "frame {frame} has {} rows, its index says {}",
                    f.len(),
                    info.rows
                ),
            ));
        }
        check_frame(&f).map_err(|e| {
            FormatError::invalid(
                &self.path,
                format!("frame {frame} is damaged or not {SCHEMA}: {e}"),
            )
        })?;
        Ok((f, extra))
    }
}
