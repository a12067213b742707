//! The bubble dynamics of Kück, Vogelgsang and Greiner (2002) §4, as docs/model.md §1–7 state it.
//!
//! [`Simulation::next_frame`] advances to the next frame in substeps, each in the order
//! neighbour search → forces → velocity solve → integrate → rupture and creation.
//! A simulation is its inputs (the scene, the file sources' bubbles), one [`State`] (the
//! bubbles in plain arrays, [`Bubbles`], the time, the generator, the event schedule, the
//! candidate lists' reference positions, the counters: everything that decides the rest
//! of the run, serialisable for checkpoints) and a scratch workspace (cell grid, candidate
//! lists, contact rows, solver vectors) that between frames can be dropped and rebuilt
//! from the state without changing any result.

pub mod aging;
pub mod drainage;
pub mod forces;
pub mod grid;
pub mod isa;
pub mod liquid;
pub mod par;
pub mod solver;
pub mod sources;

mod sim;

pub use forces::{ObjectState, PairCoefficients};
pub use sim::{
    Bubbles, ListOrigin, Phase, PhaseTimes, RunStats, Seeded, SimError, Simulation, State,
};
pub use solver::{SolveStats, SolverParams};
