//! The [`Simulation`]: its inputs, its [`State`], its workspace and its phase times; made
//! new from a scene or restored from a state, and what it shows of itself.

use super::bubbles::{Bubbles, Seeded};
use super::error::SimError;
use super::state::{RunStats, State, Workspace};
use crate::solver::SolveStats;
use crate::sources::Schedule;
use foam_core::Rng;
use foam_scene::{Scene, SourceKind};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// The parts of an evaluation, for [`PhaseTimes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Staleness check and, when needed, the candidate-list rebuild with cell reordering.
    NeighbourSearch,
    /// Overlapping neighbours, pair forces, object contacts, and from them the rows of
    /// the velocity system.
    Contacts,
    /// The conjugate-gradient solve.
    Solve,
}

/// Wall time spent in each [`Phase`] since the simulation started (for benchmarks and
/// profiling; no part of the [`State`], so never saved).
#[derive(Clone, Copy, Debug, Default)]
pub struct PhaseTimes(pub [Duration; 3]);

impl PhaseTimes {
    /// Adds the time since `since` to `phase` and returns now.
    pub(super) fn add(&mut self, phase: Phase, since: Instant) -> Instant {
        let now = Instant::now();
        self.0[phase as usize] += now - since;
        now
    }
    pub fn get(&self, phase: Phase) -> Duration {
        self.0[phase as usize]
    }
}

/// A simulation: the scene and its file sources (inputs), the [`State`], and a scratch
/// workspace that only makes it fast.
pub struct Simulation {
    pub(super) scene: Scene,
    pub(super) seeds: BTreeMap<usize, Vec<Seeded>>,
    pub(super) state: State,
    pub(super) work: Workspace,
    /// Measured, never read back: no part of the state.
    pub(super) phases: PhaseTimes,
}

/// Checks every file source's bubbles before a run starts from them.
fn check_seeds(scene: &Scene, seeds: &BTreeMap<usize, Vec<Seeded>>) -> Result<(), SimError> {
    for (&k, s) in seeds {
        if let Some((row, b)) = s.iter().enumerate().find(|(_, b)| {
            !(b.pos.iter().all(|x| x.is_finite()) && b.radius.is_finite() && b.radius > 0.0)
        }) {
            return Err(SimError::InvalidSourceBubble {
                source_name: scene
                    .sources
                    .get(k)
                    .map_or_else(|| format!("#{k}"), |s| s.name.clone()),
                row,
                pos: b.pos,
                radius: b.radius,
            });
        }
    }
    Ok(())
}

impl Simulation {
    /// A simulation at `t = 0`, with every source that starts at 0 already placed.
    /// `seeds` holds the bubbles of each file source, by source index.
    pub fn new(scene: &Scene, seeds: BTreeMap<usize, Vec<Seeded>>) -> Result<Simulation, SimError> {
        check_seeds(scene, &seeds)?;
        let mut rng = Rng::seed_from_u64(scene.seed);
        let place: Vec<f64> = scene
            .sources
            .iter()
            .map(|s| match s.kind {
                SourceKind::Random { count: 0, .. } => f64::INFINITY,
                _ => s.start_s,
            })
            .collect();
        let emit: Vec<f64> = scene
            .sources
            .iter()
            .map(|s| match s.kind {
                SourceKind::Random { rate, .. } if rate > 0.0 => {
                    let t = s.start_s + rng.exponential(rate);
                    if t < s.stop_s.unwrap_or(f64::INFINITY) {
                        t
                    } else {
                        f64::INFINITY
                    }
                }
                _ => f64::INFINITY,
            })
            .collect();
        let rupture = if scene.rupture_rate > 0.0 {
            rng.exponential(scene.rupture_rate)
        } else {
            f64::INFINITY
        };
        let state = State {
            time_s: 0.0,
            next_frame: 0,
            rng,
            next_id: 0,
            schedule: Schedule {
                place,
                emit,
                rupture,
            },
            bubbles: Bubbles::default(),
            lists: None,
            solved_speed: None,
            stats: RunStats::default(),
            liquid: None,
        };
        let mut sim = Simulation {
            scene: scene.clone(),
            seeds,
            state,
            work: Workspace::default(),
            phases: PhaseTimes::default(),
        };
        sim.run_events(0.0);
        Ok(sim)
    }

    /// The state: between frames, all that decides the rest of the run (see [`State`]).
    pub fn state(&self) -> &State {
        &self.state
    }

    /// A simulation that goes on from `state`, taken between frames of a run of this
    /// scene with these file sources, exactly as that run would have.
    pub fn restore(
        scene: &Scene,
        seeds: BTreeMap<usize, Vec<Seeded>>,
        state: State,
    ) -> Result<Simulation, SimError> {
        check_seeds(scene, &seeds)?;
        let mut state = state;
        // A state saved before bubbles had film state: films at their initial thickness.
        let b = &mut state.bubbles;
        if b.film_nm.is_empty() && b.parents.is_empty() {
            b.film_nm = vec![scene.films.initial_thickness_nm; b.len()];
            b.parents = b.id.iter().map(|&id| [id, id]).collect();
        }
        state.check_fits(scene)?;
        Ok(Simulation {
            scene: scene.clone(),
            seeds,
            work: Workspace::for_state(&state),
            state,
            phases: PhaseTimes::default(),
        })
    }

    /// Drops every scratch buffer (cell grid, candidate lists, contact rows, solver
    /// vectors) and rebuilds what the state needs: the run goes on bit for bit, with the
    /// memory of a fresh start. What [`Simulation::restore`] does, without the copy.
    pub fn reset_workspace(&mut self) {
        self.work = Workspace::for_state(&self.state);
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    pub fn bubbles(&self) -> &Bubbles {
        &self.state.bubbles
    }
    pub fn time(&self) -> f64 {
        self.state.time_s
    }
    pub fn stats(&self) -> RunStats {
        self.state.stats
    }
    pub fn phase_times(&self) -> PhaseTimes {
        self.phases
    }
    pub fn last_solve(&self) -> SolveStats {
        self.work.last_solve
    }
    /// The frame the next [`Simulation::next_frame`] returns.
    pub fn frame_index(&self) -> u32 {
        self.state.next_frame
    }
    pub fn is_done(&self) -> bool {
        self.state.next_frame >= self.scene.time.frames
    }
}
