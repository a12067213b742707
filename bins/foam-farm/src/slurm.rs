//! Slurm: the jobs of a shot as `sbatch` commands, their submission, and `--wait`.
//!
//! Jobs, in order (each only when [`Shot::plan`] finds work for it): `sim` (one task of
//! `--sim-cpus` cores), `geom` (an array, a chunk per task, `afterok` on `sim`), per
//! variant `render[-<stem>]` (an array of the same chunks, `aftercorr` on `geom`: task i
//! waits for geometry task i only) and `sheet[-<stem>]` (`afterok` on its renders).
//!
//! Before submitting, the cluster is asked what its partitions have ([`crate::cluster`]):
//! a job that no node of its partition can run is refused, and `--sim-cpus`'s default is
//! fitted to the partition.
//!
//! `--wait` watches the queue (`squeue --me`) until none of the shot's jobs is left (or
//! one is pending for a reason that cannot clear: it fails then, naming it), then reads
//! the status file each task wrote (`OUT/logs/status/<step>-<job>_<task>`, see
//! [`crate::script`]); a task that wrote none was cancelled or lost, and Slurm's
//! own record (`scontrol show job`) says which when it still has it. This needs no
//! accounting database.

use crate::cluster;
use crate::script::{self, quote, Stage};
use crate::shot::{utf8, Shot, DEFAULT_SIM_CPUS};
use crate::SubmitArgs;
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// How a job waits for an earlier one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum After {
    /// The whole earlier job ended well.
    Ok,
    /// Array task i waits for task i of the earlier array.
    Corr,
}

/// One `sbatch` submission.
#[derive(Clone, Debug)]
pub struct Job {
    /// `sim`, `geom`, `render[-<stem>]`, `sheet[-<stem>]`.
    pub step: String,
    /// The job script, under `OUT/farm/`.
    pub script_path: PathBuf,
    pub script: String,
    /// The frames of each task (one task for sim and sheet).
    pub tasks: Vec<(u32, u32)>,
    pub array: bool,
    /// The job it waits for: how, and its index in the list.
    pub after: Option<(After, usize)>,
    /// sbatch's options, before the dependency (which needs the earlier job's id).
    pub options: Vec<String>,
    /// The CPUs of each task, and the option that asked for them.
    pub cpus: u32,
    pub cpus_option: &'static str,
}

impl Job {
    /// The log of task `task` of job `id` (the `--output` pattern, filled in).
    pub fn log(&self, out: &Path, id: &str, task: usize) -> PathBuf {
        let name = if self.array {
            format!("{}-{id}_{task}.log", self.step)
        } else {
            format!("{}-{id}.log", self.step)
        };
        out.join("logs").join(name)
    }

    /// The status file a task writes (see `crate::script`).
    pub fn status(&self, out: &Path, id: &str, task: usize) -> PathBuf {
        let name = if self.array {
            format!("{}-{id}_{task}", self.step)
        } else {
            format!("{}-{id}", self.step)
        };
        out.join("logs").join("status").join(name)
    }

    /// The full sbatch argument list, given the ids of the jobs before it.
    pub fn sbatch_args(&self, ids: &[String]) -> Vec<String> {
        let mut a = self.options.clone();
        if let Some((how, k)) = self.after {
            let kind = match how {
                After::Ok => "afterok",
                After::Corr => "aftercorr",
            };
            a.push(format!("--dependency={kind}:{}", ids[k]));
        }
        a.push(utf8(&self.script_path).unwrap_or_default().to_string());
        a
    }
}

/// The jobs of a shot, for what `shot.plan()` finds to do, with `extra` sbatch options
/// on each.
pub fn jobs(shot: &Shot, extra: &[String]) -> Vec<Job> {
    let plan = shot.plan();
    let farm = shot.out.join("farm");
    let logs = shot.out.join("logs");
    let chunks = shot.chunks();
    let mut jobs: Vec<Job> = vec![];
    let mut add = |stage: Stage, after: Option<(After, usize)>| -> usize {
        let (cpus, cpus_option) = match stage {
            Stage::Sim => (shot.sim_cpus, "--sim-cpus"),
            Stage::Geom | Stage::Render(_) => (shot.task_cpus, "--task-cpus"),
            Stage::Sheet(_) => (1, "--cpus-per-task"),
        };
        let step = stage.step();
        let array = stage.chunked();
        let tasks = if array {
            chunks.clone()
        } else {
            vec![(shot.first, shot.last)]
        };
        let pattern = if array { "%A_%a" } else { "%j" };
        let mut options = vec![
            "--parsable".to_string(),
            format!("--job-name=foam-{}-{step}", shot.name),
            format!(
                "--output={}",
                utf8(&logs.join(format!("{step}-{pattern}.log"))).unwrap_or_default()
            ),
            "--open-mode=append".into(),
            "--requeue".into(),
            "--kill-on-invalid-dep=yes".into(),
            "--ntasks=1".into(),
            format!("--cpus-per-task={cpus}"),
        ];
        if array {
            options.push(format!("--array=0-{}", tasks.len() - 1));
        }
        options.extend(extra.iter().cloned());
        let script_path = farm.join(format!("{step}.sh"));
        jobs.push(Job {
            step,
            script_path,
            script: script::slurm(shot, &stage),
            tasks,
            array,
            after,
            options,
            cpus,
            cpus_option,
        });
        jobs.len() - 1
    };
    let sim = plan.sim.then(|| add(Stage::Sim, None));
    let geom = plan
        .geom
        .then(|| add(Stage::Geom, sim.map(|k| (After::Ok, k))));
    for (i, v) in shot.variants.iter().enumerate() {
        let render = plan.render[i].then(|| add(Stage::Render(v), geom.map(|k| (After::Corr, k))));
        if plan.sheet[i] {
            add(Stage::Sheet(v), render.map(|k| (After::Ok, k)));
        }
    }
    jobs
}

/// `foam-farm submit`.
pub fn submit(shot: &Shot, args: &SubmitArgs) -> Result<()> {
    let mut shot = shot.clone();
    // The partitions the jobs go to; a dry run goes on without them.
    let parts = match cluster::query() {
        Ok(all) => Some(all),
        Err(e) if args.dry_run => {
            eprintln!("foam-farm: {e:#}: the jobs are not checked against the cluster's nodes");
            None
        }
        Err(e) => return Err(e.context("cannot ask the cluster what its partitions have")),
    };
    let env = std::env::var("SBATCH_PARTITION").ok();
    let named = cluster::named(&args.sbatch_args, env.as_deref());
    let chosen = match &parts {
        Some(all) => cluster::chosen(all, named.as_deref())?,
        None => vec![],
    };
    if args.shot.sim_cpus.is_none() && !chosen.is_empty() {
        shot.sim_cpus = DEFAULT_SIM_CPUS.min(cluster::most_cpus(&chosen)).max(1);
    }
    let shot = &shot;
    let jobs = jobs(shot, &args.sbatch_args);
    if !chosen.is_empty() {
        for j in &jobs {
            cluster::check(&chosen, j.cpus, j.cpus_option, &j.step)?;
        }
    }
    if args.dry_run {
        print!("{}", dry_run(shot, &jobs));
        return Ok(());
    }
    report_skipped(shot, &jobs);
    if jobs.is_empty() {
        println!(
            "foam-farm: {}: every output is up to date; nothing submitted",
            shot.out.display()
        );
        return Ok(());
    }
    for d in [shot.out.join("farm"), shot.out.join("logs").join("status")] {
        std::fs::create_dir_all(&d)
            .with_context(|| format!("cannot create the folder {}", d.display()))?;
    }
    for j in &jobs {
        foam_formats::atomic::write_atomic(&j.script_path, j.script.as_bytes())
            .with_context(|| format!("cannot write the job script {}", j.script_path.display()))?;
    }
    let mut ids: Vec<String> = vec![];
    for j in &jobs {
        match sbatch(&j.sbatch_args(&ids)) {
            Ok(id) => {
                println!(
                    "foam-farm: submitted {} as job {id}: {} (logs {})",
                    j.step,
                    describe(shot, j),
                    j.log(&shot.out, &id, 0)
                        .with_file_name(if j.array {
                            format!("{}-{id}_*.log", j.step)
                        } else {
                            format!("{}-{id}.log", j.step)
                        })
                        .display()
                );
                ids.push(id);
            }
            Err(e) => {
                if !ids.is_empty() {
                    let _ = Command::new("scancel").args(&ids).status();
                    eprintln!(
                        "foam-farm: cancelled the jobs submitted before: {}",
                        ids.join(" ")
                    );
                }
                return Err(e);
            }
        }
    }
    if args.wait {
        wait(shot, &jobs, &ids, Duration::from_secs_f64(args.poll_s))
    } else {
        Ok(())
    }
}

fn describe(shot: &Shot, j: &Job) -> String {
    if j.array {
        format!(
            "{} tasks of up to {} frames ({}..{})",
            j.tasks.len(),
            shot.chunk,
            shot.first,
            shot.last
        )
    } else {
        format!("1 task (frames {}..{})", shot.first, shot.last)
    }
}

fn report_skipped(shot: &Shot, jobs: &[Job]) {
    let has = |s: &str| jobs.iter().any(|j| j.step == s);
    let mut steps = vec!["sim".to_string(), "geom".to_string()];
    for v in &shot.variants {
        steps.push(Stage::Render(v).step());
        if shot.whole() {
            steps.push(Stage::Sheet(v).step());
        }
    }
    for s in steps {
        if !has(&s) {
            println!("foam-farm: {s}: up to date, not submitted");
        }
    }
}

/// Runs sbatch; its job id (`--parsable` prints `id` or `id;cluster`).
fn sbatch(args: &[String]) -> Result<String> {
    let out = Command::new("sbatch")
        .args(args)
        .output()
        .with_context(|| {
            "cannot run sbatch (is Slurm's client installed and on PATH?)".to_string()
        })?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        bail!(
            "sbatch {} failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    let id = stdout.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        bail!(
            "sbatch {} printed {:?}, not a job id",
            args.join(" "),
            stdout.trim()
        );
    }
    Ok(id)
}

/// What `--dry-run` prints: a bash script that writes the job scripts and submits them
/// as `submit` would.
pub fn dry_run(shot: &Shot, jobs: &[Job]) -> String {
    let mut s = String::new();
    s.push_str("#!/bin/bash\n# foam-farm submit --dry-run: the job scripts and the sbatch commands that\n# submit them (running this does what foam-farm submit does, without --wait).\nset -eu\n");
    if jobs.is_empty() {
        s.push_str("# Every output is up to date: nothing to submit.\n");
        return s;
    }
    s.push_str(&format!(
        "mkdir -p {} {}\n",
        quote(utf8(&shot.out.join("farm")).unwrap_or_default()),
        quote(utf8(&shot.out.join("logs").join("status")).unwrap_or_default())
    ));
    let vars: Vec<String> = (0..jobs.len()).map(|k| format!("${{job{k}}}")).collect();
    for (k, j) in jobs.iter().enumerate() {
        s.push_str(&format!(
            "\n# {}: {}\ncat >{} <<'FOAM_FARM_SCRIPT'\n{}FOAM_FARM_SCRIPT\n",
            j.step,
            describe(shot, j),
            quote(utf8(&j.script_path).unwrap_or_default()),
            j.script
        ));
        let args: Vec<String> = j
            .sbatch_args(&vars)
            .iter()
            .map(|a| {
                // The dependency holds a shell variable: double quotes, not single.
                if a.starts_with("--dependency=") {
                    format!("\"{a}\"")
                } else {
                    quote(a)
                }
            })
            .collect();
        s.push_str(&format!("job{k}=$(sbatch {})\n", args.join(" ")));
        s.push_str(&format!("echo \"{}: job ${{job{k}}}\"\n", j.step));
    }
    s
}

/// A task's outcome, from its status file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Status {
    /// `ok`, `failed`, `requeued` or `running`.
    pub state: String,
    pub attempt: u32,
    pub exit: i32,
    pub log: String,
}

/// Parses a status line `STATE attempt=N exit=C frames=A..B log=PATH`.
pub fn parse_status(line: &str) -> Option<Status> {
    let line = line.trim_end_matches('\n');
    let (head, log) = line.split_once(" log=")?;
    let mut words = head.split(' ');
    let state = words.next()?.to_string();
    let mut attempt = None;
    let mut exit = None;
    for w in words {
        if let Some(v) = w.strip_prefix("attempt=") {
            attempt = v.parse().ok();
        } else if let Some(v) = w.strip_prefix("exit=") {
            exit = v.parse().ok();
        }
    }
    Some(Status {
        state,
        attempt: attempt?,
        exit: exit?,
        log: log.to_string(),
    })
}

fn read_status(p: &Path) -> Option<Status> {
    parse_status(&std::fs::read_to_string(p).ok()?)
}

/// A line of `squeue`: one job, an array's task, or an array's pending tasks.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Queued {
    /// The array's job id (the job id for a job that is not an array): what sbatch printed.
    pub array: String,
    /// `123`, `123_4` or `123_[5-9]`.
    pub id: String,
    pub state: String,
    pub reason: String,
}

/// `squeue --format=%F|%i|%T|%r` lines.
pub fn parse_queue(text: &str) -> Vec<Queued> {
    text.lines()
        .filter_map(|l| {
            let mut w = l.trim().splitn(4, '|');
            Some(Queued {
                array: w.next().filter(|a| !a.is_empty())?.to_string(),
                id: w.next()?.to_string(),
                state: w.next()?.to_string(),
                reason: w.next().unwrap_or("").to_string(),
            })
        })
        .collect()
}

/// This user's jobs still queued or running.
fn queued() -> Result<Vec<Queued>> {
    let out = Command::new("squeue")
        .args(["--me", "--noheader", "--format=%F|%i|%T|%r"])
        .output()
        .context("cannot run squeue")?;
    if !out.status.success() {
        bail!(
            "squeue failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        );
    }
    Ok(parse_queue(&String::from_utf8_lossy(&out.stdout)))
}

/// What a pending job's `reason` means when it cannot clear by itself (a request beyond
/// what the partition or its nodes allow, a dependency that can no longer be met): the
/// job would wait forever. `None` for the reasons that clear (Resources, Priority,
/// Dependency, BeginTime, a node down for a while, ...).
pub fn never_clears(reason: &str) -> Option<&'static str> {
    let r = reason.trim();
    Some(match r {
        "PartitionConfig" => "it asks for more than the partition's configuration allows",
        "PartitionNodeLimit" => "it asks for more nodes than the partition allows",
        "PartitionTimeLimit" => "its time limit is longer than the partition allows",
        "BadConstraints" => "no node of the partition has the features it asks for",
        "DependencyNeverSatisfied" => {
            "a job it depends on ended in a way that fails the dependency"
        }
        "InvalidAccount" => "its account is not valid",
        "InvalidQOS" => "its QOS is not valid",
        _ if r.starts_with("ReqNodeNotAvail")
            && r.split_once("UnavailableNodes:")
                .is_some_and(|(_, n)| n.trim().is_empty()) =>
        {
            "no node it may run on can run it"
        }
        _ => return None,
    })
}

/// Slurm's state and reason of each task of job `id`, while it still has the job
/// (`scontrol show job -o`); keyed by array task (0 for a job that is not an array).
fn slurm_states(id: &str) -> BTreeMap<usize, String> {
    let mut m = BTreeMap::new();
    let Ok(out) = Command::new("scontrol")
        .args(["show", "job", "-o", id])
        .output()
    else {
        return m;
    };
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let field = |k: &str| cluster::field(line, k);
        let task = field("ArrayTaskId")
            .and_then(|t| t.parse().ok())
            .unwrap_or(0);
        if let Some(state) = field("JobState") {
            let reason = field("Reason").unwrap_or_default();
            m.insert(task, format!("{state}, {reason}"));
        }
    }
    m
}

/// Waits for the submitted jobs, then prints the summary; an error if a task did not
/// end well or a frame is missing, or as soon as a job is pending for a reason that
/// cannot clear.
fn wait(shot: &Shot, jobs: &[Job], ids: &[String], poll: Duration) -> Result<()> {
    let total: usize = jobs.iter().map(|j| j.tasks.len()).sum();
    let mut failures = 0;
    let mut last_done = usize::MAX;
    loop {
        let left = match queued() {
            Ok(q) => {
                let ours: Vec<&Queued> = q.iter().filter(|j| ids.contains(&j.array)).collect();
                // The first such job in submission order (squeue's own order follows
                // priority), so the report names the stage that holds the rest up.
                if let Some((j, why)) = ids
                    .iter()
                    .flat_map(|id| ours.iter().filter(move |j| j.array == *id))
                    .filter(|j| j.state == "PENDING")
                    .find_map(|j| Some((j, never_clears(&j.reason)?)))
                {
                    let step = ids
                        .iter()
                        .position(|id| *id == j.array)
                        .map_or("?", |k| jobs[k].step.as_str());
                    bail!(
                        "job {} ({step}) can never start: Slurm holds it pending with reason {}: \
                         {why}. The shot's jobs are left in the queue (scancel {} removes them)",
                        j.id,
                        j.reason.trim(),
                        ids.join(" ")
                    );
                }
                ids.iter()
                    .filter(|id| ours.iter().any(|j| j.array == **id))
                    .count()
            }
            Err(e) => {
                failures += 1;
                if failures >= 30 {
                    return Err(e.context("the queue could not be read 30 times in a row"));
                }
                ids.len()
            }
        };
        if left > 0 {
            failures = 0;
        }
        let done = jobs
            .iter()
            .zip(ids)
            .map(|(j, id)| {
                (0..j.tasks.len())
                    .filter(|&t| {
                        read_status(&j.status(&shot.out, id, t))
                            .is_some_and(|s| s.state == "ok" || s.state == "failed")
                    })
                    .count()
            })
            .sum::<usize>();
        if done != last_done {
            println!("foam-farm: {done}/{total} tasks finished");
            last_done = done;
        }
        if left == 0 {
            break;
        }
        std::thread::sleep(poll);
    }
    summary(shot, jobs, ids)
}

fn summary(shot: &Shot, jobs: &[Job], ids: &[String]) -> Result<()> {
    println!(
        "foam-farm: summary of {} -> {}",
        shot.dir.display(),
        shot.out.display()
    );
    let mut bad = 0;
    for (j, id) in jobs.iter().zip(ids) {
        let mut ok = 0;
        let mut requeued = 0;
        let mut lines = vec![];
        let mut slurm: Option<BTreeMap<usize, String>> = None;
        for (t, (a, b)) in j.tasks.iter().enumerate() {
            let log = j.log(&shot.out, id, t);
            match read_status(&j.status(&shot.out, id, t)) {
                Some(s) if s.state == "ok" => {
                    ok += 1;
                    if s.attempt > 1 {
                        requeued += 1;
                    }
                }
                Some(s) if s.state == "failed" => {
                    bad += 1;
                    lines.push(format!(
                        "    FAILED task {t} (frames {a}..{b}): exit {} on attempt {}; log {}",
                        s.exit, s.attempt, s.log
                    ));
                }
                other => {
                    bad += 1;
                    let slurm = slurm.get_or_insert_with(|| slurm_states(id));
                    let state = slurm
                        .get(&t)
                        .map(|s| format!(" (Slurm: {s})"))
                        .unwrap_or_default();
                    let seen = match other {
                        Some(s) => format!("last seen {} on attempt {}", s.state, s.attempt),
                        None => "never started".to_string(),
                    };
                    lines.push(format!(
                        "    DID NOT FINISH task {t} (frames {a}..{b}): {seen}{state}; log {}",
                        log.display()
                    ));
                }
            }
        }
        let n = j.tasks.len();
        let again = if requeued > 0 {
            format!(" ({requeued} after a requeue)")
        } else {
            String::new()
        };
        println!(
            "  {:<20} job {id}: {ok}/{n} task{} done{again}",
            j.step,
            if n == 1 { "" } else { "s" }
        );
        for l in lines {
            println!("{l}");
        }
    }
    if bad > 0 {
        bail!(
            "{bad} task{} did not end well (see the summary above and their logs)",
            if bad == 1 { "" } else { "s" }
        );
    }
    let mut missing = vec![];
    for v in &shot.variants {
        for f in shot.first..=shot.last {
            let p = shot.png(v, f);
            if !p.is_file() {
                missing.push(p);
            }
        }
        if shot.whole() && !v.sheet(&shot.out).is_file() {
            missing.push(v.sheet(&shot.out));
        }
    }
    if let Some(p) = missing.first() {
        bail!(
            "every task ended well, yet {} output{} missing, the first {}",
            missing.len(),
            if missing.len() == 1 { " is" } else { "s are" },
            p.display()
        );
    }
    let dirs: Vec<String> = shot
        .variants
        .iter()
        .map(|v| v.frames_dir(&shot.out).display().to_string())
        .collect();
    println!("foam-farm: shot done: frames in {}", dirs.join(", "));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_lines_parse_back() {
        let s =
            parse_status("failed attempt=2 exit=137 frames=3..5 log=/o/logs/a b.log\n").unwrap();
        assert_eq!(
            s,
            Status {
                state: "failed".into(),
                attempt: 2,
                exit: 137,
                log: "/o/logs/a b.log".into()
            }
        );
        assert_eq!(
            parse_status("ok attempt=1 exit=0 frames=0..0 log=x")
                .unwrap()
                .state,
            "ok"
        );
        assert!(parse_status("ok attempt=1").is_none());
        assert!(parse_status("").is_none());
    }

    #[test]
    fn pending_reasons_that_never_clear_are_told_apart() {
        let q = parse_queue(
            "41|41|PENDING|PartitionConfig\n42|42_[0-2]|PENDING|Dependency\n\
             43|43_1|RUNNING|None\n44|44|PENDING|ReqNodeNotAvail, UnavailableNodes:\n\n",
        );
        assert_eq!(q.len(), 4);
        assert_eq!(
            q[1],
            Queued {
                array: "42".into(),
                id: "42_[0-2]".into(),
                state: "PENDING".into(),
                reason: "Dependency".into()
            }
        );
        let never: Vec<bool> = q
            .iter()
            .map(|j| never_clears(&j.reason).is_some())
            .collect();
        assert_eq!(never, [true, false, false, true]);
        for r in [
            "PartitionNodeLimit",
            "PartitionTimeLimit",
            "BadConstraints",
            "DependencyNeverSatisfied",
        ] {
            assert!(never_clears(r).is_some(), "{r}");
        }
        for r in [
            "Resources",
            "Priority",
            "BeginTime",
            "ReqNodeNotAvail, UnavailableNodes:node[1-2]",
            "ReqNodeNotAvail, Reserved for maintenance",
            "",
        ] {
            assert!(never_clears(r).is_none(), "{r}");
        }
    }
}
