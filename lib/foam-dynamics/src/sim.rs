//! The simulation: [`Simulation::next_frame`], and the [`State`] it keeps. Where each part
//! lives:
//!
//! - `simulation`: the [`Simulation`] (scene, file sources, state, workspace, phase
//!   times), started from a scene or restored from a state.
//! - `bubbles`: the foam's arrays ([`Bubbles`]) and their edits.
//! - `state`: the [`State`], the scratch workspace rebuilt from it, and the candidate
//!   lists' bookkeeping: the neighbour search (rebuilt, and the bubbles put in cell order,
//!   once the foam moved or grew past the skin) and the patch that follows one created or
//!   ruptured bubble.
//! - `step`: the step loop. A frame is steps of neighbour search → forces → velocity
//!   solve (one evaluation, twice a step for the midpoint integrator) → integrate →
//!   events, then the frame's aging and an evaluation at the frame's positions, and the
//!   frame table.
//! - `events`: the scheduled events (placement, emission, rupture) run after each step,
//!   and the frame's aging (gas exchange, film thinning and rupture from [`crate::aging`]).
//! - `error`: [`SimError`].

mod bubbles;
mod error;
mod events;
mod simulation;
mod state;
mod step;

pub use bubbles::{Bubbles, Seeded};
pub use error::SimError;
pub use simulation::{Phase, PhaseTimes, Simulation};
pub use state::{ListOrigin, RunStats, State};
