//! `foam.bubbles/1`: every frame of a simulation, as one logical table in two encodings.
//!
//! - Parquet ([`ParquetFrameWriter`]): one row group per non-empty frame, zstd, a `foam`
//!   key-value entry holding [`BubblesMeta`] as JSON.
//! - MCAP ([`McapFrameWriter`]): per frame a `foam.BubbleFrame` protobuf message on
//!   `/bubbles` and a `foxglove.SceneUpdate` of spheres on `/foam/scene`, log time =
//!   simulation time; the same JSON as a `foam` metadata record.
//!
//! [`BubblesReader`] reads either, one frame at a time, touching only that frame's row
//! group or chunk. `schemas/foam.bubbles.md` is the readable schema.

mod mcap_io;
mod parquet_io;
pub mod proto;
mod seed;

pub use mcap_io::McapFrameWriter;
pub use parquet_io::ParquetFrameWriter;
pub use seed::{read_seed_table, SeedTable};

use crate::{check_schema, FormatError};
use foam_core::BubbleFrame;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const SCHEMA: &str = "foam.bubbles/1";

/// The column names, in file order (the contract of PIPELINE.md and the issue).
pub const COLUMNS: [&str; 12] = [
    "frame",
    "time_s",
    "id",
    "x",
    "y",
    "z",
    "radius",
    "vx",
    "vy",
    "vz",
    "neighbours",
    "contacts",
];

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
    fn from_json(path: &Path, json: &str) -> Result<BubblesMeta, FormatError> {
        let v: serde_json::Value = serde_json::from_str(json).map_err(|e| {
            FormatError::invalid(path, format!("the `foam` metadata is not valid JSON ({e})"))
        })?;
        let schema = v.get("schema").and_then(|s| s.as_str()).unwrap_or("");
        check_schema(path, schema, SCHEMA)?;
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
        Ok(meta)
    }
}

/// Which encoding a file is, by its first bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    Parquet,
    Mcap,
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
        for name in ["bubbles.parquet", "bubbles.mcap"] {
            let f = p.join(name);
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
    /// error naming it, never a panic (the decoders run under [`crate::guard::catch`]).
    pub fn open(path: &Path) -> Result<BubblesReader, FormatError> {
        let encoding = sniff(path)?;
        let (meta, inner) =
            crate::guard::catch(path, "not a readable foam.bubbles/1 file", || {
                Ok(match encoding {
                    Encoding::Parquet => {
                        let (m, r) = parquet_io::Reader::open(path)?;
                        (m, Inner::Parquet(r))
                    }
                    Encoding::Mcap => {
                        let (m, r) = mcap_io::Reader::open(path)?;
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
        let f =
            crate::guard::catch(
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
                format!("frame {frame} is damaged or not foam.bubbles/1: {e}"),
            )
        })?;
        Ok(f)
    }
}

/// What every frame of `foam.bubbles/1` is (schemas/foam.bubbles.md): rows sorted by
/// strictly increasing id, finite centres and velocities, finite radii > 0. A file that
/// is not is damaged (Parquet pages carry no checksum) and is refused here, naming it,
/// instead of failing later in a stage that blames its own output.
fn check_frame(f: &BubbleFrame) -> Result<(), String> {
    for i in 0..f.len() {
        if i > 0 && f.id[i] <= f.id[i - 1] {
            return Err(format!(
                "ids not strictly increasing at row {i} ({} then {})",
                f.id[i - 1],
                f.id[i]
            ));
        }
        let (p, v, r) = (f.pos[i], f.vel[i], f.radius[i]);
        if !(p.iter().all(|c| c.is_finite()) && v.iter().all(|c| c.is_finite())) {
            return Err(format!("row {i} (id {}) is not finite", f.id[i]));
        }
        if !(r.is_finite() && r > 0.0) {
            return Err(format!("row {i} (id {}) has radius {r}", f.id[i]));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::Vec3;

    fn frame(n: usize, k: u32) -> BubbleFrame {
        BubbleFrame {
            frame: k,
            time_s: k as f64 / 25.0,
            id: (0..n as u64).collect(),
            pos: (0..n)
                .map(|i| Vec3::new(i as f64, 0.5 * k as f64, -1.0))
                .collect(),
            radius: vec![0.03; n],
            vel: vec![Vec3::new(0.0, -1.0, 0.0); n],
            neighbours: vec![3; n],
            contacts: vec![1; n],
        }
    }

    fn meta(frames: &[BubbleFrame]) -> BubblesMeta {
        BubblesMeta {
            schema: SCHEMA.into(),
            producer: "test".into(),
            input_hash: "sha256:0".into(),
            substeps: 7,
            complete: true,
            error: None,
            scene_file: "s.toml".into(),
            scene: "format = \"foam.scene/1\"".into(),
            frames: frames.iter().map(FrameInfo::of).collect(),
            stats: serde_json::Value::Null,
        }
    }

    #[test]
    fn both_encodings_round_trip_frame_by_frame_with_empty_frames() {
        let dir = tempfile::tempdir().unwrap();
        let frames = vec![frame(5, 0), frame(0, 1), frame(3, 2)];
        let m = meta(&frames);
        let pq = dir.path().join("b.parquet");
        let mc = dir.path().join("b.mcap");
        let mut w = ParquetFrameWriter::create(&pq).unwrap();
        let mut w2 = McapFrameWriter::create(&mc).unwrap();
        for f in &frames {
            w.write_frame(f).unwrap();
            w2.write_frame(f, &[]).unwrap();
        }
        w.finish(&m, &pq).unwrap();
        w2.finish(&m, &mc).unwrap();
        for p in [&pq, &mc] {
            let r = BubblesReader::open(p).unwrap();
            assert_eq!(r.meta(), &m);
            for f in &frames {
                assert_eq!(&r.read_frame(f.frame).unwrap(), f, "{}", p.display());
            }
            assert!(r.read_frame(3).is_err());
            assert!(r.bytes_read() > 0);
        }
    }

    #[test]
    fn other_versions_and_other_files_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("b.parquet");
        let frames = vec![frame(2, 0)];
        let mut m = meta(&frames);
        m.schema = "foam.bubbles/2".into();
        let mut w = ParquetFrameWriter::create(&p).unwrap();
        w.write_frame(&frames[0]).unwrap();
        w.finish(&m, &p).unwrap();
        let e = BubblesReader::open(&p).err().unwrap();
        assert_eq!(e.exit_code(), 3);
        assert!(
            e.to_string().contains("foam.bubbles/2") && e.to_string().contains("foam.bubbles/1"),
            "{e}"
        );
        let junk = dir.path().join("junk.parquet");
        std::fs::write(&junk, b"\x89PNG\r\n\x1a\n not parquet").unwrap();
        assert!(BubblesReader::open(&junk)
            .err()
            .unwrap()
            .to_string()
            .contains("neither Parquet nor MCAP"));
        std::fs::write(&junk, b"").unwrap();
        assert!(BubblesReader::open(&junk)
            .err()
            .unwrap()
            .to_string()
            .contains("empty file"));
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&junk, &bytes[..bytes.len() / 2]).unwrap();
        assert_eq!(BubblesReader::open(&junk).err().unwrap().exit_code(), 1);
        assert!(BubblesReader::open(dir.path()).is_err());
    }

    /// schemas/foam.bubbles.md lists the columns the writer writes, with their types.
    #[test]
    fn the_schema_page_matches_the_writer() {
        let doc = include_str!("../../../schemas/foam.bubbles.md");
        let rows: Vec<(String, String)> = doc
            .lines()
            .filter(|l| l.starts_with("| `"))
            .map(|l| {
                let c: Vec<_> = l.split('|').map(str::trim).collect();
                (c[1].trim_matches('`').to_string(), c[2].to_string())
            })
            .collect();
        let schema = parquet_io::schema();
        let written: Vec<(String, String)> = schema
            .fields()
            .iter()
            .map(|f| {
                (
                    f.name().clone(),
                    format!("{}", f.data_type()).to_lowercase(),
                )
            })
            .collect();
        assert_eq!(rows, written);
    }
}
