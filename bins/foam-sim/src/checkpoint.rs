//! Checkpoints for `--resume`: at frame boundaries, the frames done since the last
//! checkpoint go into a segment file (a complete foam.bubbles/1 Parquet) and the whole
//! simulation state into `state.json`, both written atomically under `DIR/.resume/`. A
//! resumed run re-encodes the segments' frames and continues from the state, so its
//! output is byte-identical to an uninterrupted run's.

use anyhow::{bail, Context, Result};
use foam_core::BubbleFrame;
use foam_dynamics::Snapshot;
use foam_formats::atomic::write_atomic;
use foam_formats::bubbles::{BubblesMeta, BubblesReader, FrameInfo, ParquetFrameWriter, SCHEMA};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What `state.json` holds.
#[derive(Serialize, Deserialize)]
pub struct State {
    /// `foam-sim-checkpoint/1`.
    pub format: String,
    /// The run's input hash: a resume with another scene is refused.
    pub input_hash: String,
    /// Segment files in frame order, relative to the checkpoint folder.
    pub segments: Vec<String>,
    pub frames_done: u32,
    pub snapshot: Snapshot,
}

const FORMAT: &str = "foam-sim-checkpoint/1";

pub fn dir(out: &Path) -> PathBuf {
    out.join(".resume")
}

/// Saves `pending` frames as a new segment, then the state that follows them.
pub fn save(out: &Path, state: &mut State, pending: &[BubbleFrame]) -> Result<()> {
    let d = dir(out);
    std::fs::create_dir_all(&d)
        .with_context(|| format!("cannot create the checkpoint folder {}", d.display()))?;
    if !pending.is_empty() {
        let name = format!("frames-{:06}.parquet", pending[0].frame);
        let path = d.join(&name);
        let mut w = ParquetFrameWriter::create(&path)?;
        for f in pending {
            w.write_frame(f)?;
        }
        let meta = BubblesMeta {
            schema: SCHEMA.into(),
            producer: foam_formats::meta::producer("foam-sim"),
            input_hash: state.input_hash.clone(),
            substeps: 0,
            complete: false,
            error: Some("a checkpoint segment, not a whole run".into()),
            scene_file: String::new(),
            scene: String::new(),
            frames: pending.iter().map(FrameInfo::of).collect(),
            stats: serde_json::Value::Null,
        };
        w.finish(&meta, &path)?;
        state.segments.push(name);
    }
    let json = serde_json::to_vec(state).context("cannot encode the checkpoint")?;
    write_atomic(&d.join("state.json"), &json)?;
    Ok(())
}

/// Loads the checkpoint of `out` and every frame it holds, in order.
pub fn load(out: &Path, input_hash: &str) -> Result<(State, Vec<BubbleFrame>)> {
    let d = dir(out);
    let path = d.join("state.json");
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            bail!(
                "nothing to resume in {}: no checkpoint ({} is missing); run without --resume",
                out.display(),
                path.display()
            )
        }
        Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
    };
    let state: State = serde_json::from_slice(&bytes)
        .with_context(|| format!("{} is not a foam-sim checkpoint", path.display()))?;
    if state.format != FORMAT {
        bail!(
            "{}: checkpoint format \"{}\", this build reads \"{FORMAT}\"",
            path.display(),
            state.format
        );
    }
    if state.input_hash != input_hash {
        bail!("{}: the checkpoint is of another scene (or other source files): resume needs the same inputs; run without --resume to start over", path.display());
    }
    // `frames_done` is read from a file: reserve only a little up front.
    let mut frames = Vec::with_capacity((state.frames_done as usize).min(1 << 12));
    for seg in &state.segments {
        let r = BubblesReader::open(&d.join(seg))?;
        for info in &r.meta().frames {
            frames.push(r.read_frame(info.frame)?);
        }
    }
    if frames.len() != state.frames_done as usize
        || frames
            .iter()
            .enumerate()
            .any(|(k, f)| f.frame as usize != k)
    {
        bail!(
            "{}: the checkpoint's segments do not hold frames 0..{}",
            path.display(),
            state.frames_done
        );
    }
    Ok((state, frames))
}

pub fn state(
    input_hash: &str,
    frames_done: u32,
    snapshot: Snapshot,
    segments: Vec<String>,
) -> State {
    State {
        format: FORMAT.into(),
        input_hash: input_hash.into(),
        segments,
        frames_done,
        snapshot,
    }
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
