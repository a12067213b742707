//! `foam-sim`: reads `scene.toml`, simulates, and writes every frame as `foam.bubbles/1`.

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use foam_core::{BubbleFrame, GeomObject};
use foam_dynamics::{Seeded, SimError, Simulation};
use foam_formats::bubbles::{
    film_columns, read_seed_table, written_schema, BubblesMeta, BubblesReader, FrameInfo,
    McapFrameWriter, ParquetFrameWriter,
};
use foam_formats::meta::{content_hash, producer};
use foam_scene::{Scene, SourceKind};
use std::collections::BTreeMap;

mod checkpoint;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Format {
    Parquet,
    Mcap,
    Both,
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

/// The final and partial names of an output.
fn names(out: &Path, ext: &str) -> (PathBuf, PathBuf) {
    (
        out.join(format!("bubbles.{ext}")),
        out.join(format!("bubbles.partial.{ext}")),
    )
}

/// The bubbles of each file source by source index, and the sources' content hashes.
type Seeds = (BTreeMap<usize, Vec<Seeded>>, Vec<String>);

/// Loads each file source's table.
fn load_seeds(scene: &Scene) -> Result<Seeds> {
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

/// Whether DIR holds every output `exts` asks for, complete and made from the inputs
/// hashed `input_hash`: then a resume has nothing to do. An output that cannot be read
/// is not done.
fn already_done(out: &Path, exts: &[&str], input_hash: &str, frames: u32) -> bool {
    exts.iter().all(|ext| {
        BubblesReader::open(&names(out, ext).0).is_ok_and(|r| {
            let m = r.meta();
            m.complete && m.input_hash == input_hash && m.frames.len() == frames as usize
        })
    })
}

enum Writer {
    Parquet(Box<ParquetFrameWriter>),
    Mcap(Box<McapFrameWriter>),
}

pub fn run(args: &Args) -> Result<()> {
    foam_cli::init_threads(args.threads)?;
    let scene_text = foam_scene::read_text(&args.scene)?;
    let scene = Scene::from_file(&args.scene)?;
    let (seeds, seed_hashes) = load_seeds(&scene)?;
    let mut hash_input = scene_text.clone().into_bytes();
    for h in &seed_hashes {
        hash_input.extend_from_slice(h.as_bytes());
    }
    let input_hash = content_hash(&hash_input);
    let exts: &[&str] = match args.format {
        Format::Parquet => &["parquet"],
        Format::Mcap => &["mcap"],
        Format::Both => &["parquet", "mcap"],
    };
    if args.resume && already_done(&args.out, exts, &input_hash, scene.time.frames) {
        if !args.quiet {
            let done: Vec<String> = exts
                .iter()
                .map(|ext| names(&args.out, ext).0.display().to_string())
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
    // With a film model every frame carries the film columns; without, none does.
    let optional = film_columns(scene.films.is_on());
    let mut writers = vec![];
    for ext in exts {
        let (final_path, _) = names(&args.out, ext);
        writers.push(match *ext {
            "parquet" => Writer::Parquet(Box::new(ParquetFrameWriter::create_with_optional(
                &final_path,
                optional,
            )?)),
            _ => Writer::Mcap(Box::new(McapFrameWriter::create_with_optional(
                &final_path,
                optional,
            )?)),
        });
    }

    let total = scene.time.frames;
    let mut progress = foam_cli::Progress::new("foam-sim", total as u64, "frames", args.quiet);
    // Grown as frames are made: `time.frames` may be up to 2^32 - 1, and reserving for all
    // of them up front aborted the process (96 GB for 4e9 frames).
    let mut frames: Vec<FrameInfo> = Vec::with_capacity((total as usize).min(1 << 12));
    let found = if args.resume {
        checkpoint::load(&args.out, &input_hash)?
    } else {
        checkpoint::Found::Nothing
    };
    // The checkpoint's segments, to which each new checkpoint adds one.
    let (mut sim, mut segments) = match found {
        checkpoint::Found::Resumable(saved, done) => {
            let saved = *saved;
            for f in &done {
                write_frame(&mut writers, f, &scene)?;
                frames.push(FrameInfo::of(f));
            }
            let sim = Simulation::restore(&scene, seeds, saved.state)
                .map_err(anyhow::Error::new)
                .with_context(|| {
                    format!(
                        "cannot continue the checkpoint {}",
                        checkpoint::state_path(&args.out).display()
                    )
                })?;
            (sim, saved.segments)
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
            let sim = Simulation::new(&scene, seeds).map_err(anyhow::Error::new)?;
            (sim, vec![])
        }
    };
    let steps_before = sim.stats().bubble_steps;
    let mut pending: Vec<foam_core::BubbleFrame> = vec![];
    let mut last_checkpoint = std::time::Instant::now();
    let mut failure: Option<SimError> = None;
    let mut interrupted = false;
    let mut bubbles_last = 0;
    while !sim.is_done() {
        let frame = match sim.next_frame() {
            Ok(f) => f,
            Err(e) => {
                failure = Some(e);
                break;
            }
        };
        write_frame(&mut writers, &frame, &scene)?;
        frames.push(FrameInfo::of(&frame));
        bubbles_last = frame.len();
        progress.set(
            frames.len() as u64,
            &format!("t = {:.3} s, {} bubbles", frame.time_s, frame.len()),
        );
        pending.push(frame);
        interrupted = foam_cli::interrupted();
        let due = last_checkpoint.elapsed().as_secs_f64() >= args.checkpoint_s;
        if (due || interrupted) && !sim.is_done() {
            checkpoint::save(&args.out, &input_hash, &mut segments, sim.state(), &pending)?;
            pending.clear();
            last_checkpoint = std::time::Instant::now();
        }
        if interrupted {
            break;
        }
    }
    let st = sim.stats();
    let mut meta = BubblesMeta {
        schema: written_schema(optional),
        producer: producer("foam-sim"),
        input_hash,
        substeps: st.substeps,
        complete: failure.is_none() && !interrupted,
        error: failure.as_ref().map(|e| e.to_string()),
        scene_file: args.scene.display().to_string(),
        scene: scene_text,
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
    if scene.aging.is_on() || scene.films.is_on() {
        meta.stats["dissolved"] = st.dissolved.into();
        meta.stats["merged"] = st.merged.into();
        meta.stats["burst"] = st.burst.into();
        meta.stats["gas_dissolved"] = st.gas_dissolved.into();
        meta.stats["gas_burst"] = st.gas_burst.into();
        meta.stats["gas_vented"] = st.gas_vented.into();
    }
    let mut written = vec![];
    for (w, ext) in writers.into_iter().zip(exts) {
        let (final_path, partial_path) = names(&args.out, ext);
        let stopped = failure.is_some() || interrupted;
        let dest = if stopped { &partial_path } else { &final_path };
        match w {
            Writer::Parquet(w) => w.finish(&meta, dest)?,
            Writer::Mcap(w) => w.finish(&meta, dest)?,
        }
        // The other name's file is of an earlier run: a final-named one would now describe
        // another scene, a partial one is superseded by the complete file.
        let stale = if stopped { &final_path } else { &partial_path };
        if stale.exists() {
            std::fs::remove_file(stale)
                .with_context(|| format!("cannot remove the stale {}", stale.display()))?;
        }
        written.push(dest.display().to_string());
    }
    if interrupted {
        return Err(anyhow::Error::new(foam_cli::Interrupted(format!(
            "stopped after frame {}: {} frames kept in {}; continue with --resume",
            meta.frames.len().saturating_sub(1),
            meta.frames.len(),
            written.join(", ")
        ))));
    }
    // A complete run, or one that failed numerically: its checkpoint would only lead back
    // to the same place.
    checkpoint::clear(&args.out)?;
    if let Some(e) = failure {
        return Err(anyhow::Error::new(e).context(format!(
            "{} frames kept in {}",
            meta.frames.len(),
            written.join(", ")
        )));
    }
    let secs = progress.started.elapsed().as_secs_f64();
    let aged = if scene.aging.is_on() || scene.films.is_on() {
        format!(
            " ({} dissolved, {} merged, {} burst)",
            st.dissolved, st.merged, st.burst
        )
    } else {
        String::new()
    };
    progress.finish(&format!(
        "{} frames, {} bubbles at the end{aged}, {} substeps, {:.0} bubble-steps/s, {:.2} s -> {}",
        meta.frames.len(),
        bubbles_last,
        st.substeps,
        (st.bubble_steps - steps_before) as f64 / secs.max(1e-9),
        secs,
        written.join(", ")
    ));
    Ok(())
}

fn write_frame(writers: &mut [Writer], frame: &BubbleFrame, scene: &Scene) -> Result<()> {
    for w in writers {
        match w {
            Writer::Parquet(w) => w.write_frame(frame)?,
            Writer::Mcap(w) => {
                let objects: Vec<GeomObject> = scene
                    .objects
                    .iter()
                    .map(|o| GeomObject {
                        name: o.name.clone(),
                        shape: o.shape_at(frame.time_s),
                        visible: o.visible,
                    })
                    .collect();
                w.write_frame(frame, &objects)?
            }
        }
    }
    Ok(())
}
