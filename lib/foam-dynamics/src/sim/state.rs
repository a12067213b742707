//! The [`State`] that decides the rest of a run, the scratch [`Workspace`] rebuilt from it,
//! and the candidate lists' bookkeeping between them: the neighbour search
//! ([`Workspace::refresh_candidates`]) and the patches that follow one creation or
//! removal ([`Workspace::follow`]).

use super::bubbles::{Bubbles, Spare};
use super::error::SimError;
use crate::forces::Contacts;
use crate::grid::{CandidateList, Displacement};
use crate::liquid::FoamLiquid;
use crate::solver::{SolveStats, Solver};
use crate::sources::Schedule;
use foam_core::{Rng, Vec3};
use foam_scene::Scene;

/// Counters over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunStats {
    pub substeps: u64,
    pub solves: u64,
    pub cg_iterations: u64,
    pub neighbour_builds: u64,
    pub worst_relative_residual: f64,
    pub unconverged_solves: u64,
    pub bubble_steps: u64,
    pub created: u64,
    pub ruptured: u64,
    /// Aging (docs/model.md §11): bubbles that shrank below `aging.min_radius`,
    /// coalescences (two bubbles into one), and bursts of films below the critical
    /// thickness; the gas lost by dissolving and bursting, and vented to the air.
    #[serde(default)]
    pub dissolved: u64,
    #[serde(default)]
    pub merged: u64,
    #[serde(default)]
    pub burst: u64,
    #[serde(default)]
    pub gas_dissolved: f64,
    #[serde(default)]
    pub gas_burst: f64,
    #[serde(default)]
    pub gas_vented: f64,
}

impl RunStats {
    pub(super) fn add_aging(&mut self, r: &crate::aging::Report) {
        self.dissolved += r.dissolved;
        self.merged += r.merged;
        self.burst += r.burst;
        self.gas_dissolved += r.gas_dissolved;
        self.gas_burst += r.gas_burst;
        self.gas_vented += r.gas_vented;
    }
}

/// Where the Verlet candidate lists were last built: their reference positions, in the
/// bubbles' current order, and their skin. The next rebuild comes when the bubbles have
/// moved far enough from these positions, and a rebuild reorders the bubbles (which
/// changes every later sum's order), so the reference decides the run's future as much
/// as the positions do.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ListOrigin {
    pub ref_pos: Vec<Vec3>,
    pub skin: f64,
    /// The radii the lists were built with, when aging has changed any since (else
    /// empty: the current radii).
    #[serde(default)]
    pub ref_radius: Vec<f64>,
    /// The most any radius has grown since the build (aging), which the staleness test
    /// takes from the skin.
    #[serde(default)]
    pub grown: f64,
}

impl ListOrigin {
    /// The radii the lists were built with.
    fn radii<'a>(&'a self, current: &'a [f64]) -> &'a [f64] {
        if self.ref_radius.is_empty() {
            current
        } else {
            &self.ref_radius
        }
    }
}

/// Everything that decides the rest of a run, and nothing else. Between frames (whenever
/// [`Simulation::next_frame`](super::Simulation::next_frame) has returned) it is the whole
/// run: [`Simulation::restore`](super::Simulation::restore) from a copy goes on bit for bit
/// as the simulation it came from, which is how `foam-sim` checkpoints resume. What a step
/// computes for speed lives in the simulation's scratch workspace, which can be
/// dropped and rebuilt from this between frames without changing any result
/// ([`Simulation::reset_workspace`](super::Simulation::reset_workspace)).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct State {
    /// Simulated time.
    pub time_s: f64,
    /// The frame the next [`Simulation::next_frame`](super::Simulation::next_frame)
    /// returns.
    pub next_frame: u32,
    /// The one generator of every random choice (creation, rupture, their schedule).
    pub rng: Rng,
    /// The id the next created bubble gets.
    pub next_id: u64,
    /// The next time of each source's placement and emission and of the next rupture.
    pub schedule: Schedule,
    /// The foam, in its internal order (cell order after each neighbour rebuild).
    pub bubbles: Bubbles,
    /// Where the candidate lists were built; `None`: search anew before their next use
    /// (at the start, and after many bubbles came or went at once).
    pub lists: Option<ListOrigin>,
    /// `Some(largest speed)` while `bubbles.vel` holds the velocities solved for the
    /// current positions and time (those of the frame just returned, which the next step
    /// reuses); `None` once anything moved, came or went.
    pub solved_speed: Option<f64>,
    pub stats: RunStats,
    /// The liquid in the foam's borders, with a `[drainage]` model (from the first frame
    /// that has bubbles).
    #[serde(default)]
    pub liquid: Option<FoamLiquid>,
}

impl State {
    /// A new bubble, with the next id.
    pub(super) fn add_bubble(&mut self, pos: Vec3, radius: f64, vel: Vec3, film_nm: f64) {
        let id = self.next_id;
        self.bubbles.push(id, pos, radius, vel, film_nm, [id, id]);
        self.next_id += 1;
        self.stats.created += 1;
    }

    /// Whether this can be the state of a run of `scene`: the checks that keep a damaged
    /// or foreign state from reaching an index out of bounds.
    pub(super) fn check_fits(&self, scene: &Scene) -> Result<(), SimError> {
        let mismatch =
            |expected: String, found: String| Err(SimError::StateMismatch { expected, found });
        let b = &self.bubbles;
        let n = b.len();
        let lens = [
            b.pos.len(),
            b.radius.len(),
            b.vel.len(),
            b.film_nm.len(),
            b.parents.len(),
        ];
        if lens != [n; 5] {
            return mismatch(
                format!("{n} positions, radii, velocities, film thicknesses and parents (one per bubble id)"),
                format!(
                    "{} positions, {} radii, {} velocities, {} film thicknesses, {} parents",
                    lens[0], lens[1], lens[2], lens[3], lens[4]
                ),
            );
        }
        if let Some(lists) = &self.lists {
            if lists.ref_pos.len() != n {
                return mismatch(
                    format!("{n} reference positions of the candidate lists (one per bubble)"),
                    lists.ref_pos.len().to_string(),
                );
            }
            if !(lists.ref_radius.is_empty() || lists.ref_radius.len() == n) {
                return mismatch(
                    format!("no reference radii or {n} (one per bubble)"),
                    lists.ref_radius.len().to_string(),
                );
            }
        }
        let sources = scene.sources.len();
        let (place, emit) = (self.schedule.place.len(), self.schedule.emit.len());
        if place != sources || emit != sources {
            return mismatch(
                format!("the schedules of the scene's {sources} sources"),
                format!("{place} placement and {emit} emission times"),
            );
        }
        if let Some(i) = b.id.iter().position(|&id| id >= self.next_id) {
            return mismatch(
                format!("bubble ids below the next id {}", self.next_id),
                format!("id {}", b.id[i]),
            );
        }
        if let Some(liquid) = &self.liquid {
            if liquid.fraction.is_empty() {
                return mismatch(
                    "a drainage column of at least one cell".into(),
                    "none".into(),
                );
            }
        }
        let frames = scene.time.frames;
        if self.next_frame > frames {
            return mismatch(
                format!("a next frame of at most time.frames = {frames}"),
                self.next_frame.to_string(),
            );
        }
        Ok(())
    }
}

/// The candidate lists' reference positions (none while the lists are to be searched
/// anew).
pub(super) fn reference(lists: &Option<ListOrigin>) -> &[Vec3] {
    lists.as_ref().map_or(&[], |l| &l.ref_pos)
}

/// Scratch: what a step computes and keeps only for speed. Between frames none of it
/// decides a result: dropped and rebuilt from the [`State`] ([`Workspace::for_state`]),
/// the run goes on with the same bits. Within a frame the candidate lists may also hold
/// patched-in creations and ruptures, which a frame boundary folds into a rebuild.
#[derive(Default)]
pub(super) struct Workspace {
    /// The candidate lists built at `State::lists`' reference positions, and their cell
    /// grid.
    pub(super) candidates: CandidateList,
    /// The overlapping neighbours, contact counts and rows of the velocity system of the
    /// last evaluation (the frame table's `neighbours` and `contacts` come from here).
    pub(super) contacts: Contacts,
    pub(super) solver: Solver,
    pub(super) last_solve: SolveStats,
    /// The displacements from the candidate lists' reference positions, as the last
    /// integration pass measured them, for the next staleness check (which takes them;
    /// `None`: measure anew). A patched-in bubble adds its zero displacement; a removed
    /// one leaves a bound on the others.
    pub(super) moved: Option<Displacement>,
    pub(super) spare: Spare,
}

/// Where in a step an evaluation happens: it decides what the neighbour search may do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Evaluation {
    /// At the start of a step: a rebuild may reorder the bubbles.
    StepStart,
    /// The midpoint integrator's half step: the bubble order must stay.
    HalfStep,
    /// The state written as a frame (and saved in checkpoints): as at a step start, and
    /// patched candidate lists are rebuilt.
    FrameBoundary,
}

/// One bubble that came or went, for [`Workspace::follow`].
#[derive(Clone, Copy, Debug)]
pub(super) enum Change {
    /// A bubble pushed as the last row.
    Added,
    /// The row `swap_remove`d from the bubbles.
    Removed(usize),
}

/// Created or removed bubbles patched into the candidate lists before a rebuild is due
/// (the glass shot, 640 creations and 420 ruptures a second, never reaches it: its lists go
/// stale first).
const MAX_PATCHES: u32 = 64;

/// The skin of the Verlet candidate lists, as a fraction of the smallest radius.
const SKIN_FRACTION: f64 = 1.0;

impl Workspace {
    /// A workspace for `state` as it stands between frames: the candidate lists built
    /// again at their reference positions, which in the current order gives the very
    /// lists the run had (frame boundaries fold patches into a rebuild); everything else
    /// is filled by the next evaluation.
    pub(super) fn for_state(state: &State) -> Workspace {
        let mut work = Workspace::default();
        if let Some(lists) = &state.lists {
            work.candidates.build(
                &lists.ref_pos,
                lists.radii(&state.bubbles.radius),
                lists.skin,
            );
        }
        work
    }

    /// Neighbour search: rebuilds the candidate lists if any bubble moved more than half
    /// the skin, reordering the bubbles by cell when `when` allows it. At a frame
    /// boundary patched lists are rebuilt too, so that between frames the lists are what
    /// a fresh build at [`State::lists`] gives.
    pub(super) fn refresh_candidates(&mut self, st: &mut State, when: Evaluation) {
        let patched = when == Evaluation::FrameBoundary && self.candidates.patches > 0;
        let n = st.bubbles.len();
        let grown = st.lists.as_ref().map_or(0.0, |l| l.grown);
        let stale = match self.moved.take() {
            Some(moved) => self.candidates.is_stale_after(n, &moved, grown),
            None => self
                .candidates
                .is_stale(reference(&st.lists), &st.bubbles.pos, grown),
        };
        if st.lists.is_some() && !patched && !stale {
            return;
        }
        let reorder = when != Evaluation::HalfStep;
        // An empty foam has no smallest radius: no skin (nor an infinite one, which would
        // never go stale and cannot be saved in a checkpoint).
        let skin = if st.bubbles.is_empty() {
            0.0
        } else {
            SKIN_FRACTION * st.bubbles.min_radius()
        };
        let b = &mut st.bubbles;
        if reorder {
            let order = self.candidates.cell_order(&b.pos, &b.radius, skin);
            b.permute(order, &mut self.spare);
            self.candidates.build_sorted(&b.pos, &b.radius);
        } else {
            self.candidates.build(&b.pos, &b.radius, skin);
        }
        // The reference positions are the positions now; the allocation is reused.
        let lists = st.lists.get_or_insert_with(|| ListOrigin {
            ref_pos: Vec::new(),
            skin,
            ref_radius: Vec::new(),
            grown: 0.0,
        });
        lists.ref_pos.clone_from(&b.pos);
        lists.skin = skin;
        lists.ref_radius.clear();
        lists.grown = 0.0;
        st.stats.neighbour_builds += 1;
    }

    /// Follows one bubble that came or went (`st.bubbles` already changed) in the
    /// candidate lists and their reference, or, past [`MAX_PATCHES`] patches since the
    /// build, marks the lists for a new search. Each patch rewrites all the lists (a
    /// linear copy, without the rebuild's search), which is what the bound limits.
    pub(super) fn follow(&mut self, st: &mut State, change: Change) {
        if self.candidates.patches >= MAX_PATCHES {
            st.lists = None;
        }
        let Some(lists) = &mut st.lists else {
            return;
        };
        let b = &st.bubbles;
        match change {
            Change::Added => {
                let last = b.len() - 1;
                self.candidates.add_last(&b.pos, &b.radius);
                lists.ref_pos.push(b.pos[last]);
                if !lists.ref_radius.is_empty() {
                    lists.ref_radius.push(b.radius[last]);
                }
                // At its reference position: a zero displacement, which the measure of
                // the last integration pass has to include.
                if let Some(moved) = &mut self.moved {
                    moved.add(Vec3::zeros());
                }
            }
            Change::Removed(row) => {
                lists.ref_pos.swap_remove(row);
                if !lists.ref_radius.is_empty() {
                    lists.ref_radius.swap_remove(row);
                }
                self.candidates.swap_remove(row);
            }
        }
    }
}
