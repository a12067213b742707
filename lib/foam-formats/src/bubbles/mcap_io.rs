//! The MCAP encoding of `foam.bubbles/1`, for Foxglove and other robotics tools.

use super::columns::{check_together, BubbleColumn, COLUMNS};
use super::entry::{check_entry_schema, BubblesMeta, FrameInfo};
use super::frame::{assemble, frame_values, optional_columns};
use super::frame_msg;
use super::proto::{
    self, Color, Pose, Primitive, Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector3,
};
use crate::atomic::AtomicFile;
use crate::error::{chain, FormatError};
use crate::table::OptionalColumns;
use foam_core::{BubbleFrame, GeomObject, Shape, Vec3};
use prost::Message;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const BUBBLES_TOPIC: &str = "/bubbles";
pub const SCENE_TOPIC: &str = "/foam/scene";

fn mcap_err(path: &Path, e: mcap::McapError) -> FormatError {
    FormatError::invalid(path, format!("MCAP write failed ({})", chain(&e)))
}

/// Simulation time to MCAP nanoseconds.
pub fn log_time_ns(time_s: f64) -> u64 {
    (time_s * 1e9).round().max(0.0) as u64
}

/// Streams frames into an MCAP file under a temporary name.
pub struct McapFrameWriter {
    path: PathBuf,
    writer: mcap::Writer<AtomicFile>,
    bubbles: u16,
    scene: u16,
    declared: &'static [BubbleColumn],
    optional: Vec<&'static BubbleColumn>,
    /// Whether frames' film thicknesses are checked before they are written (see
    /// [`super::ParquetFrameWriter`]).
    pub(super) check_values: bool,
}

impl McapFrameWriter {
    /// A file with the required columns.
    pub fn create(path: &Path) -> Result<Self, FormatError> {
        Self::create_with_optional(path, &[])
    }

    /// A file with the required columns and the optional columns named in `optional`
    /// (declared in [`COLUMNS`], and in the file's `foam.BubbleFrame` schema); every
    /// frame must then give their values
    /// ([`write_frame_with_optional`](Self::write_frame_with_optional)). The film columns
    /// come from each frame's [`BubbleFrame::films`], as for
    /// [`ParquetFrameWriter::create_with_optional`](super::ParquetFrameWriter::create_with_optional).
    pub fn create_with_optional(path: &Path, optional: &[&str]) -> Result<Self, FormatError> {
        Self::create_as(path, COLUMNS, optional)
    }

    pub(crate) fn create_as(
        path: &Path,
        declared: &'static [BubbleColumn],
        optional: &[&str],
    ) -> Result<Self, FormatError> {
        let optional = optional_columns(path, declared, optional)?;
        let file = AtomicFile::create(path)?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile("")
            .library(crate::meta::producer("foam-formats"))
            .chunk_size(Some(256 << 10))
            .create(file)
            .map_err(|e| mcap_err(path, e))?;
        let s1 = writer
            .add_schema(
                frame_msg::MESSAGE,
                "protobuf",
                &frame_msg::descriptor(declared, &optional),
            )
            .map_err(|e| mcap_err(path, e))?;
        let s2 = writer
            .add_schema(
                "foxglove.SceneUpdate",
                "protobuf",
                &proto::scene_update_descriptor(),
            )
            .map_err(|e| mcap_err(path, e))?;
        let bubbles = writer
            .add_channel(s1, BUBBLES_TOPIC, "protobuf", &BTreeMap::new())
            .map_err(|e| mcap_err(path, e))?;
        let scene = writer
            .add_channel(s2, SCENE_TOPIC, "protobuf", &BTreeMap::new())
            .map_err(|e| mcap_err(path, e))?;
        Ok(McapFrameWriter {
            path: path.to_path_buf(),
            writer,
            bubbles,
            scene,
            declared,
            optional,
            check_values: true,
        })
    }

    /// Appends one frame: the table, and a scene of spheres plus the visible objects.
    pub fn write_frame(
        &mut self,
        f: &BubbleFrame,
        objects: &[GeomObject],
    ) -> Result<(), FormatError> {
        self.write_frame_with_optional(f, objects, &OptionalColumns::new())
    }

    /// Appends one frame with the values of the file's optional columns.
    pub fn write_frame_with_optional(
        &mut self,
        f: &BubbleFrame,
        objects: &[GeomObject],
        extra: &OptionalColumns,
    ) -> Result<(), FormatError> {
        let columns = frame_values(self.declared, &self.optional, f, extra, self.check_values)
            .map_err(|e| FormatError::invalid(&self.path, e))?;
        let t = log_time_ns(f.time_s);
        // `frame` and `time_s` are the message's scalar fields 1 and 2.
        let refs: Vec<_> = columns
            .iter()
            .zip(self.declared)
            .map(|(v, c)| v.as_ref().filter(|_| c.per_row()))
            .collect();
        let table = frame_msg::encode(f.frame, f.time_s, &refs);
        let header = |channel_id| mcap::records::MessageHeader {
            channel_id,
            sequence: f.frame,
            log_time: t,
            publish_time: t,
        };
        self.writer
            .write_to_known_channel(&header(self.bubbles), &table)
            .map_err(|e| mcap_err(&self.path, e))?;
        let scene = scene_update(f, objects);
        self.writer
            .write_to_known_channel(&header(self.scene), &scene.encode_to_vec())
            .map_err(|e| mcap_err(&self.path, e))
    }

    /// Writes the metadata records and the summary, then renames into place at `dest`.
    /// `meta.schema` may not be older than the file's columns need
    /// ([`written_schema`](super::written_schema)).
    pub fn finish(mut self, meta: &BubblesMeta, dest: &Path) -> Result<(), FormatError> {
        check_entry_schema(&self.path, meta, &self.optional)?;
        let json = serde_json::to_string(meta).expect("metadata serialises");
        let records = [
            ("foam", BTreeMap::from([("json".to_string(), json)])),
            (
                "scene",
                BTreeMap::from([
                    ("file".to_string(), meta.scene_file.clone()),
                    ("text".to_string(), meta.scene.clone()),
                ]),
            ),
        ];
        for (name, metadata) in records {
            self.writer
                .write_metadata(&mcap::records::Metadata {
                    name: name.into(),
                    metadata,
                })
                .map_err(|e| mcap_err(&self.path, e))?;
        }
        self.writer.finish().map_err(|e| mcap_err(&self.path, e))?;
        self.writer.into_inner().commit_as(dest)
    }
}

fn v3(v: Vec3) -> Option<Vector3> {
    Some(Vector3 {
        x: v.x,
        y: v.y,
        z: v.z,
    })
}

/// The rotation taking +z to `n` (unit), as a quaternion.
fn z_to(n: Vec3) -> Quaternion {
    let z = Vec3::z();
    let c = z.dot(&n);
    if c < -0.999_999 {
        return Quaternion {
            x: 1.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
    }
    let axis = z.cross(&n);
    let q = [axis.x, axis.y, axis.z, 1.0 + c];
    let len = q.iter().map(|a| a * a).sum::<f64>().sqrt();
    Quaternion {
        x: q[0] / len,
        y: q[1] / len,
        z: q[2] / len,
        w: q[3] / len,
    }
}

const IDENTITY: Quaternion = Quaternion {
    x: 0.0,
    y: 0.0,
    z: 0.0,
    w: 1.0,
};

fn prim(center: Vec3, orientation: Quaternion, size: Vec3, color: Color) -> Primitive {
    Primitive {
        pose: Some(Pose {
            position: v3(center),
            orientation: Some(orientation),
        }),
        size: v3(size),
        color: Some(color),
    }
}

/// Bubbles as spheres of their true size (Foxglove's `size` is a diameter); sphere
/// obstacles as spheres, boxes as translucent cubes, planes as thin squares twice the
/// foam's extent.
fn scene_update(f: &BubbleFrame, objects: &[GeomObject]) -> SceneUpdate {
    let stamp = Some(Timestamp {
        seconds: (f.time_s.floor()) as i64,
        nanos: ((f.time_s - f.time_s.floor()) * 1e9)
            .round()
            .min(999_999_999.0) as i32,
    });
    let bubble = Color {
        r: 0.75,
        g: 0.85,
        b: 1.0,
        a: 0.55,
    };
    let spheres = f
        .pos
        .iter()
        .zip(&f.radius)
        .map(|(p, r)| prim(*p, IDENTITY, Vec3::repeat(2.0 * r), bubble))
        .collect();
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for p in &f.pos {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let extent = if f.is_empty() {
        2.0
    } else {
        2.0 * (hi - lo).norm().max(1e-3)
    };
    let solid = Color {
        r: 0.6,
        g: 0.55,
        b: 0.5,
        a: 1.0,
    };
    let glass = Color {
        r: 0.8,
        g: 0.85,
        b: 0.9,
        a: 0.15,
    };
    let (mut obj_spheres, mut cubes) = (vec![], vec![]);
    for o in objects.iter().filter(|o| o.visible) {
        match &o.shape {
            Shape::Sphere { center, radius } => {
                obj_spheres.push(prim(*center, IDENTITY, Vec3::repeat(2.0 * radius), solid))
            }
            Shape::Box { min, max, .. } => {
                cubes.push(prim((min + max) * 0.5, IDENTITY, max - min, glass))
            }
            Shape::Plane(p) => cubes.push(prim(
                p.point - p.normal * (extent * 0.0025),
                z_to(p.normal),
                Vec3::new(extent, extent, extent * 0.005),
                solid,
            )),
            Shape::Convex { planes } => {
                for p in planes {
                    cubes.push(prim(
                        p.point,
                        z_to(p.normal),
                        Vec3::new(extent * 0.5, extent * 0.5, extent * 0.002),
                        glass,
                    ));
                }
            }
        }
    }
    let entity = |id: &str, spheres, cubes| SceneEntity {
        timestamp: stamp.clone(),
        frame_id: "world".into(),
        id: id.into(),
        lifetime: None,
        frame_locked: false,
        cubes,
        spheres,
    };
    SceneUpdate {
        deletions: vec![],
        entities: vec![
            entity("bubbles", spheres, vec![]),
            entity("objects", obj_spheres, cubes),
        ],
    }
}

/// Reads frames from a mapped MCAP file through its summary's chunk index.
///
/// A damaged file must not make the reader trust a size it reads: before the summary is
/// parsed its CRC (in the footer) is checked, so chunk indexes are what the writer wrote;
/// the `foam` metadata record is parsed here with every length checked against the bytes
/// that are there; and chunks are decoded by mcap's indexed reader with a record length
/// limit ([`Reader::chunk_limit`]), so no chunk or record size can ask for more memory than
/// that.
pub struct Reader {
    declared: &'static [BubbleColumn],
    /// Which declared columns the file's `foam.BubbleFrame` schema has.
    present: Vec<bool>,
    map: memmap2::Mmap,
    summary: mcap::Summary,
    /// The largest chunk (compressed or not) and record the reader decodes.
    chunk_limit: usize,
    /// Bytes of the file decoded so far: the summary section and the chunks streamed.
    pub bytes_read: std::sync::atomic::AtomicU64,
}

const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// A footer record: opcode, length, summary_start, summary_offset_start, summary_crc.
const FOOTER_RECORD: usize = 1 + 8 + 20;

fn le_u64(b: &[u8], at: usize) -> Option<u64> {
    Some(u64::from_le_bytes(
        b.get(at..at.checked_add(8)?)?.try_into().ok()?,
    ))
}

fn le_u32(b: &[u8], at: usize) -> Option<u32> {
    Some(u32::from_le_bytes(
        b.get(at..at.checked_add(4)?)?.try_into().ok()?,
    ))
}

/// Checks the end magic and the footer; returns where the summary starts after checking
/// the summary section against the footer's CRC (when the writer computed one; ours does).
fn check_footer(map: &[u8]) -> Result<u64, String> {
    let n = map.len();
    if n < 2 * MAGIC.len() + FOOTER_RECORD || !map.starts_with(MAGIC) || !map.ends_with(MAGIC) {
        return Err("MCAP file without its closing magic: truncated or unfinished".into());
    }
    let at = n - MAGIC.len() - FOOTER_RECORD;
    if map[at] != 0x02 || le_u64(map, at + 1) != Some(20) {
        return Err("MCAP file without a footer record: truncated or damaged".into());
    }
    let summary_start = le_u64(map, at + 9).unwrap_or(0);
    let crc = le_u32(map, at + 25).unwrap_or(0);
    if summary_start == 0 {
        return Err("MCAP file without a summary section (truncated or unfinished)".into());
    }
    if summary_start < MAGIC.len() as u64 || summary_start > at as u64 {
        return Err(format!(
            "the MCAP footer puts the summary at byte {summary_start}, outside the file: damaged"
        ));
    }
    if crc != 0 {
        let covered = &map[summary_start as usize..n - MAGIC.len() - 4];
        if crc32fast::hash(covered) != crc {
            return Err(
                "the MCAP summary section does not match its CRC: the file is damaged".into(),
            );
        }
    }
    Ok(summary_start)
}

/// A length-prefixed string at `*at` inside `b`, moving `*at` past it.
fn mcap_string<'a>(b: &'a [u8], at: &mut usize) -> Option<&'a str> {
    let len = le_u32(b, *at)? as usize;
    let start = at.checked_add(4)?;
    let s = b.get(start..start.checked_add(len)?)?;
    *at = start + len;
    std::str::from_utf8(s).ok()
}

/// The `name` metadata record at `offset`, as `(key, value)` pairs; every length is checked
/// against the record and the file before anything is read or allocated.
fn metadata_record(
    map: &[u8],
    offset: u64,
    name: &str,
) -> Result<BTreeMap<String, String>, String> {
    let damaged = || format!("the `{name}` metadata record is damaged");
    let at = usize::try_from(offset).map_err(|_| damaged())?;
    if map.get(at) != Some(&0x0C) {
        return Err(damaged());
    }
    let len = le_u64(map, at + 1).ok_or_else(damaged)?;
    let body_start = at + 9;
    let body = usize::try_from(len)
        .ok()
        .and_then(|l| map.get(body_start..body_start.checked_add(l)?))
        .ok_or_else(damaged)?;
    let mut p = 0;
    if mcap_string(body, &mut p) != Some(name) {
        return Err(damaged());
    }
    let map_len = le_u32(body, p).ok_or_else(damaged)? as usize;
    p += 4;
    let entries = body
        .get(p..p.checked_add(map_len).ok_or_else(damaged)?)
        .ok_or_else(damaged)?;
    let mut out = BTreeMap::new();
    let mut q = 0;
    while q < entries.len() {
        let k = mcap_string(entries, &mut q).ok_or_else(damaged)?;
        let v = mcap_string(entries, &mut q).ok_or_else(damaged)?;
        out.insert(k.to_string(), v.to_string());
    }
    Ok(out)
}

impl Reader {
    pub fn open(
        path: &Path,
        declared: &'static [BubbleColumn],
    ) -> Result<(BubblesMeta, Reader), FormatError> {
        let file =
            std::fs::File::open(path).map_err(|e| FormatError::io("cannot open", path, e))?;
        // SAFETY: the file is only read; a concurrent writer would at worst give a decode
        // error, which is reported. (Truncating a file while it is mapped is the one thing
        // that can still end the process: SIGBUS. The stages never do that to their inputs.)
        let map = unsafe { memmap2::Mmap::map(&file) }
            .map_err(|e| FormatError::io("cannot map", path, e))?;
        let bad = |what: String| FormatError::invalid(path, what);
        let summary_start = check_footer(&map).map_err(bad)?;
        let summary = mcap::Summary::read(&map)
            .map_err(|e| bad(format!("not a readable MCAP file ({e})")))?
            .ok_or_else(|| {
                bad("MCAP file without a summary section (truncated or unfinished)".into())
            })?;
        let idx = summary
            .metadata_indexes
            .iter()
            .find(|m| m.name == "foam")
            .ok_or_else(|| {
                bad(
                    "MCAP file without the `foam` metadata record: not a foam.bubbles/1 file"
                        .into(),
                )
            })?;
        let md = metadata_record(&map, idx.offset, "foam").map_err(bad)?;
        let json = md
            .get("json")
            .ok_or_else(|| bad("the `foam` metadata record has no `json` entry".into()))?;
        let (meta, version) = BubblesMeta::from_json(path, json)?;
        let channel = summary
            .channels
            .values()
            .find(|c| c.topic == BUBBLES_TOPIC)
            .ok_or_else(|| bad(format!("MCAP file without the {BUBBLES_TOPIC} channel")))?;
        let schema = channel
            .schema
            .as_ref()
            .filter(|s| s.encoding == "protobuf")
            .ok_or_else(|| {
                bad(format!(
                    "the {BUBBLES_TOPIC} channel has no protobuf schema"
                ))
            })?;
        let present = frame_msg::declared_in(declared, version.minor, &schema.data).map_err(bad)?;
        let optional: Vec<&BubbleColumn> = declared
            .iter()
            .zip(&present)
            .filter(|(c, &p)| p && c.is_optional())
            .map(|(c, _)| c)
            .collect();
        check_together(declared, &optional).map_err(bad)?;
        let chunk_limit = Reader::chunk_limit(map.len());
        for c in &summary.chunk_indexes {
            let fits = c
                .chunk_start_offset
                .checked_add(c.chunk_length)
                .is_some_and(|end| end <= summary_start)
                && c.compressed_size <= c.chunk_length;
            if !fits {
                return Err(bad(format!(
                    "an MCAP chunk index points outside the data section (chunk at {}, {} bytes)",
                    c.chunk_start_offset, c.chunk_length
                )));
            }
            if c.uncompressed_size > chunk_limit as u64 {
                return Err(bad(format!(
                    "an MCAP chunk claims {} bytes uncompressed, more than a reader accepts for a file of {} bytes",
                    c.uncompressed_size,
                    map.len()
                )));
            }
        }
        let summary_bytes = (map.len() as u64).saturating_sub(summary_start);
        Ok((
            meta,
            Reader {
                declared,
                present,
                map,
                summary,
                chunk_limit,
                bytes_read: summary_bytes.into(),
            },
        ))
    }

    /// The largest chunk a file of `file_len` bytes may hold uncompressed: 64 times its
    /// size, at least 64 MiB. Frames are doubles that zstd compresses about 2:1, so a real
    /// file stays far below; a damaged or crafted size above it is refused, not allocated.
    pub fn chunk_limit(file_len: usize) -> usize {
        file_len.saturating_mul(64).max(64 << 20)
    }

    pub fn read_frame(
        &self,
        path: &Path,
        info: &FrameInfo,
    ) -> Result<(BubbleFrame, OptionalColumns), FormatError> {
        use mcap::sans_io::{IndexedReadEvent, IndexedReader, IndexedReaderOptions};
        use std::sync::atomic::Ordering::Relaxed;
        let t = log_time_ns(info.time_s);
        let bad =
            |what: String| FormatError::invalid(path, format!("frame {}: {what}", info.frame));
        let options = IndexedReaderOptions::new()
            .include_topics([BUBBLES_TOPIC])
            .starting_at(t)
            .ending_at(t)
            .with_record_length_limit(self.chunk_limit);
        let mut reader = IndexedReader::new_with_options(&self.summary, options)
            .map_err(|e| bad(format!("cannot index the chunks ({e})")))?;
        while let Some(event) = reader.next_event() {
            match event.map_err(|e| bad(format!("cannot read chunk ({e})")))? {
                IndexedReadEvent::ReadChunkRequest { offset, length } => {
                    let data = usize::try_from(offset)
                        .ok()
                        .and_then(|o| self.map.get(o..o.checked_add(length)?))
                        .ok_or_else(|| bad("a chunk lies outside the file".into()))?;
                    self.bytes_read.fetch_add(length as u64, Relaxed);
                    reader
                        .insert_chunk_record_data(offset, data)
                        .map_err(|e| bad(format!("cannot read chunk ({e})")))?;
                }
                IndexedReadEvent::Message { header, data } => {
                    if header.sequence != info.frame {
                        continue;
                    }
                    let d = frame_msg::decode(self.declared, &self.present, data)
                        .map_err(|e| bad(format!("cannot decode {} ({e})", frame_msg::MESSAGE)))?;
                    return assemble(self.declared, d.frame, d.time_s, d.columns).map_err(bad);
                }
            }
        }
        Err(bad("no /bubbles message for it".into()))
    }
}
