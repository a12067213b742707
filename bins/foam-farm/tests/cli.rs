//! foam-farm as a user runs it, without a cluster: what `submit --dry-run` would submit
//! (jobs, arrays, dependencies, the stage command lines against pipelines/common.mk's
//! recipes, what is up to date, CPUs fitted to the partition that a stand-in `scontrol`
//! describes), the OpenJD template read back as JSON, and refusals. A real cluster and
//! `openjd run`: tests/farm/.

use foam_testkit::{arg, files::set_modified, root, Bin, Run, Workdir};
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, SystemTime};

fn foam_farm() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-farm"))
}

/// A copy of the slant shot (125 frames), a folder of stand-in stage binaries (only
/// their presence and times matter without a cluster), and a stand-in `scontrol` on PATH
/// that describes a cluster from the files `cluster/partition` and `cluster/node` (by
/// default one partition, `debug`, of 8-CPU nodes).
struct Fixture {
    dir: Workdir,
}

impl Fixture {
    fn new() -> Fixture {
        let dir = Workdir::new();
        for f in [
            "scene.toml",
            "view.toml",
            "shader.toml",
            "shader-physical.toml",
        ] {
            let text = std::fs::read(root().join("pipelines/slant").join(f)).unwrap();
            dir.write(&format!("shot/{f}"), text);
        }
        for b in ["foam-sim", "foam-geom", "foam-render", "foam-sheet"] {
            dir.write(&format!("bin/{b}"), "");
        }
        dir.write(
            "path/scontrol",
            format!(
                "#!/bin/sh\ncase \"$1 $2\" in\n\
                 'show partition') cat '{c}/partition' ;;\n\
                 'show node') cat '{c}/node' ;;\n\
                 *) echo \"scontrol: unexpected $*\" >&2; exit 1 ;;\nesac\n",
                c = dir.arg("cluster")
            ),
        );
        Command::new("chmod")
            .args(["+x", &dir.arg("path/scontrol")])
            .status()
            .unwrap();
        let fx = Fixture { dir };
        fx.cluster(&[("debug", true, None)], &[("n1", 8, "debug")]);
        fx
    }

    /// The stand-in cluster: partitions (name, default, MaxCPUsPerNode) and nodes (name,
    /// CPUs, partitions).
    fn cluster(&self, parts: &[(&str, bool, Option<u32>)], nodes: &[(&str, u32, &str)]) {
        let p: String = parts
            .iter()
            .map(|(n, d, m)| {
                format!(
                    "PartitionName={n} AllowGroups=ALL Default={} MaxCPUsPerNode={} State=UP\n",
                    if *d { "YES" } else { "NO" },
                    m.map_or("UNLIMITED".to_string(), |m| m.to_string())
                )
            })
            .collect();
        let n: String = nodes
            .iter()
            .map(|(n, c, p)| {
                format!("NodeName={n} Arch=x86_64 CPUTot={c} Partitions={p} State=IDLE\n")
            })
            .collect();
        self.dir.write("cluster/partition", p);
        self.dir.write("cluster/node", n);
    }

    fn shot(&self) -> PathBuf {
        self.dir.join("shot")
    }

    fn out(&self) -> PathBuf {
        self.dir.join("out")
    }

    fn run(&self, sub: &str, extra: &[&str]) -> Run {
        let mut a: Vec<String> = vec![
            sub.into(),
            "--shot".into(),
            arg(&self.shot()).into(),
            "--out".into(),
            arg(&self.out()).into(),
            "--bin".into(),
            self.dir.arg("bin"),
        ];
        a.extend(extra.iter().map(|s| s.to_string()));
        self.run_with(a, &self.dir.arg("path"))
    }

    /// foam-farm with `args`, `path` before PATH.
    fn run_with(&self, args: Vec<String>, path: &str) -> Run {
        let path = format!("{path}:{}", std::env::var("PATH").unwrap_or_default());
        let out = foam_farm()
            .command()
            .args(args)
            .env("PATH", path)
            .env_remove("SBATCH_PARTITION")
            .output()
            .unwrap();
        Run::from(out)
    }
}

/// The `--flags` of a command line, in order.
fn flags(line: &str) -> Vec<String> {
    line.split_whitespace()
        .filter(|w| w.starts_with("--"))
        .map(|w| w.trim_matches('"').to_string())
        .collect()
}

/// The line of `text` that runs `stage` (`$(BIN)/foam-geom` or `"$BIN/foam-geom"`).
fn line_of<'a>(text: &'a str, stage: &str) -> &'a str {
    text.lines()
        .find(|l| l.contains(&format!("BIN)/{stage} ")) || l.contains(&format!("BIN/{stage}\" ")))
        .unwrap_or_else(|| panic!("no line runs {stage}"))
}

fn bash_n(script: &str, what: &str) {
    let dir = Workdir::new();
    let p = dir.write("s.sh", script);
    let r = Bin::new("bash").run(["-n", arg(&p)]);
    assert!(r.success(), "{what} is not valid bash: {}", r.stderr);
}

#[test]
fn dry_run_submits_the_sim_then_arrays_with_per_task_dependencies() {
    let fx = Fixture::new();
    fx.cluster(
        &[("debug", true, None), ("render", false, None)],
        &[("n1", 8, "debug,render")],
    );
    let physical = fx.shot().join("shader-physical.toml");
    let r = fx.run(
        "submit",
        &[
            "--dry-run",
            "--chunk",
            "50",
            "--shader",
            arg(&fx.shot().join("shader.toml")),
            "--shader",
            arg(&physical),
            "--sbatch-arg=--partition=render",
        ],
    );
    r.assert_ok();
    let out = &r.stdout;
    let sbatch: Vec<&str> = out.lines().filter(|l| l.contains("=$(sbatch ")).collect();
    let steps: Vec<&str> = sbatch
        .iter()
        .map(|l| {
            l.split("--job-name=foam-shot-")
                .nth(1)
                .unwrap()
                .split(' ')
                .next()
                .unwrap()
        })
        .collect();
    assert_eq!(
        steps,
        [
            "sim",
            "geom",
            "render",
            "sheet",
            "render-shader-physical",
            "sheet-shader-physical"
        ]
    );
    let has = |k: usize, s: &str| assert!(sbatch[k].contains(s), "{} lacks {s}", sbatch[k]);
    has(0, "--cpus-per-task=4");
    has(1, "--array=0-2");
    has(1, "--dependency=afterok:${job0}");
    has(2, "--array=0-2");
    has(2, "--dependency=aftercorr:${job1}");
    has(3, "--dependency=afterok:${job2}");
    has(4, "--dependency=aftercorr:${job1}");
    has(5, "--dependency=afterok:${job4}");
    for (k, l) in sbatch.iter().enumerate() {
        has(k, "--requeue");
        has(k, "--partition=render");
        has(k, "--kill-on-invalid-dep=yes");
        assert!(l.contains(&format!("--output={}/logs/", arg(&fx.out()))));
    }
    assert!(sbatch[2].contains("/logs/render-%A_%a.log"));
    assert!(!fx.out().exists(), "a dry run writes nothing");
    bash_n(out, "the dry run");
    // A variant's frames go beside the default ones, by the shader file's stem.
    assert!(out.contains(&format!("FRAMES={}/frames/shader-physical", arg(&fx.out()))));
    assert!(out.contains(&format!("SHADER={}", arg(&physical))));
}

#[test]
fn the_stage_command_lines_are_common_mk_recipes() {
    let fx = Fixture::new();
    let r = fx.run("submit", &["--dry-run", "--samples", "16"]);
    r.assert_ok();
    let mk = std::fs::read_to_string(root().join("pipelines/common.mk")).unwrap();
    for stage in ["foam-sim", "foam-geom", "foam-render", "foam-sheet"] {
        let mut want = flags(line_of(&mk, stage));
        let got = flags(line_of(&r.stdout, stage));
        if stage == "foam-geom" {
            // A chunk of frames in one process (the same bytes per frame).
            for f in &mut want {
                if f == "--frame" {
                    *f = "--frames".into();
                }
            }
        }
        if stage == "foam-render" {
            // make's $(if $(SAMPLES),--samples ...) is the script's SAMPLES_ARGS.
            want.retain(|f| !f.starts_with("--samples"));
        }
        assert_eq!(got, want, "{stage}: the flags of common.mk's recipe");
    }
    assert!(r.stdout.contains("SAMPLES_ARGS=(--samples 16)"));
    assert!(line_of(&r.stdout, "foam-render").contains("\"${SAMPLES_ARGS[@]}\""));
    // The default variant runs in the shot folder with shader.toml, as make does.
    assert!(r.stdout.contains(&format!(
        "SHADER=shader.toml FRAMES={}/frames ",
        arg(&fx.out())
    )));
}

#[test]
fn up_to_date_stages_are_not_submitted() {
    let fx = Fixture::new();
    let out = fx.out();
    let later = SystemTime::now() + Duration::from_secs(100);
    let mut made = vec![
        out.join("sim/bubbles.parquet"),
        out.join("contact-sheet.png"),
    ];
    for f in 0..125 {
        made.push(out.join(format!("geom/{f:04}.parquet")));
        made.push(out.join(format!("frames/{f:04}.png")));
    }
    for p in &made {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, "").unwrap();
        set_modified(p, later);
    }
    let r = fx.run("submit", &["--dry-run"]);
    r.assert_ok();
    assert!(
        r.stdout.contains("Every output is up to date"),
        "{}",
        r.stdout
    );
    assert!(!r.stdout.contains("=$(sbatch "));

    // A newer shader: its frames and sheet only.
    set_modified(
        &fx.shot().join("shader.toml"),
        later + Duration::from_secs(1),
    );
    let r = fx.run("submit", &["--dry-run"]);
    let jobs: Vec<&str> = r
        .stdout
        .lines()
        .filter(|l| l.contains("=$(sbatch "))
        .collect();
    assert_eq!(jobs.len(), 2, "{}", r.stdout);
    assert!(jobs[0].contains("foam-shot-render ") && !jobs[0].contains("--dependency"));
    assert!(jobs[1].contains("foam-shot-sheet ") && jobs[1].contains("afterok:${job0}"));

    // One missing geometry file: geometry and everything after it, not the sim.
    std::fs::remove_file(out.join("geom/0042.parquet")).unwrap();
    let r = fx.run("submit", &["--dry-run"]);
    let jobs: Vec<&str> = r
        .stdout
        .lines()
        .filter(|l| l.contains("=$(sbatch "))
        .collect();
    assert_eq!(jobs.len(), 3, "{}", r.stdout);
    assert!(jobs[0].contains("foam-shot-geom ") && !jobs[0].contains("--dependency"));

    // A newer scene: everything.
    set_modified(
        &fx.shot().join("scene.toml"),
        later + Duration::from_secs(2),
    );
    let r = fx.run("submit", &["--dry-run"]);
    assert_eq!(r.stdout.matches("=$(sbatch ").count(), 4, "{}", r.stdout);
}

#[test]
fn a_frame_range_has_no_contact_sheet() {
    let fx = Fixture::new();
    let r = fx.run(
        "submit",
        &["--dry-run", "--frames", "10..19", "--chunk", "3"],
    );
    r.assert_ok();
    let jobs: Vec<&str> = r
        .stdout
        .lines()
        .filter(|l| l.contains("=$(sbatch "))
        .collect();
    assert_eq!(jobs.len(), 3, "sim, geom, render: {}", r.stdout);
    assert!(jobs[1].contains("--array=0-3"));
    assert!(r.stdout.contains("FIRST=10\nLAST=19\nCHUNK=3\n"));
}

#[test]
fn the_openjd_template_reads_back() {
    let fx = Fixture::new();
    let r = fx.run(
        "openjd",
        &[
            "--chunk",
            "50",
            "--sim-cpus",
            "8",
            "--shader",
            arg(&fx.shot().join("shader.toml")),
            "--shader",
            arg(&fx.shot().join("shader-physical.toml")),
        ],
    );
    r.assert_ok();
    let path = fx.out().join("farm/job.json");
    assert_eq!(r.stdout.trim(), arg(&path));
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(t["specificationVersion"], "jobtemplate-2023-09");
    let steps = t["steps"].as_array().unwrap();
    let names: Vec<&str> = steps.iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["Sim", "Geometry", "Render", "Sheet"]);
    for (k, s) in steps.iter().enumerate().skip(1) {
        assert_eq!(s["dependencies"][0]["dependsOn"], names[k - 1]);
    }
    assert_eq!(
        steps[0]["hostRequirements"]["amounts"][0]["min"], 8,
        "the sim's cores"
    );
    let params = |k: usize| steps[k]["parameterSpace"]["taskParameterDefinitions"].clone();
    assert_eq!(
        params(1),
        serde_json::json!([{"name": "First", "type": "INT", "range": "0-124:50"}])
    );
    assert_eq!(
        params(2)[0],
        serde_json::json!({"name": "Variant", "type": "STRING", "range": ["default", "shader-physical"]})
    );
    assert_eq!(params(2)[1]["name"], "First");
    assert_eq!(
        steps[2]["script"]["actions"]["onRun"]["args"],
        serde_json::json!([
            "{{Task.File.Run}}",
            "{{Task.Param.Variant}}",
            "{{Task.Param.First}}"
        ])
    );
    for s in steps {
        let data = s["script"]["embeddedFiles"][0]["data"].as_str().unwrap();
        bash_n(data, s["name"].as_str().unwrap());
    }
    let render = steps[2]["script"]["embeddedFiles"][0]["data"]
        .as_str()
        .unwrap();
    assert!(render.contains(&format!(
        "    default) SHADER=shader.toml FRAMES={}/frames ",
        arg(&fx.out())
    )));
    assert!(render.contains("    shader-physical) SHADER="));

    // One chunk: the range is a list of one frame.
    let r = fx.run(
        "openjd",
        &[
            "--frames",
            "7..9",
            "--chunk",
            "10",
            "--template",
            &fx.dir.arg("one.json"),
        ],
    );
    r.assert_ok();
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fx.dir.join("one.json")).unwrap()).unwrap();
    let steps = t["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 3, "no Sheet for a frame range");
    assert_eq!(
        steps[1]["parameterSpace"]["taskParameterDefinitions"][0]["range"],
        serde_json::json!([7])
    );
}

#[test]
fn bad_arguments_are_usage_errors() {
    let fx = Fixture::new();
    for (args, needle) in [
        (vec!["--chunk", "0"], "--chunk"),
        (vec!["--frames", "5..2"], "empty"),
        (vec!["--frames", "x"], "--frames"),
        (vec!["--samples", "0"], "--samples"),
        (vec!["--sim-cpus", "0"], "--sim-cpus"),
        (vec!["--poll-s", "0"], "--poll-s"),
        (vec!["--wait", "--dry-run"], "--dry-run"),
    ] {
        fx.run("submit", &args).assert_refused(2, &[needle]);
    }
}

#[test]
fn bad_shots_are_refused_naming_the_path() {
    let fx = Fixture::new();
    let shot = fx.shot();
    // Frames past the scene's.
    fx.run("submit", &["--dry-run", "--frames", "100..125"])
        .assert_refused(1, &["scene.toml", "0..=124 (125 frames)"]);
    // A shader that does not exist, one that is invalid, one whose stem is no folder name.
    let missing = fx.dir.arg("nope.toml");
    fx.run("submit", &["--dry-run", "--shader", &missing])
        .assert_refused(1, &[&missing]);
    let broken = fx
        .dir
        .write("broken.toml", "format = \"foam.shader/1\"\nbogus = 1\n");
    fx.run("submit", &["--dry-run", "--shader", arg(&broken)])
        .assert_refused(1, &[arg(&broken), "bogus"]);
    let spaced = fx.dir.write(
        "my shader.toml",
        std::fs::read(shot.join("shader.toml")).unwrap(),
    );
    fx.run("submit", &["--dry-run", "--shader", arg(&spaced)])
        .assert_refused(1, &["my shader"]);
    let twin = fx.dir.write(
        "other/shader-physical.toml",
        std::fs::read(shot.join("shader-physical.toml")).unwrap(),
    );
    let physical = shot.join("shader-physical.toml");
    fx.run(
        "openjd",
        &["--shader", arg(&physical), "--shader", arg(&twin)],
    )
    .assert_refused(1, &["frames/shader-physical", "rename"]);
    // A stage binary missing.
    std::fs::remove_file(fx.dir.join("bin/foam-render")).unwrap();
    fx.run("submit", &["--dry-run"])
        .assert_refused(1, &["bin/foam-render does not exist", "--bin"]);
    fx.dir.write("bin/foam-render", "");
    // A shot folder that is missing, one without view.toml, a broken scene.
    let r = foam_farm().run([
        "submit",
        "--shot",
        &fx.dir.arg("no-shot"),
        "--out",
        &fx.dir.arg("o"),
        "--dry-run",
    ]);
    r.assert_refused(1, &[&fx.dir.arg("no-shot"), "does not exist"]);
    std::fs::remove_file(shot.join("view.toml")).unwrap();
    fx.run("submit", &["--dry-run"])
        .assert_refused(1, &["view.toml"]);
    std::fs::write(
        shot.join("view.toml"),
        std::fs::read(root().join("pipelines/slant/view.toml")).unwrap(),
    )
    .unwrap();
    std::fs::write(
        shot.join("scene.toml"),
        "format = \"foam.scene/1\"\n[time]\nframes = \"many\"\n",
    )
    .unwrap();
    fx.run("submit", &["--dry-run"])
        .assert_refused(1, &["scene.toml", "frames"]);
    assert!(!fx.out().exists(), "nothing written by a refused run");

    // A view whose environment map is missing: refused up front, not in each frame's task.
    std::fs::write(
        shot.join("scene.toml"),
        std::fs::read(root().join("pipelines/slant/scene.toml")).unwrap(),
    )
    .unwrap();
    let slant = std::fs::read_to_string(root().join("pipelines/slant/view.toml")).unwrap();
    let with_map = slant.replace("color = [0.08, 0.09, 0.11]", "map = \"hdri/sky.exr\"");
    assert_ne!(with_map, slant);
    std::fs::write(shot.join("view.toml"), with_map).unwrap();
    fx.run("submit", &["--dry-run"]).assert_refused(
        1,
        &[
            "view.toml",
            "environment.map",
            "hdri/sky.exr",
            "does not exist",
        ],
    );
    assert!(!fx.out().exists(), "nothing written by a refused run");
    // With the map, the render tasks check it like their other inputs.
    std::fs::create_dir(shot.join("hdri")).unwrap();
    std::fs::write(shot.join("hdri/sky.exr"), "").unwrap();
    let r = fx.run("submit", &["--dry-run"]);
    r.assert_ok();
    let map = arg(&shot.canonicalize().unwrap().join("hdri/sky.exr")).to_string();
    assert!(
        r.stdout.contains(&format!("ENV_MAP=({map})"))
            && r.stdout.contains("view.toml \"${ENV_MAP[@]}\" \"$SHADER\""),
        "{}",
        r.stdout
    );
}

/// The `--cpus-per-task` of each sbatch line of a dry run.
fn cpus(stdout: &str) -> Vec<String> {
    stdout
        .lines()
        .filter(|l| l.contains("=$(sbatch "))
        .map(|l| {
            l.split("--cpus-per-task=")
                .nth(1)
                .unwrap()
                .split(' ')
                .next()
                .unwrap()
                .to_string()
        })
        .collect()
}

#[test]
fn the_sim_cpus_default_fits_the_partition() {
    let fx = Fixture::new();
    // 8-CPU nodes: 4 for the simulation, 1 for the others.
    let r = fx.run("submit", &["--dry-run"]);
    r.assert_ok();
    assert_eq!(cpus(&r.stdout), ["4", "1", "1", "1"]);
    assert!(r.stdout.contains("\nTHREADS=4\n"), "the sim's --threads");
    // 2-CPU nodes: 2; a partition capped at 3 CPUs a node, named by --sbatch-arg: 3.
    fx.cluster(
        &[("debug", true, None), ("capped", false, Some(3))],
        &[("n1", 2, "debug"), ("fat", 64, "capped")],
    );
    let r = fx.run("submit", &["--dry-run"]);
    assert_eq!(cpus(&r.stdout), ["2", "1", "1", "1"]);
    let r = fx.run(
        "submit",
        &["--dry-run", "--sbatch-arg=-p", "--sbatch-arg=capped"],
    );
    assert_eq!(cpus(&r.stdout), ["3", "1", "1", "1"]);
    // Given, it is kept.
    let r = fx.run("submit", &["--dry-run", "--sim-cpus", "1"]);
    assert_eq!(cpus(&r.stdout), ["1", "1", "1", "1"]);
    // The help says so.
    let r = fx.run("submit", &["--help"]);
    assert!(
        r.stdout
            .contains("the most CPUs a node of the job's partition"),
        "{}",
        r.stdout
    );
    // No cluster to ask: a dry run says so and keeps 4; OpenJD never asks.
    std::fs::remove_file(fx.dir.join("cluster/node")).unwrap();
    let r = fx.run("submit", &["--dry-run"]);
    r.assert_ok();
    assert_eq!(cpus(&r.stdout), ["4", "1", "1", "1"]);
    assert!(
        r.stderr.contains("scontrol show node failed"),
        "{}",
        r.stderr
    );
    assert!(
        r.stderr.contains("not checked against the cluster"),
        "{}",
        r.stderr
    );
}

#[test]
fn a_job_no_node_can_run_is_refused() {
    let fx = Fixture::new();
    fx.cluster(
        &[
            ("debug", true, None),
            ("capped", false, Some(3)),
            ("empty", false, None),
        ],
        &[
            ("n1", 2, "debug"),
            ("n2", 2, "debug"),
            ("fat", 64, "capped"),
        ],
    );
    fx.run("submit", &["--dry-run", "--sim-cpus", "4"])
        .assert_refused(
            1,
            &[
                "--sim-cpus 4",
                "sim job could never run",
                "debug: its largest node has 2 CPUs",
                "ask for 2 or fewer",
            ],
        );
    fx.run(
        "submit",
        &[
            "--dry-run",
            "--task-cpus",
            "4",
            "--sbatch-arg=--partition=capped",
        ],
    )
    .assert_refused(
        1,
        &[
            "--task-cpus 4",
            "geom job",
            "capped: its largest node has 64 CPUs, MaxCPUsPerNode=3",
        ],
    );
    // A list of partitions: the job fits if one of them fits.
    fx.run(
        "submit",
        &[
            "--dry-run",
            "--task-cpus",
            "3",
            "--sbatch-arg=--partition=debug,capped",
        ],
    )
    .assert_ok();
    fx.run("submit", &["--dry-run", "--sbatch-arg=--partition=empty"])
        .assert_refused(1, &["empty has no nodes"]);
    fx.run("submit", &["--dry-run", "--sbatch-arg=--partition=gpu"])
        .assert_refused(1, &["no partition \"gpu\"", "debug, capped, empty"]);
    // A stage that is up to date is not submitted, so its CPUs do not matter.
    let later = SystemTime::now() + Duration::from_secs(100);
    let sim = fx.out().join("sim/bubbles.parquet");
    std::fs::create_dir_all(sim.parent().unwrap()).unwrap();
    std::fs::write(&sim, "").unwrap();
    set_modified(&sim, later);
    let r = fx.run("submit", &["--dry-run", "--sim-cpus", "4"]);
    r.assert_ok();
    assert_eq!(cpus(&r.stdout), ["1", "1", "1"]);
    // A real submit asks the cluster first: without an answer, it fails saying so (before
    // writing or submitting anything).
    std::fs::remove_file(fx.dir.join("cluster/partition")).unwrap();
    fx.run("submit", &[]).assert_refused(
        1,
        &["cannot ask the cluster", "scontrol show partition failed"],
    );
    assert!(!fx.out().join("farm").exists());
}
