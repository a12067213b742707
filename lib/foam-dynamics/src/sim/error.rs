//! What can stop a simulation ([`SimError`]).

use foam_core::Vec3;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SimError {
    #[error("the simulation went numerically wrong at frame {frame} (t = {time_s:.6} s): {what}; likely cause: {cause}")]
    Diverged {
        frame: u32,
        time_s: f64,
        what: String,
        cause: String,
    },
    /// A file source's table holds a bubble the simulation cannot start from.
    #[error("file source \"{source_name}\" row {row}: expected a finite position and a finite radius > 0, found ({}, {}, {}) radius {radius}", .pos.x, .pos.y, .pos.z)]
    InvalidSourceBubble {
        source_name: String,
        row: usize,
        pos: Vec3,
        radius: f64,
    },
    /// A [`State`](super::State) given to [`Simulation::restore`](super::Simulation::restore)
    /// that this scene cannot go on from.
    #[error(
        "the saved simulation state does not fit this scene: expected {expected}, found {found}"
    )]
    StateMismatch { expected: String, found: String },
    /// The drainage column could not be advanced.
    #[error("drainage failed at frame {frame} (t = {time_s:.6} s): {why}; likely cause: a liquid or [drainage] setting far out of scale (lower drainage.cells or time.fps' frame interval)")]
    Drainage {
        frame: u32,
        time_s: f64,
        why: String,
    },
}
