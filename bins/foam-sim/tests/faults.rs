//! foam-sim killed, interrupted and resumed: nothing final-named is ever wrong, finished
//! work is kept, and a resumed run gives the same bytes as an uninterrupted one.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn long_scene() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/scenes/long.toml")
        .display()
        .to_string()
}

fn start(out: &Path, extra: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_foam-sim"))
        .args([
            "--scene",
            &long_scene(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ])
        .args(extra)
        .stderr(Stdio::piped())
        .spawn()
        .expect("foam-sim starts")
}

/// Waits until the run has saved a checkpoint with at least `frames` frames.
fn wait_for_checkpoint(out: &Path, frames: u64, child: &mut Child) {
    let state = out.join(".resume/state.json");
    let t0 = Instant::now();
    loop {
        if let Ok(b) = std::fs::read(&state) {
            let v: serde_json::Value = serde_json::from_slice(&b).unwrap();
            if v["frames_done"].as_u64().unwrap() >= frames {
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

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill {sig}");
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

fn reference(dir: &Path) -> PathBuf {
    let out = dir.join("reference");
    let o = start(&out, &[]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn assert_same_outputs(a: &Path, b: &Path) {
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

#[test]
fn sigkill_leaves_no_final_file_and_resume_gives_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path());
    let out = dir.path().join("killed");
    let mut child = start(&out, &["--checkpoint-s", "0"]);
    wait_for_checkpoint(&out, 30, &mut child);
    signal(&child, "-KILL");
    child.wait().unwrap();
    let left = names(&out);
    assert!(
        !left
            .iter()
            .any(|n| n == "bubbles.parquet" || n == "bubbles.mcap"),
        "final-named output after SIGKILL: {left:?}"
    );
    let o = start(&out, &["--resume"]).wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_outputs(&want, &out);
}

#[test]
fn sigint_and_sigterm_stop_cleanly_keeping_the_frames_done() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path());
    for sig in ["-INT", "-TERM"] {
        let out = dir.path().join(&sig[1..]);
        let mut child = start(&out, &["--checkpoint-s", "0"]);
        wait_for_checkpoint(&out, 10, &mut child);
        signal(&child, sig);
        let o = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(130), "{sig}: {err}");
        assert!(
            err.contains("interrupted") && err.contains("--resume"),
            "{sig}: {err}"
        );
        let left = names(&out);
        assert_eq!(
            left,
            [".resume", "bubbles.partial.mcap", "bubbles.partial.parquet"],
            "{sig}: no temp files, no final names"
        );
        let o = start(&out, &["--resume"]).wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::remove_file(out.join("bubbles.partial.parquet")).unwrap();
        std::fs::remove_file(out.join("bubbles.partial.mcap")).unwrap();
        assert_same_outputs(&want, &out);
    }
}

#[test]
fn resume_needs_a_checkpoint_of_the_same_scene() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("none");
    let o = start(&out, &["--resume"]).wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nothing to resume"));
    // A checkpoint of another scene is refused.
    let mut child = start(&out, &["--checkpoint-s", "0"]);
    wait_for_checkpoint(&out, 2, &mut child);
    signal(&child, "-KILL");
    child.wait().unwrap();
    let other = dir.path().join("other.toml");
    std::fs::write(
        &other,
        std::fs::read_to_string(long_scene())
            .unwrap()
            .replace("seed = 4", "seed = 5"),
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_foam-sim"))
        .args([
            "--scene",
            other.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--resume",
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("another scene"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

#[test]
fn a_write_error_is_reported_and_leaves_no_final_file() {
    // A file-size limit makes writes fail with EFBIG, like a full disk.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("full");
    let cmd = format!(
        "ulimit -f 64; trap '' XFSZ; exec {} --scene {} --out {} --quiet",
        env!("CARGO_BIN_EXE_foam-sim"),
        long_scene(),
        out.display()
    );
    let o = Command::new("bash").args(["-c", &cmd]).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("File too large") && err.contains(&out.display().to_string()),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let left = names(&out);
    assert!(!left.iter().any(|n| n.starts_with("bubbles")), "{left:?}");
    // An output folder that cannot be made.
    let o = Command::new(env!("CARGO_BIN_EXE_foam-sim"))
        .args(["--scene", &long_scene(), "--out", "/proc/foam-out"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/proc/foam-out"));
}
