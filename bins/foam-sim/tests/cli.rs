//! foam-sim as a user runs it: the real binary, real files, exit codes and messages.

use foam_testkit::{arg, fixture, Bin, Workdir};

fn foam_sim() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-sim"))
}

fn small_scene() -> String {
    fixture::scene("small.toml").display().to_string()
}

/// Runs `scene` into `dir/a` on 1 thread and `dir/b` on 2 (quiet, which prints nothing),
/// checks that both outputs have the same bytes, and returns `dir/a`.
fn same_bytes_on_1_and_2_threads(scene: &str, dir: &Workdir) -> std::path::PathBuf {
    let (a, b) = (dir.join("a"), dir.join("b"));
    for (out, threads) in [(&a, "1"), (&b, "2")] {
        let o = foam_sim().run([
            "--scene",
            scene,
            "--out",
            arg(out),
            "--threads",
            threads,
            "--quiet",
        ]);
        o.assert_ok();
        assert!(o.stderr.is_empty(), "--quiet prints nothing: {}", o.stderr);
    }
    for name in ["bubbles.parquet", "bubbles.mcap"] {
        let (x, y) = (
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
        );
        assert!(x == y, "{name} differs between 1 and 2 threads");
    }
    a
}

#[test]
fn output_bytes_do_not_depend_on_the_thread_count() {
    let dir = Workdir::new();
    let a = same_bytes_on_1_and_2_threads(&small_scene(), &dir);
    for name in ["bubbles.parquet", "bubbles.mcap"] {
        assert!(std::fs::read(a.join(name)).unwrap().len() > 10_000);
    }
    // Nothing but the two outputs (no temp files left behind).
    assert_eq!(foam_testkit::names(&a), ["bubbles.mcap", "bubbles.parquet"]);
    // A scene without a film model: no film columns, version 1.0.
    for name in ["bubbles.parquet", "bubbles.mcap"] {
        let r = foam_formats::bubbles::BubblesReader::open(&a.join(name)).unwrap();
        assert_eq!(r.meta().schema, "foam.bubbles/1", "{name}");
        assert_eq!(r.read_frame(11).unwrap().films, None, "{name}");
    }
}

#[test]
fn a_draining_foams_bytes_do_not_depend_on_the_thread_count() {
    let dir = Workdir::new();
    let films = std::fs::read_to_string(fixture::scene("small-films.toml")).unwrap();
    let text: String = films
        .lines()
        .filter(|l| !l.starts_with("capillary_pressure_pa"))
        .map(|l| format!("{l}\n"))
        .collect();
    let scene = dir.join("drainage.toml");
    std::fs::write(
        &scene,
        text + "[liquid]\nlength_unit_m = 0.01\n[drainage]\nmodel = \"node\"\nbottom = \"wall\"\n",
    )
    .unwrap();
    let a = same_bytes_on_1_and_2_threads(arg(&scene), &dir);
    for name in ["bubbles.parquet", "bubbles.mcap"] {
        let r = foam_formats::bubbles::BubblesReader::open(&a.join(name)).unwrap();
        assert_eq!(r.meta().schema, "foam.bubbles/1.2", "{name}");
        assert!(
            r.read_frame(11).unwrap().liquid_fraction.is_some(),
            "{name}"
        );
    }
}

#[test]
fn format_selects_the_encodings_and_a_summary_line_closes_the_run() {
    let dir = Workdir::new();
    let o = foam_sim().run([
        "--scene",
        &small_scene(),
        "--out",
        arg(dir.path()),
        "--format",
        "parquet",
    ]);
    o.assert_ok();
    assert!(dir.join("bubbles.parquet").is_file());
    assert!(!dir.join("bubbles.mcap").exists());
    let last = o.last_line();
    assert!(
        last.starts_with("foam-sim: 12 frames,") && last.contains("bubble-steps/s"),
        "{}",
        o.stderr
    );
}

#[test]
fn a_run_that_goes_wrong_keeps_its_frames_in_a_partial_file() {
    let dir = Workdir::new();
    let scene = fixture::scene("runaway.toml");
    let o = foam_sim().run(["--scene", arg(&scene), "--out", arg(dir.path()), "--quiet"]);
    o.assert_refused(
        1,
        &["at frame 1 (t = 0.000000 s)", "k_air", "1 frames kept in"],
    );
    assert!(!dir.join("bubbles.parquet").exists() && !dir.join("bubbles.mcap").exists());
    assert!(dir.join("bubbles.partial.parquet").is_file());
    assert!(dir.join("bubbles.partial.mcap").is_file());
}

#[test]
fn bad_scene_files_get_errors_that_name_file_key_and_line() {
    let dir = Workdir::new();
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
    let out = dir.join("out");
    for (name, text, code, needle) in cases {
        let p = dir.write(&format!("{name}.toml"), text);
        let o = foam_sim().run(["--scene", arg(&p), "--out", arg(&out)]);
        let wrong = o.refusal_faults(&[*code], &[&format!("{}{needle}", p.display())]);
        assert!(wrong.is_empty(), "{name}: {wrong:?}: {}", o.stderr);
    }
    assert!(!out.exists(), "nothing written for a bad scene");
}

#[test]
fn usage_errors_exit_2_and_help_explains() {
    foam_sim().run(["--out", "x"]).assert_exit(2);
    for (flag, value, says) in [
        ("--checkpoint-s", "-1", ">= 0"),
        ("--checkpoint-s", "nan", ">= 0"),
        ("--threads", "0", ">= 1"),
    ] {
        foam_sim()
            .run([
                "--scene",
                "s.toml",
                "--out",
                "x",
                &format!("{flag}={value}"),
            ])
            .assert_refused(2, &[flag, says]);
    }
    let help = foam_sim().run(["--help"]).stdout;
    assert!(
        help.contains("--scene") && help.contains("bubbles.partial") && help.contains("Exit codes"),
        "{help}"
    );
    foam_sim()
        .run(["--scene", "/no/such/scene.toml", "--out", "x"])
        .assert_refused(1, &["/no/such/scene.toml"]);
}
