//! Small valid stage files for the damaged-file and fuzz tests, and the checks every
//! reader must pass on a damaged copy: `Ok`, or an error that names the file; never a
//! panic, never an allocation beyond [`ALLOC_LIMIT`].

#![allow(dead_code)]

use arrow_array::{ArrayRef, Float32Array, Float64Array, Int64Array, RecordBatch, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use foam_core::{BubbleFrame, Clip, GeomObject, GeometryFrame, Plane, Shape, Vec3};
use foam_formats::bubbles::{
    read_seed_table, written_schema, BubblesMeta, BubblesReader, FrameInfo, McapFrameWriter,
    ParquetFrameWriter,
};
use foam_formats::geometry::{read_geometry, write_geometry, GeometryMeta};
use foam_formats::FormatError;
use parquet::arrow::ArrowWriter;
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// No reader may ask for one allocation larger than this, whatever a file claims: the
/// sample files are a few kilobytes, so anything near this is a size read from a damaged
/// header and trusted.
pub const ALLOC_LIMIT: usize = 256 << 20;

/// The test binary's allocator: the system one, refusing (which aborts the test binary
/// with "memory allocation of N bytes failed") any request over [`ALLOC_LIMIT`], and
/// remembering the largest request seen.
pub struct Bounded;

pub static LARGEST: AtomicUsize = AtomicUsize::new(0);

/// Exploration only: pass requests over the limit through (up to 16 GiB, untouched
/// reservations cost nothing) so one run lists every case instead of aborting at the first.
pub static PASS_THROUGH: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn refuse(size: usize) -> bool {
    size > ALLOC_LIMIT && !(PASS_THROUGH.load(Ordering::Relaxed) && size < 16 << 30)
}

unsafe impl GlobalAlloc for Bounded {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        if refuse(layout.size()) {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        if refuse(layout.size()) {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        if refuse(new_size) {
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

pub fn bubble_frame(n: usize, k: u32) -> BubbleFrame {
    BubbleFrame {
        films: None,
        frame: k,
        time_s: k as f64 / 25.0,
        id: (0..n as u64).map(|i| 3 * i + k as u64).collect(),
        pos: (0..n)
            .map(|i| Vec3::new(i as f64 * 0.1, 0.5 * k as f64, -1.0 + 1e-3 * i as f64))
            .collect(),
        radius: (0..n).map(|i| 0.03 + 1e-4 * i as f64).collect(),
        vel: vec![Vec3::new(0.0, -1.0, 0.25); n],
        neighbours: (0..n as u32).map(|i| i % 5).collect(),
        contacts: vec![1; n],
    }
}

/// Three frames, the middle one empty.
pub fn bubble_frames() -> Vec<BubbleFrame> {
    vec![bubble_frame(6, 0), bubble_frame(0, 1), bubble_frame(4, 2)]
}

pub fn bubbles_meta(frames: &[BubbleFrame]) -> BubblesMeta {
    BubblesMeta {
        schema: written_schema(&[]),
        producer: "robustness test".into(),
        input_hash: "sha256:00".into(),
        substeps: 7,
        complete: true,
        error: None,
        scene_file: "scene.toml".into(),
        scene: "format = \"foam.scene/1\"\n".into(),
        frames: frames.iter().map(FrameInfo::of).collect(),
        stats: serde_json::Value::Null,
    }
}

/// Writes `bubbles.parquet` and `bubbles.mcap` of [`bubble_frames`] into `dir`.
pub fn write_bubbles(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let frames = bubble_frames();
    let m = bubbles_meta(&frames);
    let (pq, mc) = (dir.join("bubbles.parquet"), dir.join("bubbles.mcap"));
    let mut w = ParquetFrameWriter::create(&pq).unwrap();
    let mut w2 = McapFrameWriter::create(&mc).unwrap();
    let floor = GeomObject {
        name: "floor".into(),
        shape: Shape::Plane(Plane {
            point: Vec3::zeros(),
            normal: Vec3::y(),
        }),
        visible: true,
    };
    for f in &frames {
        w.write_frame(f).unwrap();
        w2.write_frame(f, std::slice::from_ref(&floor)).unwrap();
    }
    w.finish(&m, &pq).unwrap();
    w2.finish(&m, &mc).unwrap();
    (pq, mc)
}

pub fn geometry_frame() -> GeometryFrame {
    let up = Plane {
        point: Vec3::new(0.0, 0.0, 0.0),
        normal: Vec3::y(),
    };
    GeometryFrame {
        frame: 2,
        time_s: 0.08,
        id: vec![1, 4, 9],
        center: vec![
            Vec3::new(0.0, 0.01, 0.0),
            Vec3::new(0.1, 0.2, 0.3),
            Vec3::new(-0.2, 0.02, 0.1),
        ],
        radius: vec![0.03, 0.04, 0.05],
        clip_offsets: vec![0, 1, 1, 2],
        clip: vec![
            Clip {
                plane: up,
                object: 0,
            },
            Clip {
                plane: up,
                object: 0,
            },
        ],
        objects: vec![GeomObject {
            name: "floor".into(),
            shape: Shape::Plane(up),
            visible: true,
        }],
        film_thickness_nm: None,
        far_field: None,
    }
}

pub fn geometry_meta() -> GeometryMeta {
    GeometryMeta {
        producer: "robustness test".into(),
        input_hash: "sha256:00".into(),
        sim_schema: "foam.bubbles/1".into(),
        view_hash: "sha256:01".into(),
        stats: Default::default(),
    }
}

pub fn write_geometry_sample(path: &Path) {
    write_geometry(path, &geometry_frame(), &geometry_meta()).unwrap();
}

/// A seed table as another tool might write it: snappy (pyarrow's default), f32
/// positions, an i64 `frame` column, an extra column, two frames of three rows.
pub fn write_seed_sample(path: &Path) {
    let schema = Arc::new(Schema::new(vec![
        Field::new("frame", DataType::Int64, false),
        Field::new("x", DataType::Float32, false),
        Field::new("y", DataType::Float32, false),
        Field::new("z", DataType::Float32, false),
        Field::new("radius", DataType::Float64, false),
        Field::new("vx", DataType::Float64, false),
        Field::new("vy", DataType::Float64, false),
        Field::new("vz", DataType::Float64, false),
        Field::new("tag", DataType::UInt32, false),
    ]));
    let f32s = |v: [f32; 6]| -> ArrayRef { Arc::new(Float32Array::from(v.to_vec())) };
    let f64s = |v: [f64; 6]| -> ArrayRef { Arc::new(Float64Array::from(v.to_vec())) };
    let batch = RecordBatch::try_new(
        schema.clone(),
        vec![
            Arc::new(Int64Array::from(vec![0, 0, 0, 5, 5, 5])),
            f32s([0.0, 0.1, 0.2, 0.0, 0.1, 0.2]),
            f32s([0.5; 6]),
            f32s([0.0, 0.0, 0.0, 0.1, 0.1, 0.1]),
            f64s([0.03; 6]),
            f64s([0.0; 6]),
            f64s([-0.1; 6]),
            f64s([0.0; 6]),
            Arc::new(UInt32Array::from(vec![1, 2, 3, 4, 5, 6])),
        ],
    )
    .unwrap();
    let props = parquet::file::properties::WriterProperties::builder()
        .set_compression(parquet::basic::Compression::SNAPPY)
        .build();
    let mut w =
        ArrowWriter::try_new(std::fs::File::create(path).unwrap(), schema, Some(props)).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
}

/// The error must name the file and carry exit code 1, or 3 for a version this build
/// does not read (a damaged version digit is a legitimate other version).
pub fn check_error(path: &Path, e: &FormatError, what: &str) {
    let msg = e.to_string();
    assert!(
        msg.contains(&path.display().to_string()),
        "{what}: the error names the file: {msg}"
    );
    match e.exit_code() {
        1 => {}
        3 => assert!(
            matches!(e, FormatError::UnsupportedVersion { .. }),
            "{what}: {msg}"
        ),
        c => panic!("{what}: exit code {c}: {msg}"),
    }
}

/// Opens a bubbles file and reads every frame its index lists: each step is `Ok` or an
/// error naming the file. Returns whether everything read.
pub fn read_bubbles_fully(path: &Path, what: &str) -> bool {
    match BubblesReader::open(path) {
        Err(e) => {
            check_error(path, &e, what);
            false
        }
        Ok(r) => {
            let mut ok = true;
            let first = r.first_frame();
            for k in first..first.saturating_add(r.frame_count().min(1000)) {
                if let Err(e) = r.read_frame(k) {
                    check_error(path, &e, &format!("{what}, frame {k}"));
                    ok = false;
                }
            }
            ok
        }
    }
}

pub fn read_geometry_checked(path: &Path, what: &str) -> bool {
    match read_geometry(path) {
        Err(e) => {
            check_error(path, &e, what);
            false
        }
        Ok(_) => true,
    }
}

pub fn read_seed_checked(path: &Path, frame: Option<u64>, what: &str) -> bool {
    match read_seed_table(path, frame) {
        Err(e) => {
            check_error(path, &e, what);
            false
        }
        Ok(_) => true,
    }
}

/// Runs `f`, failing the test (instead of aborting a long run) when it panics.
pub fn no_panic<T>(what: &str, f: impl FnOnce() -> T) -> T {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(t) => t,
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!("{what}: panicked: {msg}")
        }
    }
}
