//! Damaged, empty, foreign, future and lying stage files, through every reader:
//! `BubblesReader` (Parquet and MCAP), `read_geometry` and `read_seed_table`. Each is
//! refused with an error that names the file and carries the pipeline's exit code (1, or 3
//! for another version), or (for damage in bytes a reader does not use) reads; never a
//! panic, and never an allocation of what a damaged header claims: the test binary's
//! allocator refuses any request over `common::ALLOC_LIMIT`, which aborts the test.
//!
//! `FOAM_DAMAGE_ALL=1` flips every bit of every byte instead of one bit of every third.

mod common;

use arrow_array::{ArrayRef, Float64Array, RecordBatch, StringArray, UInt32Array};
use arrow_schema::{DataType, Field, Schema};
use common::*;
use foam_formats::bubbles::{read_seed_table, BubblesReader};
use foam_formats::geometry::read_geometry;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::file::metadata::{FileMetaData, KeyValue, ParquetMetaData, ParquetMetaDataWriter};
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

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

#[test]
fn truncated_and_bit_flipped_bubbles_parquet() {
    let dir = tempfile::tempdir().unwrap();
    let (pq, _) = write_bubbles(dir.path());
    let bytes = std::fs::read(&pq).unwrap();
    let p = dir.path().join("damaged.parquet");
    damage(&bytes, &p, 1, &|p, w| read_bubbles_fully(p, w));
}

#[test]
fn truncated_and_bit_flipped_bubbles_mcap() {
    let dir = tempfile::tempdir().unwrap();
    let (_, mc) = write_bubbles(dir.path());
    let bytes = std::fs::read(&mc).unwrap();
    let p = dir.path().join("damaged.mcap");
    damage(&bytes, &p, 2, &|p, w| read_bubbles_fully(p, w));
}

#[test]
fn truncated_and_bit_flipped_seed_tables() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("seed.parquet");
    write_seed_sample(&s);
    let bytes = std::fs::read(&s).unwrap();
    let p = dir.path().join("damaged.parquet");
    damage(&bytes, &p, 3, &|p, w| read_seed_checked(p, None, w));
    let (pq, _) = write_bubbles(dir.path());
    let bytes = std::fs::read(&pq).unwrap();
    damage(&bytes, &p, 4, &|p, w| read_seed_checked(p, Some(2), w));
}

#[test]
fn truncated_and_bit_flipped_geometry() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("g.parquet");
    write_geometry_sample(&s);
    let bytes = std::fs::read(&s).unwrap();
    let p = dir.path().join("damaged.parquet");
    damage(&bytes, &p, 5, &|p, w| read_geometry_checked(p, w));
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

/// A refusal, quickly, naming the file with exit code 1.
fn refused_quickly(
    p: &Path,
    what: &str,
    read: impl FnOnce(&Path) -> Result<(), foam_formats::FormatError>,
) {
    let t = Instant::now();
    let e = read(p).expect_err(what);
    assert!(
        t.elapsed() < Duration::from_secs(2),
        "{what}: {:?}",
        t.elapsed()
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

#[test]
fn headers_claiming_a_trillion_rows_are_refused_not_allocated() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (pq, mc) = write_bubbles(d);
    // A Parquet footer claiming 10^12 rows (file and row groups), each reader.
    let lie = d.join("lie.parquet");
    std::fs::write(
        &lie,
        refooter(&std::fs::read(&pq).unwrap(), |m| claim_rows(m, TERA)),
    )
    .unwrap();
    keep(&lie, "bubbles-parquet");
    refused_quickly(&lie, "bubbles, footer num_rows 10^12", open_and_read_all);
    refused_quickly(&lie, "seed, footer num_rows 10^12", |p| {
        read_seed_table(p, None).map(|_| ())
    });
    let seed = d.join("seed.parquet");
    write_seed_sample(&seed);
    std::fs::write(
        &lie,
        refooter(&std::fs::read(&seed).unwrap(), |m| claim_rows(m, TERA)),
    )
    .unwrap();
    keep(&lie, "seed-table");
    refused_quickly(&lie, "seed table, footer num_rows 10^12", |p| {
        read_seed_table(p, None).map(|_| ())
    });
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
    refused_quickly(&lie, "seed table, row group of 10^12", |p| {
        read_seed_table(p, None).map(|_| ())
    });
    let g = d.join("g.parquet");
    write_geometry_sample(&g);
    std::fs::write(
        &lie,
        refooter(&std::fs::read(&g).unwrap(), |m| claim_rows(m, TERA)),
    )
    .unwrap();
    keep(&lie, "geometry");
    refused_quickly(&lie, "geometry, footer num_rows 10^12", |p| {
        read_geometry(p).map(|_| ())
    });
    // A `foam` entry whose frame index claims 10^12 rows, both encodings: the writer
    // writes what it is given.
    let frames = bubble_frames();
    let mut m = bubbles_meta(&frames);
    m.frames[2].rows = TERA as u64;
    for ext in ["parquet", "mcap"] {
        let p = d.join(format!("huge.{ext}"));
        if ext == "parquet" {
            let mut w = foam_formats::bubbles::ParquetFrameWriter::create(&p).unwrap();
            for f in &frames {
                w.write_frame(f).unwrap();
            }
            w.finish(&m, &p).unwrap();
        } else {
            let mut w = foam_formats::bubbles::McapFrameWriter::create(&p).unwrap();
            for f in &frames {
                w.write_frame(f, &[]).unwrap();
            }
            w.finish(&m, &p).unwrap();
        }
        refused_quickly(&p, "a foam entry claiming 10^12 rows", open_and_read_all);
    }
    // An MCAP chunk index claiming 10^12 bytes uncompressed, with the summary CRC made
    // to match (a crafted file, not a damaged one).
    let mut b = std::fs::read(&mc).unwrap();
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
    let p = d.join("chunk.mcap");
    std::fs::write(&p, &b).unwrap();
    keep(&p, "bubbles-mcap");
    refused_quickly(&p, "an MCAP chunk of 10^12 bytes", open_and_read_all);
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
            refused_quickly(p, &format!("{name}: {what}"), read);
        }
    }
    // Parquet that is not ours: no `foam` entry; the entry with other columns; with our
    // columns of other types.
    let p = d.join("other.parquet");
    let entry = serde_json::to_string(&bubbles_meta(&bubble_frames())).unwrap();
    plain_table(
        &p,
        vec![Field::new("x", DataType::Float64, false)],
        vec![f64s(&[1.0])],
        None,
    );
    refused_quickly(&p, "bubbles: no foam entry", bubbles);
    refused_quickly(&p, "geometry: no foam entry", geometry);
    refused_quickly(&p, "seed: no y, z, radius", seed);
    plain_table(
        &p,
        vec![Field::new("x", DataType::Float64, false)],
        vec![f64s(&[1.0])],
        Some(entry.clone()),
    );
    refused_quickly(&p, "bubbles: other columns", bubbles);
    let names = foam_formats::bubbles::COLUMNS;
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
    let frames = bubble_frames();
    let mut m = bubbles_meta(&frames);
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
                && msg.contains("\"foam.bubbles/1\"")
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
    let frames = bubble_frames();
    let mut bad = frames.clone();
    bad[0].id.swap(1, 2);
    let m = bubbles_meta(&bad);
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
    w.finish(&bubbles_meta(&bad), &p).unwrap();
    let e = BubblesReader::open(&p).unwrap().read_frame(2).unwrap_err();
    assert!(e.to_string().contains("radius -0.5"), "{e}");
}
