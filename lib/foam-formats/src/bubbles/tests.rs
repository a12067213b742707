//! The round trips, versions and refusals of both encodings.

use super::{frame_msg, parquet_io, *};
use crate::table::{ColumnType::*, OptionalColumns};
use foam_core::{BubbleFrame, FilmColumns, Vec3};
use std::path::{Path, PathBuf};

fn frame(n: usize, k: u32) -> BubbleFrame {
    BubbleFrame {
        liquid_fraction: None,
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

/// [`COLUMNS`] with an optional column added in 1.3, as the next one will be.
fn with_later_column() -> &'static [BubbleColumn] {
    let mut v = COLUMNS.to_vec();
    v.push(BubbleColumn::optional("drained_s", Float32, 3, Held::Extra));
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
    m.schema = "foam.bubbles/1.3".into();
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
        // This build's reader (1.2) reads the newer file (with a warning) and ignores
        // the unknown trailing column / protobuf field 17.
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
    let doc = include_str!("../../../../schemas/foam.bubbles.md");
    let rows: Vec<(String, String)> = doc
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let c: Vec<_> = l.split('|').map(str::trim).collect();
            (c[1].trim_matches('`').to_string(), c[2].to_string())
        })
        .collect();
    let optional: Vec<&BubbleColumn> = COLUMNS.iter().filter(|c| c.is_optional()).collect();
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
fn write_both(dir: &Path, name: &str, frames: &[BubbleFrame], films: bool) -> (PathBuf, PathBuf) {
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
    // In the MCAP descriptor: fields 13, 14, 15 (and 16, the liquid fraction of 1.2).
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
            ("parent_b".into(), 15),
            ("liquid_fraction".into(), 16)
        ]
    );
}

#[test]
fn a_run_without_films_is_written_as_1_0_was() {
    let dir = tempfile::tempdir().unwrap();
    let frames = vec![frame(5, 0), frame(0, 1), frame(3, 2)];
    let (pq, mc) = write_both(dir.path(), "now", &frames, false);
    // The columns of 1.0: the required ones only.
    let v1_0: &'static [BubbleColumn] = &COLUMNS[..12];
    assert!(v1_0.iter().all(|c| !c.is_optional()) && COLUMNS[12..].iter().all(|c| c.is_optional()));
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
        msg.contains("`parent_a`") && msg.contains("come together") && msg.contains("w.parquet"),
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
    let only: &'static [BubbleColumn] = &COLUMNS[..13];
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

#[test]
fn the_run_writer_gives_each_encoding_its_own_bytes_under_a_final_or_partial_name() {
    let dir = tempfile::tempdir().unwrap();
    let frames: Vec<BubbleFrame> = [frame(5, 0), frame(0, 1), frame(3, 2)]
        .into_iter()
        .map(with_films)
        .collect();
    let (pq, mc) = write_both(dir.path(), "alone", &frames, true);
    let run = dir.path().join("run");
    std::fs::create_dir(&run).unwrap();
    let both = [Encoding::Parquet, Encoding::Mcap];
    let mut m = meta(&frames);
    m.schema = written_schema(&FILM_COLUMNS);
    // A stopped run: the partial names, and nothing under the final ones, which an earlier
    // complete run's files leave.
    for e in both {
        std::fs::write(e.run_file(&run), b"an earlier run").unwrap();
    }
    let mut w = BubblesWriter::create(&run, &both, &FILM_COLUMNS).unwrap();
    for f in &frames {
        w.write_frame(f, &[]).unwrap();
    }
    m.complete = false;
    let written = w.finish(&m).unwrap();
    assert_eq!(written, both.map(|e| e.partial_file(&run)));
    assert!(both.iter().all(|e| !e.run_file(&run).exists()));
    // A complete run: the final names, each encoding's bytes as its own writer gives them,
    // and the partial files of the run before removed.
    let mut w = BubblesWriter::create(&run, &both, &FILM_COLUMNS).unwrap();
    for f in &frames {
        w.write_frame(f, &[]).unwrap();
        assert!(
            both.iter().all(|e| !e.run_file(&run).exists()),
            "half written"
        );
    }
    m.complete = true;
    let written = w.finish(&m).unwrap();
    assert_eq!(written, both.map(|e| e.run_file(&run)));
    // `m` is now the entry `write_both` wrote.
    assert_eq!(
        std::fs::read(&written[0]).unwrap(),
        std::fs::read(&pq).unwrap()
    );
    assert_eq!(
        std::fs::read(&written[1]).unwrap(),
        std::fs::read(&mc).unwrap()
    );
    assert!(both.iter().all(|e| !e.partial_file(&run).exists()));
    let left: Vec<_> = std::fs::read_dir(&run).unwrap().collect();
    assert_eq!(left.len(), 2, "no temporary files left: {left:?}");
    // One encoding only; a frame the files refuse names the file.
    let mut w = BubblesWriter::create(&run, &[Encoding::Mcap], &[]).unwrap();
    let e = w.write_frame(&frames[0], &[]).unwrap_err().to_string();
    assert!(
        e.contains("bubbles.mcap") && e.contains("without the film columns"),
        "{e}"
    );
}

/// The columns held once per frame are the first two: `frame_msg` makes them the
/// message's scalar fields 1 and 2, and its repeated fields start at 3.
#[test]
fn the_columns_held_once_per_frame_come_first() {
    let per_row: Vec<bool> = COLUMNS.iter().map(BubbleColumn::per_row).collect();
    assert_eq!(per_row[..2], [false, false]);
    assert!(per_row[2..].iter().all(|&r| r));
    assert_eq!(
        COLUMNS
            .iter()
            .filter(|c| c.group().is_some())
            .map(|c| c.name)
            .collect::<Vec<_>>(),
        [&FILM_COLUMNS[..], &[LIQUID_FRACTION]].concat()
    );
}
