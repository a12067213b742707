//! Checkpoints for `--resume`: at frame boundaries, the frames done since the last
//! checkpoint go into a segment file (a complete foam.bubbles/1 Parquet, with the film
//! columns when the frames carry films, so a resumed run writes them again) and the
//! simulation's [`State`] into `state.json`, both written atomically under `DIR/.resume/`.
//! A resumed run re-encodes the segments' frames and continues from the state, so its
//! output is byte-identical to an uninterrupted run's.
//!
//! A checkpoint belongs to one run of one build: its format changes with the state's
//! fields (version 1 held the state's fields under other names, before the state was one
//! type). A checkpoint of these inputs in another format is an error that says so, not a
//! reason to throw the work away; one of other inputs is of no use to this run.

use anyhow::{bail, Context, Result};
use foam_core::BubbleFrame;
use foam_dynamics::State;
use foam_formats::atomic::write_atomic;
use foam_formats::bubbles::{
    frame_columns, written_schema, BubblesMeta, BubblesReader, FrameInfo, ParquetFrameWriter,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What `state.json` holds: `S` is the simulation state (borrowed to save, owned once
/// loaded).
#[derive(Serialize, Deserialize)]
pub struct Checkpoint<S> {
    /// [`FORMAT`].
    pub format: String,
    /// The run's input hash: a checkpoint of other inputs is never continued.
    pub input_hash: String,
    /// Segment files in frame order, relative to the checkpoint folder: together they
    /// hold frames `0..state.next_frame`.
    pub segments: Vec<String>,
    pub state: S,
}

/// The two fields every checkpoint format has, read before the rest.
#[derive(Deserialize)]
struct Header {
    format: String,
    input_hash: String,
}

pub const FORMAT: &str = "foam-sim-checkpoint/2";

pub fn dir(out: &Path) -> PathBuf {
    out.join(".resume")
}

/// Where the checkpoint's state is.
pub fn state_path(out: &Path) -> PathBuf {
    dir(out).join("state.json")
}

/// Saves `pending` frames as a new segment, then `state`, the state that follows them;
/// `segments` grows by the new segment.
pub fn save(
    out: &Path,
    input_hash: &str,
    segments: &mut Vec<String>,
    state: &State,
    pending: &[BubbleFrame],
) -> Result<()> {
    let d = dir(out);
    std::fs::create_dir_all(&d)
        .with_context(|| format!("cannot create the checkpoint folder {}", d.display()))?;
    if !pending.is_empty() {
        let name = format!("frames-{:06}.parquet", pending[0].frame);
        let path = d.join(&name);
        // The frames of one run all carry the same optional columns (the writer checks).
        let optional = frame_columns(&pending[0]);
        let mut w = ParquetFrameWriter::create_with_optional(&path, &optional)?;
        for f in pending {
            w.write_frame(f)?;
        }
        let meta = BubblesMeta {
            schema: written_schema(&optional),
            producer: foam_formats::meta::producer("foam-sim"),
            input_hash: input_hash.into(),
            substeps: 0,
            complete: false,
            error: Some("a checkpoint segment, not a whole run".into()),
            scene_file: String::new(),
            scene: String::new(),
            frames: pending.iter().map(FrameInfo::of).collect(),
            stats: serde_json::Value::Null,
        };
        w.finish(&meta, &path)?;
        segments.push(name);
    }
    let checkpoint = Checkpoint {
        format: FORMAT.into(),
        input_hash: input_hash.into(),
        segments: segments.clone(),
        state,
    };
    let json = serde_json::to_vec(&checkpoint).context("cannot encode the checkpoint")?;
    write_atomic(&state_path(out), &json)?;
    Ok(())
}

/// What `DIR/.resume` holds for a run of the inputs hashed `input_hash`.
pub enum Found {
    /// No checkpoint.
    Nothing,
    /// A checkpoint of other inputs (another scene, other source files).
    OtherInputs,
    /// A checkpoint of this run, with every frame it holds, in order.
    Resumable(Box<Checkpoint<State>>, Vec<BubbleFrame>),
}

/// Reads the checkpoint of `out`. A checkpoint of these inputs that cannot be continued
/// (damaged, or of another format) is an error naming the file.
pub fn load(out: &Path, input_hash: &str) -> Result<Found> {
    let d = dir(out);
    let path = state_path(out);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Found::Nothing),
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let damaged = || {
        format!(
            "{} is not a readable foam-sim checkpoint (damaged?): remove {} to start over",
            path.display(),
            d.display()
        )
    };
    let header: Header = serde_json::from_slice(&bytes).with_context(damaged)?;
    if header.input_hash != input_hash {
        return Ok(Found::OtherInputs);
    }
    if header.format != FORMAT {
        bail!(
            "{}: a checkpoint of this run in format \"{}\", but this foam-sim reads \"{FORMAT}\": \
             finish the run with the foam-sim that started it, or remove {} to start over",
            path.display(),
            header.format,
            d.display()
        );
    }
    let checkpoint: Checkpoint<State> = serde_json::from_slice(&bytes).with_context(damaged)?;
    let done = checkpoint.state.next_frame;
    // `done` is read from a file: reserve only a little up front.
    let mut frames = Vec::with_capacity((done as usize).min(1 << 12));
    for seg in &checkpoint.segments {
        let r = BubblesReader::open(&d.join(seg))?;
        for info in &r.meta().frames {
            frames.push(r.read_frame(info.frame)?);
        }
    }
    if frames.len() != done as usize
        || frames
            .iter()
            .enumerate()
            .any(|(k, f)| f.frame as usize != k)
    {
        bail!(
            "{}: the checkpoint's segments do not hold frames 0..{} before its state (damaged?): remove {} to start over",
            path.display(),
            done,
            d.display()
        );
    }
    Ok(Found::Resumable(Box::new(checkpoint), frames))
}

/// Removes the checkpoint folder (after a complete run, or before a fresh one).
pub fn clear(out: &Path) -> Result<()> {
    let d = dir(out);
    if d.exists() {
        std::fs::remove_dir_all(&d)
            .with_context(|| format!("cannot remove the old checkpoint {}", d.display()))?;
    }
    Ok(())
}
