//! foam-sim as a user runs it: the real binary, real files, exit codes and messages.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn foam_sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foam-sim"))
        .args(args)
        .output()
        .expect("foam-sim runs")
}

fn small_scene() -> String {
    root().join("tests/scenes/small.toml").display().to_string()
}

#[test]
fn output_bytes_do_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for (out, threads) in [(&a, "1"), (&b, "2")] {
        let o = foam_sim(&[
            "--scene",
            &small_scene(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            threads,
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(o.stderr.is_empty(), "--quiet prints nothing");
    }
    for name in ["bubbles.parquet", "bubbles.mcap"] {
        let (x, y) = (
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
        );
        assert!(x.len() > 10_000);
        assert!(x == y, "{name} differs between 1 and 2 threads");
    }
    // Nothing but the two outputs (no temp files left behind).
    let mut names: Vec<_> = std::fs::read_dir(&a)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["bubbles.mcap", "bubbles.parquet"]);
}

#[test]
fn format_selects_the_encodings_and_a_summary_line_closes_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let o = foam_sim(&[
        "--scene",
        &small_scene(),
        "--out",
        dir.path().to_str().unwrap(),
        "--format",
        "parquet",
    ]);
    assert!(o.status.success());
    assert!(dir.path().join("bubbles.parquet").is_file());
    assert!(!dir.path().join("bubbles.mcap").exists());
    let err = String::from_utf8_lossy(&o.stderr);
    let last = err.lines().last().unwrap_or("");
    assert!(
        last.starts_with("foam-sim: 12 frames,") && last.contains("bubble-steps/s"),
        "{err}"
    );
}

#[test]
fn a_run_that_goes_wrong_keeps_its_frames_in_a_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let scene = root().join("tests/scenes/runaway.toml");
    let out = dir.path().to_str().unwrap();
    let o = foam_sim(&["--scene", scene.to_str().unwrap(), "--out", out, "--quiet"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("at frame 1 (t = 0.000000 s)") && err.contains("k_air"),
        "{err}"
    );
    assert!(err.contains("1 frames kept in"), "{err}");
    assert!(
        !dir.path().join("bubbles.parquet").exists() && !dir.path().join("bubbles.mcap").exists()
    );
    assert!(dir.path().join("bubbles.partial.parquet").is_file());
    assert!(dir.path().join("bubbles.partial.mcap").is_file());
}

#[test]
fn bad_scene_files_get_errors_that_name_file_key_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let cases: &[(&str, &str, i32, &str)] = &[
        ("neg_radius", "format = \"foam.scene/1\"\n[[source]]\ncount = 2\nregion = { kind = \"box\", min = [0,0,0], max = [1,1,1] }\nradius = { kind = \"fixed\", value = -1.0 }\n", 1, ":5: `source[0].radius.value`: expected a number > 0, found -1"),
        ("k_air", "format = \"foam.scene/1\"\n[foam]\nk_air = 0.0\n", 1, ":3: `foam.k_air`: expected k_air > 0"),
        ("fps", "format = \"foam.scene/1\"\n[time]\nfps = 0\n", 1, ":3: `time.fps`: expected a number > 0, found 0"),
        ("unknown", "format = \"foam.scene/1\"\n[time]\nfps = 25\nspeed = 2\n", 1, ":4: `time.speed`: unknown key"),
        ("wrong_type", "format = \"foam.scene/1\"\nseed = \"seven\"\n", 1, ":2: `seed`: expected a non-negative integer, found the string \"seven\""),
        ("nan", "format = \"foam.scene/1\"\n[foam]\ngravity = [0, nan, 0]\n", 1, ":3: `foam.gravity[1]`: expected a finite number, found NaN"),
        ("empty_region", "format = \"foam.scene/1\"\n[[source]]\ncount = 2\nregion = { kind = \"sphere\", center = [0,0,0], radius = 0 }\nradius = { kind = \"fixed\", value = 1.0 }\n", 1, ":4: `source[0].region.radius`: empty region"),
        ("version", "format = \"foam.scene/9\"\n", 3, ":1: `format`: unsupported version \"foam.scene/9\""),
    ];
    for (name, text, code, needle) in cases {
        let p = dir.path().join(format!("{name}.toml"));
        std::fs::write(&p, text).unwrap();
        let o = foam_sim(&[
            "--scene",
            p.to_str().unwrap(),
            "--out",
            dir.path().join("out").to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(*code), "{name}: {err}");
        assert!(
            err.contains(&format!("{}{needle}", p.display())),
            "{name}: {err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
    assert!(
        !dir.path().join("out").exists(),
        "nothing written for a bad scene"
    );
}

#[test]
fn usage_errors_exit_2_and_help_explains() {
    let o = foam_sim(&["--out", "x"]);
    assert_eq!(o.status.code(), Some(2));
    let o = foam_sim(&["--help"]);
    let help = String::from_utf8_lossy(&o.stdout);
    assert!(
        help.contains("--scene") && help.contains("bubbles.partial") && help.contains("Exit codes"),
        "{help}"
    );
    let o = foam_sim(&["--scene", "/no/such/scene.toml", "--out", "x"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/no/such/scene.toml"));
}
