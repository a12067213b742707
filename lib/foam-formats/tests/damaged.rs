//! Damaged, empty, foreign, future and lying stage files, through every reader:
//! `BubblesReader` (Parquet and MCAP), `read_geometry` and `read_seed_table`, each sample
//! file in every version foam-testkit writes (so with every column: the films and lineage
//! of bubbles 1.1, the film thicknesses of geometry 1.2, the far field of 1.3). Each is
//! refused with an error that names the file and carries the pipeline's exit code (1, or 3
//! for another version), or (for damage in bytes a reader does not use) reads; never a
//! panic, and never an allocation of what a damaged header claims: the test binary's
//! allocator refuses any request over `common::ALLOC_LIMIT`, which aborts the test, and a
//! lying or foreign file is refused holding little heap (`common::heap_peak`).
//!
//! `FOAM_DAMAGE_ALL=1` flips every bit of every byte instead of one bit of every third.

mod common;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use common::*;
use foam_formats::bubbles::{read_seed_table, BubblesReader};
use foam_formats::geometry::read_geometry;
use foam_testkit::fixture::{
    bubbles_meta, sample_run, write_sample_geometry, write_sample_run, BUBBLES_MINORS,
    GEOMETRY_MINORS,
};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::file::metadata::{FileMetaData, KeyValue, ParquetMetaData, ParquetMetaDataWriter};
use std::path::Path;
use std::sync::Arc;

#[global_allocator]
static ALLOC: Bounded = Bounded;

type Check<'a> = &'a dyn Fn(&Path, &str) -> bool;
type Read<'a> = &'a dyn Fn(&Path) -> Result<(), foam_formats::FormatError>;

fn all() -> bool {
    std::env::var_os("FOAM_DAMAGE_ALL").is_some()
}

/// Every cut point, and single-bit flips (one bit of every third byte, or with
/// `FOAM_DAMAGE_ALL` every bit of every byte); returns how many damaged copies read.
fn damage(bytes: &[u8], p: &Path, seed: u64, check: Check) -> usize {
    let mut read = 0;
    for cut in 0..bytes.len() {
        std::fs::write(p, &bytes[..cut]).unwrap();
        no_panic(&format!("truncated at {cut}"), || {
            assert!(
                !check(p, &format!("truncated at {cut}")),
                "truncated at {cut} of {} read as valid",
                bytes.len()
            )
        });
    }
    let mut rng = foam_core::Rng::seed_from_u64(seed);
    let step = if all() { 1 } else { 3 };
    for k in (0..bytes.len()).step_by(step) {
        let bits: Vec<u32> = if all() {
            (0..8).collect()
        } else {
            vec![rng.below(8) as u32]
        };
        for bit in bits {
            let mut b = bytes.to_vec();
            b[k] ^= 1 << bit;
            std::fs::write(p, &b).unwrap();
            let what = format!("bit {bit} flipped at byte {k}");
            read += no_panic(&what, || check(p, &what)) as usize;
        }
    }
    read
}

/// [`damage`] of the sample run of each bubbles version, in the encoding `ext`, read as
/// `check` reads it; the flips drawn from `seed` and the version.
fn damage_bubbles(ext: &str, seed: u64, check: Check) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(format!("damaged.{ext}"));
    for minor in BUBBLES_MINORS {
        let (pq, mc) = write_sample_run(dir.path(), minor);
        let bytes = std::fs::read(if ext == "mcap" { mc } else { pq }).unwrap();
        damage(&bytes, &p, seed + 10 * minor as u64, &|p, w| {
            check(p, &format!("foam.bubbles/1.{minor}, {w}"))
        });
    }
}

#[test]
fn truncated_and_bit_flipped_bubbles_parquet() {
    damage_bubbles("parquet", 1, &|p, w| read_bubbles_fully(p, w));
}

#[test]
fn truncated_and_bit_flipped_bubbles_mcap() {
    damage_bubbles("mcap", 2, &|p, w| read_bubbles_fully(p, w));
}

#[test]
fn truncated_and_bit_flipped_seed_tables() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("seed.parquet");
    write_seed_sample(&s);
    let bytes = std::fs::read(&s).unwrap();
    let p = dir.path().join("damaged.parquet");
    damage(&bytes, &p, 3, &|p, w| read_seed_checked(p, None, w));
    // A simulation's frame as a seed table.
    damage_bubbles("parquet", 4, &|p, w| read_seed_checked(p, Some(2), w));
}

#[test]
fn truncated_and_bit_flipped_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("g.parquet");
    let p = dir.path().join("damaged.parquet");
    for minor in GEOMETRY_MINORS {
        write_sample_geometry(&s, minor);
        let bytes = std::fs::read(&s).unwrap();
        damage(&bytes, &p, 5 + 10 * minor as u64, &|p, w| {
            read_geometry_checked(p, &format!("foam.geometry/1.{minor}, {w}"))
        });
    }
}

/// Rewrites the Parquet footer of `bytes` with `edit` applied to its metadata (the data
/// pages stay where they are): a footer that lies about the file.
fn refooter(bytes: &[u8], edit: impl FnOnce(ParquetMetaData) -> ParquetMetaData) -> Vec<u8> {
    let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::copy_from_slice(bytes)).unwrap();
    let md = edit(b.metadata().as_ref().clone());
    let footer_len =
        u32::from_le_bytes(bytes[bytes.len() - 8..bytes.len() - 4].try_into().unwrap());
    let mut out = bytes[..bytes.len() - 8 - footer_len as usize].to_vec();
    let mut footer = vec![];
    ParquetMetaDataWriter::new(&mut footer, &md)
        .finish()
        .unwrap();
    out.extend_from_slice(&footer);
    out
}

/// The same metadata, claiming `rows` rows in the file and in every row group.
fn claim_rows(md: ParquetMetaData, rows: i64) -> ParquetMetaData {
    let f = md.file_metadata();
    let file = FileMetaData::new(
        f.version(),
        rows,
        f.created_by().map(str::to_string),
        f.key_value_metadata().cloned(),
        f.schema_descr_ptr(),
        f.column_orders().cloned(),
    );
    let groups = md
        .row_groups()
        .iter()
        .map(|rg| {
            rg.clone()
                .into_builder()
                .set_num_rows(rows)
                .build()
                .unwrap()
        })
        .collect();
    ParquetMetaData::new(file, groups)
}

const TERA: i64 = 1_000_000_000_000;

/// With `FOAM_FUZZ_WRITE_SEEDS=1`, keeps a crafted file in the fuzz corpus as
/// `tests/corpus/fuzz/<target>/crafted-trillion-rows` (the fuzzer replays it, and the
/// foam-sim corpus test feeds the seed-table one to the binary).
fn keep(p: &Path, target: &str) {
    if std::env::var_os("FOAM_FUZZ_WRITE_SEEDS").is_some() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/corpus/fuzz")
            .join(target);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(p, dir.join("crafted-trillion-rows")).unwrap();
    }
}

/// The most heap a reader may hold at once to refuse one of these few-kilobyte files:
/// the refusals here take tens of KiB, a reservation of what a lying header claims
/// megabytes to terabytes.
const REFUSAL_HEAP: usize = 4 << 20;

/// A refusal naming the file with exit code 1, holding at most [`REFUSAL_HEAP`] bytes of
/// heap at once.
fn refused(
    p: &Path,
    what: &str,
    read: impl FnOnce(&Path) -> Result<(), foam_formats::FormatError>,
) {
    let (r, heap) = heap_peak(|| read(p));
    let e = r.expect_err(what);
    assert!(
        heap <= REFUSAL_HEAP,
        "{what}: the reader held {heap} bytes of heap to refuse it: {e}"
    );
    assert_eq!(e.exit_code(), 1, "{what}: {e}");
    assert!(
        e.to_string().contains(&p.display().to_string()),
        "{what}: {e}"
    );
}

fn open_and_read_all(p: &Path) -> Result<(), foam_formats::FormatError> {
    let r = BubblesReader::open(p)?;
    for k in 0..r.frame_count() {
        r.read_frame(r.first_frame() + k)?;
    }
    Ok(())
}

/// The MCAP file `bytes` with its chunk index claiming 10^12 bytes uncompressed, and the
/// summary CRC made to match (a crafted file, not a damaged one).
fn claim_huge_chunk(bytes: &[u8]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    let n = b.len();
    let footer = n - 8 - 29;
    let summary_start = u64::from_le_bytes(b[footer + 9..footer + 17].try_into().unwrap()) as usize;
    let mut at = summary_start;
    let mut patched = false;
    while at < footer {
        let op = b[at];
        let len = u64::from_le_bytes(b[at + 1..at + 9].try_into().unwrap()) as usize;
        if op == 0x08 {
            let end = at + 9 + len;
            b[end - 8..end].copy_from_slice(&(TERA as u64).to_le_bytes());
            patched = true;
        }
        at += 9 + len;
    }
    assert!(patched, "the sample has a chunk index");
    let crc = crc32fast::hash(&b[summary_start..n - 8 - 4]);
    b[n - 12..n - 8].copy_from_slice(&crc.to_le_bytes());
    b
}

#[test]
fn headers_claiming_a_trillion_rows_are_refused_not_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let lie = d.join("lie.parquet");
    let seed_read = |p: &Path| read_seed_table(p, None).map(|_| ());
    // The files kept for the fuzzer and the binaries are the newest version's.
    let newest = |minor, versions: &[u32]| versions.last() == Some(&minor);
    for minor in BUBBLES_MINORS {
        let v = format!("foam.bubbles/1.{minor}");
        let (pq, mc) = write_sample_run(d, minor);
        // A Parquet footer claiming 10^12 rows (file and row groups), each reader.
        std::fs::write(
            &lie,
            refooter(&std::fs::read(&pq).unwrap(), |m| claim_rows(m, TERA)),
        )
        .unwrap();
        if newest(minor, &BUBBLES_MINORS) {
            keep(&lie, "bubbles-parquet");
        }
        refused(
            &lie,
            &format!("{v}, footer num_rows 10^12"),
            open_and_read_all,
        );
        refused(
            &lie,
            &format!("{v} as a seed, footer num_rows 10^12"),
            seed_read,
        );
        // A `foam` entry whose frame index claims 10^12 rows, both encodings: the writer
        // writes what it is given.
        let frames = sample_run(minor);
        let mut m = bubbles_meta(&frames, "", "");
        m.frames[2].rows = TERA as u64;
        let (hpq, hmc) = (d.join("huge.parquet"), d.join("huge.mcap"));
        foam_testkit::fixture::write_bubbles_parquet(&hpq, &frames, &m);
        foam_testkit::fixture::write_bubbles_mcap(&hmc, &frames, &m);
        for p in [hpq, hmc] {
            refused(
                &p,
                &format!("{v}, a foam entry claiming 10^12 rows"),
                open_and_read_all,
            );
        }
        // An MCAP chunk index claiming 10^12 bytes uncompressed.
        let p = d.join("chunk.mcap");
        std::fs::write(&p, claim_huge_chunk(&std::fs::read(&mc).unwrap())).unwrap();
        if newest(minor, &BUBBLES_MINORS) {
            keep(&p, "bubbles-mcap");
        }
        refused(
            &p,
            &format!("{v}, an MCAP chunk of 10^12 bytes"),
            open_and_read_all,
        );
    }
    let seed = d.join("seed.parquet");
    write_seed_sample(&seed);
    std::fs::write(
        &lie,
        refooter(&std::fs::read(&seed).unwrap(), |m| claim_rows(m, TERA)),
    )
    .unwrap();
    keep(&lie, "seed-table");
    refused(&lie, "seed table, footer num_rows 10^12", seed_read);
    // Within the seed limit in the file total, but a row group claiming 10^12.
    std::fs::write(
        &lie,
        refooter(&std::fs::read(&seed).unwrap(), |m| {
            let groups = m
                .row_groups()
                .iter()
                .map(|rg| {
                    rg.clone()
                        .into_builder()
                        .set_num_rows(TERA)
                        .build()
                        .unwrap()
                })
                .collect();
            ParquetMetaData::new(m.file_metadata().clone(), groups)
        }),
    )
    .unwrap();
    refused(&lie, "seed table, row group of 10^12", seed_read);
    let g = d.join("g.parquet");
    for minor in GEOMETRY_MINORS {
        write_sample_geometry(&g, minor);
        std::fs::write(
            &lie,
            refooter(&std::fs::read(&g).unwrap(), |m| claim_rows(m, TERA)),
        )
        .unwrap();
        if newest(minor, &GEOMETRY_MINORS) {
            keep(&lie, "geometry");
        }
        refused(
            &lie,
            &format!("foam.geometry/1.{minor}, footer num_rows 10^12"),
            |p| read_geometry(p).map(|_| ()),
        );
    }
}

fn plain_table(p: &Path, fields: Vec<Field>, columns: Vec<ArrayRef>, foam: Option<String>) {
    let schema = Arc::new(Schema::new(fields));
    let batch = RecordBatch::try_new(schema.clone(), columns).unwrap();
    let mut w = ArrowWriter::try_new(std::fs::File::create(p).unwrap(), schema, None).unwrap();
    w.write(&batch).unwrap();
    if let Some(json) = foam {
        w.append_key_value_metadata(KeyValue::new("foam".into(), json));
    }
    w.close().unwrap();
}

fn f64s(v: &[f64]) -> ArrayRef {
    Arc::new(Float64Array::from(v.to_vec()))
}

#[test]
fn foreign_wrong_schema_future_and_non_files_are_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let bubbles = |p: &Path| open_and_read_all(p);
    let seed = |p: &Path| read_seed_table(p, None).map(|_| ());
    let geometry = |p: &Path| read_geometry(p).map(|_| ());
    let readers: [(&str, Read); 3] = [
        ("bubbles", &bubbles),
        ("seed", &seed),
        ("geometry", &geometry),
    ];
    let png = d.join("picture.parquet");
    std::fs::write(
        &png,
        b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x01\0\0\0\x01\x08\x02\0\0\0",
    )
    .unwrap();
    let empty = d.join("empty.parquet");
    std::fs::write(&empty, b"").unwrap();
    let text = d.join("scene.toml");
    std::fs::write(&text, b"format = \"foam.scene/1\"\n").unwrap();
    for (name, read) in readers {
        for (p, what) in [
            (&png, "a PNG"),
            (&empty, "a zero-length file"),
            (&text, "a text file"),
            (&d.to_path_buf(), "a directory"),
            (&d.join("missing.parquet"), "a missing file"),
        ] {
            refused(p, &format!("{name}: {what}"), read);
        }
    }
    // Parquet that is not ours: no `foam` entry; the entry with other columns; with our
    // columns of other types.
    let p = d.join("other.parquet");
    let entry = serde_json::to_string(&bubbles_meta(&sample_run(0), "", "")).unwrap();
    plain_table(
        &p,
        vec![Field::new("x", DataType::Float64, false)],
        vec![f64s(&[1.0])],
        None,
    );
    refused(&p, "bubbles: no foam entry", bubbles);
    refused(&p, "geometry: no foam entry", geometry);
    refused(&p, "seed: no y, z, radius", seed);
    plain_table(
        &p,
        vec![Field::new("x", DataType::Float64, false)],
        vec![f64s(&[1.0])],
        Some(entry.clone()),
    );
    refused(&p, "bubbles: other columns", bubbles);
    let names: Vec<&str> = foam_formats::bubbles::COLUMNS
        .iter()
        .map(|c| c.name)
        .collect();
    let fields: Vec<Field> = names
        .iter()
        .map(|n| {
            Field::new(
                *n,
                if *n == "id" {
                    DataType::Utf8
                } else {
                    DataType::Float64
                },
                false,
            )
        })
        .collect();
    let columns: Vec<ArrayRef> = names
        .iter()
        .map(|n| -> ArrayRef {
            if *n == "id" {
                Arc::new(StringArray::from(vec!["a"]))
            } else {
                f64s(&[1.0])
            }
        })
        .collect();
    plain_table(&p, fields, columns, Some(entry));
    let e = open_and_read_all(&p).unwrap_err();
    assert!(
        e.to_string()
            .contains("column `frame` is Float64, expected UInt32"),
        "{e}"
    );
    // A seed table whose radius is text, and one with a null.
    plain_table(
        &p,
        ["x", "y", "z", "radius"]
            .map(|n| {
                Field::new(
                    n,
                    if n == "radius" {
                        DataType::Utf8
                    } else {
                        DataType::Float64
                    },
                    false,
                )
            })
            .to_vec(),
        vec![
            f64s(&[0.0]),
            f64s(&[0.0]),
            f64s(&[0.0]),
            Arc::new(StringArray::from(vec!["big"])),
        ],
        None,
    );
    let e = read_seed_table(&p, None).unwrap_err();
    assert!(
        e.to_string()
            .contains("column `radius` is Utf8, expected a number type"),
        "{e}"
    );
    plain_table(
        &p,
        ["x", "y", "z", "radius"]
            .map(|n| Field::new(n, DataType::UInt32, true))
            .to_vec(),
        ["x", "y", "z", "radius"]
            .map(|_| -> ArrayRef { Arc::new(UInt32Array::from(vec![Some(1), None])) })
            .to_vec(),
        None,
    );
    let e = read_seed_table(&p, None).unwrap_err();
    assert!(e.to_string().contains("null values"), "{e}");
    // Another major version: exit 3, naming both versions, either encoding.
    let frames = sample_run(0);
    let mut m = bubbles_meta(&frames, "", "");
    m.schema = "foam.bubbles/2".into();
    let p = d.join("future.parquet");
    let mut w = foam_formats::bubbles::ParquetFrameWriter::create(&p).unwrap();
    w.write_frame(&frames[0]).unwrap();
    w.finish(&m, &p).unwrap();
    let q = d.join("future.mcap");
    let mut w = foam_formats::bubbles::McapFrameWriter::create(&q).unwrap();
    w.write_frame(&frames[0], &[]).unwrap();
    w.finish(&m, &q).unwrap();
    for f in [&p, &q] {
        let e = BubblesReader::open(f).err().unwrap();
        assert_eq!(e.exit_code(), 3, "{e}");
        let msg = e.to_string();
        assert!(
            msg.contains("\"foam.bubbles/2\"")
                && msg.contains(&format!("\"{}\"", foam_formats::bubbles::SCHEMA))
                && msg.contains(&f.display().to_string()),
            "{msg}"
        );
    }
}

#[test]
fn regression_a_flipped_bit_in_the_data_is_refused_by_the_reader_not_by_the_next_writer() {
    // Found by the foam-geom corpus test: a flip in a Parquet data page turned an id into
    // another number; the reader returned the frame and foam-geom failed writing its own
    // output ("cannot write an inconsistent geometry frame: ids not strictly increasing"),
    // naming the wrong file. The reader now checks every frame it returns.
    let dir = tempfile::tempdir().unwrap();
    let frames = sample_run(0);
    let mut bad = frames.clone();
    bad[0].id.swap(1, 2);
    let m = bubbles_meta(&bad, "", "");
    let p = dir.path().join("unsorted.parquet");
    let mut w = foam_formats::bubbles::ParquetFrameWriter::create(&p).unwrap();
    for f in &bad {
        w.write_frame(f).unwrap();
    }
    w.finish(&m, &p).unwrap();
    let e = BubblesReader::open(&p).unwrap().read_frame(0).unwrap_err();
    assert!(e.to_string().contains("ids not strictly increasing"), "{e}");
    assert!(e.to_string().contains(&p.display().to_string()), "{e}");
    let mut bad = frames;
    bad[2].radius[1] = -0.5;
    let mut w = foam_formats::bubbles::ParquetFrameWriter::create(&p).unwrap();
    for f in &bad {
        w.write_frame(f).unwrap();
    }
    w.finish(&bubbles_meta(&bad, "", ""), &p).unwrap();
    let e = BubblesReader::open(&p).unwrap().read_frame(2).unwrap_err();
    assert!(e.to_string().contains("radius -0.5"), "{e}");
}

#[test]
fn regression_mcap_chunk_headers_in_the_data_section_are_not_trusted() {
    // Found by the bit-flip test (before the fix it aborted the process): a flipped length
    // in a chunk record's header made mcap reserve half a gigabyte for the compression
    // name, and a damaged record length inside a decompressed chunk made it zero-fill
    // 8 * 10^18 bytes ("memory allocation failed", an abort, not a panic). The reader now
    // takes chunk sizes only from the CRC-checked summary and decodes with a record length
    // limit. Here: the first chunk's compression-name length and uncompressed size set to
    // absurd values, and a record length inside its data overwritten.
    let dir = tempfile::tempdir().unwrap();
    let (_, mc) = write_sample_run(dir.path(), 0);
    let good = std::fs::read(&mc).unwrap();
    let mut at = 8;
    let chunk = loop {
        let len = u64::from_le_bytes(good[at + 1..at + 9].try_into().unwrap()) as usize;
        if good[at] == 0x06 {
            break at;
        }
        at += 9 + len;
    };
    let body = chunk + 9;
    let p = dir.path().join("chunk-header.mcap");
    for (offset, value) in [
        (body + 28, 0x7fff_ffffu64.to_le_bytes()[..4].to_vec()),
        (body + 16, u64::MAX.to_le_bytes().to_vec()),
        (body + 48, u64::MAX.to_le_bytes().to_vec()),
    ] {
        let mut b = good.clone();
        b[offset..offset + value.len()].copy_from_slice(&value);
        std::fs::write(&p, &b).unwrap();
        no_panic("a lying chunk header", || {
            read_bubbles_fully(&p, "a lying chunk header")
        });
    }
    assert!(LARGEST.load(std::sync::atomic::Ordering::Relaxed) <= ALLOC_LIMIT);
}

#[test]
fn regression_parquet_decoder_panics_are_errors_naming_the_file() {
    // Found by the bit-flip test and kept by the fuzzer (tests/corpus/fuzz/*/caught-*):
    // damaged footers and pages make parquet-rs panic ("column start and length should not
    // be negative", "Decoder for dict should have been set", index out of bounds). The
    // bubbles reader and read_seed_table let the panic escape; now every reader decodes
    // under a guard that turns it into an error naming the file, without printing it.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/corpus/fuzz");
    let mut replayed = 0;
    for target in ["bubbles-parquet", "seed-table", "geometry"] {
        let mut files: Vec<_> = std::fs::read_dir(root.join(target))
            .unwrap()
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                p.file_name()
                    .unwrap()
                    .to_string_lossy()
                    .starts_with("caught-")
            })
            .collect();
        files.sort();
        for f in files {
            let what = f.display().to_string();
            let e = no_panic(&what, || match target {
                "bubbles-parquet" => open_and_read_all(&f).err(),
                "seed-table" => read_seed_table(&f, None).err(),
                _ => read_geometry(&f).err(),
            });
            match e {
                Some(e) => check_error(&f, &e, &what),
                // A seed table is read for its x, y, z, radius, frame, vx, vy, vz
                // columns only: damage in another column does not matter.
                None => assert_eq!(target, "seed-table", "{what} read as valid"),
            }
            replayed += 1;
        }
    }
    assert!(
        replayed >= 6,
        "only {replayed} caught-panic inputs in tests/corpus/fuzz"
    );
}

/// The first page header of the file's first column chunk claims `i32::MAX` bytes
/// uncompressed (its varint rewritten; the page's data shifts, as after a damaged write).
fn claim_huge_page(bytes: &[u8]) -> Vec<u8> {
    let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::copy_from_slice(bytes)).unwrap();
    let (start, _) = b.metadata().row_group(0).column(0).byte_range();
    let at = start as usize;
    // PageHeader: field 1 (type, i32), field 2 (uncompressed_page_size, i32), ...
    assert_eq!(
        (bytes[at], bytes[at + 2]),
        (0x15, 0x15),
        "a compact PageHeader"
    );
    let mut end = at + 3;
    while bytes[end] & 0x80 != 0 {
        end += 1;
    }
    let mut out = bytes[..at + 3].to_vec();
    out.extend_from_slice(&[0xfe, 0xff, 0xff, 0xff, 0x0f]);
    out.extend_from_slice(&bytes[end + 1..]);
    out
}

#[test]
fn regression_a_page_header_claiming_2_gib_is_refused_before_the_decoder_reserves_it() {
    // Found by the long fuzz campaign on a snappy seed table (it aborted the test binary:
    // "memory allocation of 913103283 bytes failed" under the bounded allocator):
    // parquet-rs reserves a page's uncompressed size, read from the page header (up to
    // 2 GiB, no checksum), before decompressing it. The readers now check the page headers
    // of what they decode (pages.rs) against the row group's row count.
    let dir = tempfile::tempdir().unwrap();
    let seed = dir.path().join("seed.parquet");
    write_seed_sample(&seed);
    let p = dir.path().join("huge-page.parquet");
    std::fs::write(&p, claim_huge_page(&std::fs::read(&seed).unwrap())).unwrap();
    let e = read_seed_table(&p, None).unwrap_err();
    check_error(&p, &e, "seed table with a 2 GiB page");
    assert!(
        e.to_string()
            .contains("a page header claims 2147483647 bytes"),
        "{e}"
    );
    let (pq, _) = write_sample_run(dir.path(), 0);
    std::fs::write(&p, claim_huge_page(&std::fs::read(&pq).unwrap())).unwrap();
    let e = match BubblesReader::open(&p) {
        Ok(r) => r.read_frame(0).unwrap_err(),
        Err(e) => e,
    };
    check_error(&p, &e, "bubbles with a 2 GiB page");
    assert!(LARGEST.load(std::sync::atomic::Ordering::Relaxed) <= ALLOC_LIMIT);
}
