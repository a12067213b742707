//! The Slurm task script run by bash without Slurm: the environment an array task gets
//! (`SLURM_ARRAY_JOB_ID`, `SLURM_ARRAY_TASK_ID`, `SLURM_RESTART_COUNT`) set by hand, a
//! stand-in foam-render that logs its arguments, a stand-in `scontrol` on PATH. Checks
//! which frames a task makes, what it skips, its status file, and the one requeue.

use foam_farm::script::{self, Stage};
use foam_farm::shot::{Shot, Variant};
use foam_testkit::{arg, Workdir};
use std::path::Path;
use std::process::Command;

struct Task {
    dir: Workdir,
    shot: Shot,
}

impl Task {
    /// A shot of frames 0..=4 in chunks of 2; foam-render fails on frame 3 when told to.
    fn new() -> Task {
        let dir = Workdir::new();
        for f in ["scene.toml", "view.toml", "shader.toml"] {
            dir.write(&format!("shot/{f}"), "");
        }
        for f in 0..5 {
            dir.write(&format!("out/geom/{f:04}.parquet"), "");
        }
        let render = format!(
            "#!/usr/bin/env bash\necho \"$*\" >>'{log}'\n\
             if [ -e '{fail}' ] && [[ \" $* \" == *'/0003.png '* ]]; then exit 3; fi\n\
             while [ $# -gt 0 ]; do [ \"$1\" = --out ] && : >\"$2\"; shift; done\n",
            log = dir.arg("render.log"),
            fail = dir.arg("fail"),
        );
        for b in ["foam-sim", "foam-geom", "foam-sheet"] {
            dir.write(&format!("bin/{b}"), "#!/bin/sh\nexit 0\n");
        }
        dir.write("bin/foam-render", render);
        dir.write(
            "path/scontrol",
            format!(
                "#!/bin/sh\necho \"$*\" >>'{}'\nexit 1\n",
                dir.arg("scontrol.log")
            ),
        );
        for p in ["bin/foam-render", "path/scontrol"] {
            Command::new("chmod")
                .args(["+x", &dir.arg(p)])
                .status()
                .unwrap();
        }
        let shot = Shot {
            dir: dir.join("shot"),
            name: "shot".into(),
            total_frames: 5,
            first: 0,
            last: 4,
            chunk: 2,
            out: dir.join("out"),
            bin: dir.join("bin"),
            variants: vec![Variant {
                name: None,
                shader_arg: "shader.toml".into(),
                shader_path: dir.join("shot/shader.toml"),
            }],
            samples: Some(4),
            env_map: None,
            sim_cpus: 2,
            task_cpus: 3,
        };
        Task { dir, shot }
    }

    /// Runs render task `task` on attempt `restarts + 1`; its exit code.
    fn run(&self, task: u32, restarts: u32) -> i32 {
        let s = script::slurm(&self.shot, &Stage::Render(&self.shot.variants[0]));
        let p = self.dir.write("render.sh", s);
        let path = format!(
            "{}:{}",
            self.dir.arg("path"),
            std::env::var("PATH").unwrap_or_default()
        );
        Command::new("bash")
            .arg(arg(&p))
            .env("PATH", path)
            .env("SLURM_ARRAY_JOB_ID", "7")
            .env("SLURM_ARRAY_TASK_ID", task.to_string())
            .env("SLURM_RESTART_COUNT", restarts.to_string())
            .env("SLURM_JOB_ID", "12")
            .output()
            .unwrap()
            .status
            .code()
            .unwrap_or(-1)
    }

    fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.join(name)).unwrap_or_default()
    }

    fn status(&self, task: u32) -> String {
        self.read(&format!("out/logs/status/render-7_{task}"))
    }
}

#[test]
fn a_task_makes_its_chunk_with_makes_command_line_and_says_so() {
    let t = Task::new();
    assert_eq!(t.run(1, 0), 0);
    let log = t.read("render.log");
    let lines: Vec<&str> = log.lines().collect();
    assert_eq!(lines.len(), 2, "frames 2 and 3: {log}");
    let out = arg(&t.shot.out).to_string();
    assert_eq!(
        lines[0],
        format!(
            "--geom {out}/geom/0002.parquet --view view.toml --shader shader.toml --samples 4 \
             --out {out}/frames/0002.png --exr {out}/frames/0002.exr --threads 3 --quiet"
        )
    );
    assert!(lines[1].contains("/frames/0003.png"));
    let status = t.status(1);
    assert_eq!(
        status,
        format!("ok attempt=1 exit=0 frames=2..3 log={out}/logs/render-7_1.log\n")
    );
    // The last chunk is short: frame 4 only.
    assert_eq!(t.run(2, 0), 0);
    assert_eq!(t.read("render.log").lines().count(), 3);
    assert!(t.status(2).contains(" frames=4..4 "));
    // Run again: every frame is up to date, nothing is rendered.
    assert_eq!(t.run(1, 0), 0);
    assert_eq!(t.read("render.log").lines().count(), 3);
    // A newer geometry file: that frame only.
    let g = t.shot.out.join("geom/0003.parquet");
    touch_later(&g);
    assert_eq!(t.run(1, 0), 0);
    let log = t.read("render.log");
    assert_eq!(log.lines().count(), 4);
    assert!(log.lines().last().unwrap().contains("/frames/0003.png"));
    assert_eq!(t.read("scontrol.log"), "", "no requeue when all went well");
}

#[test]
fn a_failed_task_requeues_itself_once_then_fails_for_good() {
    let t = Task::new();
    t.dir.write("fail", "");
    // First attempt: frame 2 made, frame 3 fails; the task asks Slurm to requeue it. The
    // stand-in scontrol refuses, so the script goes on to fail (a real requeue ends it).
    assert_eq!(t.run(1, 0), 3);
    assert_eq!(t.read("scontrol.log"), "requeue 7_1\n");
    assert!(t
        .status(1)
        .starts_with("failed attempt=1 exit=3 frames=2..3 "));
    // Second attempt (SLURM_RESTART_COUNT=1): frame 2 is up to date, frame 3 fails again,
    // and the task is not requeued again.
    assert_eq!(t.run(1, 1), 3);
    assert_eq!(t.read("scontrol.log"), "requeue 7_1\n", "one requeue only");
    let log = t.read("render.log");
    assert_eq!(log.matches("/frames/0002.png").count(), 1, "{log}");
    assert_eq!(log.matches("/frames/0003.png").count(), 2, "{log}");
    assert!(t
        .status(1)
        .starts_with("failed attempt=2 exit=3 frames=2..3 "));
    assert!(!t.shot.out.join("logs/status/.render-7_1.tmp").exists());
    // Repaired: the second attempt succeeds.
    std::fs::remove_file(t.dir.join("fail")).unwrap();
    assert_eq!(t.run(1, 1), 0);
    assert!(t.status(1).starts_with("ok attempt=2 exit=0 "));
}

fn touch_later(p: &Path) {
    std::fs::File::options()
        .write(true)
        .open(p)
        .unwrap()
        .set_modified(std::time::SystemTime::now() + std::time::Duration::from_secs(60))
        .unwrap();
}
