//! foam-geom on what a person or a damaged disk may hand it: every broken `view.toml` of
//! `tests/corpus/inputs/view/`, and damaged, foreign, future and lying simulation files
//! (Parquet and MCAP). Each is refused with the documented exit code and a message naming
//! the file; nothing panics and no output file appears. foam-geom runs on two threads with
//! an address-space limit ([`SMALL_RUN_ADDRESS_SPACE`]): a file is refused without
//! reserving what it claims, on any machine.

use foam_core::{BubbleFrame, Vec3};
use foam_formats::bubbles::BubblesMeta;
use foam_testkit::corpus as expect;
use foam_testkit::run::SMALL_RUN_ADDRESS_SPACE;
use foam_testkit::{arg, files, fixture, root, Bin, Run};
use std::path::{Path, PathBuf};

/// Five bubbles in a row on the floor, each touching it.
fn frame(k: u32) -> BubbleFrame {
    let mut f = fixture::bubble_row(
        k,
        5,
        Vec3::new(-0.1, 0.03, 0.0),
        Vec3::new(0.05, 0.0, 0.0),
        0.03,
    );
    f.neighbours = vec![1; 5];
    f.contacts = vec![1; 5];
    f
}

fn meta(frames: &[BubbleFrame]) -> BubblesMeta {
    let scene = std::fs::read_to_string(fixture::scene("small.toml")).unwrap();
    fixture::bubbles_meta(frames, "small.toml", &scene)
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
    fixture::write_bubbles_parquet(&pq, &frames, &m);
    fixture::write_bubbles_mcap(&mc, &frames, &m);
    (pq, mc)
}

fn foam_geom() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-geom")).address_space(SMALL_RUN_ADDRESS_SPACE)
}

fn geom(sim: &Path, view: &Path, out: &Path) -> Run {
    foam_geom().run([
        "--threads",
        "2",
        "--sim",
        arg(sim),
        "--view",
        arg(view),
        "--frame",
        "1",
        "--out",
        arg(out),
        "--quiet",
    ])
}

#[test]
fn every_broken_view_is_refused_naming_file_line_key_and_expectation() {
    let dir = foam_testkit::Workdir::new();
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
    geom(&sim, &fixture::scene("small-view.toml"), &out).assert_ok();
}

/// Runs foam-geom on `sim` and returns what is wrong, if anything: the exit code must be
/// `code` (1 or 3: for a damaged file either, since a damaged version digit is another
/// version, which must then name both versions), stderr must name `named`, no panic, no
/// output.
fn refused(sim: &Path, named: &Path, code: &[i32], what: &str, out: &Path) -> Option<String> {
    let view = fixture::scene("small-view.toml");
    let o = geom(sim, &view, out);
    let err = &o.stderr;
    let c = o.code().unwrap_or(-1);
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
    let dir = foam_testkit::Workdir::new();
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
        for cut in files::spread(bytes.len(), 40) {
            std::fs::write(&p, &bytes[..cut]).unwrap();
            check!(&p, &[1], &format!("{ext} truncated at {cut}"));
        }
        // 40 single-bit flips spread over the file: refused, or (in bytes the reader does
        // not use) read fine; never a panic. Outputs of flips that read are removed.
        let mut rng = foam_core::Rng::seed_from_u64(11);
        for at in files::spread(bytes.len(), 40) {
            std::fs::write(&p, files::flip_bit(&bytes, at, &mut rng)).unwrap();
            let o = geom(&p, &fixture::scene("small-view.toml"), &out);
            let err = &o.stderr;
            let ok = match o.code() {
                Some(0) => true,
                Some(1) => err.contains(&p.display().to_string()) && !out.exists(),
                Some(3) => err.contains("foam.bubbles/1") && !out.exists(),
                _ => false,
            };
            if !ok || err.contains("panicked") {
                failures.push(format!("{ext} flip at {at}: {:?} {err}", o.code()));
            }
            let _ = std::fs::remove_file(&out);
        }
        // Empty (zero-length) and a PNG under the simulation's name.
        std::fs::write(&p, b"").unwrap();
        check!(&p, &[1], &format!("{ext}: empty"));
        std::fs::write(&p, files::PNG_START).unwrap();
        check!(&p, &[1], &format!("{ext}: a PNG"));
    }
    // A folder with no simulation in it, and a folder given as the view.
    let empty = d.join("nothing-here");
    std::fs::create_dir(&empty).unwrap();
    check!(&empty, &[1], "a folder without bubbles files");
    let o = geom(&pq, d, &out);
    let err = &o.stderr;
    if o.code() != Some(1) || !err.contains("is a directory") || out.exists() {
        failures.push(format!("a folder as the view: {err}"));
    }
    // A Parquet file that is another stage's (foam.geometry/1), and one whose `foam` key is
    // renamed (no `foam` entry at all).
    let geometry = d.join("0001.parquet");
    geom(&pq, &fixture::scene("small-view.toml"), &geometry).assert_ok();
    check!(&geometry, &[1], "a foam.geometry/1 file as the simulation");
    let nokey = d.join("nokey.parquet");
    std::fs::write(
        &nokey,
        files::without_foam_entry(&std::fs::read(&pq).unwrap()),
    )
    .unwrap();
    check!(&nokey, &[1], "Parquet without the foam entry");
    // A future version: exit 3, naming both versions.
    let (fpq, fmc) = write_sim(d, "future", |m| m.schema = "foam.bubbles/2".into());
    for f in [&fpq, &fmc] {
        check!(f, &[3], "foam.bubbles/2");
        let o = geom(f, &fixture::scene("small-view.toml"), &out);
        let err = &o.stderr;
        assert!(
            err.contains("\"foam.bubbles/2\"")
                && err.contains(&format!("\"{}\"", foam_formats::bubbles::SCHEMA)),
            "{err}"
        );
    }
    // A header claiming 10^12 rows in a frame: refused, nothing reserved.
    let (hpq, hmc) = write_sim(d, "huge", |m| m.frames[1].rows = 1_000_000_000_000);
    for f in [&hpq, &hmc] {
        check!(f, &[1], "a frame index claiming 10^12 rows");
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
            let o = foam_geom().run([
                "--threads",
                "2",
                "--sim",
                arg(&p),
                "--view",
                arg(&fixture::scene("small-view.toml")),
                "--frames",
                "0..2",
                "--out",
                arg(&frames),
                "--quiet",
            ]);
            let err = &o.stderr;
            if o.code() != Some(1)
                || !err.contains(&p.display().to_string())
                || err.contains("panicked")
            {
                failures.push(format!("{}: {:?} {err}", f.display(), o.code()));
            }
            caught += 1;
        }
    }
    assert!(caught >= 2, "{caught} caught-panic inputs");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
