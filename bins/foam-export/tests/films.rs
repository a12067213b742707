//! `foam-export --geom FILE --films OUT` as a user runs it, on geometry foam-geom made from
//! a foam-sim run: the PLY read back by a reader written here from the format's
//! description, the USD text's arrays, and the refusals. (tests/python/check_films.py reads
//! both with Pixar's USD and plyfile, and checks the films' geometry.)

use clap::Parser;
use foam_formats::geometry::{read_geometry_with_optional, NEIGHBOURS};
use foam_geometry::cells::ARC_SEGMENTS;
use foam_testkit::{arg, fixture, Bin, Workdir};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn foam_export() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-export"))
}

/// Simulates `tests/scenes/small.toml` and makes the geometry of its frames 0..=`last` into
/// `dir/geom/NNNN.parquet`.
fn geometry(dir: &Path, last: u32) -> PathBuf {
    let sim = foam_testkit::simulate(dir, last + 1, |argv| {
        foam_sim::run(&foam_sim::Args::try_parse_from(argv)?)
    });
    let out = dir.join("geom");
    let view = fixture::scene("small-view.toml");
    let frames = format!("0..{last}");
    let argv = [
        "foam-geom",
        "--sim",
        arg(&sim),
        "--view",
        arg(&view),
        "--frames",
        &frames,
        "--out",
        arg(&out),
        "--quiet",
    ];
    foam_geom::run(&foam_geom::Args::try_parse_from(argv).unwrap()).unwrap();
    out
}

/// A binary little-endian films PLY: vertex x y z (double), face vertex_indices (uchar
/// count, uint indices), bubble_a, bubble_b (uint).
struct Ply {
    points: Vec<[f64; 3]>,
    faces: Vec<(Vec<u32>, u32, u32)>,
}

fn read_ply(path: &Path) -> Ply {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .expect("end_header")
        + 11;
    let header = std::str::from_utf8(&bytes[..end]).expect("an ASCII header");
    let lines: Vec<&str> = header
        .lines()
        .filter(|l| !l.starts_with("comment "))
        .collect();
    let (nv, nf) = match lines[..] {
        ["ply", "format binary_little_endian 1.0", v, "property double x", "property double y", "property double z", f, "property list uchar uint vertex_indices", "property uint bubble_a", "property uint bubble_b", "end_header"] =>
        {
            let count =
                |l: &str, e: &str| -> usize { l.strip_prefix(e).expect(e).parse().unwrap() };
            (count(v, "element vertex "), count(f, "element face "))
        }
        _ => panic!("unexpected header {header}"),
    };
    let mut at = end;
    let mut take = |n: usize| {
        let s = &bytes[at..at + n];
        at += n;
        s
    };
    let f64_of = |b: &[u8]| f64::from_le_bytes(b.try_into().unwrap());
    let u32_of = |b: &[u8]| u32::from_le_bytes(b.try_into().unwrap());
    let points = (0..nv)
        .map(|_| [f64_of(take(8)), f64_of(take(8)), f64_of(take(8))])
        .collect();
    let faces = (0..nf)
        .map(|_| {
            let n = take(1)[0] as usize;
            let v = (0..n).map(|_| u32_of(take(4))).collect();
            (v, u32_of(take(4)), u32_of(take(4)))
        })
        .collect();
    assert_eq!(at, bytes.len(), "nothing after the faces");
    Ply { points, faces }
}

/// The integers of USD text's `name = [...]` array.
fn usd_ints(text: &str, name: &str) -> Vec<i64> {
    let start = text
        .find(&format!("{name} = ["))
        .unwrap_or_else(|| panic!("no {name}"))
        + name.len()
        + 4;
    let end = start + text[start..].find(']').unwrap();
    let body = text[start..end].trim();
    if body.is_empty() {
        return vec![];
    }
    body.split(", ").map(|x| x.parse().unwrap()).collect()
}

#[test]
fn each_film_once_as_many_as_foam_geom_counts_in_ply_and_usd() {
    let dir = Workdir::new();
    let geom = geometry(dir.path(), 11);
    let mut total = 0;
    for f in [3, 11] {
        let file = geom.join(format!("{f:04}.parquet"));
        let (g, meta, optional) = read_geometry_with_optional(&file).unwrap();
        let lists = optional.get_lists(NEIGHBOURS).unwrap();
        let list =
            |i: usize| &lists.values[lists.offsets[i] as usize..lists.offsets[i + 1] as usize];
        let films = meta.stats["films"] as usize;
        // The pairs that list each other.
        let mut pairs = BTreeSet::new();
        for (i, &a) in g.id.iter().enumerate() {
            for &b in list(i).iter().filter(|&&b| b > a as i64) {
                pairs.insert((a as u32, b as u32));
            }
        }
        assert_eq!(pairs.len(), films);
        assert!(films > 100, "frame {f}: {films} films");
        total += films;

        let (ply, usda) = (
            dir.join(&format!("out/{f}.ply")),
            dir.join(&format!("{f}.USDA")),
        );
        let o = foam_export().run(["--geom", arg(&file), "--films", arg(&ply)]);
        o.assert_ok();
        assert!(
            o.last_line().starts_with(&format!(
                "foam-export: {films} films (0 degenerate left out), "
            )),
            "{}",
            o.stderr
        );
        foam_export()
            .run([
                "--geom",
                arg(&file),
                "--films",
                arg(&usda),
                "--threads",
                "1",
            ])
            .assert_ok();

        let p = read_ply(&ply);
        let got: Vec<(u32, u32)> = p.faces.iter().map(|f| (f.1, f.2)).collect();
        assert_eq!(
            got,
            pairs.iter().copied().collect::<Vec<_>>(),
            "each film once, in order"
        );
        // A film's points are its own, in order.
        let mut next = 0;
        for (v, ..) in &p.faces {
            assert!(v.len() >= 3);
            assert_eq!(*v, (next..next + v.len() as u32).collect::<Vec<_>>());
            next += v.len() as u32;
        }
        assert_eq!(next as usize, p.points.len());

        let text = std::fs::read_to_string(&usda).unwrap();
        assert!(text.starts_with("#usda 1.0\n"));
        let counts = usd_ints(&text, "int[] faceVertexCounts");
        let sizes: Vec<i64> = p.faces.iter().map(|f| f.0.len() as i64).collect();
        assert_eq!(counts, sizes);
        let a: Vec<i64> = got.iter().map(|x| x.0 as i64).collect();
        let b: Vec<i64> = got.iter().map(|x| x.1 as i64).collect();
        assert_eq!(usd_ints(&text, "int[] primvars:bubble_a"), a);
        assert_eq!(usd_ints(&text, "int[] primvars:bubble_b"), b);
        let ids: Vec<i64> = g.id.iter().map(|&i| i as i64).collect();
        assert_eq!(usd_ints(&text, "int64[] ids"), ids);
        assert!(!text.contains("velocities"), "a geometry file has none");

        // The same bytes for any thread count.
        for out in [&ply, &usda] {
            let again = dir.join(&format!(
                "again.{}",
                out.extension().unwrap().to_str().unwrap()
            ));
            foam_export()
                .run([
                    "--geom",
                    arg(&file),
                    "--films",
                    arg(&again),
                    "--threads",
                    "3",
                ])
                .assert_ok();
            assert!(std::fs::read(&again).unwrap() == std::fs::read(out).unwrap());
        }
    }
    eprintln!("{total} films in frames 3 and 11");
}

#[test]
fn a_frame_without_films_is_an_empty_mesh() {
    let dir = Workdir::new();
    let file = dir.join("g.parquet");
    fixture::write_sample_geometry(&file, 4);
    let (ply, usda) = (dir.join("f.ply"), dir.join("f.usda"));
    for out in [&ply, &usda] {
        foam_export()
            .run(["--geom", arg(&file), "--films", arg(out)])
            .assert_ok();
    }
    let p = read_ply(&ply);
    assert!(p.points.is_empty() && p.faces.is_empty());
    let text = std::fs::read_to_string(&usda).unwrap();
    assert!(usd_ints(&text, "int[] faceVertexCounts").is_empty());
    assert_eq!(usd_ints(&text, "int64[] ids"), [1, 4, 9]);
}

#[test]
fn bad_inputs_and_outputs_are_refused_naming_them_and_write_nothing() {
    let dir = Workdir::new();
    let out = dir.join("out/f.ply");
    let films =
        |geom: &Path, out: &Path| foam_export().run(["--geom", arg(geom), "--films", arg(out)]);
    let missing = dir.join("nope.parquet");
    films(&missing, &out).assert_refused(1, &["nope.parquet"]);
    // Every sample version before the cell network.
    for minor in fixture::GEOMETRY_MINORS.into_iter().filter(|&m| m < 4) {
        let old = dir.join(&format!("old-1.{minor}.parquet"));
        fixture::write_sample_geometry(&old, minor);
        films(&old, &out).assert_refused(1, &[arg(&old), "`neighbours` column", "1.4"]);
    }
    let new = dir.join("new.parquet");
    fixture::write_sample_geometry(&new, 4);
    films(&new, &dir.join("f.obj")).assert_refused(2, &["f.obj", "unknown extension .obj"]);
    films(&new, &dir.join("f")).assert_refused(2, &["no extension"]);
    let folder = dir.join("out/folder.usda");
    std::fs::create_dir_all(&folder).unwrap();
    films(&new, &folder).assert_refused(1, &[arg(&folder)]);
    std::fs::remove_dir(&folder).unwrap();
    assert!(foam_testkit::names(&dir.join("out")).is_empty());
    assert!(!dir.join("f.obj").exists() && !dir.join("f").exists());
}

#[test]
fn films_flags_fit_with_the_bubbles_ones_and_help_explains() {
    let usage = |argv: &[&str]| foam_export().run(argv).assert_exit(2).stderr.clone();
    assert!(usage(&["--films", "f.ply"]).contains("--geom"));
    assert!(usage(&["--geom", "g.parquet"]).contains("--films"));
    for extra in [&["--sim", "x"][..], &["--frame", "1"], &["--out", "y"]] {
        let mut argv = vec!["--geom", "g.parquet", "--films", "f.ply"];
        argv.extend_from_slice(extra);
        assert!(usage(&argv).contains("cannot be used with"), "{extra:?}");
    }
    let o = foam_export().run(["--help"]);
    o.assert_ok();
    for needle in [
        "--geom",
        "--films",
        "--threads",
        ".ply: binary little-endian PLY",
        ".usda: USD text",
        "metersPerUnit 1 and upAxis Y",
        "widths the DIAMETERS",
        "bubble_a (the smaller id) toward bubble_b",
        "no velocities",
        &format!("{ARC_SEGMENTS} segments a full circle"),
        "docs/films.md",
    ] {
        assert!(
            o.stdout.contains(needle),
            "{needle:?} not in --help:\n{}",
            o.stdout
        );
    }
}
