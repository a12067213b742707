use super::*;
use crate::table::{self, Column, ColumnType::*, Int64Lists};
use arrow_array::{RecordBatch, UInt64Array};
use arrow_schema::{DataType, Field, Schema};
use foam_core::{Clip, Face, FarCell, FarField, GeomObject, Plane, Vec3};
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::file::metadata::KeyValue;
use std::sync::Arc;

/// The bytes of a file of `g`, its `foam` entry changed by `edit` before the checksum.
fn encode(
    p: &Path,
    g: &GeometryFrame,
    m: &GeometryMeta,
    edit: &dyn Fn(&mut serde_json::Value),
) -> Result<Vec<u8>, FormatError> {
    super::encode::encode(p, COLUMNS, g, m, &OptionalColumns::new(), edit)
}

fn frame() -> GeometryFrame {
    let up = Plane {
        point: Vec3::new(0.1, 0.0, -0.3),
        normal: Vec3::y(),
    };
    let s = (1.0f64 / 3.0).sqrt();
    GeometryFrame {
        frame: 42,
        time_s: 42.0 / 24.0,
        id: vec![2, 3, 10, 11],
        center: vec![
            Vec3::new(0.1, 0.02, 0.3),
            Vec3::new(-0.7, 0.5, 1e-300),
            Vec3::new(1.0 / 3.0, 2.0, -5.5),
            Vec3::new(0.0, 0.0, 0.0),
        ],
        radius: vec![0.03, 0.1, std::f64::consts::PI, 0.2],
        clip_offsets: vec![0, 1, 1, 3, 3],
        clip: vec![
            Clip {
                plane: up,
                object: 0,
            },
            Clip {
                plane: Plane {
                    point: Vec3::new(0.1, 0.2, 0.3),
                    normal: Vec3::new(s, -s, s),
                },
                object: 1,
            },
            Clip {
                plane: Plane {
                    point: Vec3::new(-0.0, 7.0, 1.0 / 7.0),
                    normal: -Vec3::z(),
                },
                object: 2,
            },
        ],
        objects: vec![
            GeomObject {
                name: "floor".into(),
                shape: Shape::Plane(up),
                visible: true,
            },
            GeomObject {
                name: "rock".into(),
                shape: Shape::Sphere {
                    center: Vec3::new(0.1, 0.2, 0.3 + 1e-9),
                    radius: 0.15,
                },
                visible: false,
            },
            GeomObject {
                name: "tank ✓".into(),
                shape: Shape::Box {
                    min: Vec3::new(-1.0, -0.5, -1.0),
                    max: Vec3::new(1.0, 2.0, 1.0),
                    open: vec![Face::PosY],
                },
                visible: true,
            },
            GeomObject {
                name: "glass".into(),
                shape: Shape::Convex {
                    planes: vec![up, up],
                },
                visible: true,
            },
        ],
        film_thickness_nm: None,
        liquid_fraction: None,
        far_field: None,
    }
}

fn meta() -> GeometryMeta {
    GeometryMeta {
        producer: crate::meta::producer("foam-geom"),
        input_hash: crate::meta::content_hash(b"sim"),
        sim_schema: "foam.bubbles/1".into(),
        view_hash: crate::meta::content_hash(b"view"),
        stats: [("input".to_string(), 9u64), ("kept".to_string(), 4)]
            .into_iter()
            .collect(),
    }
}

#[test]
fn round_trip_and_same_bytes_twice() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (
        dir.path().join("0042.parquet"),
        dir.path().join("again.parquet"),
    );
    let g = frame();
    write_geometry(&a, &g, &meta()).unwrap();
    write_geometry(&b, &g, &meta()).unwrap();
    let (back, m) = read_geometry(&a).unwrap();
    assert_eq!(back, g);
    assert_eq!(m, meta());
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // Only the final files are left.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    // An empty frame too.
    let empty = GeometryFrame {
        clip_offsets: vec![0],
        objects: g.objects.clone(),
        ..Default::default()
    };
    write_geometry(&a, &empty, &meta()).unwrap();
    assert_eq!(read_geometry(&a).unwrap().0, empty);
}

/// schemas/foam.geometry.md lists the columns, the clip fields and the `foam` keys the
/// writer writes, with their types.
#[test]
fn the_schema_page_matches_the_writer() {
    let doc = include_str!("../../../../schemas/foam.geometry.md");
    let rows: Vec<(String, String)> = doc
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let c: Vec<_> = l.split('|').map(str::trim).collect();
            (c[1].to_string(), c[2].to_string())
        })
        .collect();
    let ty = |d: &DataType| match d {
        DataType::List(item) if item.data_type() == &DataType::Int64 => {
            "list\\<int64\\>".to_string()
        }
        DataType::List(_) => "list\\<struct\\>".to_string(),
        d => d.to_string().to_lowercase(),
    };
    let optional: Vec<&Column> = COLUMNS.iter().filter(|c| c.is_optional()).collect();
    let mut written: Vec<(String, String)> = table::arrow_schema(COLUMNS, &optional)
        .fields()
        .iter()
        .map(|f| (format!("`{}`", f.name()), ty(f.data_type())))
        .collect();
    written.extend(
        table::struct_fields(CLIP_FIELDS)
            .iter()
            .map(|f| (format!("`{}`", f.name()), ty(f.data_type()))),
    );
    assert_eq!(rows[..written.len()], written[..]);
    // Each optional column's row names the version that added it.
    for c in &optional {
        let row = doc
            .lines()
            .find(|l| l.starts_with(&format!("| `{}` |", c.name)))
            .unwrap();
        let since = format!("from 1.{}", c.since_minor.unwrap());
        assert!(row.contains(&since), "`{}`: {since} not in {row}", c.name);
    }
    // Every key of the `foam` entry is described (a far field's too).
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("keys.parquet");
    let b = encode(&p, &with_far_field(frame()), &meta(), &|_| {}).unwrap();
    let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(b)).unwrap();
    let kv = b.metadata().file_metadata().key_value_metadata().unwrap();
    let json = kv
        .iter()
        .find(|k| k.key == META_KEY)
        .unwrap()
        .value
        .clone()
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let keys = &rows[written.len()..];
    for k in v.as_object().unwrap().keys() {
        assert!(
            keys.iter()
                .any(|(name, _)| name.split(", ").any(|n| n == format!("`{k}`"))),
            "key `{k}` is not in the page"
        );
    }
    // And every member of `far_field`, with its type.
    let members = [
        ("cell_size", "float64"),
        ("cells", "uint64"),
        ("i", "array of int32"),
        ("j", "array of int32"),
        ("k", "array of int32"),
        ("bubbles", "array of uint32"),
        ("volume_fraction", "array of float64"),
        ("sauter_diameter", "array of float64"),
    ];
    let mut written: Vec<&str> = v["far_field"]
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    written.sort_unstable();
    let mut listed: Vec<&str> = members.iter().map(|(m, _)| *m).collect();
    listed.sort_unstable();
    assert_eq!(written, listed, "the members the writer writes");
    for (m, ty) in members {
        assert!(
            keys.iter()
                .any(|(name, t)| t == ty && name.split(", ").any(|n| n == format!("`{m}`"))),
            "far_field member `{m}` ({ty}) is not in the page"
        );
    }
}

#[test]
fn large_frames_span_row_groups_and_batches() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("big.parquet");
    let mut g = frame();
    let n = ROW_GROUP_ROWS + 3 * READ_BATCH_ROWS / 2;
    g.id = (0..n as u64).collect();
    g.center = (0..n)
        .map(|i| Vec3::new(i as f64, 0.5, -(i as f64)))
        .collect();
    g.radius = vec![0.01; n];
    g.clip = (0..n / 3)
        .map(|i| Clip {
            plane: Plane {
                point: Vec3::new(i as f64, 0.0, 0.0),
                normal: Vec3::y(),
            },
            object: 0,
        })
        .collect();
    g.clip_offsets = (0..=n).map(|i| (i / 3).min(n / 3) as u32).collect();
    write_geometry(&p, &g, &meta()).unwrap();
    assert_eq!(read_geometry(&p).unwrap().0, g);
}

#[test]
fn another_major_version_is_refused_with_exit_code_3() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("v2.parquet");
    let bump = |v: &mut serde_json::Value| v["schema"] = "foam.geometry/2".into();
    std::fs::write(&p, encode(&p, &frame(), &meta(), &bump).unwrap()).unwrap();
    let e = read_geometry(&p).unwrap_err();
    assert_eq!(e.exit_code(), 3, "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains("foam.geometry/2")
            && msg.contains("foam.geometry/1")
            && msg.contains("v2.parquet"),
        "{msg}"
    );
    // Another family altogether is not a version question.
    let other = |v: &mut serde_json::Value| v["schema"] = "foam.bubbles/1".into();
    std::fs::write(&p, encode(&p, &frame(), &meta(), &other).unwrap()).unwrap();
    let e = read_geometry(&p).unwrap_err();
    assert_eq!(e.exit_code(), 1, "{e}");
    assert!(
        e.to_string().contains(&format!("not a {SCHEMA} file")),
        "{e}"
    );
}

fn refused(p: &Path, what: &str) {
    match read_geometry(p) {
        Ok(_) => panic!("{what}: read as valid"),
        Err(e) => {
            assert_eq!(e.exit_code(), 1, "{what}: {e}");
            assert!(
                e.to_string().contains(&p.display().to_string()),
                "{what}: the error names the file: {e}"
            );
        }
    }
}

#[test]
fn garbage_is_refused_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.parquet");
    refused(dir.path(), "a directory");
    refused(&dir.path().join("missing.parquet"), "a missing file");
    std::fs::write(&p, b"").unwrap();
    refused(&p, "an empty file");
    std::fs::write(&p, b"format = \"foam.view/1\"\n").unwrap();
    refused(&p, "a text file");
    std::fs::write(&p, b"PAR1 and then nothing PAR1").unwrap();
    refused(&p, "a fake Parquet file");
    // Truncated anywhere, and bytes flipped: an error, never a panic.
    let good = dir.path().join("good.parquet");
    write_geometry(&good, &frame(), &meta()).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    for cut in (0..bytes.len()).step_by(7) {
        std::fs::write(&p, &bytes[..cut]).unwrap();
        refused(&p, &format!("truncated at {cut}"));
    }
    // Any flipped bit: refused, or (only past the checksummed data, in parts of the
    // footer the reader does not use: statistics, the embedded Arrow schema) read back
    // unchanged; never different data. (parquet-rs panics on some damaged footers: the
    // reader turns that into an error, and the panic is not printed.)
    let data_bytes = {
        let b =
            ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(bytes.clone())).unwrap();
        let kv = b.metadata().file_metadata().key_value_metadata().unwrap();
        let json = kv
            .iter()
            .find(|k| k.key == META_KEY)
            .unwrap()
            .value
            .clone()
            .unwrap();
        serde_json::from_str::<serde_json::Value>(&json).unwrap()["data_bytes"]
            .as_u64()
            .unwrap() as usize
    };
    assert!(
        data_bytes > 100 && data_bytes < bytes.len(),
        "{data_bytes} of {} bytes are data",
        bytes.len()
    );
    let mut rng = foam_core::Rng::seed_from_u64(3);
    for k in 0..bytes.len() {
        let mut b = bytes.clone();
        b[k] ^= 1 << rng.below(8);
        std::fs::write(&p, &b).unwrap();
        if let Ok(back) = read_geometry(&p) {
            assert_eq!(
                back,
                (frame(), meta()),
                "flip at byte {k} read as other data"
            );
            assert!(
                k >= data_bytes,
                "a flip in the data at byte {k} went unnoticed"
            );
        }
    }
    // A Parquet file that is not ours: no `foam` entry, or other columns.
    let batch = RecordBatch::try_new(
        Arc::new(Schema::new(vec![Field::new("id", DataType::UInt64, false)])),
        vec![Arc::new(UInt64Array::from(vec![1u64, 2]))],
    )
    .unwrap();
    let mut w =
        ArrowWriter::try_new(std::fs::File::create(&p).unwrap(), batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.close().unwrap();
    refused(&p, "no foam entry");
    let entry = serde_json::to_string(&serde_json::json!({
        "schema": SCHEMA, "producer": "x", "frame": 0, "time_s": 0.0, "rows": 2, "clips": 0, "objects": [],
        "provenance": {"input_hash": "", "sim_schema": "", "view_hash": ""}, "data_bytes": 4
    }))
    .unwrap();
    let mut w =
        ArrowWriter::try_new(std::fs::File::create(&p).unwrap(), batch.schema(), None).unwrap();
    w.write(&batch).unwrap();
    w.append_key_value_metadata(KeyValue::new(META_KEY.into(), entry));
    w.close().unwrap();
    refused(&p, "other columns");
}

#[test]
fn entries_that_disagree_with_the_table_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lies.parquet");
    let g = frame();
    let rewrite = |edit: &dyn Fn(&mut serde_json::Value)| {
        std::fs::write(&p, encode(&p, &g, &meta(), edit).unwrap()).unwrap()
    };
    rewrite(&|v| v["rows"] = 5.into());
    refused(&p, "more rows claimed");
    rewrite(&|v| v["rows"] = (MAX_ROWS + 1).into());
    refused(&p, "absurd row count");
    rewrite(&|v| v["clips"] = 2.into());
    refused(&p, "fewer clips claimed");
    rewrite(&|v| v["objects"].as_array_mut().unwrap().truncate(2));
    refused(&p, "a clip naming a missing object");
    rewrite(&|v| v["time_s"] = "soon".into());
    refused(&p, "a malformed entry");
    rewrite(&|v| v["data_bytes"] = 5.into());
    refused(&p, "a checksum over other bytes");
    rewrite(&|v| v["data_bytes"] = u64::MAX.into());
    refused(&p, "a checksum over more bytes than the file has");
    rewrite(&|v| {
        v.as_object_mut()
            .unwrap()
            .insert("added_in_1_1".into(), 1.into());
    });
    assert_eq!(
        read_geometry(&p).unwrap().0,
        g,
        "unknown keys are a compatible addition"
    );
}

#[test]
fn inconsistent_frames_are_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.parquet");
    let mut g = frame();
    g.clip_offsets[2] = 9;
    assert!(write_geometry(&p, &g, &meta()).is_err());
    let mut g = frame();
    g.center[1].y = f64::NAN;
    let e = write_geometry(&p, &g, &meta()).unwrap_err();
    assert!(
        e.to_string().contains("bubble 3 has a non-finite centre"),
        "{e}"
    );
    let mut g = frame();
    g.clip[1].plane.normal *= 2.0;
    assert!(write_geometry(&p, &g, &meta()).is_err());
    assert!(!p.exists());
}

#[test]
fn an_optional_column_reads_as_absent_in_older_files_and_is_ignored_by_older_readers() {
    // A later build's column, added in 1.6.
    let mut v = COLUMNS.to_vec();
    v.push(Column::optional("drained_s", Float64, 6));
    let newer: &'static [Column] = Box::leak(v.into_boxed_slice());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("new.parquet");
    let g = with_film(frame());
    let mut extra = OptionalColumns::new();
    extra.insert("drained_s", vec![0.5, 1.5, 2.0, 1e3]);
    let bytes = super::encode::encode(&p, newer, &g, &meta(), &extra, &|_| {}).unwrap();
    std::fs::write(&p, bytes).unwrap();
    assert_eq!(
        entry(&p)["schema"],
        "foam.geometry/1.6",
        "the newest column's version"
    );
    assert!(!crate::version::warned(&p));
    let (back, m, got) = super::decode::read(&p, newer).unwrap();
    assert!(
        crate::version::warned(&p),
        "a newer minor version is warned about"
    );
    assert_eq!((back, m, got.clone()), (g.clone(), meta(), extra));
    // This build (1.5) reads the 1.6 file, ignoring the unknown column.
    let (back, _, got) = read_geometry_with_optional(&p).unwrap();
    assert_eq!((&back, got.is_empty()), (&g, true));
    // A file without the column reads as absent.
    write_geometry(&p, &g, &meta()).unwrap();
    let (back, _, got) = super::decode::read(&p, newer).unwrap();
    assert_eq!((back, got.get::<f64>("drained_s")), (g.clone(), None));
    // Values of another length or an undeclared column are not written.
    let mut bad = OptionalColumns::new();
    bad.insert("drained_s", vec![1.0]);
    assert!(super::encode::encode(&p, newer, &g, &meta(), &bad, &|_| {}).is_err());
    assert!(write_geometry_with_optional(&p, &g, &meta(), &bad).is_err());
}

/// The `foam` entry of a file.
fn entry(p: &Path) -> serde_json::Value {
    let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(std::fs::read(p).unwrap()))
        .unwrap();
    serde_json::from_str(table::key_value(b.metadata(), META_KEY).unwrap()).unwrap()
}

/// [`frame`] with a film thickness per row: a black film (0), fractions, a thick film.
fn with_film(mut g: GeometryFrame) -> GeometryFrame {
    g.film_thickness_nm = Some(vec![0.0, 312.25, 1e-3, 1500.0]);
    g
}

#[test]
fn film_thickness_round_trips_as_a_float32_column_of_version_1_2() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (
        dir.path().join("film.parquet"),
        dir.path().join("again.parquet"),
    );
    let g = with_film(frame());
    write_geometry(&a, &g, &meta()).unwrap();
    write_geometry(&b, &g, &meta()).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let (back, m, extra) = read_geometry_with_optional(&a).unwrap();
    assert_eq!((&back, &m), (&g, &meta()));
    assert!(extra.is_empty(), "the frame holds the column: {extra:?}");
    assert!(
        !crate::version::warned(&a),
        "1.2 is older than this build's own version"
    );
    assert_eq!(
        entry(&a)["schema"],
        "foam.geometry/1.2",
        "the oldest version with the column"
    );
    // In the file: after `clip`, float32, not nullable, the values as given.
    let r =
        ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(std::fs::read(&a).unwrap()))
            .unwrap();
    let f = r.schema().fields().last().unwrap().clone();
    assert_eq!(
        (f.name().as_str(), f.data_type(), f.is_nullable()),
        ("film_thickness_nm", &DataType::Float32, false)
    );
    let batch = r.build().unwrap().next().unwrap().unwrap();
    let col = batch
        .column_by_name("film_thickness_nm")
        .unwrap()
        .as_any()
        .downcast_ref::<arrow_array::Float32Array>()
        .unwrap()
        .values()
        .to_vec();
    assert_eq!(col, [0.0f32, 312.25, 1e-3, 1500.0]);
    // An empty frame carries an empty column.
    let empty = GeometryFrame {
        clip_offsets: vec![0],
        objects: g.objects.clone(),
        film_thickness_nm: Some(vec![]),
        liquid_fraction: None,
        ..Default::default()
    };
    write_geometry(&a, &empty, &meta()).unwrap();
    assert_eq!(read_geometry(&a).unwrap().0, empty);
    // The column comes from the frame, not twice.
    let mut extra = OptionalColumns::new();
    extra.insert("film_thickness_nm", vec![1.0f32; 4]);
    let e = write_geometry_with_optional(&a, &frame(), &meta(), &extra).unwrap_err();
    assert!(e.to_string().contains("the frame's own field"), "{e}");
}

#[test]
fn a_frame_without_film_thickness_is_written_as_1_1_was() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("old.parquet");
    // The columns of 1.1: the required ones only.
    let v1_1: &'static [Column] = &COLUMNS[..6];
    assert!(v1_1.iter().all(|c| !c.is_optional()) && COLUMNS[6..].iter().all(|c| c.is_optional()));
    let old = super::encode::encode(
        &p,
        v1_1,
        &frame(),
        &meta(),
        &OptionalColumns::new(),
        &|_| {},
    )
    .unwrap();
    write_geometry(&p, &frame(), &meta()).unwrap();
    assert_eq!(
        std::fs::read(&p).unwrap(),
        old,
        "the same bytes, so the same checksum"
    );
    assert_eq!(entry(&p)["schema"], "foam.geometry/1.1");
    let (back, _) = read_geometry(&p).unwrap();
    assert_eq!(back.film_thickness_nm, None);
}

#[test]
fn film_thickness_must_be_finite_not_negative_and_one_per_row() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad-film.parquet");
    for (k, v) in [(1, -0.5f32), (2, f32::NAN), (3, f32::INFINITY), (0, -1e-30)] {
        let mut g = with_film(frame());
        g.film_thickness_nm.as_mut().unwrap()[k] = v;
        let id = g.id[k];
        let want = format!("column `film_thickness_nm`, row {k} (bubble {id}): {v} nm");
        let e = write_geometry(&p, &g, &meta()).unwrap_err();
        assert!(e.to_string().contains(&want), "{e}");
        assert!(!p.exists());
        // A file from a writer that let the value through: refused on read, naming the
        // file, the column and the row.
        let bytes = super::encode::encode_unchecked(
            &p,
            COLUMNS,
            &g,
            &meta(),
            &OptionalColumns::new(),
            &|_| {},
        )
        .unwrap();
        std::fs::write(&p, bytes).unwrap();
        let e = read_geometry(&p).unwrap_err();
        assert_eq!(e.exit_code(), 1);
        let msg = e.to_string();
        assert!(
            msg.contains(&p.display().to_string()) && msg.contains(&want),
            "{msg}"
        );
        std::fs::remove_file(&p).unwrap();
    }
    let mut g = with_film(frame());
    g.film_thickness_nm.as_mut().unwrap().pop();
    let e = write_geometry(&p, &g, &meta()).unwrap_err();
    assert!(
        e.to_string()
            .contains("column `film_thickness_nm` has 3 values for 4 rows"),
        "{e}"
    );
}

#[test]
fn the_checksum_covers_the_film_thickness_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("film.parquet");
    write_geometry(&p, &with_film(frame()), &meta()).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(bytes.clone())).unwrap();
    let rg = b.metadata().row_group(0);
    let chunk = (0..rg.num_columns())
        .map(|i| rg.column(i))
        .find(|c| c.column_path().string() == "film_thickness_nm")
        .unwrap();
    let (start, len) = chunk.byte_range();
    let data_bytes = entry(&p)["data_bytes"].as_u64().unwrap();
    assert!(
        start + len <= data_bytes,
        "the column's pages are in the covered bytes"
    );
    for at in [start, start + len / 2, start + len - 1] {
        let mut damaged = bytes.clone();
        damaged[at as usize] ^= 0x04;
        std::fs::write(&p, &damaged).unwrap();
        let e = read_geometry(&p).unwrap_err();
        assert!(e.to_string().contains("checksum"), "flip at {at}: {e}");
    }
}

#[test]
fn the_checksum_has_its_own_key_and_covers_the_whole_entry() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("sum.parquet");
    write_geometry(&p, &frame(), &meta()).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(bytes.clone())).unwrap();
    let text = table::key_value(b.metadata(), META_KEY).unwrap();
    assert!(
        !text.contains("checksum"),
        "not spliced into the JSON: {text}"
    );
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    assert_eq!(v["schema"], "foam.geometry/1.1", "no optional columns: 1.1");
    let data = &bytes[..v["data_bytes"].as_u64().unwrap() as usize];
    let mut covered = data.to_vec();
    covered.extend_from_slice(text.as_bytes());
    assert_eq!(
        table::key_value(b.metadata(), CHECKSUM_KEY),
        Some(crate::meta::content_hash(&covered).as_str())
    );
}

/// A cell of a far field.
fn cell(index: [i32; 3], bubbles: u32, volume_fraction: f64, sauter_diameter: f64) -> FarCell {
    FarCell {
        index,
        bubbles,
        volume_fraction,
        sauter_diameter,
    }
}

/// [`frame`] with a far field: indices negative and at the ends of i32, sorted by
/// (i, j, k) with each component deciding once; floats that print long; a dry cell
/// (volume fraction > 1); counts up to u32::MAX.
fn with_far_field(mut g: GeometryFrame) -> GeometryFrame {
    g.far_field = Some(FarField {
        cell_size: 0.0625,
        cells: vec![
            cell([i32::MIN, 0, 5], 1, 1e-300, 0.1),
            cell([-1, -1, -1], 3, 1.0 / 3.0, std::f64::consts::PI),
            cell([-1, -1, 0], u32::MAX, 2.5, 1e-5),
            cell([-1, 0, i32::MIN], 7, 0.1 + 0.2, 1e300),
            cell([0, i32::MAX, -7], 2, f64::MIN_POSITIVE, 0.02),
        ],
    });
    g
}

#[test]
fn a_far_field_round_trips_exactly_as_version_1_3() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (
        dir.path().join("far.parquet"),
        dir.path().join("again.parquet"),
    );
    for g in [with_far_field(frame()), with_far_field(with_film(frame()))] {
        write_geometry(&a, &g, &meta()).unwrap();
        write_geometry(&b, &g, &meta()).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        let (back, m, extra) = read_geometry_with_optional(&a).unwrap();
        assert_eq!((&back, &m, extra.is_empty()), (&g, &meta(), true));
        assert!(
            !crate::version::warned(&a),
            "1.3 is older than this build's version"
        );
        let e = entry(&a);
        assert_eq!(e["schema"], "foam.geometry/1.3", "with or without films");
        // In the entry: the cells as columns of JSON arrays, `cells` long.
        let f = &e["far_field"];
        assert_eq!(
            (f["cell_size"].as_f64(), f["cells"].as_u64()),
            (Some(0.0625), Some(5))
        );
        assert_eq!(f["i"], serde_json::json!([i32::MIN, -1, -1, -1, 0]));
        assert_eq!(f["k"], serde_json::json!([5, -1, 0, i32::MIN, -7]));
        assert_eq!(f["bubbles"], serde_json::json!([1, 3, u32::MAX, 7, 2]));
        assert_eq!(f["volume_fraction"][1], serde_json::json!(1.0 / 3.0));
    }
    // A frame that is all far field: no rows, and still the cells.
    let all_far = GeometryFrame {
        clip_offsets: vec![0],
        objects: frame().objects,
        ..with_far_field(GeometryFrame::default())
    };
    write_geometry(&a, &all_far, &meta()).unwrap();
    assert_eq!(read_geometry(&a).unwrap().0, all_far);
    assert_eq!(entry(&a)["schema"], "foam.geometry/1.3");
}

#[test]
fn a_frame_without_a_far_field_has_no_far_field_key_and_keeps_its_version() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("near.parquet");
    for (g, schema) in [
        (frame(), "foam.geometry/1.1"),
        (with_film(frame()), "foam.geometry/1.2"),
    ] {
        write_geometry(&p, &g, &meta()).unwrap();
        let e = entry(&p);
        assert_eq!(e["schema"], schema);
        assert!(e.get("far_field").is_none(), "{e}");
        assert_eq!(read_geometry(&p).unwrap().0.far_field, None);
    }
}

/// Writes `g` as a writer that skips the checks would, its `foam` entry changed by
/// `edit`, and asserts that the reader refuses it with exit code 1, naming the file, the
/// `far_field` and `want`.
fn far_field_refused(g: &GeometryFrame, edit: &dyn Fn(&mut serde_json::Value), want: &str) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("far.parquet");
    let bytes =
        super::encode::encode_unchecked(&p, COLUMNS, g, &meta(), &OptionalColumns::new(), edit)
            .unwrap();
    std::fs::write(&p, bytes).unwrap();
    let e = read_geometry(&p).expect_err(want);
    let msg = e.to_string();
    assert_eq!(e.exit_code(), 1, "{msg}");
    assert!(
        msg.contains(&p.display().to_string()) && msg.contains("`far_field") && msg.contains(want),
        "expected the file, `far_field` and {want:?} in: {msg}"
    );
}

/// [`with_far_field`] with `change` made to its far field.
fn far(change: impl FnOnce(&mut FarField)) -> GeometryFrame {
    let mut g = with_far_field(frame());
    change(g.far_field.as_mut().unwrap());
    g
}

#[test]
fn far_field_cells_out_of_order_or_repeated_are_refused() {
    let unsorted = far(|f| f.cells.swap(1, 2));
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("unsorted.parquet");
    let e = write_geometry(&p, &unsorted, &meta()).unwrap_err();
    assert!(
        e.to_string().contains("does not come after"),
        "not written: {e}"
    );
    assert!(!p.exists());
    far_field_refused(
        &unsorted,
        &|_| {},
        "cell 2 ([-1, -1, -1]) does not come after cell 1 ([-1, -1, 0])",
    );
    let repeated = far(|f| f.cells[4].index = f.cells[3].index);
    far_field_refused(
        &repeated,
        &|_| {},
        "cell 4 ([-1, 0, -2147483648]) does not come after cell 3",
    );
}

#[test]
fn far_field_cells_without_bubbles_or_with_bad_means_are_refused() {
    far_field_refused(
        &far(|f| f.cells[2].bubbles = 0),
        &|_| {},
        "cell 2 ([-1, -1, 0]): 0 bubbles",
    );
    for v in [0.0, -0.25] {
        far_field_refused(
            &far(|f| f.cells[1].volume_fraction = v),
            &|_| {},
            &format!("volume fraction {v}"),
        );
        far_field_refused(
            &far(|f| f.cells[3].sauter_diameter = v),
            &|_| {},
            &format!("Sauter diameter {v}"),
        );
        far_field_refused(
            &far(|f| f.cell_size = v),
            &|_| {},
            &format!("`far_field.cell_size` is {v}"),
        );
    }
    // JSON has no non-finite numbers: the writer's null, or a number beyond float64.
    for v in [f64::NAN, f64::INFINITY, -f64::INFINITY] {
        far_field_refused(
            &far(|f| f.cells[0].volume_fraction = v),
            &|_| {},
            "expected f64",
        );
        far_field_refused(
            &far(|f| f.cells[4].sauter_diameter = v),
            &|_| {},
            "expected f64",
        );
        far_field_refused(&far(|f| f.cell_size = v), &|_| {}, "expected f64");
    }
    // Finite means whose bubble surface per cell no medium could be tracked through (or
    // that underflows to none).
    far_field_refused(
        &far(|f| {
            f.cells[1].volume_fraction = 1e300;
            f.cells[1].sauter_diameter = 1e-300;
        }),
        &|_| {},
        "cell 1 ([-1, -1, -1]): volume fraction 1e300 and Sauter diameter 1e-300",
    );
    far_field_refused(
        &far(|f| f.cells[3].volume_fraction = 1e-300),
        &|_| {},
        "expected a finite value in (0, 1000000]",
    );
    // Another type: a number written as a string.
    let text = |v: &mut serde_json::Value| v["far_field"]["cell_size"] = "0.0625".into();
    far_field_refused(&with_far_field(frame()), &text, "expected f64");
}

#[test]
fn far_field_columns_of_another_length_than_cells_or_missing_are_refused() {
    let g = with_far_field(frame());
    for name in [
        "i",
        "j",
        "k",
        "bubbles",
        "volume_fraction",
        "sauter_diameter",
    ] {
        let shorter = |v: &mut serde_json::Value| {
            v["far_field"][name].as_array_mut().unwrap().pop();
        };
        far_field_refused(
            &g,
            &shorter,
            &format!("`far_field.{name}` has 4 values, `far_field.cells` says 5"),
        );
        let missing = |v: &mut serde_json::Value| {
            v["far_field"].as_object_mut().unwrap().remove(name);
        };
        far_field_refused(&g, &missing, &format!("missing field `{name}`"));
    }
    let more = |v: &mut serde_json::Value| v["far_field"]["cells"] = u64::MAX.into();
    far_field_refused(
        &g,
        &more,
        "`far_field.i` has 5 values, `far_field.cells` says",
    );
}

/// A cell network for [`frame`]'s bubbles 2, 3, 10, 11 (4 objects): a film 2–3 and a film
/// 3–10, bubble 2 against object 0 (code -1) and object 3 (-4), 2 and 10 on the open
/// surface, 11's cell empty.
fn network() -> Int64Lists {
    Int64Lists::from_rows([&[OPEN, -4, -1, 3][..], &[2, 10], &[OPEN, 3], &[]])
}

fn with_network(l: Int64Lists) -> OptionalColumns {
    let mut o = OptionalColumns::new();
    o.insert_lists(NEIGHBOURS, l);
    o
}

#[test]
fn the_cell_network_round_trips_exactly_as_version_1_4() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.parquet"), dir.path().join("b.parquet"));
    let (g, extra) = (with_film(frame()), with_network(network()));
    write_geometry_with_optional(&a, &g, &meta(), &extra).unwrap();
    write_geometry_with_optional(&b, &g, &meta(), &extra).unwrap();
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(entry(&a)["schema"], "foam.geometry/1.4");
    let (back, m, got) = read_geometry_with_optional(&a).unwrap();
    assert_eq!((&back, &m, &got), (&g, &meta(), &extra));
    assert!(!crate::version::warned(&a), "this build's own version");
    // In the file: the last column, list<int64>, nothing nullable.
    let r =
        ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(std::fs::read(&a).unwrap()))
            .unwrap();
    let f = r.schema().fields().last().unwrap().clone();
    let DataType::List(item) = f.data_type() else {
        panic!("{f:?}")
    };
    assert_eq!(
        (
            f.name().as_str(),
            item.data_type(),
            f.is_nullable(),
            item.is_nullable()
        ),
        (NEIGHBOURS, &DataType::Int64, false, false)
    );
    // A reader that knows only the columns up to 1.3 ignores it.
    let (back, _, got) = super::decode::read(&a, &COLUMNS[..7]).unwrap();
    assert_eq!((&back, got.is_empty()), (&g, true));
    // A frame with no rows carries an empty column; a file without it reads as absent.
    let empty = GeometryFrame {
        clip_offsets: vec![0],
        objects: g.objects.clone(),
        ..Default::default()
    };
    let none = with_network(Int64Lists::default());
    write_geometry_with_optional(&a, &empty, &meta(), &none).unwrap();
    assert_eq!(read_geometry_with_optional(&a).unwrap().2, none);
    write_geometry(&a, &g, &meta()).unwrap();
    assert_eq!(
        read_geometry_with_optional(&a)
            .unwrap()
            .2
            .get_lists(NEIGHBOURS),
        None
    );
    assert_eq!(entry(&a)["schema"], "foam.geometry/1.2");
}

/// Lists that are not a cell network: refused by the writer, and by the reader in a file
/// whose writer let them through, naming the file, the row and the bubble.
#[test]
fn malformed_cell_networks_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad-cells.parquet");
    let g = frame();
    let rows = |r: [&[i64]; 4]| Int64Lists::from_rows(r);
    for (lists, want) in [
        (
            rows([&[3, -1], &[2, 10], &[3], &[]]),
            "row 0 (bubble 2): 3 then -1, expected each code once in increasing order",
        ),
        (
            rows([&[3, 3], &[2, 10], &[3], &[]]),
            "row 0 (bubble 2): 3 then 3",
        ),
        (
            rows([&[3], &[2, 3, 10], &[3], &[]]),
            "row 1 (bubble 3): lists itself",
        ),
        (
            rows([&[3], &[2, 10], &[3, 12], &[]]),
            "row 2 (bubble 10): lists bubble 12, which is no row",
        ),
        (
            rows([&[-5, 3], &[2, 10], &[3], &[]]),
            "row 0 (bubble 2): code -5 names object 4, there are 4",
        ),
        (
            rows([&[3], &[2, 10], &[3, 11], &[]]),
            "row 2 (bubble 10): lists bubble 11, whose list does not list it back",
        ),
    ] {
        let want = format!("column `{NEIGHBOURS}`, {want}");
        let extra = with_network(lists);
        let e = write_geometry_with_optional(&p, &g, &meta(), &extra).unwrap_err();
        assert!(e.to_string().contains(&want), "{e}");
        assert!(!p.exists());
        let bytes =
            super::encode::encode_unchecked(&p, COLUMNS, &g, &meta(), &extra, &|_| {}).unwrap();
        std::fs::write(&p, bytes).unwrap();
        let e = read_geometry(&p).unwrap_err();
        let msg = e.to_string();
        assert_eq!(e.exit_code(), 1, "{msg}");
        assert!(
            msg.contains(&p.display().to_string()) && msg.contains(&want),
            "{msg}"
        );
        std::fs::remove_file(&p).unwrap();
    }
    // One list per row, offsets that hold together.
    let e =
        write_geometry_with_optional(&p, &g, &meta(), &with_network(rows([&[], &[], &[], &[]])))
            .map(|_| ());
    assert!(e.is_ok(), "four empty cells are a network");
    let short = with_network(Int64Lists::from_rows([&[][..], &[], &[]]));
    let e = write_geometry_with_optional(&p, &g, &meta(), &short).unwrap_err();
    assert!(e.to_string().contains("3 lists for 4 rows"), "{e}");
    let mut broken = network();
    broken.offsets[2] = 99;
    let e = write_geometry_with_optional(&p, &g, &meta(), &with_network(broken)).unwrap_err();
    assert!(e.to_string().contains("list offsets"), "{e}");
}

/// A `neighbours` column of another type (a writer that declared it otherwise) is refused.
#[test]
fn a_neighbours_column_that_is_not_a_list_of_int64_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("typed.parquet");
    let mut v = COLUMNS[..7].to_vec();
    v.push(Column::optional(NEIGHBOURS, UInt64, 4));
    let other: &'static [Column] = Box::leak(v.into_boxed_slice());
    let mut extra = OptionalColumns::new();
    extra.insert(NEIGHBOURS, vec![1u64, 2, 3, 4]);
    let bytes = super::encode::encode(&p, other, &frame(), &meta(), &extra, &|_| {}).unwrap();
    std::fs::write(&p, bytes).unwrap();
    let e = read_geometry(&p).unwrap_err();
    assert_eq!(e.exit_code(), 1);
    assert!(
        e.to_string()
            .contains("column `neighbours` is UInt64, expected List("),
        "{e}"
    );
    // And the lists are not given as another type.
    let e = write_geometry_with_optional(&p, &frame(), &meta(), &extra).unwrap_err();
    assert!(e.to_string().contains("expected ListInt64"), "{e}");
}

#[test]
fn the_checksum_covers_the_neighbours_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("cells.parquet");
    write_geometry_with_optional(&p, &frame(), &meta(), &with_network(network())).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let b = ParquetRecordBatchReaderBuilder::try_new(bytes::Bytes::from(bytes.clone())).unwrap();
    let rg = b.metadata().row_group(0);
    let chunk = (0..rg.num_columns())
        .map(|i| rg.column(i))
        .find(|c| c.column_path().string().starts_with(NEIGHBOURS))
        .unwrap();
    let (start, len) = chunk.byte_range();
    assert!(start + len <= entry(&p)["data_bytes"].as_u64().unwrap());
    for at in [start, start + len / 2, start + len - 1] {
        let mut damaged = bytes.clone();
        damaged[at as usize] ^= 0x04;
        std::fs::write(&p, &damaged).unwrap();
        let e = read_geometry(&p).unwrap_err();
        assert!(e.to_string().contains("checksum"), "flip at {at}: {e}");
    }
}
