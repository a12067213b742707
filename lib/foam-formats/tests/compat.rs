//! The compat corpus (`tests/compat/`): frozen files of every schema version released so
//! far, written by the programs of that release. Every later build must read each of them
//! and get exactly the results recorded in `tests/compat/expected.txt`: a reader that stops
//! reading an old file, or reads it differently, fails here.

use foam_core::{BubbleFrame, FarField, FilmColumns, GeometryFrame};
use foam_formats::bubbles::{frame_columns, BubblesReader, ParquetFrameWriter};
use foam_formats::geometry::{
    read_geometry, read_geometry_with_optional, write_geometry_with_optional, NEIGHBOURS,
};
use foam_formats::table::Int64Lists;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/compat")
}

fn hex(d: impl AsRef<[u8]>) -> String {
    d.as_ref().iter().map(|b| format!("{b:02x}")).collect()
}

/// The frame as foam-export (at the release that wrote the corpus) laid out its PLY vertices.
fn ply_digest(f: &BubbleFrame) -> String {
    let mut h = Sha256::new();
    for i in 0..f.len() {
        let p = f.pos[i];
        for x in [p.x, p.y, p.z, f.radius[i], f.radius[i]] {
            h.update((x as f32).to_le_bytes());
        }
        h.update(u32::try_from(f.id[i]).unwrap().to_le_bytes());
        for x in f.vel[i].iter() {
            h.update((*x as f32).to_le_bytes());
        }
        h.update(f.neighbours[i].to_le_bytes());
        h.update(f.contacts[i].to_le_bytes());
    }
    hex(h.finalize())
}

fn exact_digest(f: &BubbleFrame) -> String {
    let mut h = Sha256::new();
    for i in 0..f.len() {
        h.update(f.id[i].to_le_bytes());
        let (p, v) = (f.pos[i], f.vel[i]);
        for x in [p.x, p.y, p.z, f.radius[i], v.x, v.y, v.z] {
            h.update(x.to_le_bytes());
        }
        h.update(f.neighbours[i].to_le_bytes());
        h.update(f.contacts[i].to_le_bytes());
    }
    hex(h.finalize())
}

fn geometry_digest(g: &GeometryFrame) -> String {
    let mut h = Sha256::new();
    for i in 0..g.len() {
        h.update(g.id[i].to_le_bytes());
        let c = g.center[i];
        for x in [c.x, c.y, c.z, g.radius[i]] {
            h.update(x.to_le_bytes());
        }
        let clips = g.clips(i);
        h.update((clips.len() as u32).to_le_bytes());
        for k in clips {
            let (p, n) = (k.plane.point, k.plane.normal);
            for x in [p.x, p.y, p.z, n.x, n.y, n.z] {
                h.update(x.to_le_bytes());
            }
            h.update(k.object.to_le_bytes());
        }
    }
    hex(h.finalize())
}

/// What a bubbles line records of the film columns: the sum of the thicknesses (float32
/// values added in float64, in row order), the rows that merging made (`parent_a != id`),
/// and the sha256 of the columns (per row: thickness f32, parent_a u64, parent_b u64;
/// little-endian).
fn film_fields(f: &BubbleFrame, films: &FilmColumns) -> [String; 3] {
    let sum: f64 = films.thickness_nm.iter().map(|&t| f64::from(t)).sum();
    let merged = (0..f.len())
        .filter(|&i| films.parent_a[i] != f.id[i])
        .count();
    let mut h = Sha256::new();
    for i in 0..f.len() {
        h.update(films.thickness_nm[i].to_le_bytes());
        h.update(films.parent_a[i].to_le_bytes());
        h.update(films.parent_b[i].to_le_bytes());
    }
    [sum.to_string(), merged.to_string(), hex(h.finalize())]
}

/// Lineage as `schemas/foam.bubbles.md` states it: a bubble a source made is its own parent
/// twice; a merged one has two distinct parents, older (smaller ids) and gone from the frame.
fn check_lineage(name: &str, f: &BubbleFrame, films: &FilmColumns) {
    for i in 0..f.len() {
        let (id, a, b) = (f.id[i], films.parent_a[i], films.parent_b[i]);
        if a == id {
            assert_eq!(b, id, "{name} frame {}: bubble {id}", f.frame);
        } else {
            assert!(
                a != b && a < id && b < id && !f.id.contains(&a) && !f.id.contains(&b),
                "{name} frame {}: bubble {id} has parents {a} and {b}",
                f.frame
            );
        }
    }
}

/// The film thicknesses as float32, little-endian; `-` when the file has none.
fn film_digest(g: &GeometryFrame) -> String {
    match &g.film_thickness_nm {
        Some(t) => hex(Sha256::digest(
            t.iter().flat_map(|v| v.to_le_bytes()).collect::<Vec<u8>>(),
        )),
        None => "-".into(),
    }
}

/// What a cells line records of the `neighbours` column: the faces (entries of all
/// lists), the films (entries naming a bubble of a larger id), and the sha256 of the lists
/// (per row: its length u32, then its codes i64; little-endian).
/// sha256 of a liquid fraction column (per row f32, little-endian).
fn liquid_digest(values: &[f32]) -> String {
    let mut h = Sha256::new();
    for v in values {
        h.update(v.to_le_bytes());
    }
    hex(h.finalize())
}

fn cells_fields(g: &GeometryFrame, lists: &Int64Lists) -> [String; 3] {
    let mut h = Sha256::new();
    let mut films = 0;
    for i in 0..lists.len() {
        let row = lists.row(i);
        h.update((row.len() as u32).to_le_bytes());
        for &c in row {
            h.update(c.to_le_bytes());
        }
        films += row.iter().filter(|&&c| c > g.id[i] as i64).count();
    }
    [
        lists.values.len().to_string(),
        films.to_string(),
        hex(h.finalize()),
    ]
}

/// What a far line records: the cell size (as Rust's `{}` writes an f64), the cells, the
/// bubbles counted into them, and the sha256 of the cells (per cell, in file order: i j k
/// i32, bubbles u32, volume_fraction sauter_diameter f64; little-endian).
fn far_fields(far: &FarField) -> [String; 4] {
    let mut h = Sha256::new();
    for c in &far.cells {
        for i in c.index {
            h.update(i.to_le_bytes());
        }
        h.update(c.bubbles.to_le_bytes());
        h.update(c.volume_fraction.to_le_bytes());
        h.update(c.sauter_diameter.to_le_bytes());
    }
    let bubbles: u64 = far.cells.iter().map(|c| u64::from(c.bubbles)).sum();
    [
        far.cell_size.to_string(),
        far.cells.len().to_string(),
        bubbles.to_string(),
        hex(h.finalize()),
    ]
}

/// The bubbles of `f` that are not rows of `g`, counted into the cells of edge `h` that
/// hold their centres (`floor(x / h)` and so on), sorted by index: what `g`'s far field
/// must count when everything else was kept.
fn far_counts(g: &GeometryFrame, f: &BubbleFrame, h: f64) -> Vec<([i32; 3], u32)> {
    let mut cells = std::collections::BTreeMap::<[i32; 3], u32>::new();
    for i in (0..f.len()).filter(|&i| !g.id.contains(&f.id[i])) {
        let p = f.pos[i];
        let index = [p.x, p.y, p.z].map(|x| (x / h).floor() as i32);
        *cells.entry(index).or_default() += 1;
    }
    cells.into_iter().collect()
}

#[test]
fn every_frozen_file_reads_and_gives_its_recorded_results() {
    let expected = std::fs::read_to_string(dir().join("expected.txt")).unwrap();
    let mut wrong = vec![];
    let mut checked = 0;
    let mut frames_read: Vec<(String, BubbleFrame)> = vec![];
    let lines: Vec<Vec<&str>> = expected
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split_whitespace().collect())
        .collect();
    // The geometry files with a far field: those with a far line.
    let with = |kind: &str| -> Vec<&str> {
        lines
            .iter()
            .filter(|w| w[0] == kind)
            .map(|w| w[1])
            .collect()
    };
    let (with_far, with_cells, with_liquid) = (with("far"), with("cells"), with("liquid"));
    for w in &lines {
        let path = dir().join(w[1]);
        match w[0] {
            "bubbles" => {
                let r = BubblesReader::open(&path)
                    .unwrap_or_else(|e| panic!("{} no longer reads: {e}", w[1]));
                let frame: u32 = w[2].parse().unwrap();
                let f = r
                    .read_frame(frame)
                    .unwrap_or_else(|e| panic!("{} frame {frame} no longer reads: {e}", w[1]));
                let mut got = vec![
                    f.len().to_string(),
                    f.time_s.to_string(),
                    ply_digest(&f),
                    exact_digest(&f),
                ];
                // A line with the film fields is a file with the film columns (1.1); one
                // without, a file that must read with them absent.
                match (w.len(), &f.films) {
                    (7, None) => {}
                    (10, Some(films)) => {
                        got.extend(film_fields(&f, films));
                        check_lineage(w[1], &f, films);
                    }
                    (7 | 10, films) => wrong.push(format!(
                        "{} frame {frame}: film columns {}, expected {}",
                        w[1],
                        if films.is_some() { "read" } else { "absent" },
                        if w.len() == 10 { "them" } else { "none" }
                    )),
                    (n, _) => panic!("expected.txt: a bubbles line has 7 or 10 fields, not {n}"),
                }
                for (k, g) in got.iter().enumerate() {
                    if *g != w[3 + k] {
                        wrong.push(format!(
                            "{} frame {frame}: field {} is {g}, expected {}",
                            w[1],
                            3 + k,
                            w[3 + k]
                        ));
                    }
                }
                if f.liquid_fraction.is_some() != with_liquid.contains(&w[1]) {
                    wrong.push(format!(
                        "{} frame {frame}: liquid fraction read or absent against its liquid lines",
                        w[1]
                    ));
                }
                let (_, extra) = r.read_frame_with_optional(frame).unwrap();
                assert!(extra.is_empty(), "{}: no optional columns but films", w[1]);
                frames_read.push((w[1].to_string(), f));
            }
            "geometry" => {
                let (g, m, extra) = read_geometry_with_optional(&path)
                    .unwrap_or_else(|e| panic!("{} no longer reads: {e}", w[1]));
                if g.liquid_fraction.is_some() != with_liquid.contains(&w[1]) {
                    wrong.push(format!(
                        "{}: liquid fraction read or absent against its liquid lines",
                        w[1]
                    ));
                }
                // A file with the cell network is one with a cells line.
                match (extra.get_lists(NEIGHBOURS), with_cells.contains(&w[1])) {
                    (None, false) | (Some(_), true) => {}
                    (n, _) => wrong.push(format!(
                        "{}: neighbours {}, expected {}",
                        w[1],
                        if n.is_some() { "read" } else { "absent" },
                        if n.is_some() { "none" } else { "them" }
                    )),
                }
                let got = [
                    g.frame.to_string(),
                    g.time_s.to_string(),
                    g.len().to_string(),
                    g.clip.len().to_string(),
                    g.objects.len().to_string(),
                    geometry_digest(&g),
                    film_digest(&g),
                ];
                for (k, v) in got.iter().enumerate() {
                    if *v != w[2 + k] {
                        wrong.push(format!(
                            "{}: field {} is {v}, expected {}",
                            w[1],
                            2 + k,
                            w[2 + k]
                        ));
                    }
                }
                // Made from a frame of the 1.0 bubbles file (frame 5), of the 1.1 file
                // (frame 0, the 1.4 file) or of the 1.2 file (frame 0, the 1.5 file),
                // nothing culled: the same bubbles, or, in a file
                // with a far field, some of them as rows (in id order) and the others
                // counted into the far field's cells.
                let source = match m.sim_schema.as_str() {
                    "foam.bubbles/1" => "foam.bubbles-1.parquet",
                    "foam.bubbles/1.1" => "foam.bubbles-1.1.parquet",
                    "foam.bubbles/1.2" => "foam.bubbles-1.2.parquet",
                    other => panic!("{}: made from {other}", w[1]),
                };
                let (_, f) = frames_read
                    .iter()
                    .find(|(n, f)| n == source && f.frame == g.frame)
                    .expect("the bubbles lines come first");
                match (&g.far_field, with_far.contains(&w[1])) {
                    (None, false) => {
                        assert_eq!((&g.id, &g.center, &g.radius), (&f.id, &f.pos, &f.radius))
                    }
                    (Some(far), true) => {
                        let rows: Vec<usize> =
                            g.id.iter()
                                .map(|id| f.id.iter().position(|i| i == id).unwrap())
                                .collect();
                        assert!(rows.windows(2).all(|r| r[0] < r[1]), "{}: {rows:?}", w[1]);
                        for (k, &i) in rows.iter().enumerate() {
                            assert_eq!((g.center[k], g.radius[k]), (f.pos[i], f.radius[i]));
                        }
                        let got: Vec<([i32; 3], u32)> =
                            far.cells.iter().map(|c| (c.index, c.bubbles)).collect();
                        assert_eq!(got, far_counts(&g, f, far.cell_size), "{}", w[1]);
                    }
                    (far, _) => wrong.push(format!(
                        "{}: far field {}, expected {}",
                        w[1],
                        if far.is_some() { "read" } else { "absent" },
                        if far.is_some() { "none" } else { "one" }
                    )),
                }
            }
            "far" => {
                let (g, _) = read_geometry(&path)
                    .unwrap_or_else(|e| panic!("{} no longer reads: {e}", w[1]));
                let Some(far) = &g.far_field else {
                    wrong.push(format!("{}: no far field read", w[1]));
                    continue;
                };
                for (k, v) in far_fields(far).iter().enumerate() {
                    if *v != w[2 + k] {
                        wrong.push(format!(
                            "{} far field: field {} is {v}, expected {}",
                            w[1],
                            2 + k,
                            w[2 + k]
                        ));
                    }
                }
            }
            "cells" => {
                let (g, _, extra) = read_geometry_with_optional(&path)
                    .unwrap_or_else(|e| panic!("{} no longer reads: {e}", w[1]));
                let Some(lists) = extra.get_lists(NEIGHBOURS) else {
                    wrong.push(format!("{}: no neighbours read", w[1]));
                    continue;
                };
                for (k, v) in cells_fields(&g, lists).iter().enumerate() {
                    if *v != w[2 + k] {
                        wrong.push(format!(
                            "{} cells: field {} is {v}, expected {}",
                            w[1],
                            2 + k,
                            w[2 + k]
                        ));
                    }
                }
            }
            "liquid" => {
                let frame: u32 = w[2].parse().unwrap();
                let values = if w[1].starts_with("foam.bubbles") {
                    let r = BubblesReader::open(&path).unwrap();
                    r.read_frame(frame).unwrap().liquid_fraction
                } else {
                    let (g, _, _) = read_geometry_with_optional(&path).unwrap();
                    assert_eq!(g.frame, frame, "{}", w[1]);
                    g.liquid_fraction
                };
                match values {
                    Some(v) if liquid_digest(&v) == w[3] => {}
                    Some(v) => wrong.push(format!(
                        "{} frame {frame}: liquid {}, expected {}",
                        w[1],
                        liquid_digest(&v),
                        w[3]
                    )),
                    None => wrong.push(format!("{} frame {frame}: no liquid fraction read", w[1])),
                }
            }
            other => panic!("expected.txt: unknown kind {other}"),
        }
        checked += 1;
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    assert_eq!(
        checked, 58,
        "six frames in each bubbles encoding of 1.0, 1.1 and 1.2, six geometry files, one far \
         field, two cell networks and thirteen liquid columns"
    );
    // Both encodings of a release hold the same frames.
    for stem in ["foam.bubbles-1", "foam.bubbles-1.1", "foam.bubbles-1.2"] {
        let of = |ext: &str| {
            let name = format!("{stem}.{ext}");
            frames_read
                .iter()
                .filter(|(n, _)| *n == name)
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
        };
        let (pq, mc) = (of("parquet"), of("mcap"));
        assert_eq!(pq.len(), 6, "{stem}");
        assert!(pq == mc, "{stem}: the Parquet and MCAP frames differ");
    }
}

#[test]
fn the_frozen_files_carry_their_versions_and_a_damaged_one_is_still_refused() {
    let r = BubblesReader::open(&dir().join("foam.bubbles-1.parquet")).unwrap();
    assert_eq!(r.meta().schema, "foam.bubbles/1");
    assert_eq!(r.frame_count(), 6);
    assert!(r.meta().complete);
    let r = BubblesReader::open(&dir().join("foam.bubbles-1.mcap")).unwrap();
    assert_eq!(r.meta().schema, "foam.bubbles/1");
    for (name, schema, scene) in [
        (
            "foam.bubbles-1.1.parquet",
            "foam.bubbles/1.1",
            "scene-films.toml",
        ),
        (
            "foam.bubbles-1.1.mcap",
            "foam.bubbles/1.1",
            "scene-films.toml",
        ),
        (
            "foam.bubbles-1.2.parquet",
            "foam.bubbles/1.2",
            "scene-drainage.toml",
        ),
        (
            "foam.bubbles-1.2.mcap",
            "foam.bubbles/1.2",
            "scene-drainage.toml",
        ),
    ] {
        let r = BubblesReader::open(&dir().join(name)).unwrap();
        assert_eq!(r.meta().schema, schema, "{name}");
        assert_eq!(
            r.meta().scene_file,
            format!("tests/compat/{scene}"),
            "{name}"
        );
        assert_eq!(r.frame_count(), 6, "{name}");
        assert!(r.meta().complete, "{name}");
    }
    // The 1.0 geometry file's checksum (at the end of its `foam` text) is still checked:
    // a flip in its data is refused.
    let bytes = std::fs::read(dir().join("foam.geometry-1.parquet")).unwrap();
    let text = String::from_utf8_lossy(&bytes).into_owned();
    assert!(text.contains("\"schema\":\"foam.geometry/1\""));
    assert!(text.contains(",\"checksum\":\"sha256:"));
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("flipped.parquet");
    for at in [4, 100, 1000] {
        let mut b = bytes.clone();
        b[at] ^= 0x10;
        std::fs::write(&p, &b).unwrap();
        let e = read_geometry(&p).unwrap_err();
        assert!(e.to_string().contains("checksum"), "flip at {at}: {e}");
    }
    // 1.1, 1.2 and 1.3 carry their versions, and the checksum under its own key; in the
    // 1.2 file it covers the film thicknesses: a flip in their values is refused.
    for (name, schema) in [
        ("foam.geometry-1.1.parquet", "foam.geometry/1.1"),
        ("foam.geometry-1.2.parquet", "foam.geometry/1.2"),
        ("foam.geometry-1.3.parquet", "foam.geometry/1.3"),
        ("foam.geometry-1.4.parquet", "foam.geometry/1.4"),
        ("foam.geometry-1.5.parquet", "foam.geometry/1.5"),
    ] {
        let bytes = std::fs::read(dir().join(name)).unwrap();
        let text = String::from_utf8_lossy(&bytes).into_owned();
        assert!(text.contains(&format!("\"schema\":\"{schema}\"")), "{name}");
        assert!(text.contains("foam.checksum") && !text.contains(",\"checksum\":"));
    }
    let bytes = std::fs::read(dir().join("foam.geometry-1.2.parquet")).unwrap();
    let (g, _) = read_geometry(&dir().join("foam.geometry-1.2.parquet")).unwrap();
    let film = g.film_thickness_nm.unwrap();
    // The README's values: 12.5 nm times the row.
    assert!(film.iter().enumerate().all(|(k, &v)| v == 12.5 * k as f32));
    let md = parquet::file::reader::FileReader::metadata(
        &parquet::file::reader::SerializedFileReader::new(bytes::Bytes::from(bytes.clone()))
            .unwrap(),
    )
    .clone();
    let rg = md.row_group(0);
    let (start, len) = (0..rg.num_columns())
        .map(|c| rg.column(c))
        .find(|c| c.column_path().string() == "film_thickness_nm")
        .unwrap()
        .byte_range();
    for at in [start, start + len - 1] {
        let mut b = bytes.clone();
        b[at as usize] ^= 0x01;
        std::fs::write(&p, &b).unwrap();
        let e = read_geometry(&p).unwrap_err();
        assert!(e.to_string().contains("checksum"), "flip at {at}: {e}");
    }
}

/// A frame without film thicknesses is written as 1.1 wrote it, one with them but without
/// a far field as 1.2 wrote it, one with a far field as 1.3 wrote it, one with the cell
/// network as 1.4 wrote it, and one with the liquid fraction as 1.5 wrote it: the frozen
/// 1.1 to 1.5 files, read and written again, give
/// their own bytes (and so their checksums). This holds while this build's parquet-rs encodes as the one that wrote
/// the files, and the crate's version in Parquet's `created_by` is the same; when either
/// changes, compare the `foam` entries instead.
#[test]
fn the_1_1_to_1_5_files_written_again_give_their_own_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    for (name, films, far, cells) in [
        ("foam.geometry-1.1.parquet", false, false, false),
        ("foam.geometry-1.2.parquet", true, false, false),
        ("foam.geometry-1.3.parquet", false, true, false),
        ("foam.geometry-1.4.parquet", true, false, true),
        ("foam.geometry-1.5.parquet", true, false, true),
    ] {
        let frozen = dir().join(name);
        let (g, m, extra) = read_geometry_with_optional(&frozen).unwrap();
        assert_eq!(
            (
                g.film_thickness_nm.is_some(),
                g.far_field.is_some(),
                extra.get_lists(NEIGHBOURS).is_some()
            ),
            (films, far, cells),
            "{name}"
        );
        let p = tmp.path().join(name);
        write_geometry_with_optional(&p, &g, &m, &extra).unwrap();
        assert!(
            std::fs::read(&p).unwrap() == std::fs::read(&frozen).unwrap(),
            "{name} written again differs"
        );
    }
}

#[test]
fn the_frozen_1_0_bubbles_file_written_again_by_this_build_gives_its_own_bytes() {
    // A run without films is written as 1.0 was: the frozen Parquet file's frames and
    // entry, written again, are its bytes.
    let src = dir().join("foam.bubbles-1.parquet");
    let r = BubblesReader::open(&src).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("again.parquet");
    let mut w = ParquetFrameWriter::create(&p).unwrap();
    for info in &r.meta().frames {
        let f = r.read_frame(info.frame).unwrap();
        assert_eq!(f.films, None, "a 1.0 file has no films");
        w.write_frame(&f).unwrap();
    }
    w.finish(r.meta(), &p).unwrap();
    assert!(std::fs::read(&p).unwrap() == std::fs::read(&src).unwrap());
}

/// The same for 1.1 and 1.2: the frozen files with film columns (and, in 1.2, the liquid
/// fraction), their frames and entry written again by this build, give their own bytes (as
/// long as parquet-rs encodes alike; see above).
#[test]
fn the_frozen_1_1_and_1_2_bubbles_files_written_again_by_this_build_give_their_own_bytes() {
    for (name, liquid) in [
        ("foam.bubbles-1.1.parquet", false),
        ("foam.bubbles-1.2.parquet", true),
    ] {
        let src = dir().join(name);
        let r = BubblesReader::open(&src).unwrap();
        let first = r.read_frame(r.meta().frames[0].frame).unwrap();
        assert_eq!(first.liquid_fraction.is_some(), liquid, "{name}");
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("again.parquet");
        let mut w = ParquetFrameWriter::create_with_optional(&p, &frame_columns(&first)).unwrap();
        for info in &r.meta().frames {
            let f = r.read_frame(info.frame).unwrap();
            assert!(f.films.is_some(), "{name} has films");
            w.write_frame(&f).unwrap();
        }
        w.finish(r.meta(), &p).unwrap();
        assert!(
            std::fs::read(&p).unwrap() == std::fs::read(&src).unwrap(),
            "{name} written again differs"
        );
    }
}
