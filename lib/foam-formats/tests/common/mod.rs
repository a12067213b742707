//! What the readers' damaged-file and fuzz tests share besides the sample files (those
//! are foam-testkit's, `fixture::write_sample_run` and `write_sample_geometry`, of every
//! version): a seed table as another tool writes it, and the checks every reader must pass
//! on a damaged copy: `Ok`, or an error that names the file; never a panic, never an
//! allocation beyond [`ALLOC_LIMIT`].

#![allow(dead_code)]

use arrow_array::{ArrayRef, Float32Array, Float64Array, Int64Array, RecordBatch, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use foam_formats::bubbles::{read_seed_table, BubblesReader};
use foam_formats::geometry::read_geometry;
use foam_formats::FormatError;
use parquet::arrow::ArrowWriter;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

/// No reader may ask for one allocation larger than this, whatever a file claims: the
/// sample files are a few kilobytes, so anything near this is a size read from a damaged
/// header and trusted.
pub const ALLOC_LIMIT: usize = 256 << 20;

/// The test binary's allocator: the system one, refusing (which aborts the test binary
/// with "memory allocation of N bytes failed") any request over [`ALLOC_LIMIT`],
/// remembering the largest request seen, and counting each thread's heap for
/// [`heap_peak`].
pub struct Bounded;

thread_local! {
    /// Bytes this thread allocated and has not freed (frees of another thread's blocks
    /// count against it: it can go below zero).
    static LIVE: Cell<isize> = const { Cell::new(0) };
    /// The most [`LIVE`] was since [`heap_peak`] last reset it.
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

/// Counts `delta` bytes allocated (freed, if negative) by this thread. Const-initialised
/// thread locals without a destructor never allocate, so the allocator may use them.
fn count(delta: isize) {
    let _ = LIVE.try_with(|live| {
        let now = live.get() + delta;
        live.set(now);
        let _ = PEAK.try_with(|peak| peak.set(peak.get().max(now)));
    });
}

/// Runs `f` and returns its result and the most heap this thread held at once while it
/// ran, beyond what it held before: how much memory a reader (which runs on the caller's
/// thread) took for a file, whatever other tests do meanwhile.
pub fn heap_peak<T>(f: impl FnOnce() -> T) -> (T, usize) {
    let before = LIVE.with(Cell::get);
    PEAK.with(|p| p.set(before));
    let t = f();
    (t, (PEAK.with(Cell::get) - before).max(0) as usize)
}

pub static LARGEST: AtomicUsize = AtomicUsize::new(0);

/// Exploration only: pass requests over the limit through (up to 16 GiB, untouched
/// reservations cost nothing) so one run lists every case instead of aborting at the first.
pub static PASS_THROUGH: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn refuse(size: usize) -> bool {
    size > ALLOC_LIMIT && !(PASS_THROUGH.load(Ordering::Relaxed) && size < 16 << 30)
}

/// `p`, counting `size` bytes when the allocation succeeded.
fn counted(p: *mut u8, size: usize) -> *mut u8 {
    if !p.is_null() {
        count(size as isize);
    }
    p
}

unsafe impl GlobalAlloc for Bounded {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        if refuse(layout.size()) {
            return std::ptr::null_mut();
        }
        counted(unsafe { System.alloc(layout) }, layout.size())
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        if refuse(layout.size()) {
            return std::ptr::null_mut();
        }
        counted(unsafe { System.alloc_zeroed(layout) }, layout.size())
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count(-(layout.size() as isize));
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        if refuse(new_size) {
            return std::ptr::null_mut();
        }
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            count(new_size as isize - layout.size() as isize);
        }
        p
    }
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
