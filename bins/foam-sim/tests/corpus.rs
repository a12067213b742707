//! Every broken `scene.toml` of `tests/corpus/inputs/scene/` through the real foam-sim:
//! the exit code, `file:line: `key`: message` as its header says, no panic, and nothing
//! written.

mod common;

use common::foam_sim;
use foam_testkit::corpus as expect;
use foam_testkit::run::SMALL_RUN_ADDRESS_SPACE;
use foam_testkit::{arg, files, fixture};

#[test]
fn every_broken_scene_is_refused_naming_file_line_key_and_expectation() {
    let dir = foam_testkit::Workdir::new();
    let out = dir.path().join("out");
    let mut failures = vec![];
    let files = expect::files("scene");
    for scene in &files {
        let o = foam_sim().run(["--scene", arg(scene), "--out", arg(&out), "--quiet"]);
        failures.extend(expect::check(scene, &o));
        if foam_testkit::take_output(&out) {
            failures.push(format!(
                "{}: the output folder was created",
                scene.display()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} corpus scenes:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

/// A scene whose one source is the table `seed.parquet` beside it.
const FILE_SCENE: &str = "format = \"foam.scene/1\"\n[time]\nframes = 1\n[[source]]\nname = \"start\"\nfile = \"seed.parquet\"\n";

/// Four bubbles in a row at rest, as frame 0 of a Parquet table.
fn seed_table(path: &std::path::Path) {
    use foam_core::Vec3;
    let f = [fixture::bubble_row(
        0,
        4,
        Vec3::new(0.0, 0.5, 0.0),
        Vec3::new(0.07, 0.0, 0.0),
        0.03,
    )];
    fixture::write_bubbles_parquet(path, &f, &fixture::bubbles_meta(&f, "", ""));
}

/// foam-sim's `file` source on damaged, foreign and absurd tables: exit 1, the message
/// names the table (and the source), no panic, no output folder. A flip the reader cannot
/// notice (Parquet pages carry no checksum) may simulate; nothing else may. Each run has
/// [`SMALL_RUN_ADDRESS_SPACE`]: a table is refused without reserving what it claims.
#[test]
fn a_file_source_that_is_damaged_or_foreign_is_refused_naming_the_table() {
    let dir = foam_testkit::Workdir::new();
    let d = dir.path();
    let scene = d.join("scene.toml");
    std::fs::write(&scene, FILE_SCENE).unwrap();
    let seed = d.join("seed.parquet");
    seed_table(&seed);
    let good = std::fs::read(&seed).unwrap();
    let out = d.join("out");
    let run = || {
        foam_sim().address_space(SMALL_RUN_ADDRESS_SPACE).run([
            "--scene",
            arg(&scene),
            "--out",
            arg(&out),
            "--quiet",
            "--threads",
            "1",
        ])
    };
    run().assert_ok();
    std::fs::remove_dir_all(&out).unwrap();
    let mut failures = vec![];
    let mut refused = |what: &str, may_read: bool| {
        let o = run();
        let err = &o.stderr;
        let ok = match o.code() {
            Some(0) => may_read,
            Some(1) => {
                err.contains(&seed.display().to_string())
                    && err.contains("source \"start\"")
                    && !out.exists()
            }
            _ => false,
        };
        if !ok || err.contains("panicked") {
            failures.push(format!("{what}: exit {:?}: {err}", o.code()));
        }
        let _ = std::fs::remove_dir_all(&out);
    };
    for cut in files::spread(good.len(), 30) {
        std::fs::write(&seed, &good[..cut]).unwrap();
        refused(&format!("truncated at {cut}"), false);
    }
    let mut rng = foam_core::Rng::seed_from_u64(17);
    for at in files::spread(good.len(), 30) {
        std::fs::write(&seed, files::flip_bit(&good, at, &mut rng)).unwrap();
        refused(&format!("bit flip at {at}"), true);
    }
    std::fs::write(&seed, b"").unwrap();
    refused("empty", false);
    std::fs::write(&seed, files::PNG_START).unwrap();
    refused("a PNG", false);
    std::fs::write(&seed, FILE_SCENE).unwrap();
    refused("a TOML file", false);
    // A footer claiming 10^12 rows (crafted by foam-formats' damaged-file test).
    let crafted = foam_testkit::root().join("tests/corpus/fuzz/seed-table/crafted-trillion-rows");
    std::fs::copy(&crafted, &seed).unwrap();
    refused("a footer claiming 10^12 rows", false);
    // Tables that make the Parquet decoder panic (kept by the fuzzer): the panic is caught
    // and not printed; the error names the table.
    let fuzz = crafted.parent().unwrap().to_path_buf();
    let mut caught = 0;
    for e in std::fs::read_dir(&fuzz).unwrap() {
        let f = e.unwrap().path();
        if f.file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("caught-")
        {
            std::fs::copy(&f, &seed).unwrap();
            // One may simulate: its damage is in a column a source does not read.
            refused(&format!("{}", f.display()), true);
            caught += 1;
        }
    }
    assert!(caught >= 2, "{caught} caught-panic inputs");
    std::fs::remove_file(&seed).unwrap();
    std::fs::create_dir(&seed).unwrap();
    refused("a directory", false);
    std::fs::remove_dir(&seed).unwrap();
    refused("a missing file", false);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn regression_a_scene_of_four_billion_frames_does_not_abort_foam_sim() {
    // Found while writing the corpus: `time.frames = 4000000000` is a valid scene, and
    // foam-sim reserved its frame index for all frames up front ("memory allocation of
    // 96000000000 bytes failed", SIGABRT, temp files left behind). A machine that grants
    // the reservation (untouched, it costs nothing) would not see it, so foam-sim runs
    // under an address-space limit that refuses it anywhere, and must get through two
    // frames (a checkpoint after each) before the test stops it.
    let dir = foam_testkit::Workdir::new();
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        "format = \"foam.scene/1\"\n[time]\nframes = 4000000000\n[[source]]\ncount = 2\nregion = { kind = \"sphere\", center = [0, 0, 0], radius = 0.2 }\nradius = { kind = \"fixed\", value = 0.03 }\n",
    )
    .unwrap();
    let out = dir.path().join("out");
    let mut child = foam_sim()
        .address_space(SMALL_RUN_ADDRESS_SPACE)
        .command()
        .args(["--scene", arg(&scene), "--out", arg(&out), "--quiet"])
        .args(["--threads", "2", "--checkpoint-s", "0"])
        .spawn()
        .unwrap();
    common::wait_for_checkpoint(&out, 2, &mut child);
    let _ = child.kill();
    let _ = child.wait();
}
