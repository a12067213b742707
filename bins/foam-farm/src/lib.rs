//! `foam-farm`: a shot (a `pipelines/SHOT` folder) on the engines farms already have.
//!
//! - [`stages`]: the stage table, `pipelines/common.mk`'s rules once: each stage's
//!   output, per-frame inputs and command line (held equal to common.mk by a test).
//! - [`shot`]: the shot, its frames, its render variants and the stage binaries, checked
//!   before anything is submitted; whether a stage's outputs are up to date.
//! - [`script`]: the bash of each stage's task (the table's up-to-date checks and command
//!   lines), with the Slurm task wrapper (frames of an array task, status file, one
//!   requeue) or the OpenJD one.
//! - [`cluster`]: what the Slurm cluster's partitions offer a job (asked of scontrol), so
//!   a job that could never run is refused at submit.
//! - [`slurm`]: the `sbatch` commands (a job for the simulation, job arrays for geometry
//!   and rendering, `aftercorr` between them), submission and `--wait`.
//! - [`openjd`]: the Open Job Description template (steps Sim, Geometry, Render, Sheet).

pub mod cluster;
pub mod openjd;
pub mod script;
pub mod shot;
pub mod slurm;
pub mod stages;

use anyhow::Result;
use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// Run a shot on a farm: Slurm through sbatch, or any manager that reads Open Job
/// Description (AWS Deadline Cloud, `openjd run` locally).
///
/// A shot is a folder with scene.toml, view.toml and shader.toml (pipelines/SHOT).
/// The stages run the same command lines as pipelines/common.mk, so the frames are
/// byte-identical to those `make` writes and land in the same layout:
///   OUT/sim/bubbles.parquet (+ .mcap), OUT/geom/NNNN.parquet,
///   OUT/frames/NNNN.png (+ .exr) for the shot's shader.toml,
///   OUT/frames/STEM/NNNN.png (+ .exr) for any other shader file (STEM: its file stem),
///   OUT/contact-sheet.png (contact-sheet-STEM.png), when every frame is asked for.
/// The farm's own files: OUT/farm/ (job scripts, the template), OUT/logs/ (one log per
/// task), OUT/logs/status/ (one status file per task).
///
/// Up to date as with make: a stage whose outputs are newer than their inputs (and than
/// the stage binary) is not submitted, and inside each task every frame is checked again
/// before it is made, so a later submit with one more --shader renders only that variant.
///
/// Exit codes: 0 ok (with --wait: every task done); 1 failure (a shot file missing or
/// invalid, named; a job no node of the partition can run; sbatch refused a job; with
/// --wait, a task that failed after its one requeue, never ran, or waits for what cannot
/// come); 2 usage (--chunk 0, --frames 5..2); 3 an input's `format` of
/// another major version; 130 interrupted (submitted jobs keep running).
#[derive(Debug, Parser)]
#[command(name = "foam-farm", version)]
pub struct Args {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Submit the shot to Slurm with sbatch (found on PATH).
    ///
    /// Jobs: the simulation as one job of --sim-cpus cores (only when its output is not up
    /// to date); geometry as a job array of --chunk frames per task after it (afterok);
    /// each render variant as a job array whose task i starts when geometry task i is done
    /// (aftercorr), so the first frames are rendered long before the last geometry; a
    /// contact sheet per variant after its frames. Every job is submitted with --requeue;
    /// a task whose stage fails requeues itself once (scontrol requeue), and a second
    /// failure is final: the task's status file names its log, and the jobs that depend on
    /// it are cancelled (--kill-on-invalid-dep=yes).
    Submit(SubmitArgs),
    /// Write an Open Job Description template (JSON, jobtemplate-2023-09) of the shot.
    ///
    /// Steps Sim, Geometry, Render (a task per variant and chunk of frames) and Sheet,
    /// each depending on the one before. The tasks run the same scripts as the Slurm
    /// tasks (each checks what is up to date). `openjd check` accepts it, `openjd run
    /// TEMPLATE --step Sheet --run-dependencies` runs it here; AWS Deadline Cloud reads it
    /// (the workers must see the shot, OUT and the binaries at the same paths).
    Openjd(OpenjdArgs),
}

/// What both subcommands take.
#[derive(Clone, Debug, clap::Args)]
pub struct ShotArgs {
    /// The shot folder (scene.toml, view.toml, shader.toml), as in pipelines/SHOT.
    #[arg(long, value_name = "DIR")]
    pub shot: PathBuf,
    /// The output folder (the same layout as make's OUT; created if missing). Farm nodes
    /// must see it at the same path.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Frames A..B of the shot, both ends included (default: all of scene.toml's
    /// time.frames). The contact sheet is made only for the whole shot.
    #[arg(long, value_name = "A..B", value_parser = foam_cli::parse_frame_range)]
    pub frames: Option<(u32, u32)>,
    /// Frames per task (geometry and render tasks alike; at least 1).
    #[arg(long, value_name = "N", default_value_t = 10,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub chunk: u32,
    /// A shader file to render with; repeat for more variants. The shot's own shader.toml
    /// renders into OUT/frames, any other file into OUT/frames/STEM (its stem). Default: the
    /// shot's shader.toml alone.
    #[arg(long = "shader", value_name = "FILE")]
    pub shaders: Vec<PathBuf>,
    /// Samples per pixel for every render, in place of view.toml's image.samples (as
    /// make's SAMPLES; 1 to 4096).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub samples: Option<u32>,
    /// Cores of the simulation's job (its --threads). Default: 4, or for submit the most
    /// CPUs a node of the job's partition offers when that is fewer (asked of the cluster
    /// with scontrol). submit refuses a count no node of the partition has.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
    pub sim_cpus: Option<u32>,
    /// Cores of each geometry and render task (their --threads; submit refuses a count
    /// no node of the partition has).
    #[arg(long, value_name = "N", default_value_t = 1,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub task_cpus: u32,
    /// The folder of foam-sim, foam-geom, foam-render and foam-sheet (default:
    /// FOAM_FARM_BIN, else foam-farm's own folder). Written into the jobs as an absolute
    /// path: farm nodes must see it there.
    #[arg(long, value_name = "DIR")]
    pub bin: Option<PathBuf>,
}

#[derive(Clone, Debug, clap::Args)]
pub struct SubmitArgs {
    #[command(flatten)]
    pub shot: ShotArgs,
    /// An extra sbatch option for every job (--sbatch-arg=--partition=render); repeat
    /// for more.
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// Wait until every task has finished, print a summary, and exit 1 if any failed; or
    /// exit 1 as soon as a job waits for something that cannot come (Slurm's pending
    /// reasons PartitionConfig, PartitionTimeLimit, BadConstraints,
    /// DependencyNeverSatisfied, ...), naming the job and the reason.
    #[arg(long)]
    pub wait: bool,
    /// Print the job scripts and sbatch commands (as a bash script that would submit
    /// them) instead of submitting; writes nothing.
    #[arg(long, conflicts_with = "wait")]
    pub dry_run: bool,
    /// Seconds between two looks at the queue under --wait.
    #[arg(long, value_name = "S", default_value_t = 2.0, value_parser = parse_poll)]
    pub poll_s: f64,
}

#[derive(Clone, Debug, clap::Args)]
pub struct OpenjdArgs {
    #[command(flatten)]
    pub shot: ShotArgs,
    /// Where the template goes (default OUT/farm/job.json).
    #[arg(long, value_name = "FILE")]
    pub template: Option<PathBuf>,
}

fn parse_poll(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if (0.1..=600.0).contains(&v) => Ok(v),
        _ => Err(format!("expected 0.1 to 600 seconds, found {s:?}")),
    }
}

pub fn run(args: &Args) -> Result<()> {
    match &args.command {
        Command::Submit(a) => {
            let shot = shot::Shot::load(&a.shot)?;
            slurm::submit(&shot, a)
        }
        Command::Openjd(a) => {
            let shot = shot::Shot::load(&a.shot)?;
            let path = a
                .template
                .clone()
                .unwrap_or_else(|| shot.out.join("farm").join("job.json"));
            openjd::write(&shot, &path)?;
            println!("{}", path.display());
            Ok(())
        }
    }
}
