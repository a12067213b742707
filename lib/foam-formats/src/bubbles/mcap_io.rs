//! The MCAP encoding of `foam.bubbles/1`, for Foxglove and other robotics tools.

use super::proto::{
    self, BubbleFrameMsg, Color, Pose, Primitive, Quaternion, SceneEntity, SceneUpdate, Timestamp,
    Vector3,
};
use super::{BubblesMeta, FrameInfo};
use crate::{AtomicFile, FormatError};
use foam_core::{BubbleFrame, GeomObject, Shape, Vec3};
use prost::Message;
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub const BUBBLES_TOPIC: &str = "/bubbles";
pub const SCENE_TOPIC: &str = "/foam/scene";

fn mcap_err(path: &Path, e: mcap::McapError) -> FormatError {
    FormatError::invalid(path, format!("MCAP write failed ({})", crate::chain(&e)))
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
}

impl McapFrameWriter {
    pub fn create(path: &Path) -> Result<Self, FormatError> {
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
                "foam.BubbleFrame",
                "protobuf",
                &proto::bubble_frame_descriptor(),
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
        })
    }

    /// Appends one frame: the table, and a scene of spheres plus the visible objects.
    pub fn write_frame(
        &mut self,
        f: &BubbleFrame,
        objects: &[GeomObject],
    ) -> Result<(), FormatError> {
        let t = log_time_ns(f.time_s);
        let table = BubbleFrameMsg {
            frame: f.frame,
            time_s: f.time_s,
            id: f.id.clone(),
            x: f.pos.iter().map(|p| p.x).collect(),
            y: f.pos.iter().map(|p| p.y).collect(),
            z: f.pos.iter().map(|p| p.z).collect(),
            radius: f.radius.clone(),
            vx: f.vel.iter().map(|p| p.x).collect(),
            vy: f.vel.iter().map(|p| p.y).collect(),
            vz: f.vel.iter().map(|p| p.z).collect(),
            neighbours: f.neighbours.clone(),
            contacts: f.contacts.clone(),
        };
        let header = |channel_id| mcap::records::MessageHeader {
            channel_id,
            sequence: f.frame,
            log_time: t,
            publish_time: t,
        };
        self.writer
            .write_to_known_channel(&header(self.bubbles), &table.encode_to_vec())
            .map_err(|e| mcap_err(&self.path, e))?;
        let scene = scene_update(f, objects);
        self.writer
            .write_to_known_channel(&header(self.scene), &scene.encode_to_vec())
            .map_err(|e| mcap_err(&self.path, e))
    }

    /// Writes the metadata records and the summary, then renames into place at `dest`.
    pub fn finish(mut self, meta: &BubblesMeta, dest: &Path) -> Result<(), FormatError> {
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
pub struct Reader {
    map: memmap2::Mmap,
    summary: mcap::Summary,
    /// Bytes of the file decoded so far: the summary section and the chunks streamed.
    pub bytes_read: std::sync::atomic::AtomicU64,
}

impl Reader {
    pub fn open(path: &Path) -> Result<(BubblesMeta, Reader), FormatError> {
        let file =
            std::fs::File::open(path).map_err(|e| FormatError::io("cannot open", path, e))?;
        // SAFETY: the file is only read; a concurrent writer would at worst give a decode
        // error, which is reported.
        let map = unsafe { memmap2::Mmap::map(&file) }
            .map_err(|e| FormatError::io("cannot map", path, e))?;
        let bad = |what: String| FormatError::invalid(path, what);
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
        let md = mcap::read::metadata(&map, idx)
            .map_err(|e| bad(format!("cannot read the `foam` metadata record ({e})")))?;
        let json = md
            .metadata
            .get("json")
            .ok_or_else(|| bad("the `foam` metadata record has no `json` entry".into()))?;
        let meta = BubblesMeta::from_json(path, json)?;
        if !summary.channels.values().any(|c| c.topic == BUBBLES_TOPIC) {
            return Err(bad(format!(
                "MCAP file without the {BUBBLES_TOPIC} channel"
            )));
        }
        let footer = mcap::read::footer(&map)
            .map_err(|e| bad(format!("cannot read the MCAP footer ({e})")))?;
        let summary_bytes = (map.len() as u64).saturating_sub(footer.summary_start);
        Ok((
            meta,
            Reader {
                map,
                summary,
                bytes_read: summary_bytes.into(),
            },
        ))
    }

    pub fn read_frame(&self, path: &Path, info: &FrameInfo) -> Result<BubbleFrame, FormatError> {
        let t = log_time_ns(info.time_s);
        let bad =
            |what: String| FormatError::invalid(path, format!("frame {}: {what}", info.frame));
        for chunk in self
            .summary
            .chunk_indexes
            .iter()
            .filter(|c| c.message_start_time <= t && t <= c.message_end_time)
        {
            let messages = self
                .summary
                .stream_chunk(&self.map, chunk)
                .map_err(|e| bad(format!("cannot read chunk ({e})")))?;
            for m in messages {
                let m = m.map_err(|e| bad(format!("cannot read message ({e})")))?;
                if m.channel.topic != BUBBLES_TOPIC || m.sequence != info.frame {
                    continue;
                }
                let msg = BubbleFrameMsg::decode(Cow::as_ref(&m.data))
                    .map_err(|e| bad(format!("cannot decode foam.BubbleFrame ({e})")))?;
                return from_msg(msg).map_err(bad);
            }
        }
        Err(bad("no /bubbles message for it".into()))
    }
}

fn from_msg(m: BubbleFrameMsg) -> Result<BubbleFrame, String> {
    let n = m.id.len();
    let lens = [
        m.x.len(),
        m.y.len(),
        m.z.len(),
        m.radius.len(),
        m.vx.len(),
        m.vy.len(),
        m.vz.len(),
        m.neighbours.len(),
        m.contacts.len(),
    ];
    if lens.iter().any(|&l| l != n) {
        return Err(format!("columns of unequal length {lens:?} for {n} ids"));
    }
    Ok(BubbleFrame {
        frame: m.frame,
        time_s: m.time_s,
        pos: (0..n).map(|i| Vec3::new(m.x[i], m.y[i], m.z[i])).collect(),
        vel: (0..n)
            .map(|i| Vec3::new(m.vx[i], m.vy[i], m.vz[i]))
            .collect(),
        id: m.id,
        radius: m.radius,
        neighbours: m.neighbours,
        contacts: m.contacts,
    })
}
