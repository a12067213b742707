//! foam-geom on what a person or a damaged disk may hand it: every broken `view.toml` of
//! `tests/corpus/inputs/view/`, and damaged, foreign, future and lying simulation files
//! (Parquet and MCAP). Each is refused with the documented exit code and a message naming
//! the file; nothing panics and no output file appears.

#[path = "../../../tests/corpus/expect.rs"]
mod expect;

use foam_core::{BubbleFrame, Vec3};
use foam_formats::bubbles::{BubblesMeta, FrameInfo, McapFrameWriter, ParquetFrameWriter, SCHEMA};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn frame(k: u32) -> BubbleFrame {
    let n = 5;
    BubbleFrame {
        frame: k,
        time_s: k as f64 / 25.0,
        id: (0..n as u64).collect(),
        pos: (0..n)
            .map(|i| Vec3::new(-0.1 + 0.05 * i as f64, 0.03, 0.0))
            .collect(),
        radius: vec![0.03; n],
        vel: vec![Vec3::zeros(); n],
        neighbours: vec![1; n],
        contacts: vec![1; n],
    }
}

fn meta(frames: &[BubbleFrame]) -> BubblesMeta {
    BubblesMeta {
        schema: SCHEMA.into(),
        producer: "corpus test".into(),
        input_hash: "sha256:00".into(),
        substeps: 2,
        complete: true,
        error: None,
        scene_file: "small.toml".into(),
        scene: std::fs::read_to_string(root().join("tests/scenes/small.toml")).unwrap(),
        frames: frames.iter().map(FrameInfo::of).collect(),
        stats: serde_json::Value::Null,
    }
}

/// Writes a two-frame simulation as `NAME.parquet` and `NAME.mcap`, with `edit` applied
/// to the `foam` entry (a lying or future header).
fn write_sim(dir: &Path, name: &str, edit: impl Fn(&mut BubblesMeta)) -> (PathBuf, PathBuf) {
    let frames = [frame(0), frame(1)];
    let mut m = meta(&frames);
    edit(&mut m);
    let (pq, mc) = (
        dir.join(format!("{name}.parquet")),
        dir.join(format!("{name}.mcap")),
    );
    let mut w = ParquetFrameWriter::create(&pq).unwrap();
    let mut w2 = McapFrameWriter::create(&mc).unwrap();
    for f in &frames {
        w.write_frame(f).unwrap();
        w2.write_frame(f, &[]).unwrap();
    }
    w.finish(&m, &pq).unwrap();
    w2.finish(&m, &mc).unwrap();
    (pq, mc)
}

fn geom(sim: &Path, view: &Path, out: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foam-geom"))
        .args([
            "--sim",
            sim.to_str().unwrap(),
            "--view",
            view.to_str().unwrap(),
        ])
        .args(["--frame", "1", "--out", out.to_str().unwrap(), "--quiet"])
        .output()
        .expect("foam-geom runs")
}

#[test]
fn every_broken_view_is_refused_naming_file_line_key_and_expectation() {
    let dir = tempfile::tempdir().unwrap();
    let (sim, _) = write_sim(dir.path(), "bubbles", |_| {});
    let out = dir.path().join("g.parquet");
    let mut failures = vec![];
    let files = expect::files("view");
    for view in &files {
        let o = geom(&sim, view, &out);
        failures.extend(expect::check(view, &o));
        if out.exists() {
            failures.push(format!("{}: an output was written", view.display()));
            std::fs::remove_file(&out).unwrap();
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} corpus views:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
    // The corpus runs against a simulation that does read.
    let o = geom(&sim, &root().join("tests/scenes/small-view.toml"), &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Runs foam-geom on `sim` and returns what is wrong, if anything: the exit code must be
/// `code` (1 or 3: for a damaged file either, since a damaged version digit is another
/// version, which must then name both versions), stderr must name `named`, no panic, no
/// output.
fn refused(sim: &Path, named: &Path, code: &[i32], what: &str, out: &Path) -> Option<String> {
    let view = root().join("tests/scenes/small-view.toml");
    let o = geom(sim, &view, out);
    let err = String::from_utf8_lossy(&o.stderr);
    let c = o.status.code().unwrap_or(-1);
    let mut wrong = vec![];
    if !code.contains(&c) {
        wrong.push(format!("exit {c}, expected {code:?}"));
    }
    if c == 3 && !(err.contains("foam.bubbles/1") && err.contains("unsupported")) {
        wrong.push("exit 3 without naming the versions".into());
    }
    if !err.contains(&named.display().to_string()) {
        wrong.push("the error does not name the file".into());
    }
    if err.contains("panicked") {
        wrong.push("panicked".into());
    }
    if out.exists() {
        wrong.push("an output was written".into());
        std::fs::remove_file(out).unwrap();
    }
    (!wrong.is_empty()).then(|| format!("{what}: {}\n  stderr: {err}", wrong.join("; ")))
}

#[test]
fn damaged_foreign_future_and_lying_simulation_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("g.parquet");
    let (pq, mc) = write_sim(d, "bubbles", |_| {});
    let mut failures = vec![];
    macro_rules! check {
        ($sim:expr, $code:expr, $what:expr) => {
            failures.extend(refused($sim, $sim, $code, $what, &out))
        };
    }
    for (good, ext) in [(&pq, "parquet"), (&mc, "mcap")] {
        let bytes = std::fs::read(good).unwrap();
        let p = d.join(format!("damaged.{ext}"));
        // Truncated at 40 points spread over the file, the last byte included.
        for i in 0..40 {
            let cut = (bytes.len() - 1) * i / 39;
            std::fs::write(&p, &bytes[..cut]).unwrap();
            check!(&p, &[1], &format!("{ext} truncated at {cut}"));
        }
        // 40 single-bit flips spread over the file: refused, or (in bytes the reader does
        // not use) read fine; never a panic. Outputs of flips that read are removed.
        let mut rng = foam_core::Rng::seed_from_u64(11);
        for i in 0..40 {
            let at = (bytes.len() - 1) * i / 39;
            let mut b = bytes.clone();
            b[at] ^= 1 << rng.below(8);
            std::fs::write(&p, &b).unwrap();
            let o = geom(&p, &root().join("tests/scenes/small-view.toml"), &out);
            let err = String::from_utf8_lossy(&o.stderr);
            let ok = match o.status.code() {
                Some(0) => true,
                Some(1) => err.contains(&p.display().to_string()) && !out.exists(),
                Some(3) => err.contains("foam.bubbles/1") && !out.exists(),
                _ => false,
            };
            if !ok || err.contains("panicked") {
                failures.push(format!("{ext} flip at {at}: {:?} {err}", o.status.code()));
            }
            let _ = std::fs::remove_file(&out);
        }
        // Empty (zero-length) and a PNG under the simulation's name.
        std::fs::write(&p, b"").unwrap();
        check!(&p, &[1], &format!("{ext}: empty"));
        std::fs::write(
            &p,
            b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x01\0\0\0\x01\x08\x02",
        )
        .unwrap();
        check!(&p, &[1], &format!("{ext}: a PNG"));
    }
    // A folder with no simulation in it, and a folder given as the view.
    let empty = d.join("nothing-here");
    std::fs::create_dir(&empty).unwrap();
    check!(&empty, &[1], "a folder without bubbles files");
    let o = geom(&pq, d, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    if o.status.code() != Some(1) || !err.contains("is a directory") || out.exists() {
        failures.push(format!("a folder as the view: {err}"));
    }
    // A Parquet file that is another stage's (foam.geometry/1), and one whose `foam` key is
    // renamed (no `foam` entry at all).
    let geometry = d.join("0001.parquet");
    let o = geom(&pq, &root().join("tests/scenes/small-view.toml"), &geometry);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    check!(&geometry, &[1], "a foam.geometry/1 file as the simulation");
    let mut b = std::fs::read(&pq).unwrap();
    let key = b
        .windows(5)
        .rposition(|w| w == b"\x04foam")
        .expect("the foam key");
    b[key + 2] = b'x';
    let nokey = d.join("nokey.parquet");
    std::fs::write(&nokey, &b).unwrap();
    check!(&nokey, &[1], "Parquet without the foam entry");
    // A future version: exit 3, naming both versions.
    let (fpq, fmc) = write_sim(d, "future", |m| m.schema = "foam.bubbles/2".into());
    for f in [&fpq, &fmc] {
        check!(f, &[3], "foam.bubbles/2");
        let o = geom(f, &root().join("tests/scenes/small-view.toml"), &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("\"foam.bubbles/2\"") && err.contains("\"foam.bubbles/1\""),
            "{err}"
        );
    }
    // A header claiming 10^12 rows in a frame: refused at once, nothing allocated.
    let (hpq, hmc) = write_sim(d, "huge", |m| m.frames[1].rows = 1_000_000_000_000);
    for f in [&hpq, &hmc] {
        let t = Instant::now();
        check!(f, &[1], "a frame index claiming 10^12 rows");
        assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
    }
    // Inputs that make the Parquet decoder panic (kept by the fuzzer): the panic is caught
    // and not printed; the error names the file.
    let mut caught = 0;
    for e in std::fs::read_dir(root().join("tests/corpus/fuzz/bubbles-parquet")).unwrap() {
        let f = e.unwrap().path();
        if f.file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("caught-")
        {
            let p = d.join("caught.parquet");
            std::fs::copy(&f, &p).unwrap();
            // Every frame of it (frames before the damaged one are written, and correct).
            let frames = d.join("caught-frames");
            let o = Command::new(env!("CARGO_BIN_EXE_foam-geom"))
                .args(["--sim", p.to_str().unwrap()])
                .args([
                    "--view",
                    root()
                        .join("tests/scenes/small-view.toml")
                        .to_str()
                        .unwrap(),
                ])
                .args([
                    "--frames",
                    "0..2",
                    "--out",
                    frames.to_str().unwrap(),
                    "--quiet",
                ])
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            if o.status.code() != Some(1)
                || !err.contains(&p.display().to_string())
                || err.contains("panicked")
            {
                failures.push(format!("{}: {:?} {err}", f.display(), o.status.code()));
            }
            caught += 1;
        }
    }
    assert!(caught >= 2, "{caught} caught-panic inputs");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
