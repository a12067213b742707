//! The stage table (`foam_farm::stages`) against `pipelines/common.mk` itself, on a copy
//! of a shot of 3 frames with two render variants and known BIN, OUT, THREADS and SAMPLES,
//! with and without an environment map named in its view.toml:
//!   - `make -n` prints the recipes' command lines: after the shell's word splitting they
//!     are the table's, word for word, for every stage and frame;
//!   - with every output made, `make -n -W FILE` (as if FILE had just changed) reruns
//!     exactly the stages and frames the table's inputs say, for every file a stage reads.
//!
//! So a change to a recipe, to a prerequisite or to the table alone fails here.

use foam_farm::shot::{Shot, Variant};
use foam_farm::stages::RULES;
use foam_testkit::{arg, files::set_modified, root, Workdir};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, SystemTime};

struct Fixture {
    /// Holds the files (removed on drop).
    _dir: Workdir,
    shot: Shot,
}

/// The environment map of [`Fixture::with_map`]'s view, in the shot folder.
const MAP: &str = "sky.exr";

impl Fixture {
    fn new() -> Fixture {
        Fixture::make(false)
    }

    /// The shot with a view that names [`MAP`] (as common.mk reads it, among other keys).
    fn with_map() -> Fixture {
        Fixture::make(true)
    }

    fn make(map: bool) -> Fixture {
        let dir = Workdir::new();
        dir.write("shot/scene.toml", "[time]\nframes = 3\nfps = 25\n");
        for f in ["view.toml", "shader.toml", "shader-physical.toml"] {
            dir.write(&format!("shot/{f}"), "");
        }
        if map {
            dir.write(
                "shot/view.toml",
                format!("[camera]\nposition = [0, 0, 1]\n\n[environment]\nmap = \"{MAP}\"  # HDR\nintensity = 2\n"),
            );
            dir.write(&format!("shot/{MAP}"), "");
        }
        dir.write(
            "shot/Makefile",
            format!(
                "OUT ?= out\ninclude {}\n",
                arg(&root().join("pipelines/common.mk"))
            ),
        );
        for b in ["foam-sim", "foam-geom", "foam-render", "foam-sheet"] {
            dir.write(&format!("bin/{b}"), "");
        }
        let physical = dir.join("shot/shader-physical.toml");
        let shot = Shot {
            dir: dir.join("shot"),
            name: "shot".into(),
            total_frames: 3,
            first: 0,
            last: 2,
            chunk: 1,
            out: dir.join("out"),
            bin: dir.join("bin"),
            variants: vec![
                Variant {
                    name: None,
                    shader_arg: "shader.toml".into(),
                    shader_path: dir.join("shot/shader.toml"),
                },
                Variant {
                    name: Some("shader-physical".into()),
                    shader_arg: arg(&physical).into(),
                    shader_path: physical,
                },
            ],
            samples: Some(16),
            env_map: map.then(|| dir.join(&format!("shot/{MAP}"))),
            sim_cpus: 3,
            task_cpus: 3,
        };
        Fixture { _dir: dir, shot }
    }

    /// The stage commands `make -n` prints for variant `v` (as if `what_if` had changed,
    /// when given), each split into words by bash as make's shell would.
    fn make_n(&self, v: &Variant, what_if: Option<&str>) -> BTreeSet<Vec<String>> {
        let mut c = Command::new("make");
        c.arg("-n")
            .arg("-C")
            .arg(&self.shot.dir)
            .arg(format!("BIN={}", arg(&self.shot.bin)))
            .arg(format!("OUT={}", arg(&self.shot.out)))
            .arg("THREADS=3")
            .arg("SAMPLES=16")
            .arg(format!("SHADER={}", v.shader_arg))
            .env_remove("MAKEFLAGS")
            .env_remove("MFLAGS")
            .env_remove("MAKELEVEL");
        if let Some(w) = what_if {
            c.arg(format!("--what-if={w}"));
        }
        let out = c.output().expect("make runs");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "make -n: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let bin = format!("{}/", arg(&self.shot.bin));
        text.lines()
            .filter(|l| l.trim_start().starts_with(&bin))
            .map(|l| {
                let words = Command::new("bash")
                    .args(["-c", &format!("printf '%s\\0' {l}")])
                    .output()
                    .unwrap();
                assert!(words.status.success(), "bash cannot split {l}");
                String::from_utf8(words.stdout)
                    .unwrap()
                    .split_terminator('\0')
                    .map(str::to_string)
                    .collect()
            })
            .collect()
    }

    /// The table's commands of variant `v` for the stages and frames that `rerun` picks.
    fn table(&self, v: &Variant, rerun: impl Fn(usize, u32) -> bool) -> BTreeSet<Vec<String>> {
        let mut c = BTreeSet::new();
        for (k, rule) in RULES.iter().enumerate() {
            for f in self.frames(k) {
                if rerun(k, f) {
                    c.insert(rule.argv(&self.shot, v, f));
                }
            }
        }
        c
    }

    /// The frames of stage `k`'s outputs (one for a stage that is not per frame).
    fn frames(&self, k: usize) -> Vec<u32> {
        if RULES[k].per_frame() {
            (self.shot.first..=self.shot.last).collect()
        } else {
            vec![self.shot.first]
        }
    }

    /// Which stages and frames of variant `v` the table remakes when `changed` is newer
    /// than everything else: those with an input changed or remade, in the table's order.
    fn table_rerun(&self, v: &Variant, changed: &Path) -> BTreeSet<(usize, u32)> {
        let mut dirty: BTreeSet<PathBuf> = BTreeSet::from([changed.to_path_buf()]);
        let mut rerun = BTreeSet::new();
        for (k, rule) in RULES.iter().enumerate() {
            for f in self.frames(k) {
                if rule
                    .inputs(&self.shot, v, f)
                    .iter()
                    .any(|i| dirty.contains(i))
                {
                    rerun.insert((k, f));
                }
            }
            for &(_, f) in rerun.iter().filter(|(j, _)| *j == k) {
                dirty.insert(rule.output(&self.shot, v, f));
            }
        }
        rerun
    }
}

#[test]
fn the_tables_command_lines_are_common_mks_recipes() {
    for fx in [Fixture::new(), Fixture::with_map()] {
        recipes_match(&fx);
    }
}

fn recipes_match(fx: &Fixture) {
    for v in &fx.shot.variants {
        let make = fx.make_n(v, None);
        let table = fx.table(v, |_, _| true);
        // sim, 3 geometry frames, 3 frames, the sheet.
        assert_eq!(table.len(), 8);
        assert_eq!(
            make,
            table,
            "variant {}: make -n against the table",
            v.label()
        );
    }
}

#[test]
fn the_tables_inputs_are_common_mks_prerequisites() {
    prerequisites_match(&Fixture::new());
}

/// With a map, it is an input of every frame and nothing else: a new map re-renders.
#[test]
fn the_environment_map_is_a_prerequisite_of_the_frames_in_both() {
    let fx = Fixture::with_map();
    prerequisites_match(&fx);
    let physical = &fx.shot.variants[1];
    let map = fx.table_rerun(physical, &fx.shot.dir.join(MAP));
    assert_eq!(map, BTreeSet::from([(2, 0), (2, 1), (2, 2), (3, 0)]));
}

fn prerequisites_match(fx: &Fixture) {
    let shot = &fx.shot;
    // Every output made, later than what it is made from, the stages in order.
    let t0 = SystemTime::now() - Duration::from_secs(1000);
    for p in [
        "scene.toml",
        "view.toml",
        "shader.toml",
        "shader-physical.toml",
    ] {
        set_modified(&shot.dir.join(p), t0);
    }
    if let Some(map) = &shot.env_map {
        set_modified(map, t0);
    }
    for b in ["foam-sim", "foam-geom", "foam-render", "foam-sheet"] {
        set_modified(&shot.bin.join(b), t0);
    }
    for v in &shot.variants {
        for (k, rule) in RULES.iter().enumerate() {
            for f in fx.frames(k) {
                let p = rule.output(shot, v, f);
                std::fs::create_dir_all(p.parent().unwrap()).unwrap();
                std::fs::write(&p, "").unwrap();
                set_modified(&p, t0 + Duration::from_secs(100 * (k as u64 + 1)));
            }
        }
    }
    let physical = &shot.variants[1];
    for v in &shot.variants {
        assert_eq!(
            fx.make_n(v, None),
            BTreeSet::new(),
            "variant {}: the table's outputs are make's targets, all up to date",
            v.label()
        );
        // Each file a stage reads, as make names it and as the table does.
        let mut files: Vec<(String, PathBuf)> = ["scene.toml", "view.toml", "shader.toml"]
            .iter()
            .map(|f| (f.to_string(), shot.dir.join(f)))
            .collect();
        let mut made = vec![
            physical.shader_path.clone(),
            shot.sim_file(),
            shot.geom_file(1),
            shot.png(v, 1),
        ];
        made.extend(
            ["foam-sim", "foam-geom", "foam-render", "foam-sheet"].map(|b| shot.bin.join(b)),
        );
        files.extend(made.into_iter().map(|p| (arg(&p).to_string(), p)));
        if let Some(map) = &shot.env_map {
            files.push((MAP.to_string(), map.clone()));
        }
        for (name, path) in &files {
            let rerun = fx.table_rerun(v, path);
            assert_eq!(
                fx.make_n(v, Some(name)),
                fx.table(v, |k, f| rerun.contains(&(k, f))),
                "variant {}: what make remakes when {name} changed, against the table",
                v.label()
            );
        }
    }
    // Not a test that cannot fail: a changed view remakes geometry and frames, a changed
    // variant's shader its frames and sheet only.
    let view = fx.table_rerun(physical, &shot.dir.join("view.toml"));
    assert_eq!(view.len(), 7);
    let shader = fx.table_rerun(physical, &physical.shader_path);
    assert_eq!(shader, BTreeSet::from([(2, 0), (2, 1), (2, 2), (3, 0)]));
}
