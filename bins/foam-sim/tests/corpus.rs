//! Every broken `scene.toml` of `tests/corpus/inputs/scene/` through the real foam-sim:
//! the exit code, `file:line: `key`: message` as its header says, no panic, and nothing
//! written.

#[path = "../../../tests/corpus/expect.rs"]
mod expect;

use std::process::Command;

#[test]
fn every_broken_scene_is_refused_naming_file_line_key_and_expectation() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut failures = vec![];
    let files = expect::files("scene");
    for scene in &files {
        let o = Command::new(env!("CARGO_BIN_EXE_foam-sim"))
            .args([
                "--scene",
                scene.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .arg("--quiet")
            .output()
            .expect("foam-sim runs");
        failures.extend(expect::check(scene, &o));
        if out.exists() {
            failures.push(format!(
                "{}: the output folder was created",
                scene.display()
            ));
            std::fs::remove_dir_all(&out).unwrap();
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

fn seed_table(path: &std::path::Path) {
    use foam_core::{BubbleFrame, Vec3};
    use foam_formats::bubbles::{BubblesMeta, FrameInfo, ParquetFrameWriter, SCHEMA};
    let n = 4;
    let f = BubbleFrame {
        frame: 0,
        time_s: 0.0,
        id: (0..n as u64).collect(),
        pos: (0..n)
            .map(|i| Vec3::new(0.07 * i as f64, 0.5, 0.0))
            .collect(),
        radius: vec![0.03; n],
        vel: vec![Vec3::zeros(); n],
        neighbours: vec![0; n],
        contacts: vec![0; n],
    };
    let meta = BubblesMeta {
        schema: SCHEMA.into(),
        producer: "corpus test".into(),
        input_hash: String::new(),
        substeps: 0,
        complete: true,
        error: None,
        scene_file: String::new(),
        scene: String::new(),
        frames: vec![FrameInfo {
            frame: 0,
            time_s: 0.0,
            rows: n as u64,
        }],
        stats: serde_json::Value::Null,
    };
    let mut w = ParquetFrameWriter::create(path).unwrap();
    w.write_frame(&f).unwrap();
    w.finish(&meta, path).unwrap();
}

/// foam-sim's `file` source on damaged, foreign and absurd tables: exit 1, the message
/// names the table (and the source), no panic, no output folder. A flip the reader cannot
/// notice (Parquet pages carry no checksum) may simulate; nothing else may.
#[test]
fn a_file_source_that_is_damaged_or_foreign_is_refused_naming_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = d.join("scene.toml");
    std::fs::write(&scene, FILE_SCENE).unwrap();
    let seed = d.join("seed.parquet");
    seed_table(&seed);
    let good = std::fs::read(&seed).unwrap();
    let out = d.join("out");
    let run = || {
        Command::new(env!("CARGO_BIN_EXE_foam-sim"))
            .args([
                "--scene",
                scene.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .args(["--quiet", "--threads", "1"])
            .output()
            .expect("foam-sim runs")
    };
    let o = run();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::remove_dir_all(&out).unwrap();
    let mut failures = vec![];
    let mut refused = |what: &str, may_read: bool| {
        let o = run();
        let err = String::from_utf8_lossy(&o.stderr);
        let ok = match o.status.code() {
            Some(0) => may_read,
            Some(1) => {
                err.contains(&seed.display().to_string())
                    && err.contains("source \"start\"")
                    && !out.exists()
            }
            _ => false,
        };
        if !ok || err.contains("panicked") {
            failures.push(format!("{what}: exit {:?}: {err}", o.status.code()));
        }
        let _ = std::fs::remove_dir_all(&out);
    };
    for i in 0..30 {
        let cut = (good.len() - 1) * i / 29;
        std::fs::write(&seed, &good[..cut]).unwrap();
        refused(&format!("truncated at {cut}"), false);
    }
    let mut rng = foam_core::Rng::seed_from_u64(17);
    for i in 0..30 {
        let at = (good.len() - 1) * i / 29;
        let mut b = good.clone();
        b[at] ^= 1 << rng.below(8);
        std::fs::write(&seed, &b).unwrap();
        refused(&format!("bit flip at {at}"), true);
    }
    std::fs::write(&seed, b"").unwrap();
    refused("empty", false);
    std::fs::write(
        &seed,
        b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x01\0\0\0\x01\x08\x02",
    )
    .unwrap();
    refused("a PNG", false);
    std::fs::write(&seed, FILE_SCENE).unwrap();
    refused("a TOML file", false);
    // A footer claiming 10^12 rows (crafted by foam-formats' damaged-file test).
    let crafted = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/corpus/fuzz/seed-table/crafted-trillion-rows");
    std::fs::copy(&crafted, &seed).unwrap();
    let t = std::time::Instant::now();
    refused("a footer claiming 10^12 rows", false);
    assert!(t.elapsed() < std::time::Duration::from_secs(5));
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
    // 96000000000 bytes failed", SIGABRT, temp files left behind). It now simulates (this
    // test kills it after 1.5 s).
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(
        &scene,
        "format = \"foam.scene/1\"\n[time]\nframes = 4000000000\n[[source]]\ncount = 2\nregion = { kind = \"sphere\", center = [0, 0, 0], radius = 0.2 }\nradius = { kind = \"fixed\", value = 0.03 }\n",
    )
    .unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_foam-sim"))
        .args(["--scene", scene.to_str().unwrap()])
        .args(["--out", dir.path().join("out").to_str().unwrap(), "--quiet"])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    let early = child.try_wait().unwrap();
    let _ = child.kill();
    let _ = child.wait();
    assert!(early.is_none(), "foam-sim ended at once: {early:?}");
}
