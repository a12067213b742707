//! `foam.bubbles/1`: every frame of a simulation, as one logical table in two encodings.
//!
//! - Parquet ([`ParquetFrameWriter`]): one row group per non-empty frame, zstd, a `foam`
//!   key-value entry holding [`BubblesMeta`] as JSON.
//! - MCAP ([`McapFrameWriter`]): per frame a `foam.BubbleFrame` protobuf message on
//!   `/bubbles` and a `foxglove.SceneUpdate` of spheres on `/foam/scene`, log time =
//!   simulation time; the same JSON as a `foam` metadata record.
//!
//! [`BubblesReader`] reads either, one frame at a time, touching only that frame's row
//! group or chunk. From 1.1 a file may carry the film columns ([`FILM_COLUMNS`]), held by
//! [`BubbleFrame::films`]; a file without them (every 1.0 file) reads with `films: None`.
//! `schemas/foam.bubbles.md` is the readable schema.

pub mod frame_msg;
mod mcap_io;
mod parquet_io;
pub mod proto;
mod seed;

pub use mcap_io::McapFrameWriter;
pub use parquet_io::ParquetFrameWriter;
pub use seed::{read_seed_table, SeedTable};

use crate::table::{Column, ColumnType::*, OptionalColumns, Values};
use crate::{check_schema, FormatError, Version};
use foam_core::{BubbleFrame, FilmColumns, Vec3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The schema id this build reads (with every older minor version of it, and newer ones
/// with a warning), and the newest it writes: see `schemas/README.md`. 1.1: the optional
/// film columns ([`FILM_COLUMNS`]).
///
/// A file is written as the oldest minor version that has everything in it
/// ([`written_schema`]): `foam.bubbles/1` without optional columns, so a run without films
/// gives the very bytes a 1.0 writer gave it, and readers of 1.0 read it without a warning.
pub const SCHEMA: &str = "foam.bubbles/1.1";

/// The optional per-bubble film thickness, nm (float32, from 1.1).
pub const FILM_THICKNESS_NM: &str = "film_thickness_nm";
/// The optional per-bubble lineage (uint64, from 1.1): the two bubbles whose coalescence
/// made this one, both the row's own `id` for a bubble a source made.
pub const PARENT_A: &str = "parent_a";
pub const PARENT_B: &str = "parent_b";

/// The film columns, held by [`BubbleFrame::films`]: written from the frame and read into
/// it, never passed in [`OptionalColumns`]. They come together: a file has all three or
/// none (a file with some is refused). Give them to
/// [`ParquetFrameWriter::create_with_optional`] / [`McapFrameWriter::create_with_optional`]
/// for a file with films ([`film_columns`]).
pub const FILM_COLUMNS: [&str; 3] = [FILM_THICKNESS_NM, PARENT_A, PARENT_B];

/// The optional columns of a file with films (`films`) or without.
pub fn film_columns(films: bool) -> &'static [&'static str] {
    if films {
        &FILM_COLUMNS
    } else {
        &[]
    }
}

/// The schema id of a file with the optional columns named in `optional` (declared in
/// [`COLUMNS`]; other names are ignored): the oldest minor version that has them all,
/// `foam.bubbles/1` for none. What [`BubblesMeta::schema`] must say for a file of a
/// writer created with them.
pub fn written_schema(optional: &[&str]) -> String {
    let present: Vec<&Column> = COLUMNS
        .iter()
        .filter(|c| c.is_optional() && optional.contains(&c.name))
        .collect();
    schema_of(&present)
}

/// The schema id of a file with the optional columns `present`.
fn schema_of(present: &[&Column]) -> String {
    let (family, v) = crate::version::parse(SCHEMA).expect("this build's schema id is well-formed");
    let minor = present
        .iter()
        .filter_map(|c| c.since_minor)
        .fold(0, u32::max);
    match minor {
        0 => format!("{family}/{}", v.major),
        m => format!("{family}/{}.{m}", v.major),
    }
}

/// Refuses a `foam` entry whose schema id is older than the columns a writer wrote need
/// (readers of that version would ignore them): same family and major version, lower minor.
fn check_entry_schema(
    path: &Path,
    meta: &BubblesMeta,
    optional: &[&Column],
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

/// Checks that the film columns among `present` (the optional columns of a file, or of a
/// writer) come together: all of those `declared`, or none. Names the first one missing.
fn check_films_together(declared: &[Column], present: &[&Column]) -> Result<(), String> {
    let films: Vec<&str> = declared
        .iter()
        .filter(|c| FILM_COLUMNS.contains(&c.name))
        .map(|c| c.name)
        .collect();
    let has = |n: &str| present.iter().any(|c| c.name == n);
    let (with, without): (Vec<&str>, Vec<&str>) = films.iter().partition(|n| has(n));
    match (with.first(), without.first()) {
        (Some(a), Some(b)) => Err(format!(
            "has the film column `{a}` but not `{b}`: the film columns {} come together",
            FILM_COLUMNS.map(|n| format!("`{n}`")).join(", ")
        )),
        _ => Ok(()),
    }
}

/// Checks that a frame's film columns hold one value per row.
fn check_film_lengths(f: &BubbleFrame) -> Result<(), String> {
    let Some(c) = &f.films else {
        return Ok(());
    };
    let n = f.len();
    for (name, len) in [
        (FILM_THICKNESS_NM, c.thickness_nm.len()),
        (PARENT_A, c.parent_a.len()),
        (PARENT_B, c.parent_b.len()),
    ] {
        if len != n {
            return Err(format!("column `{name}` has {len} values for {n} rows"));
        }
    }
    Ok(())
}

/// Checks a frame's film columns: one value per row, thicknesses finite and >= 0.
fn check_films(f: &BubbleFrame) -> Result<(), String> {
    check_film_lengths(f)?;
    let Some(c) = &f.films else {
        return Ok(());
    };
    if let Some(k) = c
        .thickness_nm
        .iter()
        .position(|v| !(v.is_finite() && *v >= 0.0))
    {
        return Err(format!(
            "column `{FILM_THICKNESS_NM}`, row {k} (id {}): {} nm, expected a finite thickness >= 0",
            f.id[k], c.thickness_nm[k]
        ));
    }
    Ok(())
}

/// The columns, in file order: the one place they are declared. The Parquet schema, the
/// protobuf message (field number = position + 1) and its descriptor, the readers and
/// the test of `schemas/foam.bubbles.md` all follow this list. A new column goes at the
/// end as `Column::optional(name, type, minor)` with the minor version of [`SCHEMA`] that
/// adds it; writers take its values and readers return them in [`OptionalColumns`], but
/// for the film columns ([`FILM_COLUMNS`]), which [`BubbleFrame::films`] holds.
pub const COLUMNS: &[Column] = &[
    Column::required("frame", UInt32),
    Column::required("time_s", Float64),
    Column::required("id", UInt64),
    Column::required("x", Float64),
    Column::required("y", Float64),
    Column::required("z", Float64),
    Column::required("radius", Float64),
    Column::required("vx", Float64),
    Column::required("vy", Float64),
    Column::required("vz", Float64),
    Column::required("neighbours", UInt32),
    Column::required("contacts", UInt32),
    Column::optional(FILM_THICKNESS_NM, Float32, 1),
    Column::optional(PARENT_A, UInt64, 1),
    Column::optional(PARENT_B, UInt64, 1),
];

/// The values of a required column of `f` (`frame` and `time_s` once per row).
fn required_values(f: &BubbleFrame, name: &str) -> Values {
    let n = f.len();
    let of = |v: &[Vec3], k: usize| Values::Float64(v.iter().map(|p| p[k]).collect());
    match name {
        "frame" => Values::UInt32(vec![f.frame; n]),
        "time_s" => Values::Float64(vec![f.time_s; n]),
        "id" => Values::UInt64(f.id.clone()),
        "x" => of(&f.pos, 0),
        "y" => of(&f.pos, 1),
        "z" => of(&f.pos, 2),
        "radius" => Values::Float64(f.radius.clone()),
        "vx" => of(&f.vel, 0),
        "vy" => of(&f.vel, 1),
        "vz" => of(&f.vel, 2),
        "neighbours" => Values::UInt32(f.neighbours.clone()),
        "contacts" => Values::UInt32(f.contacts.clone()),
        _ => unreachable!("`{name}` is not a required column of {SCHEMA}"),
    }
}

/// The values of a film column of `f` (`None` for another column, or a frame without
/// films).
fn film_values(f: &BubbleFrame, name: &str) -> Option<Values> {
    let c = f.films.as_ref()?;
    Some(match name {
        FILM_THICKNESS_NM => Values::Float32(c.thickness_nm.clone()),
        PARENT_A => Values::UInt64(c.parent_a.clone()),
        PARENT_B => Values::UInt64(c.parent_b.clone()),
        _ => return None,
    })
}

/// Every column of a frame to write, by position in `declared`: the required ones from
/// `f`, the optional ones in `optional` from `f.films` (the film columns) or `extra`
/// (checked by the writer), `None` for the rest.
fn frame_columns(
    declared: &[Column],
    f: &BubbleFrame,
    optional: &[&Column],
    extra: &OptionalColumns,
) -> Vec<Option<Values>> {
    declared
        .iter()
        .map(|c| {
            if !c.is_optional() {
                Some(required_values(f, c.name))
            } else if !optional.iter().any(|o| o.name == c.name) {
                None
            } else if FILM_COLUMNS.contains(&c.name) {
                film_values(f, c.name)
            } else {
                extra.values(c.name).cloned()
            }
        })
        .collect()
}

/// The declared optional columns a writer is created with, by name, in declaration order.
fn optional_columns(
    path: &Path,
    declared: &'static [Column],
    names: &[&str],
) -> Result<Vec<&'static Column>, FormatError> {
    if let Some(n) = names
        .iter()
        .find(|n| !declared.iter().any(|c| c.name == **n && c.is_optional()))
    {
        return Err(FormatError::invalid(
            path,
            format!("`{n}` is not an optional column of {SCHEMA}"),
        ));
    }
    let optional: Vec<&'static Column> = declared
        .iter()
        .filter(|c| names.contains(&c.name))
        .collect();
    check_films_together(declared, &optional)
        .map_err(|e| FormatError::invalid(path, format!("cannot create a file that {e}")))?;
    Ok(optional)
}

/// Checks that a frame gives what its writer was created with: the film columns in
/// `f.films` when `optional` has them (one value per row, thicknesses finite and >= 0 when
/// `check_values`), none otherwise; the other optional columns in `extra`.
fn check_optional(
    declared: &'static [Column],
    optional: &[&'static Column],
    f: &BubbleFrame,
    extra: &OptionalColumns,
    check_values: bool,
) -> Result<(), String> {
    if let Some(name) = extra.names().find(|n| FILM_COLUMNS.contains(n)) {
        return Err(format!(
            "frame {}: `{name}` is given by the frame's own field `films`, not as an extra column",
            f.frame
        ));
    }
    let films = optional.iter().any(|c| FILM_COLUMNS.contains(&c.name));
    match (films, &f.films) {
        (true, None) => {
            return Err(format!(
                "frame {}: the file was created with the film columns, the frame has no films",
                f.frame
            ))
        }
        (false, Some(_)) => {
            return Err(format!(
                "frame {}: the frame has films, the file was created without the film columns",
                f.frame
            ))
        }
        (true, Some(_)) => {
            check_film_lengths(f)
                .and_then(|()| if check_values { check_films(f) } else { Ok(()) })
                .map_err(|e| format!("frame {}: {e}", f.frame))?;
        }
        (false, None) => {}
    }
    let given = extra.check(declared, f.len())?;
    let expected: Vec<&Column> = optional
        .iter()
        .copied()
        .filter(|c| !FILM_COLUMNS.contains(&c.name))
        .collect();
    if given != expected {
        let names = |v: &[&Column]| v.iter().map(|c| c.name).collect::<Vec<_>>();
        return Err(format!(
            "frame {}: optional columns {:?} given, the file was created with {:?}",
            f.frame,
            names(&given),
            names(&expected)
        ));
    }
    Ok(())
}

/// A frame from decoded columns (`columns[k]`: the column at position `k >= 2` of
/// `declared`, `None` where the file has none): the required ones make the frame, the
/// optional ones go to the [`OptionalColumns`]. Every column must hold one value per id.
fn assemble(
    declared: &[Column],
    frame: u32,
    time_s: f64,
    columns: Vec<Option<Values>>,
) -> Result<(BubbleFrame, OptionalColumns), String> {
    let mut named: std::collections::BTreeMap<&str, Values> = declared
        .iter()
        .zip(columns)
        .skip(2)
        .filter_map(|(c, v)| Some((c.name, v?)))
        .collect();
    let n = named.get("id").map_or(0, Values::len);
    if let Some((name, v)) = named.iter().find(|(_, v)| v.len() != n) {
        return Err(format!(
            "columns of unequal length: `{name}` has {} values for {n} ids",
            v.len()
        ));
    }
    let mut take = |name: &str| {
        named
            .remove(name)
            .ok_or_else(|| format!("column `{name}` missing"))
    };
    let (Values::UInt64(id), Values::Float64(x), Values::Float64(y), Values::Float64(z)) =
        (take("id")?, take("x")?, take("y")?, take("z")?)
    else {
        return Err("columns of other types".into());
    };
    let (Values::Float64(r), Values::Float64(vx), Values::Float64(vy), Values::Float64(vz)) =
        (take("radius")?, take("vx")?, take("vy")?, take("vz")?)
    else {
        return Err("columns of other types".into());
    };
    let (Values::UInt32(neighbours), Values::UInt32(contacts)) =
        (take("neighbours")?, take("contacts")?)
    else {
        return Err("columns of other types".into());
    };
    let films = match (
        named.remove(FILM_THICKNESS_NM),
        named.remove(PARENT_A),
        named.remove(PARENT_B),
    ) {
        (None, None, None) => None,
        (
            Some(Values::Float32(thickness_nm)),
            Some(Values::UInt64(parent_a)),
            Some(Values::UInt64(parent_b)),
        ) => Some(FilmColumns {
            thickness_nm,
            parent_a,
            parent_b,
        }),
        (t, a, b) => {
            let missing = [
                (FILM_THICKNESS_NM, t.is_none()),
                (PARENT_A, a.is_none()),
                (PARENT_B, b.is_none()),
            ]
            .into_iter()
            .find_map(|(n, gone)| gone.then_some(n));
            return Err(match missing {
                Some(n) => format!("column `{n}` missing: the film columns come together"),
                None => "film columns of other types".into(),
            });
        }
    };
    let mut extra = OptionalColumns::new();
    for (name, v) in named {
        extra.insert_values(name, v);
    }
    let f = BubbleFrame {
        films,
        frame,
        time_s,
        id,
        pos: (0..n).map(|i| Vec3::new(x[i], y[i], z[i])).collect(),
        radius: r,
        vel: (0..n).map(|i| Vec3::new(vx[i], vy[i], vz[i])).collect(),
        neighbours,
        contacts,
    };
    Ok((f, extra))
}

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
    fn from_json(path: &Path, json: &str) -> Result<(BubblesMeta, Version), FormatError> {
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
    /// error naming it, never a panic (the decoders run under `guard::catch`); so is a file
    /// with some of the film columns but not all three.
    pub fn open(path: &Path) -> Result<BubblesReader, FormatError> {
        Self::open_as(path, COLUMNS)
    }

    /// Opens a file as one of a schema with the columns `declared`.
    pub(crate) fn open_as(
        path: &Path,
        declared: &'static [Column],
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

/// What every frame of `foam.bubbles/1` is (schemas/foam.bubbles.md): rows sorted by
/// strictly increasing id, finite centres and velocities, finite radii > 0, and from 1.1
/// film thicknesses, where the file has them, finite and >= 0. A file that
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
    check_films(f)
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::Vec3;

    fn frame(n: usize, k: u32) -> BubbleFrame {
        BubbleFrame {
            films: None,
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

    /// [`COLUMNS`] with an optional column added in 1.2, as the next one will be.
    fn with_later_column() -> &'static [Column] {
        let mut v = COLUMNS.to_vec();
        v.push(Column::optional("drained_s", Float32, 2));
        Box::leak(v.into_boxed_slice())
    }

    #[test]
    fn an_optional_column_reads_as_absent_in_older_files_and_is_ignored_by_older_readers() {
        let dir = tempfile::tempdir().unwrap();
        let newer = with_later_column();
        let frames = vec![frame(5, 0), frame(0, 1), frame(3, 2)];
        let thickness = |f: &BubbleFrame| {
            let mut o = OptionalColumns::new();
            o.insert(
                "drained_s",
                (0..f.len()).map(|i| 100.0 + i as f32).collect(),
            );
            o
        };
        let mut m = meta(&frames);
        m.schema = "foam.bubbles/1.2".into();
        let (pq, mc) = (dir.path().join("new.parquet"), dir.path().join("new.mcap"));
        let mut w = ParquetFrameWriter::create_as(&pq, newer, &["drained_s"]).unwrap();
        let mut w2 = McapFrameWriter::create_as(&mc, newer, &["drained_s"]).unwrap();
        for f in &frames {
            w.write_frame_with_optional(f, &thickness(f)).unwrap();
            w2.write_frame_with_optional(f, &[], &thickness(f)).unwrap();
        }
        // Every frame must give the file's optional columns, of their type and length.
        assert!(w.write_frame(&frames[0]).is_err());
        let mut short = thickness(&frames[0]);
        short.insert("drained_s", vec![1.0f32]);
        assert!(w2
            .write_frame_with_optional(&frames[0], &[], &short)
            .is_err());
        w.finish(&m, &pq).unwrap();
        w2.finish(&m, &mc).unwrap();
        for p in [&pq, &mc] {
            // A reader that knows the column returns it.
            let r = BubblesReader::open_as(p, newer).unwrap();
            for f in &frames {
                let (back, mut extra) = r.read_frame_with_optional(f.frame).unwrap();
                assert_eq!(&back, f);
                let want = thickness(f).take::<f32>("drained_s");
                assert_eq!(extra.take::<f32>("drained_s"), want, "{}", p.display());
            }
            // This build's reader (1.1) reads the newer file (with a warning) and ignores
            // the unknown trailing column / protobuf field 16.
            let r = BubblesReader::open(p).unwrap();
            assert!(crate::version::warned(p));
            for f in &frames {
                let (back, extra) = r.read_frame_with_optional(f.frame).unwrap();
                assert_eq!((&back, extra.is_empty()), (f, true));
            }
        }
        // A file without the column (written by a 1.1 writer) reads as absent.
        let (old_pq, old_mc) = (dir.path().join("old.parquet"), dir.path().join("old.mcap"));
        let mut w = ParquetFrameWriter::create(&old_pq).unwrap();
        let mut w2 = McapFrameWriter::create(&old_mc).unwrap();
        for f in &frames {
            w.write_frame(f).unwrap();
            w2.write_frame(f, &[]).unwrap();
        }
        w.finish(&meta(&frames), &old_pq).unwrap();
        w2.finish(&meta(&frames), &old_mc).unwrap();
        for p in [&old_pq, &old_mc] {
            let r = BubblesReader::open_as(p, newer).unwrap();
            let (back, extra) = r.read_frame_with_optional(2).unwrap();
            assert_eq!(&back, &frames[2]);
            assert_eq!(extra.get::<f32>("drained_s"), None, "{}", p.display());
        }
        // Naming a column that is not declared optional is refused at creation.
        let e = ParquetFrameWriter::create_with_optional(&old_pq, &["id"])
            .err()
            .unwrap();
        assert!(
            e.to_string().contains("`id` is not an optional column"),
            "{e}"
        );
    }

    /// schemas/foam.bubbles.md lists the columns the writer writes, with their types, and
    /// each optional column's row names the version that added it.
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
        let optional: Vec<&Column> = COLUMNS.iter().filter(|c| c.is_optional()).collect();
        let schema = crate::table::arrow_schema(COLUMNS, &optional);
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
        assert_eq!(
            parquet_io::schema().fields().len(),
            12,
            "the required columns"
        );
        for c in &optional {
            let row = doc
                .lines()
                .find(|l| l.starts_with(&format!("| `{}` |", c.name)))
                .unwrap();
            let since = format!("from 1.{}", c.since_minor.unwrap());
            assert!(row.contains(&since), "`{}`: {since} not in {row}", c.name);
        }
    }

    /// [`frame`] with films: thicknesses of every kind (a black film, fractions, thick),
    /// bubbles from sources (parents = own id) and one from a merge.
    fn with_films(mut f: BubbleFrame) -> BubbleFrame {
        let n = f.len();
        let mut parent_a = f.id.clone();
        let mut parent_b = f.id.clone();
        if n > 2 {
            parent_a[2] = 1000 + f.frame as u64;
            parent_b[2] = 2000 + f.frame as u64;
        }
        f.films = Some(FilmColumns {
            thickness_nm: (0..n)
                .map(|i| [0.0, 312.25, 1e-3, 1500.0][i % 4] + f.frame as f32)
                .collect(),
            parent_a,
            parent_b,
        });
        f
    }

    /// Writes `frames` to both encodings with the film columns or without; returns the paths.
    fn write_both(
        dir: &Path,
        name: &str,
        frames: &[BubbleFrame],
        films: bool,
    ) -> (PathBuf, PathBuf) {
        let cols = film_columns(films);
        let mut m = meta(frames);
        m.schema = written_schema(cols);
        let (pq, mc) = (
            dir.join(format!("{name}.parquet")),
            dir.join(format!("{name}.mcap")),
        );
        let mut w = ParquetFrameWriter::create_with_optional(&pq, cols).unwrap();
        let mut w2 = McapFrameWriter::create_with_optional(&mc, cols).unwrap();
        for f in frames {
            w.write_frame(f).unwrap();
            w2.write_frame(f, &[]).unwrap();
        }
        w.finish(&m, &pq).unwrap();
        w2.finish(&m, &mc).unwrap();
        (pq, mc)
    }

    #[test]
    fn films_round_trip_in_both_encodings_as_version_1_1() {
        let dir = tempfile::tempdir().unwrap();
        let frames: Vec<BubbleFrame> = [frame(5, 0), frame(0, 1), frame(3, 2)]
            .into_iter()
            .map(with_films)
            .collect();
        assert_eq!(
            frames[1].films.as_ref().unwrap().thickness_nm,
            Vec::<f32>::new()
        );
        let (pq, mc) = write_both(dir.path(), "films", &frames, true);
        let (pq2, mc2) = write_both(dir.path(), "again", &frames, true);
        assert_eq!(std::fs::read(&pq).unwrap(), std::fs::read(&pq2).unwrap());
        assert_eq!(std::fs::read(&mc).unwrap(), std::fs::read(&mc2).unwrap());
        for p in [&pq, &mc] {
            let r = BubblesReader::open(p).unwrap();
            assert_eq!(r.meta().schema, "foam.bubbles/1.1");
            assert!(
                !crate::version::warned(p),
                "1.1 is this build's own version"
            );
            for f in &frames {
                let (back, extra) = r.read_frame_with_optional(f.frame).unwrap();
                assert_eq!(&back, f, "{}", p.display());
                assert!(extra.is_empty(), "the frame holds them: {extra:?}");
            }
        }
        // In the Parquet file: after `contacts`, in order, of their types, not nullable.
        let b = parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder::try_new(
            bytes::Bytes::from(std::fs::read(&pq).unwrap()),
        )
        .unwrap();
        let tail: Vec<_> = b.schema().fields()[12..]
            .iter()
            .map(|f| (f.name().clone(), f.data_type().clone(), f.is_nullable()))
            .collect();
        use arrow_schema::DataType;
        assert_eq!(
            tail,
            [
                ("film_thickness_nm".into(), DataType::Float32, false),
                ("parent_a".into(), DataType::UInt64, false),
                ("parent_b".into(), DataType::UInt64, false),
            ]
        );
        // In the MCAP descriptor: fields 13, 14, 15.
        let d = frame_msg::descriptor(COLUMNS, &COLUMNS.iter().collect::<Vec<_>>());
        let set = <prost_types::FileDescriptorSet as prost::Message>::decode(&d[..]).unwrap();
        let fields: Vec<(String, i32)> = set.file[0].message_type[0]
            .field
            .iter()
            .skip(12)
            .map(|f| (f.name().to_string(), f.number()))
            .collect();
        assert_eq!(
            fields,
            [
                ("film_thickness_nm".into(), 13),
                ("parent_a".into(), 14),
                ("parent_b".into(), 15)
            ]
        );
    }

    #[test]
    fn a_run_without_films_is_written_as_1_0_was() {
        let dir = tempfile::tempdir().unwrap();
        let frames = vec![frame(5, 0), frame(0, 1), frame(3, 2)];
        let (pq, mc) = write_both(dir.path(), "now", &frames, false);
        // The columns of 1.0: the required ones only.
        let v1_0: &'static [Column] = &COLUMNS[..12];
        assert!(
            v1_0.iter().all(|c| !c.is_optional()) && COLUMNS[12..].iter().all(|c| c.is_optional())
        );
        let (old_pq, old_mc) = (dir.path().join("old.parquet"), dir.path().join("old.mcap"));
        let mut w = ParquetFrameWriter::create_as(&old_pq, v1_0, &[]).unwrap();
        let mut w2 = McapFrameWriter::create_as(&old_mc, v1_0, &[]).unwrap();
        for f in &frames {
            w.write_frame(f).unwrap();
            w2.write_frame(f, &[]).unwrap();
        }
        let mut m = meta(&frames);
        m.schema = "foam.bubbles/1".into();
        w.finish(&m, &old_pq).unwrap();
        w2.finish(&m, &old_mc).unwrap();
        assert_eq!(written_schema(&[]), "foam.bubbles/1");
        assert_eq!(std::fs::read(&pq).unwrap(), std::fs::read(&old_pq).unwrap());
        assert_eq!(std::fs::read(&mc).unwrap(), std::fs::read(&old_mc).unwrap());
        for p in [&pq, &mc] {
            let r = BubblesReader::open(p).unwrap();
            assert_eq!(r.meta().schema, "foam.bubbles/1");
            assert_eq!(r.read_frame(0).unwrap().films, None);
        }
    }

    #[test]
    fn writers_take_the_film_columns_together_from_every_frame() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("w.parquet");
        let m = dir.path().join("w.mcap");
        // Some of the three: refused at creation, naming the one missing.
        let e = ParquetFrameWriter::create_with_optional(&p, &["film_thickness_nm", "parent_b"])
            .err()
            .unwrap();
        let msg = e.to_string();
        assert!(
            msg.contains("`parent_a`")
                && msg.contains("come together")
                && msg.contains("w.parquet"),
            "{msg}"
        );
        assert!(McapFrameWriter::create_with_optional(&m, &["parent_a"]).is_err());
        // A file with films takes them from every frame, one value per row.
        let mut w = ParquetFrameWriter::create_with_optional(&p, &FILM_COLUMNS).unwrap();
        let mut w2 = McapFrameWriter::create_with_optional(&m, &FILM_COLUMNS).unwrap();
        let e = w.write_frame(&frame(3, 4)).unwrap_err().to_string();
        assert!(
            e.contains("frame 4") && e.contains("no films") && e.contains("w.parquet"),
            "{e}"
        );
        let e = w2.write_frame(&frame(3, 4), &[]).unwrap_err().to_string();
        assert!(
            e.contains("frame 4") && e.contains("no films") && e.contains("w.mcap"),
            "{e}"
        );
        let mut short = with_films(frame(3, 5));
        short.films.as_mut().unwrap().parent_b.pop();
        let e = w.write_frame(&short).unwrap_err().to_string();
        assert!(
            e.contains("frame 5: column `parent_b` has 2 values for 3 rows"),
            "{e}"
        );
        let mut bad = with_films(frame(3, 6));
        bad.films.as_mut().unwrap().thickness_nm[1] = -0.5;
        let e = w2.write_frame(&bad, &[]).unwrap_err().to_string();
        assert!(
            e.contains("frame 6: column `film_thickness_nm`, row 1 (id 1): -0.5 nm"),
            "{e}"
        );
        // The film columns come from the frame, not as extra columns.
        let mut extra = OptionalColumns::new();
        extra.insert("parent_a", vec![0u64; 3]);
        let e = w
            .write_frame_with_optional(&with_films(frame(3, 7)), &extra)
            .unwrap_err()
            .to_string();
        assert!(e.contains("the frame's own field `films`"), "{e}");
        // A file without films refuses a frame with them (they would be lost).
        let mut w = ParquetFrameWriter::create(&p).unwrap();
        let e = w
            .write_frame(&with_films(frame(3, 8)))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("frame 8") && e.contains("without the film columns"),
            "{e}"
        );
        // A `foam` entry older than the columns is refused.
        let mut w = ParquetFrameWriter::create_with_optional(&p, &FILM_COLUMNS).unwrap();
        let frames = vec![with_films(frame(2, 0))];
        w.write_frame(&frames[0]).unwrap();
        let mut m = meta(&frames);
        m.schema = "foam.bubbles/1".into();
        let e = w.finish(&m, &p).unwrap_err().to_string();
        assert!(
            e.contains("names \"foam.bubbles/1\"") && e.contains("must name \"foam.bubbles/1.1\""),
            "{e}"
        );
        assert!(!p.exists());
    }

    #[test]
    fn readers_refuse_some_film_columns_without_the_others_and_bad_thicknesses() {
        let dir = tempfile::tempdir().unwrap();
        // A writer that declares only the thickness: a file with one film column of three.
        let only: &'static [Column] = &COLUMNS[..13];
        let frames = vec![with_films(frame(3, 0))];
        let mut m = meta(&frames);
        m.schema = "foam.bubbles/1.1".into();
        let (pq, mc) = (
            dir.path().join("some.parquet"),
            dir.path().join("some.mcap"),
        );
        let mut w = ParquetFrameWriter::create_as(&pq, only, &["film_thickness_nm"]).unwrap();
        let mut w2 = McapFrameWriter::create_as(&mc, only, &["film_thickness_nm"]).unwrap();
        w.write_frame(&frames[0]).unwrap();
        w2.write_frame(&frames[0], &[]).unwrap();
        w.finish(&m, &pq).unwrap();
        w2.finish(&m, &mc).unwrap();
        for p in [&pq, &mc] {
            let e = BubblesReader::open(p).err().unwrap();
            assert_eq!(e.exit_code(), 1);
            let msg = e.to_string();
            assert!(
                msg.contains(&p.display().to_string())
                    && msg.contains("has the film column `film_thickness_nm` but not `parent_a`"),
                "{msg}"
            );
        }
        // A thickness that is negative or not finite, from a writer that let it through:
        // refused on read, naming the file, frame, column, row and id.
        for v in [-1e-30f32, f32::NAN, f32::INFINITY] {
            let mut f = with_films(frame(4, 0));
            f.films.as_mut().unwrap().thickness_nm[3] = v;
            let frames = vec![f];
            let mut m = meta(&frames);
            m.schema = "foam.bubbles/1.1".into();
            let (pq, mc) = (dir.path().join("bad.parquet"), dir.path().join("bad.mcap"));
            let mut w = ParquetFrameWriter::create_with_optional(&pq, &FILM_COLUMNS).unwrap();
            let mut w2 = McapFrameWriter::create_with_optional(&mc, &FILM_COLUMNS).unwrap();
            w.check_values = false;
            w2.check_values = false;
            w.write_frame(&frames[0]).unwrap();
            w2.write_frame(&frames[0], &[]).unwrap();
            w.finish(&m, &pq).unwrap();
            w2.finish(&m, &mc).unwrap();
            for p in [&pq, &mc] {
                let e = BubblesReader::open(p).unwrap().read_frame(0).unwrap_err();
                let msg = e.to_string();
                let want = format!("frame 0 is damaged or not {SCHEMA}: column `film_thickness_nm`, row 3 (id 3): {v} nm");
                assert!(
                    msg.contains(&p.display().to_string()) && msg.contains(&want),
                    "{msg}"
                );
            }
        }
    }
}
