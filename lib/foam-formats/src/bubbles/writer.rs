//! [`BubblesWriter`]: a run's frames in the encodings asked for, beside the reader that
//! reads either.

use super::entry::BubblesMeta;
use super::mcap_io::McapFrameWriter;
use super::parquet_io::ParquetFrameWriter;
use super::reader::Encoding;
use crate::error::FormatError;
use foam_core::{BubbleFrame, GeomObject};
use std::path::{Path, PathBuf};

/// A run's output in a folder: one file per encoding asked for
/// ([`Encoding::run_file`]), each written under a temporary name until
/// [`finish`](Self::finish) puts it in place, so no file under a final name is ever half
/// written.
pub struct BubblesWriter {
    dir: PathBuf,
    sinks: Vec<Sink>,
}

enum Sink {
    Parquet(Box<ParquetFrameWriter>),
    Mcap(Box<McapFrameWriter>),
}

impl Sink {
    fn encoding(&self) -> Encoding {
        match self {
            Sink::Parquet(_) => Encoding::Parquet,
            Sink::Mcap(_) => Encoding::Mcap,
        }
    }
}

impl BubblesWriter {
    /// The files of `encodings` in `dir`, in that order, with the optional columns named
    /// in `optional` (see [`ParquetFrameWriter::create_with_optional`]).
    pub fn create(
        dir: &Path,
        encodings: &[Encoding],
        optional: &[&str],
    ) -> Result<BubblesWriter, FormatError> {
        let sinks = encodings
            .iter()
            .map(|e| {
                let path = e.run_file(dir);
                Ok(match e {
                    Encoding::Parquet => Sink::Parquet(Box::new(
                        ParquetFrameWriter::create_with_optional(&path, optional)?,
                    )),
                    Encoding::Mcap => Sink::Mcap(Box::new(McapFrameWriter::create_with_optional(
                        &path, optional,
                    )?)),
                })
            })
            .collect::<Result<_, FormatError>>()?;
        Ok(BubblesWriter {
            dir: dir.to_path_buf(),
            sinks,
        })
    }

    /// Appends one frame to every file; `objects`, the scene's objects at the frame's time,
    /// go into the MCAP file's scene.
    pub fn write_frame(
        &mut self,
        f: &BubbleFrame,
        objects: &[GeomObject],
    ) -> Result<(), FormatError> {
        for s in &mut self.sinks {
            match s {
                Sink::Parquet(w) => w.write_frame(f)?,
                Sink::Mcap(w) => w.write_frame(f, objects)?,
            }
        }
        Ok(())
    }

    /// Writes each file's metadata and renames it into place: under its final name for a
    /// complete run (`meta.complete`), else under its partial name
    /// ([`Encoding::partial_file`]). The file of the other name, of an earlier run, is
    /// removed: a final-named one would now describe another run, a partial one is
    /// superseded by the complete file. Returns the paths written, in order.
    pub fn finish(self, meta: &BubblesMeta) -> Result<Vec<PathBuf>, FormatError> {
        let mut written = vec![];
        for s in self.sinks {
            let e = s.encoding();
            let (done, partial) = (e.run_file(&self.dir), e.partial_file(&self.dir));
            let (dest, stale) = if meta.complete {
                (done, partial)
            } else {
                (partial, done)
            };
            match s {
                Sink::Parquet(w) => w.finish(meta, &dest)?,
                Sink::Mcap(w) => w.finish(meta, &dest)?,
            }
            if stale.exists() {
                std::fs::remove_file(&stale)
                    .map_err(|e| FormatError::io("cannot remove the stale file", &stale, e))?;
            }
            written.push(dest);
        }
        Ok(written)
    }
}
