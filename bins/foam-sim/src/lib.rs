//! `foam-sim`: reads `scene.toml`, simulates, and writes every frame as `foam.bubbles/1`.

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use foam_cli::Progress;
use foam_core::{BubbleFrame, GeomObject};
use foam_dynamics::{RunStats, Seeded, SimError, Simulation};
use foam_formats::bubbles::{
    film_columns, read_seed_table, written_schema, BubblesMeta, BubblesReader, BubblesWriter,
    Encoding, FrameInfo, LIQUID_FRACTION,
};
use foam_formats::meta::{content_hash, producer};
use foam_scene::{Scene, SourceKind};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

mod checkpoint;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Parquet,
    Mcap,
    Both,
}

impl Format {
    /// The encodings written, in the order their files are finished and named.
    fn encodings(self) -> &'static [Encoding] {
        match self {
            Format::Parquet => &[Encoding::Parquet],
            Format::Mcap => &[Encoding::Mcap],
            Format::Both => &[Encoding::Parquet, Encoding::Mcap],
        }
    }
}

/// Simulate a liquid foam (Kück et al. 2002, §4) and write every frame.
///
/// Writes DIR/bubbles.parquet and/or DIR/bubbles.mcap (schema foam.bubbles/1, or 1.1 with
/// the film columns when the scene has a film model, `[films]`; see
/// schemas/foam.bubbles.md). Files appear under their final names only when the run
/// completes; a run that fails keeps the frames done so far in
/// DIR/bubbles.partial.parquet / .partial.mcap and exits 1.
///
/// Exit codes: 0 ok, 1 failure, 2 usage, 3 unsupported file version, 130 interrupted
/// (the frames done so far kept, as above; continue with --resume).
#[derive(Debug, Parser)]
#[command(name = "foam-sim", version)]
pub struct Args {
    /// The scene (TOML, format = "foam.scene/1"); see docs/inputs.md for every key.
    #[arg(long, value_name = "FILE")]
    pub scene: PathBuf,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Which encodings to write.
    #[arg(long, value_enum, default_value_t = Format::Both)]
    pub format: Format,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS). Output bytes do not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = foam_cli::parse_threads)]
    pub threads: Option<usize>,
    /// No progress and no summary line (a --resume that starts from frame 0 still says
    /// why, in one line).
    #[arg(long)]
    pub quiet: bool,
    /// Make the outputs reusing what DIR holds, as a make recipe wants: if DIR already
    /// holds complete outputs of these inputs (the scene text and source files, by the
    /// input hash in the files' `foam` metadata) in every --format asked for, do nothing
    /// and exit 0, leaving them untouched. Else continue from the checkpoint in
    /// DIR/.resume that a stopped run (killed, interrupted, out of power) left, to the
    /// bytes an uninterrupted run gives; with no checkpoint, or one of other inputs
    /// (another scene or other source files: it is discarded), start from frame 0 and say
    /// so on stderr, even with --quiet. A checkpoint of these inputs that cannot be
    /// continued (damaged, or written by another foam-sim version) is an error.
    #[arg(long)]
    pub resume: bool,
    /// Seconds of wall time between checkpoints (0: after every frame). A checkpoint
    /// holds the frames done since the last one and the whole state.
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0, value_parser = parse_seconds)]
    pub checkpoint_s: f64,
}

/// The `--checkpoint-s` value parser: a finite number of seconds >= 0 (else exit 2).
fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("expected a number of seconds >= 0, found {s:?}")),
    }
}

/// The bubbles of each file source, by source index.
type Seeds = BTreeMap<usize, Vec<Seeded>>;

/// What a run reads besides the file sources' bubbles: the scene, its text, and the hash
/// of both with the sources' contents, which names the run's inputs.
struct Inputs {
    scene: Scene,
    scene_text: String,
    hash: String,
}

impl Inputs {
    fn read(path: &Path) -> Result<(Inputs, Seeds)> {
        let scene_text = foam_scene::read_text(path)?;
        let scene = Scene::from_file(path)?;
        let (seeds, seed_hashes) = load_seeds(&scene)?;
        let mut hash_input = scene_text.clone().into_bytes();
        for h in &seed_hashes {
            hash_input.extend_from_slice(h.as_bytes());
        }
        let hash = content_hash(&hash_input);
        let inputs = Inputs {
            scene,
            scene_text,
            hash,
        };
        Ok((inputs, seeds))
    }

    /// Whether the scene ages its bubbles (then the files and the summary count what
    /// aging did).
    fn ages(&self) -> bool {
        self.scene.aging.is_on() || self.scene.films.is_on()
    }
}

/// Loads each file source's table; returns the bubbles and the sources' content hashes.
fn load_seeds(scene: &Scene) -> Result<(Seeds, Vec<String>)> {
    let mut seeds = BTreeMap::new();
    let mut hashes = vec![];
    for (k, s) in scene.sources.iter().enumerate() {
        if let SourceKind::File { path, frame } = &s.kind {
            let t =
                read_seed_table(path, *frame).with_context(|| format!("source \"{}\"", s.name))?;
            let bytes =
                std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
            hashes.push(content_hash(&bytes));
            let rows = (0..t.pos.len())
                .map(|i| Seeded {
                    pos: t.pos[i],
                    radius: t.radius[i],
                    vel: t.vel[i],
                })
                .collect();
            seeds.insert(k, rows);
        }
    }
    Ok((seeds, hashes))
}

/// Whether DIR holds every output `encodings` asks for, complete and made from the inputs
/// hashed `input_hash`: then a resume has nothing to do. An output that cannot be read
/// is not done.
fn already_done(out: &Path, encodings: &[Encoding], input_hash: &str, frames: u32) -> bool {
    encodings.iter().all(|e| {
        BubblesReader::open(&e.run_file(out)).is_ok_and(|r| {
            let m = r.meta();
            m.complete && m.input_hash == input_hash && m.frames.len() == frames as usize
        })
    })
}

/// The run's output as it grows: its files, and the index of the frames written.
struct Output<'a> {
    scene: &'a Scene,
    files: BubblesWriter,
    frames: Vec<FrameInfo>,
}

impl Output<'_> {
    fn write(&mut self, frame: &BubbleFrame) -> Result<()> {
        let objects: Vec<GeomObject> = self
            .scene
            .objects
            .iter()
            .map(|o| GeomObject {
                name: o.name.clone(),
                shape: o.shape_at(frame.time_s),
                visible: o.visible,
            })
            .collect();
        self.files.write_frame(frame, &objects)?;
        self.frames.push(FrameInfo::of(frame));
        Ok(())
    }
}

/// How the frame loop ended.
struct Ending {
    /// The simulation failed (numerically): the frames before are kept.
    failure: Option<SimError>,
    /// Stopped by a signal, after a checkpoint.
    interrupted: bool,
    /// The bubbles of the last frame made.
    bubbles_last: usize,
}

impl Ending {
    fn stopped(&self) -> bool {
        self.failure.is_some() || self.interrupted
    }
}

pub fn run(args: &Args) -> Result<()> {
    foam_cli::init_threads(args.threads)?;
    let (inputs, seeds) = Inputs::read(&args.scene)?;
    let encodings = args.format.encodings();
    if args.resume && already_done(&args.out, encodings, &inputs.hash, inputs.scene.time.frames) {
        if !args.quiet {
            let done: Vec<String> = encodings
                .iter()
                .map(|e| e.run_file(&args.out).display().to_string())
                .collect();
            eprintln!(
                "foam-sim: nothing to do: {} already complete for these inputs",
                done.join(", ")
            );
        }
        return Ok(());
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output folder {}", args.out.display()))?;
    foam_formats::atomic::remove_stale_temps(&args.out);
    // With a film model every frame carries the film columns, with a drainage model the
    // liquid fraction; without, none does.
    let mut optional = film_columns(inputs.scene.films.is_on()).to_vec();
    if inputs.scene.drainage.is_on() {
        optional.push(LIQUID_FRACTION);
    }
    let total = inputs.scene.time.frames;
    let mut out = Output {
        scene: &inputs.scene,
        files: BubblesWriter::create(&args.out, encodings, &optional)?,
        // Grown as frames are made: `time.frames` may be up to 2^32 - 1, and reserving for
        // all of them up front aborted the process (96 GB for 4e9 frames).
        frames: Vec::with_capacity((total as usize).min(1 << 12)),
    };
    let mut progress = Progress::new("foam-sim", total as u64, "frames", args.quiet);
    let (mut sim, segments) = start(args, &inputs, seeds, &mut out)?;
    let steps_before = sim.stats().bubble_steps;
    let ending = simulate(
        args,
        &inputs.hash,
        &mut sim,
        segments,
        &mut out,
        &mut progress,
    )?;
    let st = sim.stats();
    let meta = bubbles_meta(args, &inputs, &optional, &st, &ending, out.frames);
    let written: Vec<String> = out
        .files
        .finish(&meta)?
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    let written = written.join(", ");
    if ending.interrupted {
        return Err(anyhow::Error::new(foam_cli::Interrupted(format!(
            "stopped after frame {}: {} frames kept in {written}; continue with --resume",
            meta.frames.len().saturating_sub(1),
            meta.frames.len(),
        ))));
    }
    // A complete run, or one that failed numerically: its checkpoint would only lead back
    // to the same place.
    checkpoint::clear(&args.out)?;
    if let Some(e) = ending.failure {
        return Err(anyhow::Error::new(e)
            .context(format!("{} frames kept in {written}", meta.frames.len())));
    }
    let secs = progress.started.elapsed().as_secs_f64();
    let aged = if inputs.ages() {
        format!(
            " ({} dissolved, {} merged, {} burst)",
            st.dissolved, st.merged, st.burst
        )
    } else {
        String::new()
    };
    progress.finish(&format!(
        "{} frames, {} bubbles at the end{aged}, {} substeps, {:.0} bubble-steps/s, {:.2} s -> {written}",
        meta.frames.len(),
        ending.bubbles_last,
        st.substeps,
        (st.bubble_steps - steps_before) as f64 / secs.max(1e-9),
        secs,
    ));
    Ok(())
}

/// The simulation from where this run starts, with the checkpoint's segments (to which
/// each new checkpoint adds one): with `--resume`, a checkpoint's, whose frames are
/// written again first; else, or with no checkpoint of these inputs (said so), frame 0.
fn start(
    args: &Args,
    inputs: &Inputs,
    seeds: Seeds,
    out: &mut Output,
) -> Result<(Simulation, Vec<String>)> {
    let found = if args.resume {
        checkpoint::load(&args.out, &inputs.hash)?
    } else {
        checkpoint::Found::Nothing
    };
    match found {
        checkpoint::Found::Resumable(saved, done) => {
            let saved = *saved;
            for f in &done {
                out.write(f)?;
            }
            let sim = Simulation::restore(&inputs.scene, seeds, saved.state)
                .map_err(anyhow::Error::new)
                .with_context(|| {
                    format!(
                        "cannot continue the checkpoint {}",
                        checkpoint::state_path(&args.out).display()
                    )
                })?;
            Ok((sim, saved.segments))
        }
        start_over @ (checkpoint::Found::Nothing | checkpoint::Found::OtherInputs) => {
            if args.resume {
                let d = checkpoint::dir(&args.out).display().to_string();
                let why = if matches!(start_over, checkpoint::Found::OtherInputs) {
                    format!("the checkpoint in {d} is of other inputs (another scene or other source files): discarding it")
                } else {
                    format!("no checkpoint in {d}")
                };
                eprintln!("foam-sim: --resume: {why}; starting from frame 0");
            }
            checkpoint::clear(&args.out)?;
            let sim = Simulation::new(&inputs.scene, seeds).map_err(anyhow::Error::new)?;
            Ok((sim, vec![]))
        }
    }
}

/// Makes the frames left, writing each, with a checkpoint every `--checkpoint-s` of wall
/// time and when interrupted (then the loop stops); a failed frame ends the loop too.
fn simulate(
    args: &Args,
    input_hash: &str,
    sim: &mut Simulation,
    mut segments: Vec<String>,
    out: &mut Output,
    progress: &mut Progress,
) -> Result<Ending> {
    let mut pending: Vec<BubbleFrame> = vec![];
    let mut last_checkpoint = Instant::now();
    let mut ending = Ending {
        failure: None,
        interrupted: false,
        bubbles_last: 0,
    };
    while !sim.is_done() {
        let frame = match sim.next_frame() {
            Ok(f) => f,
            Err(e) => {
                ending.failure = Some(e);
                break;
            }
        };
        out.write(&frame)?;
        ending.bubbles_last = frame.len();
        progress.set(
            out.frames.len() as u64,
            &format!("t = {:.3} s, {} bubbles", frame.time_s, frame.len()),
        );
        pending.push(frame);
        ending.interrupted = foam_cli::interrupted();
        let due = last_checkpoint.elapsed().as_secs_f64() >= args.checkpoint_s;
        if (due || ending.interrupted) && !sim.is_done() {
            checkpoint::save(&args.out, input_hash, &mut segments, sim.state(), &pending)?;
            pending.clear();
            last_checkpoint = Instant::now();
        }
        if ending.interrupted {
            break;
        }
    }
    Ok(ending)
}

/// The `foam` entry of the run's files.
fn bubbles_meta(
    args: &Args,
    inputs: &Inputs,
    optional: &[&str],
    st: &RunStats,
    ending: &Ending,
    frames: Vec<FrameInfo>,
) -> BubblesMeta {
    let mut meta = BubblesMeta {
        schema: written_schema(optional),
        producer: producer("foam-sim"),
        input_hash: inputs.hash.clone(),
        substeps: st.substeps,
        complete: !ending.stopped(),
        error: ending.failure.as_ref().map(|e| e.to_string()),
        scene_file: args.scene.display().to_string(),
        scene: inputs.scene_text.clone(),
        frames,
        stats: serde_json::json!({
            "solves": st.solves,
            "cg_iterations": st.cg_iterations,
            "worst_relative_residual": st.worst_relative_residual,
            "unconverged_solves": st.unconverged_solves,
            "neighbour_builds": st.neighbour_builds,
            "bubble_steps": st.bubble_steps,
            "created": st.created,
            "ruptured": st.ruptured,
        }),
    };
    // Aging's counters, only where the scene ages (files of other scenes keep their bytes).
    if inputs.ages() {
        meta.stats["dissolved"] = st.dissolved.into();
        meta.stats["merged"] = st.merged.into();
        meta.stats["burst"] = st.burst.into();
        meta.stats["gas_dissolved"] = st.gas_dissolved.into();
        meta.stats["gas_burst"] = st.gas_burst.into();
        meta.stats["gas_vented"] = st.gas_vented.into();
    }
    meta
}
