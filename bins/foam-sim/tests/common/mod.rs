//! What the end-to-end tests of stopping and resuming foam-sim share (on top of
//! foam-testkit): the real binary on the long scene, stopped at a checkpoint.

#![allow(dead_code)] // each test file uses its own part

use foam_testkit::{arg, fixture, names, Bin};
use std::path::{Path, PathBuf};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

pub fn foam_sim() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-sim"))
}

/// The long scene: 200 frames, long enough to be stopped halfway.
pub fn long_scene() -> String {
    fixture::scene("long.toml").display().to_string()
}

/// Starts foam-sim (quiet) on `scene`, writing to `out`, stderr piped.
pub fn start_scene(scene: &str, out: &Path, extra: &[&str]) -> Child {
    foam_sim()
        .command()
        .args(["--scene", scene, "--out", arg(out), "--quiet"])
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .expect("foam-sim starts")
}

/// Starts foam-sim (quiet) on the long scene.
pub fn start(out: &Path, extra: &[&str]) -> Child {
    start_scene(&long_scene(), out, extra)
}

/// Waits until the run has saved a checkpoint with at least `frames` frames.
pub fn wait_for_checkpoint(out: &Path, frames: u64, child: &mut Child) {
    let state = out.join(".resume/state.json");
    let t0 = Instant::now();
    loop {
        if let Ok(b) = std::fs::read(&state) {
            let v: serde_json::Value = serde_json::from_slice(&b).unwrap();
            if v["state"]["next_frame"].as_u64().unwrap() >= frames {
                return;
            }
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before it could be stopped"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

pub fn signal(child: &Child, sig: &str) {
    let ok = std::process::Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig}");
}

/// A run of the long scene killed (SIGKILL) once its checkpoint holds `frames` frames.
pub fn killed_at(out: &Path, frames: u64) {
    killed_at_scene(&long_scene(), out, frames)
}

/// A run of `scene` killed (SIGKILL) once its checkpoint holds `frames` frames.
pub fn killed_at_scene(scene: &str, out: &Path, frames: u64) {
    let mut child = start_scene(scene, out, &["--checkpoint-s", "0"]);
    wait_for_checkpoint(out, frames, &mut child);
    signal(&child, "-KILL");
    child.wait().unwrap();
}

/// The long scene with a film model (`[films] model = "drainage"`) whose films drain fast
/// to a high critical thickness, so that films rupture and bubbles merge from about frame
/// 20 on, before and after a kill at frame 30; written into `dir`.
pub fn long_films_scene(dir: &Path) -> String {
    let text = std::fs::read_to_string(long_scene()).unwrap();
    let p = dir.join("long-films.toml");
    std::fs::write(
        &p,
        format!(
            "{text}\n[films]\nmodel = \"drainage\"\ncritical_thickness_nm = 500.0\n\
             capillary_pressure_pa = 1.0e6\n"
        ),
    )
    .unwrap();
    p.display().to_string()
}

/// The long scene with films and drainage: liquid poured on a wet foam (ε = 0.2) drains
/// through it, the films thin under the borders' suction (10 scene units a millimetre)
/// and burst at the top.
pub fn long_drainage_scene(dir: &Path) -> String {
    let text = std::fs::read_to_string(long_scene()).unwrap();
    let p = dir.join("long-drainage.toml");
    std::fs::write(
        &p,
        format!(
            "{text}\n[films]\nmodel = \"drainage\"\ninitial_thickness_nm = 600\n\
             critical_thickness_nm = 450\n[liquid]\nlength_unit_m = 0.01\n\
             [drainage]\nmodel = \"channel\"\ninitial_liquid_fraction = 0.2\n\
             inflow_m_s = 1e-4\n"
        ),
    )
    .unwrap();
    p.display().to_string()
}

/// An uninterrupted run of `scene` into `dir/name`.
pub fn reference_of(scene: &str, dir: &Path, name: &str) -> PathBuf {
    let out = dir.join(name);
    foam_sim()
        .run(["--scene", scene, "--out", arg(&out), "--quiet"])
        .assert_ok();
    out
}

/// An uninterrupted run of the long scene.
pub fn reference(dir: &Path) -> PathBuf {
    reference_of(&long_scene(), dir, "reference")
}

/// Both outputs of `b` have the bytes of `a`'s, and `b` holds nothing else.
pub fn assert_same_outputs(a: &Path, b: &Path) {
    for name in ["bubbles.parquet", "bubbles.mcap"] {
        let (x, y) = (
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
        );
        assert!(
            x == y,
            "{name}: the resumed run differs from the uninterrupted one"
        );
    }
    assert_eq!(
        names(b),
        ["bubbles.mcap", "bubbles.parquet"],
        "no temp files, no checkpoint left"
    );
}
