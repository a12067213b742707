//! foam-sim killed, interrupted and resumed: nothing final-named is ever wrong, finished
//! work is kept, and a resumed run gives the same bytes as an uninterrupted one.

mod common;

use common::*;
use foam_testkit::names;
use std::process::Command;

#[test]
fn sigkill_leaves_no_final_file_and_resume_gives_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let want = reference(dir.path());
    let out = dir.path().join("killed");
    killed_at(&out, 30);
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
