//! The bubble dynamics of Kück, Vogelgsang and Greiner (2002) §4, as MODEL.md §1–7 state it.
//!
//! [`Simulation::next_frame`] advances to the next frame in substeps, each in the order
//! neighbour search → forces → velocity solve → integrate → rupture and creation.
//! State lives in plain arrays ([`Bubbles`]); the simulation object owns only those, the
//! schedule, the generator and scratch buffers.

pub mod forces;
pub mod grid;
pub mod isa;
pub mod par;
pub mod solver;
pub mod sources;

mod sim;

pub use forces::{ObjectState, PairCoefficients};
pub use sim::{Bubbles, Phase, PhaseTimes, RunStats, Seeded, SimError, Simulation, Snapshot};
pub use solver::{SolveStats, SolverParams};
