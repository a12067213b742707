//! The Open Job Description template of a shot (JSON, `jobtemplate-2023-09`), for AWS
//! Deadline Cloud and anything else that reads OpenJD, and for `openjd run` here.
//!
//! Steps: `Sim` (one task, host needing `--sim-cpus` vCPUs), `Geometry` (a task per
//! chunk: task parameter `First`, the chunk's first frame), `Render` (a task per variant
//! and chunk: `Variant` × `First`) and `Sheet` (a task per variant; only for the whole
//! shot). OpenJD 2023-09 dependencies are between whole steps, so `Render` starts when
//! every `Geometry` task is done (Slurm's `aftercorr` has no equivalent there). Each
//! task runs [`crate::script::openjd`] of its step, embedded in the template, so the
//! template needs nothing but the shot, OUT and the binaries at the same paths.

use crate::script::{self, Stage};
use crate::shot::Shot;
use anyhow::{Context, Result};
use serde_json::{json, Value};
use std::path::Path;

/// The `First` parameter's range: `A-B:C` (every chunk's first frame).
fn first_range(shot: &Shot) -> Value {
    let starts: Vec<u32> = shot.chunks().iter().map(|c| c.0).collect();
    if starts.len() == 1 {
        json!([starts[0]])
    } else {
        json!(format!("{}-{}:{}", shot.first, shot.last, shot.chunk))
    }
}

fn step(
    name: &str,
    description: &str,
    script: String,
    args: &[&str],
    after: Option<&str>,
    params: Vec<Value>,
) -> Value {
    let mut all_args = vec!["{{Task.File.Run}}".to_string()];
    all_args.extend(args.iter().map(|a| a.to_string()));
    let mut s = json!({
        "name": name,
        "description": description,
        "script": {
            "embeddedFiles": [{"name": "Run", "type": "TEXT", "data": script}],
            "actions": {"onRun": {"command": "bash", "args": all_args}},
        },
    });
    if let Some(a) = after {
        s["dependencies"] = json!([{"dependsOn": a}]);
    }
    if !params.is_empty() {
        s["parameterSpace"] = json!({"taskParameterDefinitions": params});
    }
    s
}

/// The template as JSON.
pub fn template(shot: &Shot) -> Value {
    let labels: Vec<&str> = shot.variants.iter().map(|v| v.label()).collect();
    let variant = json!({"name": "Variant", "type": "STRING", "range": labels});
    let first = json!({"name": "First", "type": "INT", "range": first_range(shot)});
    // One script per step, for every variant: the first variant stands for them in the
    // stage (the task's Variant parameter selects its own).
    let v0 = &shot.variants[0];
    let mut sim = step(
        "Sim",
        "The simulation (skipped when sim/bubbles.parquet is up to date).",
        script::openjd(shot, &Stage::Sim),
        &[],
        None,
        vec![],
    );
    sim["hostRequirements"] =
        json!({"amounts": [{"name": "amount.worker.vcpu", "min": shot.sim_cpus}]});
    let mut steps = vec![
        sim,
        step(
            "Geometry",
            "Geometry of a chunk of frames per task.",
            script::openjd(shot, &Stage::Geom),
            &["{{Task.Param.First}}"],
            Some("Sim"),
            vec![first.clone()],
        ),
        step(
            "Render",
            "A chunk of frames of one variant per task.",
            script::openjd(shot, &Stage::Render(v0)),
            &["{{Task.Param.Variant}}", "{{Task.Param.First}}"],
            Some("Geometry"),
            vec![variant.clone(), first],
        ),
    ];
    if shot.whole() {
        steps.push(step(
            "Sheet",
            "The contact sheet of one variant per task.",
            script::openjd(shot, &Stage::Sheet(v0)),
            &["{{Task.Param.Variant}}"],
            Some("Render"),
            vec![variant],
        ));
    }
    json!({
        "specificationVersion": "jobtemplate-2023-09",
        "name": format!("foam {} frames {}..{}", shot.name, shot.first, shot.last),
        "description": format!(
            "The shot {} into {}, written by foam-farm {}.",
            shot.dir.display(),
            shot.out.display(),
            env!("CARGO_PKG_VERSION")
        ),
        "steps": steps,
    })
}

/// Writes the template to `path` (atomically; its folder is created).
pub fn write(shot: &Shot, path: &Path) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the folder {}", dir.display()))?;
    }
    let mut text = serde_json::to_string_pretty(&template(shot))?;
    text.push('\n');
    foam_formats::atomic::write_atomic(path, text.as_bytes())
        .with_context(|| format!("cannot write the template {}", path.display()))?;
    Ok(())
}
