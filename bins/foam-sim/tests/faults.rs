//! foam-sim killed, interrupted and resumed: nothing final-named is ever wrong, finished
//! work is kept, and a resumed run gives the same bytes as an uninterrupted one.

mod common;

use common::*;
use foam_formats::bubbles::BubblesReader;
use foam_testkit::{names, Bin, Run, Workdir};
use std::path::Path;

#[test]
fn sigkill_leaves_no_final_file_and_resume_gives_the_same_bytes() {
    let dir = Workdir::new();
    let want = reference(dir.path());
    let out = dir.join("killed");
    killed_at(&out, 30);
    let left = names(&out);
    assert!(
        !left
            .iter()
            .any(|n| n == "bubbles.parquet" || n == "bubbles.mcap"),
        "final-named output after SIGKILL: {left:?}"
    );
    Run::from(start(&out, &["--resume"]).wait_with_output().unwrap()).assert_ok();
    assert_same_outputs(&want, &out);
}

/// Every frame of a bubbles file, and the rows that a merge made (`parent_a != id`).
fn frames_and_merges(p: &Path) -> (Vec<foam_core::BubbleFrame>, usize) {
    let r = BubblesReader::open(p).unwrap();
    let frames: Vec<_> = r
        .meta()
        .frames
        .iter()
        .map(|i| r.read_frame(i.frame).unwrap())
        .collect();
    let merges = frames
        .iter()
        .map(|f| {
            let c = f.films.as_ref().expect("every frame carries films");
            (0..f.len()).filter(|&k| c.parent_a[k] != f.id[k]).count()
        })
        .sum();
    (frames, merges)
}

#[test]
fn a_run_with_films_killed_and_resumed_gives_the_same_bytes_films_and_lineage_included() {
    let dir = Workdir::new();
    let scene = long_films_scene(dir.path());
    let want = reference_of(&scene, dir.path(), "reference");
    let (frames, merges) = frames_and_merges(&want.join("bubbles.parquet"));
    assert!(merges > 0, "the scene's films rupture and bubbles merge");
    let meta = BubblesReader::open(&want.join("bubbles.mcap"))
        .unwrap()
        .meta()
        .clone();
    assert_eq!(meta.schema, "foam.bubbles/1.1");
    // The run's stats count the merges and bursts: every bubble is accounted for.
    let count = |k: &str| {
        meta.stats[k]
            .as_u64()
            .unwrap_or_else(|| panic!("stats.{k}"))
    };
    let (created, merged, burst) = (count("created"), count("merged"), count("burst"));
    assert!(merged > 0 && burst > 0, "merged {merged} burst {burst}");
    let last = frames.last().unwrap().len() as u64;
    let gone = 2 * merged + burst + count("dissolved") + count("ruptured");
    assert_eq!(created + merged - gone, last, "{:?}", meta.stats);
    let out = dir.join("killed");
    killed_at_scene(&scene, &out, 30);
    // The checkpoint's segments keep the frames' films.
    let resume = out.join(".resume");
    let mut kept = 0;
    for seg in names(&resume).iter().filter(|n| n.ends_with(".parquet")) {
        let (seg_frames, _) = frames_and_merges(&resume.join(seg));
        for f in seg_frames {
            assert_eq!(f, frames[f.frame as usize], "{seg}: frame {}", f.frame);
            kept += 1;
        }
    }
    assert!(kept >= 30, "{kept} frames in the checkpoint");
    Run::from(
        start_scene(&scene, &out, &["--resume"])
            .wait_with_output()
            .unwrap(),
    )
    .assert_ok();
    assert_same_outputs(&want, &out);
}

#[test]
fn a_draining_run_killed_and_resumed_gives_the_same_bytes_liquid_included() {
    let dir = Workdir::new();
    let scene = long_drainage_scene(dir.path());
    let want = reference_of(&scene, dir.path(), "reference");
    let r = BubblesReader::open(&want.join("bubbles.parquet")).unwrap();
    assert_eq!(r.meta().schema, "foam.bubbles/1.2");
    let last = r.read_frame(r.meta().frames.last().unwrap().frame).unwrap();
    let e = last
        .liquid_fraction
        .as_ref()
        .expect("every frame carries the liquid");
    assert!(
        e.iter().any(|&x| x != e[0]),
        "the liquid moved: {:?}",
        &e[..5]
    );
    let out = dir.join("killed");
    killed_at_scene(&scene, &out, 30);
    Run::from(
        start_scene(&scene, &out, &["--resume"])
            .wait_with_output()
            .unwrap(),
    )
    .assert_ok();
    assert_same_outputs(&want, &out);
}

#[test]
fn sigint_and_sigterm_stop_cleanly_keeping_the_frames_done() {
    let dir = Workdir::new();
    let want = reference(dir.path());
    for sig in ["-INT", "-TERM"] {
        let out = dir.join(&sig[1..]);
        let mut child = start(&out, &["--checkpoint-s", "0"]);
        wait_for_checkpoint(&out, 10, &mut child);
        signal(&child, sig);
        let o = Run::from(child.wait_with_output().unwrap());
        let wrong = o.refusal_faults(&[130], &["interrupted", "--resume"]);
        assert!(wrong.is_empty(), "{sig}: {wrong:?}: {}", o.stderr);
        let left = names(&out);
        assert_eq!(
            left,
            [".resume", "bubbles.partial.mcap", "bubbles.partial.parquet"],
            "{sig}: no temp files, no final names"
        );
        Run::from(start(&out, &["--resume"]).wait_with_output().unwrap()).assert_ok();
        // The completed run replaces the partial files the interrupted one kept.
        assert_eq!(
            names(&out),
            ["bubbles.mcap", "bubbles.parquet"],
            "{sig}: after the resumed run"
        );
        assert_same_outputs(&want, &out);
    }
}

#[test]
fn a_write_error_is_reported_and_leaves_no_final_file() {
    // A file-size limit makes writes fail with EFBIG, like a full disk.
    let dir = Workdir::new();
    let out = dir.join("full");
    let cmd = format!(
        "ulimit -f 64; trap '' XFSZ; exec {} --scene {} --out {} --quiet",
        env!("CARGO_BIN_EXE_foam-sim"),
        long_scene(),
        out.display()
    );
    Bin::new("bash")
        .run(["-c", &cmd])
        .assert_refused(1, &["File too large", &out.display().to_string()]);
    assert!(out.is_dir(), "the run got as far as its output folder");
    let left = names(&out);
    assert!(!left.iter().any(|n| n.starts_with("bubbles")), "{left:?}");
    // An output folder that cannot be made.
    foam_sim()
        .run(["--scene", &long_scene(), "--out", "/proc/foam-out"])
        .assert_refused(1, &["/proc/foam-out"]);
}
