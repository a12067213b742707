//! `foam-sim --resume` as a make recipe uses it: with nothing to resume it starts from
//! frame 0 and says so; on outputs already complete for these inputs it does nothing;
//! a checkpoint of other inputs is discarded, one of these inputs that cannot be continued
//! is an error. (A killed run resumed to the same bytes: `faults.rs`.)

mod common;

use common::*;
use foam_testkit::fixture::{scene, small_scene};
use foam_testkit::{arg, names, Run, Workdir};
use std::os::unix::fs::MetadataExt;
use std::path::Path;

fn run(scene: &str, out: &Path, extra: &[&str]) -> Run {
    foam_sim().run(["--scene", scene, "--out", arg(out)].iter().chain(extra))
}

/// Bytes, modification time and inode of every file in a folder (an atomic rewrite
/// would give a new inode even within the clock's resolution).
fn files(dir: &Path) -> Vec<(String, Vec<u8>, i64, i64, u64)> {
    names(dir)
        .into_iter()
        .map(|n| {
            let p = dir.join(&n);
            let m = std::fs::metadata(&p).unwrap();
            (
                n,
                std::fs::read(&p).unwrap(),
                m.mtime(),
                m.mtime_nsec(),
                m.ino(),
            )
        })
        .collect()
}

#[test]
fn with_no_checkpoint_resume_starts_from_frame_0_and_says_so_even_when_quiet() {
    let dir = Workdir::new();
    let small = scene("small.toml").display().to_string();
    let want = reference_of(&small, dir.path(), "plain");
    let out = dir.join("new/sim");
    let o = run(&small, &out, &["--resume", "--quiet"]);
    o.assert_ok();
    assert_eq!(
        o.stderr,
        format!(
            "foam-sim: --resume: no checkpoint in {}; starting from frame 0\n",
            out.join(".resume").display()
        )
    );
    assert_same_outputs(&want, &out);
}

#[test]
fn resume_of_a_complete_run_of_the_same_inputs_leaves_every_file_untouched() {
    let dir = Workdir::new();
    let small = scene("small.toml").display().to_string();
    let out = reference_of(&small, dir.path(), "done");
    let before = files(&out);
    for extra in [&["--resume"][..], &["--resume", "--format", "parquet"]] {
        let o = run(&small, &out, extra);
        o.assert_ok();
        assert!(
            o.stderr.contains("nothing to do") && o.stderr.contains("already complete"),
            "{extra:?}: {}",
            o.stderr
        );
        assert!(files(&out) == before, "{extra:?}: a file changed");
    }
    let o = run(&small, &out, &["--resume", "--quiet"]);
    o.assert_ok();
    assert!(o.stderr.is_empty(), "{}", o.stderr);
    assert!(files(&out) == before);
    // Outputs of other inputs are not done: the run is made again, from frame 0.
    let other = small_scene(dir.path(), 5).display().to_string();
    let o = run(&other, &out, &["--resume", "--quiet"]);
    o.assert_ok();
    assert!(o.stderr.contains("no checkpoint"), "{}", o.stderr);
    assert_same_outputs(&reference_of(&other, dir.path(), "other"), &out);
    // Nor are outputs of a format not asked for before.
    let parquet_only = dir.join("parquet-only");
    run(&other, &parquet_only, &["--format", "parquet", "--quiet"]).assert_ok();
    run(&other, &parquet_only, &["--resume", "--quiet"]).assert_ok();
    assert_same_outputs(&dir.join("other"), &parquet_only);
}

#[test]
fn a_checkpoint_of_other_inputs_is_discarded_one_of_these_that_cannot_be_read_refused() {
    let dir = Workdir::new();
    let killed = dir.join("killed");
    killed_at(&killed, 2);
    let state = killed.join(".resume/state.json");
    let saved = std::fs::read(&state).unwrap();
    let resume = || run(&long_scene(), &killed, &["--resume"]);

    // Of this run but in another format (an older foam-sim's): an error, nothing lost.
    let mut v: serde_json::Value = serde_json::from_slice(&saved).unwrap();
    v["format"] = "foam-sim-checkpoint/1".into();
    std::fs::write(&state, serde_json::to_vec(&v).unwrap()).unwrap();
    resume().assert_refused(
        1,
        &[
            &state.display().to_string(),
            "\"foam-sim-checkpoint/1\"",
            "\"foam-sim-checkpoint/2\"",
            "start over",
        ],
    );
    // Damaged: an error too.
    std::fs::write(&state, &saved[..saved.len() / 2]).unwrap();
    resume().assert_refused(1, &["not a readable foam-sim checkpoint"]);
    // A state that parses but does not fit the scene: an error naming what was expected.
    v["format"] = "foam-sim-checkpoint/2".into();
    v["state"]["schedule"]["emit"] = serde_json::json!([null]);
    std::fs::write(&state, serde_json::to_vec(&v).unwrap()).unwrap();
    resume().assert_refused(
        1,
        &[
            "cannot continue the checkpoint",
            "expected the schedules of the scene's 2 sources, found 2 placement and 1 emission times",
        ],
    );
    assert!(state.is_file(), "a refused checkpoint is kept");

    // Other inputs: the checkpoint is of no use; it goes, and the run starts over.
    std::fs::write(&state, &saved).unwrap();
    let other = small_scene(dir.path(), 6).display().to_string();
    let o = run(&other, &killed, &["--resume", "--quiet"]);
    o.assert_ok();
    assert!(
        o.stderr.contains("is of other inputs")
            && o.stderr.contains("discarding it; starting from frame 0"),
        "{}",
        o.stderr
    );
    assert_same_outputs(&reference_of(&other, dir.path(), "other"), &killed);
}
