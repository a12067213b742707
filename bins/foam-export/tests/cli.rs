//! foam-export as a user runs it, on simulations made by foam-sim: the PLY read back by a
//! small PLY reader written here from the format's description (not foam-export's
//! encoder), exit codes and messages, and nothing half-written under a final name.

use clap::Parser;
use foam_core::BubbleFrame;
use foam_formats::bubbles::BubblesReader;
use foam_testkit::{arg, files, Bin, Workdir};
use std::path::{Path, PathBuf};

fn foam_export() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-export"))
}

/// Simulates `tests/scenes/small.toml` (with `frames` frames) into `dir/sim`.
fn simulate(dir: &Path, frames: u32) -> PathBuf {
    foam_testkit::simulate(dir, frames, |argv| {
        foam_sim::run(&foam_sim::Args::try_parse_from(argv)?)
    })
}

/// A value of a PLY vertex property.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Value {
    Float(f32),
    Uint(u32),
}

/// A binary little-endian PLY file with one `vertex` element.
struct Ply {
    comments: Vec<String>,
    /// (type, name) of each vertex property, in order.
    properties: Vec<(String, String)>,
    vertices: Vec<Vec<Value>>,
}

impl Ply {
    fn column(&self, name: &str) -> Vec<Value> {
        let k = self
            .properties
            .iter()
            .position(|(_, n)| n == name)
            .unwrap_or_else(|| panic!("no property {name}"));
        self.vertices.iter().map(|v| v[k]).collect()
    }
}

/// Reads a PLY file as the format describes it: ASCII header lines up to `end_header`,
/// then `count` records of the properties' binary little-endian values, and nothing more.
fn read_ply(path: &Path) -> Ply {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .expect("end_header")
        + 11;
    let header = std::str::from_utf8(&bytes[..end]).expect("an ASCII header");
    let mut lines = header.lines();
    assert_eq!(lines.next(), Some("ply"));
    assert_eq!(lines.next(), Some("format binary_little_endian 1.0"));
    let (mut comments, mut properties, mut count) = (vec![], vec![], None);
    for line in lines {
        let words: Vec<&str> = line.split(' ').collect();
        match words.as_slice() {
            ["comment", ..] => comments.push(line["comment ".len()..].to_string()),
            ["element", "vertex", n] => {
                assert!(count.is_none(), "one element");
                count = Some(n.parse::<usize>().unwrap());
            }
            ["property", ty, name] => {
                assert!(count.is_some(), "a property before its element");
                properties.push((ty.to_string(), name.to_string()));
            }
            ["end_header"] => {}
            _ => panic!("unexpected header line {line:?}"),
        }
    }
    let count = count.expect("element vertex N");
    let size: usize = properties
        .iter()
        .map(|(ty, _)| match ty.as_str() {
            "float" | "uint" => 4,
            t => panic!("property type {t}"),
        })
        .sum();
    let body = &bytes[end..];
    assert_eq!(body.len(), count * size, "{count} records of {size} bytes");
    let vertices = body
        .chunks(size)
        .map(|rec| {
            properties
                .iter()
                .enumerate()
                .map(|(k, (ty, _))| {
                    let b: [u8; 4] = rec[4 * k..4 * k + 4].try_into().unwrap();
                    match ty.as_str() {
                        "float" => Value::Float(f32::from_le_bytes(b)),
                        _ => Value::Uint(u32::from_le_bytes(b)),
                    }
                })
                .collect()
        })
        .collect();
    Ply {
        comments,
        properties,
        vertices,
    }
}

/// The PLY of `frame` holds its bubbles: centre, radius (twice: radius and pscale), id,
/// velocity, neighbours and contacts, in the frame's row order.
fn assert_holds(ply: &Ply, frame: &BubbleFrame) {
    assert_eq!(ply.vertices.len(), frame.len());
    let floats = |name: &str| -> Vec<f32> {
        ply.column(name)
            .iter()
            .map(|v| match v {
                Value::Float(x) => *x,
                v => panic!("{name}: {v:?}"),
            })
            .collect()
    };
    let uints = |name: &str| -> Vec<u32> {
        ply.column(name)
            .iter()
            .map(|v| match v {
                Value::Uint(x) => *x,
                v => panic!("{name}: {v:?}"),
            })
            .collect()
    };
    let f32s = |v: Vec<f64>| -> Vec<f32> { v.into_iter().map(|x| x as f32).collect() };
    assert_eq!(floats("x"), f32s(frame.pos.iter().map(|p| p.x).collect()));
    assert_eq!(floats("y"), f32s(frame.pos.iter().map(|p| p.y).collect()));
    assert_eq!(floats("z"), f32s(frame.pos.iter().map(|p| p.z).collect()));
    assert_eq!(floats("radius"), f32s(frame.radius.clone()));
    assert_eq!(floats("pscale"), f32s(frame.radius.clone()), "a radius");
    assert_eq!(floats("vx"), f32s(frame.vel.iter().map(|v| v.x).collect()));
    assert_eq!(floats("vy"), f32s(frame.vel.iter().map(|v| v.y).collect()));
    assert_eq!(floats("vz"), f32s(frame.vel.iter().map(|v| v.z).collect()));
    let ids: Vec<u64> = uints("id").into_iter().map(u64::from).collect();
    assert_eq!(ids, frame.id);
    assert_eq!(uints("neighbours"), frame.neighbours);
    assert_eq!(uints("contacts"), frame.contacts);
}

#[test]
fn a_frame_reads_back_as_its_bubbles_from_either_encoding() {
    let dir = Workdir::new();
    let sim = simulate(dir.path(), 6);
    let (a, b) = (dir.join("a/frame.ply"), dir.join("b.ply"));
    let o = foam_export().run(["--sim", arg(&sim), "--frame", "5", "--out", arg(&a)]);
    o.assert_ok();
    assert!(
        o.last_line().starts_with("foam-export: 1 frames, ")
            && o.last_line().contains("a/frame.ply"),
        "{}",
        o.stderr
    );
    let mcap = sim.join("bubbles.mcap");
    foam_export()
        .run(["--sim", arg(&mcap), "--frame", "5", "--out", arg(&b)])
        .assert_ok();

    let frame = BubblesReader::open(&sim.join("bubbles.parquet"))
        .unwrap()
        .read_frame(5)
        .unwrap();
    assert!(frame.len() > 100, "{} bubbles", frame.len());
    assert!(frame.contacts.iter().any(|&c| c > 0));
    assert!(frame.vel.iter().any(|v| v.y != 0.0));
    let ply = read_ply(&a);
    let props: Vec<String> = ply
        .properties
        .iter()
        .map(|(t, n)| format!("{t} {n}"))
        .collect();
    assert_eq!(
        props,
        [
            "float x",
            "float y",
            "float z",
            "float radius",
            "float pscale",
            "uint id",
            "float vx",
            "float vy",
            "float vz",
            "uint neighbours",
            "uint contacts"
        ]
    );
    assert!(
        ply.comments[0].starts_with(&format!(
            "foam.bubbles/1 frame 5 time_s {} from ",
            frame.time_s
        )),
        "{:?}",
        ply.comments
    );
    assert_holds(&ply, &frame);
    // The MCAP file holds the same frame: the same points (the comment names its source).
    assert_holds(&read_ply(&b), &frame);
    assert_eq!(read_ply(&b).vertices, ply.vertices);
    assert_eq!(foam_testkit::names(&dir.join("a")), ["frame.ply"]);
}

#[test]
fn a_frame_range_writes_one_numbered_file_per_frame() {
    let dir = Workdir::new();
    let sim = simulate(dir.path(), 4);
    let out = dir.join("ply");
    foam_export()
        .run(["--sim", arg(&sim), "--frames", "1..3", "--out", arg(&out)])
        .assert_ok();
    let names = foam_testkit::names(&out);
    assert_eq!(names, ["0001.ply", "0002.ply", "0003.ply"]);
    let r = BubblesReader::open(&sim.join("bubbles.parquet")).unwrap();
    for (k, n) in names.iter().enumerate() {
        assert_holds(
            &read_ply(&out.join(n)),
            &r.read_frame(k as u32 + 1).unwrap(),
        );
    }
}

#[test]
fn bad_inputs_exit_1_naming_the_file_and_write_nothing() {
    let dir = Workdir::new();
    let sim = simulate(dir.path(), 2);
    let pq = sim.join("bubbles.parquet");
    let outs = dir.join("out");
    let out = outs.join("x.ply");
    let export = |sim: &Path, out: &Path| {
        foam_export().run(["--sim", arg(sim), "--frame", "1", "--out", arg(out)])
    };
    let mut failures = vec![];
    let mut refused = |what: &str, sim: &Path, out: &Path, needles: &[&str]| {
        let o = export(sim, out);
        let mut wrong = o.refusal_faults(&[1], needles);
        let left = foam_testkit::names(&outs);
        if out.exists() || !left.is_empty() {
            wrong.push(format!("wrote {} or left {left:?}", out.display()));
        }
        if !wrong.is_empty() {
            failures.push(format!(
                "{what}: {}\n  stderr: {}",
                wrong.join("; "),
                o.stderr
            ));
        }
    };
    // A frame the simulation does not hold.
    let o = foam_export().run(["--sim", arg(&pq), "--frame", "2", "--out", arg(&out)]);
    o.assert_refused(1, &[arg(&pq), "holds frames 0..=1"]);
    assert!(foam_testkit::names(&outs).is_empty());
    // Missing, damaged and foreign simulation files.
    let missing = dir.join("nope.parquet");
    refused("a missing file", &missing, &out, &["nope.parquet"]);
    let bytes = std::fs::read(&pq).unwrap();
    let damaged = dir.join("damaged.parquet");
    for cut in files::spread(bytes.len(), 8) {
        std::fs::write(&damaged, &bytes[..cut]).unwrap();
        refused(
            &format!("truncated at {cut}"),
            &damaged,
            &out,
            &[arg(&damaged)],
        );
    }
    std::fs::write(&damaged, files::PNG_START).unwrap();
    refused("a PNG", &damaged, &out, &[arg(&damaged)]);
    let mcap = std::fs::read(sim.join("bubbles.mcap")).unwrap();
    let damaged = dir.join("damaged.mcap");
    std::fs::write(&damaged, &mcap[..mcap.len() / 2]).unwrap();
    refused("MCAP cut in half", &damaged, &out, &[arg(&damaged)]);
    // Outputs that cannot be written: under a file, a folder, in /proc.
    let file = dir.write("plain.txt", "not a folder");
    refused(
        "OUT under a file",
        &pq,
        &file.join("x.ply"),
        &[arg(&file), "cannot create the output folder"],
    );
    assert_eq!(std::fs::read(&file).unwrap(), b"not a folder");
    let folder = dir.join("out/folder.ply");
    std::fs::create_dir_all(&folder).unwrap();
    let o = export(&pq, &folder);
    o.assert_refused(1, &[arg(&folder), "is a directory"]);
    assert!(foam_testkit::names(&folder).is_empty());
    std::fs::remove_dir(&folder).unwrap();
    let o = export(&pq, Path::new("/proc/foam-export.ply"));
    o.assert_refused(1, &["/proc/foam-export.ply"]);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn usage_errors_exit_2_and_help_explains() {
    foam_export()
        .run(["--sim", "x", "--out", "y.ply"])
        .assert_exit(2);
    foam_export()
        .run([
            "--sim", "x", "--frame", "1", "--frames", "1..2", "--out", "y",
        ])
        .assert_exit(2);
    let o = foam_export().run(["--help"]);
    o.assert_ok();
    for needle in [
        "--sim",
        "--frame",
        "--frames",
        "--out",
        "binary little-endian PLY",
        "pscale",
        "RADIUS, not its diameter",
        "NNNN.ply",
        "Exit codes",
        "1 failure",
        "2 usage",
        "3 unsupported",
        "130 interrupted",
    ] {
        assert!(
            o.stdout.contains(needle),
            "{needle:?} not in --help:\n{}",
            o.stdout
        );
    }
}
