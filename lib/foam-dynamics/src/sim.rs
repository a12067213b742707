use crate::forces::{Contacts, ObjectState, PairCoefficients, SystemCoefficients};
use crate::grid::{CandidateList, Displacement};
use crate::par::BLOCK;
use crate::solver::{SolveStats, Solver, SolverParams, System};
use crate::sources::{sample_radius, sample_region, EventKind, Schedule};
use foam_core::{BubbleFrame, FilmColumns, Rng, Vec3};
use foam_scene::{Integrator, Scene, SourceKind};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, Ordering};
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

/// Runs on a worker of the pool while a frame is computed, taking the frame's parallel
/// work as it appears, until `done`. A parallel pass lasts some tens of µs in a small foam;
/// a worker left idle between passes goes to sleep, and waking it costs about as much as
/// the pass (the "active wait" of OpenMP runtimes, for the same reason). Which worker runs
/// which block does not change any result. A spinner that finds itself on the frame's own
/// thread (which would wait on it forever) returns at once.
fn keep_awake(done: &AtomicBool, frame_thread: Option<usize>) {
    if rayon::current_thread_index() == frame_thread {
        return;
    }
    while !done.load(Ordering::Acquire) {
        if rayon::yield_now() != Some(rayon::Yield::Executed) {
            std::hint::spin_loop();
        }
    }
}

/// Sets the flag when dropped, however the frame ends.
struct Stop<'a>(&'a AtomicBool);

impl Drop for Stop<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// Wall time spent in each [`Phase`] since the simulation started (for benchmarks and
/// profiling; no part of the [`State`], so never saved).
#[derive(Clone, Copy, Debug, Default)]
pub struct PhaseTimes(pub [Duration; 3]);

impl PhaseTimes {
    /// Adds the time since `since` to `phase` and returns now.
    fn add(&mut self, phase: Phase, since: Instant) -> Instant {
        let now = Instant::now();
        self.0[phase as usize] += now - since;
        now
    }
    pub fn get(&self, phase: Phase) -> Duration {
        self.0[phase as usize]
    }
}

/// A bubble given from outside (a file source).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seeded {
    pub pos: Vec3,
    pub radius: f64,
    pub vel: Vec3,
}

/// The foam: one row per living bubble, in an internal order (cell order after each
/// neighbour rebuild). Ids are stable and never reused.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Bubbles {
    pub id: Vec<u64>,
    pub pos: Vec<Vec3>,
    pub radius: Vec<f64>,
    pub vel: Vec<Vec3>,
    /// The thickness of each bubble's films, nm (a film model's state; the initial
    /// thickness when the scene has none).
    #[serde(default)]
    pub film_nm: Vec<f64>,
    /// The ids of the two bubbles that merged into each one; `[id, id]` for a bubble that
    /// a source made.
    #[serde(default)]
    pub parents: Vec<[u64; 2]>,
}

impl Bubbles {
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
    fn push(
        &mut self,
        id: u64,
        pos: Vec3,
        radius: f64,
        vel: Vec3,
        film_nm: f64,
        parents: [u64; 2],
    ) {
        self.id.push(id);
        self.pos.push(pos);
        self.radius.push(radius);
        self.vel.push(vel);
        self.film_nm.push(film_nm);
        self.parents.push(parents);
    }
    fn swap_remove(&mut self, i: usize) {
        self.id.swap_remove(i);
        self.pos.swap_remove(i);
        self.radius.swap_remove(i);
        self.vel.swap_remove(i);
        self.film_nm.swap_remove(i);
        self.parents.swap_remove(i);
    }
    /// Keeps the bubbles whose `alive` is true, in order.
    fn retain(&mut self, alive: &[bool]) {
        fn keep<T>(v: &mut Vec<T>, alive: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                alive[k - 1]
            });
        }
        keep(&mut self.id, alive);
        keep(&mut self.pos, alive);
        keep(&mut self.radius, alive);
        keep(&mut self.vel, alive);
        keep(&mut self.film_nm, alive);
        keep(&mut self.parents, alive);
    }
    /// Reorders every array so that new bubble `k` is old bubble `order[k]`, through
    /// `spare` buffers that keep their memory from one reordering to the next.
    fn permute(&mut self, order: &[u32], spare: &mut Spare) {
        fn apply<T: Copy + Send + Sync>(v: &mut Vec<T>, order: &[u32], spare: &mut Vec<T>) {
            order
                .par_iter()
                .with_min_len(BLOCK)
                .map(|&i| v[i as usize])
                .collect_into_vec(spare);
            std::mem::swap(v, spare);
        }
        apply(&mut self.id, order, &mut spare.ids);
        apply(&mut self.pos, order, &mut spare.vectors);
        apply(&mut self.radius, order, &mut spare.scalars);
        apply(&mut self.vel, order, &mut spare.vectors);
        apply(&mut self.film_nm, order, &mut spare.scalars);
        apply(&mut self.parents, order, &mut spare.pairs);
    }
}

/// Scratch for [`Bubbles::permute`] and the frame table's id order.
#[derive(Default)]
struct Spare {
    ids: Vec<u64>,
    vectors: Vec<Vec3>,
    scalars: Vec<f64>,
    pairs: Vec<[u64; 2]>,
    /// The ids, in internal order, for which `by_id` was computed.
    sorted_ids: Vec<u64>,
    /// Internal indices in ascending id order.
    by_id: Vec<usize>,
}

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
    fn add_aging(&mut self, r: &crate::aging::Report) {
        self.dissolved += r.dissolved;
        self.merged += r.merged;
        self.burst += r.burst;
        self.gas_dissolved += r.gas_dissolved;
        self.gas_burst += r.gas_burst;
        self.gas_vented += r.gas_vented;
    }
}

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
    /// A [`State`] given to [`Simulation::restore`] that this scene cannot go on from.
    #[error(
        "the saved simulation state does not fit this scene: expected {expected}, found {found}"
    )]
    StateMismatch { expected: String, found: String },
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
/// [`Simulation::next_frame`] has returned) it is the whole run: [`Simulation::restore`]
/// from a copy goes on bit for bit as the simulation it came from, which is how `foam-sim`
/// checkpoints resume. What a step computes for speed lives in the simulation's scratch
/// workspace, which can be dropped and rebuilt from this between frames without changing
/// any result ([`Simulation::reset_workspace`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct State {
    /// Simulated time.
    pub time_s: f64,
    /// The frame the next [`Simulation::next_frame`] returns.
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
}

/// Scratch: what a step computes and keeps only for speed. Between frames none of it
/// decides a result: dropped and rebuilt from the [`State`] ([`Workspace::for_state`]),
/// the run goes on with the same bits. Within a frame the candidate lists may also hold
/// patched-in creations and ruptures, which a frame boundary folds into a rebuild.
#[derive(Default)]
struct Workspace {
    /// The candidate lists built at `State::lists`' reference positions, and their cell
    /// grid.
    candidates: CandidateList,
    /// The overlapping neighbours, contact counts and rows of the velocity system of the
    /// last evaluation (the frame table's `neighbours` and `contacts` come from here).
    contacts: Contacts,
    solver: Solver,
    last_solve: SolveStats,
    /// The displacements from the candidate lists' reference positions, as the last
    /// integration pass measured them, for the next staleness check (which takes them;
    /// `None`: measure anew). A patched-in bubble adds its zero displacement; a removed
    /// one leaves a bound on the others.
    moved: Option<Displacement>,
    spare: Spare,
}

impl Workspace {
    /// A workspace for `state` as it stands between frames: the candidate lists built
    /// again at their reference positions, which in the current order gives the very
    /// lists the run had (frame boundaries fold patches into a rebuild); everything else
    /// is filled by the next evaluation.
    fn for_state(state: &State) -> Workspace {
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
}

/// Substeps allowed between two frames before the run is called runaway.
pub const MAX_SUBSTEPS_PER_FRAME: u64 = 200_000;

/// Where in a step an evaluation happens: it decides what the neighbour search may do.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Evaluation {
    /// At the start of a step: a rebuild may reorder the bubbles.
    StepStart,
    /// The midpoint integrator's half step: the bubble order must stay.
    HalfStep,
    /// The state written as a frame (and saved in checkpoints): as at a step start, and
    /// patched candidate lists are rebuilt.
    FrameBoundary,
}

/// Created or removed bubbles patched into the candidate lists before a rebuild is due
/// (the glass shot, 640 creations and 420 ruptures a second, never reaches it: its lists go
/// stale first).
pub const MAX_PATCHES: u32 = 64;

/// The skin of the Verlet candidate lists, as a fraction of the smallest radius.
pub const SKIN_FRACTION: f64 = 1.0;

/// Moves every bubble to `to(i, p_i)` and returns the displacements from `reference`
/// (`None` when it does not fit the foam): integration and the staleness measure in one
/// pass.
fn move_bubbles(
    pos: &mut [Vec3],
    reference: &[Vec3],
    to: impl Fn(usize, Vec3) -> Vec3 + Sync,
) -> Option<Displacement> {
    let fits = reference.len() == pos.len();
    let moved = pos
        .par_chunks_mut(BLOCK)
        .enumerate()
        .map(|(blk, ps)| {
            crate::isa_run!({
                let mut moved = Displacement::default();
                for (k, p) in ps.iter_mut().enumerate() {
                    let i = blk * BLOCK + k;
                    *p = to(i, *p);
                    if fits {
                        moved.add(*p - reference[i]);
                    }
                }
                moved
            })
        })
        .reduce(Displacement::default, Displacement::merge);
    fits.then_some(moved)
}

/// The candidate lists' reference positions (none while the lists are to be searched
/// anew).
fn reference(lists: &Option<ListOrigin>) -> &[Vec3] {
    lists.as_ref().map_or(&[], |l| &l.ref_pos)
}

impl State {
    /// A new bubble, with the next id.
    fn add_bubble(&mut self, pos: Vec3, radius: f64, vel: Vec3, film_nm: f64) {
        let id = self.next_id;
        self.bubbles.push(id, pos, radius, vel, film_nm, [id, id]);
        self.next_id += 1;
        self.stats.created += 1;
    }
}

/// Whether to patch one more created or removed bubble into the candidate lists: then
/// their reference positions, for the caller to patch along with the workspace's lists;
/// if not, marks them for a new search. Each patch rewrites all the lists (a linear copy,
/// without the rebuild's search), so [`MAX_PATCHES`] bounds that work between builds.
fn patchable<'a>(
    lists: &'a mut Option<ListOrigin>,
    candidates: &CandidateList,
) -> Option<&'a mut ListOrigin> {
    if candidates.patches >= MAX_PATCHES {
        *lists = None;
    }
    lists.as_mut()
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

/// Whether `state` can be the state of a run of `scene`: the checks that keep a damaged
/// or foreign state from reaching an index out of bounds.
fn check_state(scene: &Scene, state: &State) -> Result<(), SimError> {
    let mismatch =
        |expected: String, found: String| Err(SimError::StateMismatch { expected, found });
    let b = &state.bubbles;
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
    if let Some(lists) = &state.lists {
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
    let (place, emit) = (state.schedule.place.len(), state.schedule.emit.len());
    if place != sources || emit != sources {
        return mismatch(
            format!("the schedules of the scene's {sources} sources"),
            format!("{place} placement and {emit} emission times"),
        );
    }
    if let Some(i) = b.id.iter().position(|&id| id >= state.next_id) {
        return mismatch(
            format!("bubble ids below the next id {}", state.next_id),
            format!("id {}", b.id[i]),
        );
    }
    let frames = scene.time.frames;
    if state.next_frame > frames {
        return mismatch(
            format!("a next frame of at most time.frames = {frames}"),
            state.next_frame.to_string(),
        );
    }
    Ok(())
}

/// A simulation: the scene and its file sources (inputs), the [`State`], and a scratch
/// workspace that only makes it fast.
pub struct Simulation {
    scene: Scene,
    seeds: BTreeMap<usize, Vec<Seeded>>,
    state: State,
    work: Workspace,
    /// Measured, never read back: no part of the state.
    phases: PhaseTimes,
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
        check_state(scene, &state)?;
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

    /// Applies every scheduled event at or before `t`, in time order.
    fn run_events(&mut self, t: f64) {
        while let Some((when, kind)) = self.state.schedule.next_until(t) {
            match kind {
                EventKind::Place(k) => {
                    self.state.schedule.place[k] = f64::INFINITY;
                    match &self.scene.sources[k].kind {
                        SourceKind::Random {
                            count,
                            region,
                            radius,
                            velocity,
                            ..
                        } => {
                            let (count, region, radius, velocity) =
                                (*count, *region, *radius, *velocity);
                            for _ in 0..count {
                                self.create(&region, &radius, velocity);
                            }
                        }
                        SourceKind::File { .. } => {
                            for b in self.seeds.get(&k).map_or(&[][..], |s| &s[..]) {
                                let film = self.scene.films.initial_thickness_nm;
                                self.state.add_bubble(b.pos, b.radius, b.vel, film);
                            }
                        }
                    }
                    // Many bubbles at once: search anew.
                    self.state.lists = None;
                }
                EventKind::Emit(k) => {
                    let src = &self.scene.sources[k];
                    if let SourceKind::Random {
                        rate,
                        region,
                        radius,
                        velocity,
                        ..
                    } = src.kind
                    {
                        let stop = src.stop_s.unwrap_or(f64::INFINITY);
                        self.create(&region, &radius, velocity);
                        let (st, w) = (&mut self.state, &mut self.work);
                        if let Some(lists) = patchable(&mut st.lists, &w.candidates) {
                            let b = &st.bubbles;
                            w.candidates.add_last(&b.pos, &b.radius);
                            lists.ref_pos.push(b.pos[b.len() - 1]);
                            if !lists.ref_radius.is_empty() {
                                lists.ref_radius.push(b.radius[b.len() - 1]);
                            }
                            // At its reference position: a zero displacement, which the
                            // measure of the last integration pass has to include.
                            if let Some(moved) = &mut w.moved {
                                moved.add(Vec3::zeros());
                            }
                        }
                        let next = when + st.rng.exponential(rate);
                        st.schedule.emit[k] = if next < stop { next } else { f64::INFINITY };
                    }
                }
                EventKind::Rupture => {
                    let (st, w) = (&mut self.state, &mut self.work);
                    if !st.bubbles.is_empty() {
                        let victim = st.rng.below(st.bubbles.len() as u64) as usize;
                        st.bubbles.swap_remove(victim);
                        st.stats.ruptured += 1;
                        if let Some(lists) = patchable(&mut st.lists, &w.candidates) {
                            lists.ref_pos.swap_remove(victim);
                            if !lists.ref_radius.is_empty() {
                                lists.ref_radius.swap_remove(victim);
                            }
                            w.candidates.swap_remove(victim);
                        }
                    }
                    st.schedule.rupture = when + st.rng.exponential(self.scene.rupture_rate);
                }
            }
            self.state.solved_speed = None;
        }
    }

    /// A frame's aging (docs/model.md §11) over the `dt` since the last frame, at the
    /// positions the mechanics reached: gas exchange, then film thinning and rupture.
    /// Radii that only grew keep the candidate lists while the growth fits in their skin;
    /// bubbles that went or came send them to be searched anew.
    fn age(&mut self, dt: f64) {
        use crate::aging::{self, Foam, Report, Rupturing};
        // Candidate lists current for these positions (a rebuild here may reorder).
        self.refresh_candidates(Evaluation::FrameBoundary);
        // Objects that exert a force (scenery with every coefficient 0 does not touch foam).
        let objects: Vec<foam_core::Shape> = self
            .objects_at(self.state.time_s)
            .into_iter()
            .filter(|o| o.k_r > 0.0 || o.k_a > 0.0 || o.k_of > 0.0)
            .map(|o| o.shape)
            .collect();
        let (scene, st, w) = (&self.scene, &mut self.state, &mut self.work);
        let b = &mut st.bubbles;
        let mut alive = vec![true; b.len()];
        let mut report = Report::default();
        let radii_before = b.radius.clone();
        if scene.aging.is_on() {
            let mut foam = Foam {
                pos: &b.pos,
                radius: &mut b.radius,
                alive: &mut alive,
                pairs: &w.candidates.pairs,
                objects: &objects,
            };
            aging::exchange_gas(&scene.aging, &mut foam, dt, &mut report);
        }
        let mut merged = vec![];
        if scene.films.is_on() {
            let up = aging::up(scene.foam.gravity);
            aging::thin_films(
                &scene.films,
                up,
                &b.pos,
                &b.radius,
                &alive,
                &mut b.film_nm,
                dt,
            );
            merged = aging::rupture_films(
                Rupturing {
                    pos: &b.pos,
                    radius: &b.radius,
                    vel: &b.vel,
                    id: &b.id,
                    thickness_nm: &b.film_nm,
                    alive: &mut alive,
                    pairs: &w.candidates.pairs,
                    objects: &objects,
                },
                scene.films.critical_thickness_nm,
                &mut report,
            );
        }
        st.stats.add_aging(&report);
        let removed = !merged.is_empty() || alive.iter().any(|a| !a);
        if !removed {
            if b.radius == radii_before {
                return;
            }
            // Only radii changed: the lists hold while the growth fits in the skin.
            if let Some(lists) = &mut st.lists {
                if lists.ref_radius.is_empty() {
                    lists.ref_radius = radii_before;
                }
                lists.grown = b
                    .radius
                    .iter()
                    .zip(&lists.ref_radius)
                    .map(|(r, r0)| r - r0)
                    .fold(0.0, f64::max);
            }
            st.solved_speed = None;
            return;
        }
        // Merged bubbles get their ids in the order made; a parent made by an earlier
        // merge of this frame is named by its new id.
        let n = b.len();
        let mut ids: Vec<u64> = b.id.clone();
        for c in &merged {
            let id = st.next_id;
            st.next_id += 1;
            let parents = [ids[c.parents[0]], ids[c.parents[1]]];
            ids.push(id);
            b.push(id, c.pos, c.radius, c.vel, c.thickness_nm, parents);
        }
        debug_assert_eq!(b.len(), n + merged.len());
        b.retain(&alive);
        st.lists = None;
        st.solved_speed = None;
        w.moved = None;
    }

    fn create(
        &mut self,
        region: &foam_scene::Region,
        radius: &foam_scene::RadiusDist,
        velocity: Vec3,
    ) {
        let st = &mut self.state;
        let pos = sample_region(&mut st.rng, region);
        let r = sample_radius(&mut st.rng, radius);
        st.add_bubble(pos, r, velocity, self.scene.films.initial_thickness_nm);
    }

    fn objects_at(&self, t: f64) -> Vec<ObjectState> {
        self.scene
            .objects
            .iter()
            .map(|o| ObjectState {
                shape: o.shape_at(t),
                velocity: o.motion.velocity_at(t),
                k_r: o.coefficients.k_r,
                k_a: o.coefficients.k_a,
                k_of: o.coefficients.k_of,
            })
            .collect()
    }

    fn r_min(&self) -> f64 {
        self.state
            .bubbles
            .radius
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min)
    }

    /// Neighbour search: rebuilds the candidate lists if any bubble moved more than half
    /// the skin, reordering the bubbles by cell when `when` allows it. At a frame
    /// boundary patched lists are rebuilt too, so that between frames the lists are what
    /// a fresh build at [`State::lists`] gives.
    fn refresh_candidates(&mut self, when: Evaluation) {
        let w = &mut self.work;
        let patched = when == Evaluation::FrameBoundary && w.candidates.patches > 0;
        let n = self.state.bubbles.len();
        let grown = self.state.lists.as_ref().map_or(0.0, |l| l.grown);
        let stale = match w.moved.take() {
            Some(moved) => w.candidates.is_stale_after(n, &moved, grown),
            None => {
                w.candidates
                    .is_stale(reference(&self.state.lists), &self.state.bubbles.pos, grown)
            }
        };
        if self.state.lists.is_some() && !patched && !stale {
            return;
        }
        let reorder = when != Evaluation::HalfStep;
        // An empty foam has no smallest radius: no skin (nor an infinite one, which would
        // never go stale and cannot be saved in a checkpoint).
        let skin = if self.state.bubbles.is_empty() {
            0.0
        } else {
            SKIN_FRACTION * self.r_min()
        };
        let st = &mut self.state;
        let w = &mut self.work;
        let b = &mut st.bubbles;
        if reorder {
            let order = w.candidates.cell_order(&b.pos, &b.radius, skin);
            b.permute(order, &mut w.spare);
            w.candidates.build_sorted(&b.pos, &b.radius);
        } else {
            w.candidates.build(&b.pos, &b.radius, skin);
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

    /// Forces and the velocity solve at the current positions and time `t`; leaves the
    /// velocities in `bubbles.vel` and returns the largest speed.
    fn evaluate(&mut self, t: f64, when: Evaluation) -> f64 {
        let t0 = Instant::now();
        self.refresh_candidates(when);
        let t0 = self.phases.add(Phase::NeighbourSearch, t0);
        let objects = self.objects_at(t);
        let f = &self.scene.foam;
        let st = &mut self.state;
        let w = &mut self.work;
        let b = &mut st.bubbles;
        w.contacts.update(
            &b.pos,
            &b.radius,
            &w.candidates.pairs,
            &objects,
            PairCoefficients {
                k_r: f.k_r,
                k_a: f.k_a,
            },
            SystemCoefficients {
                k_v: f.k_v,
                k_air: f.k_air,
                gravity: f.gravity,
            },
            &b.vel,
            w.solver.warm_start(),
        );
        let t0 = self.phases.add(Phase::Contacts, t0);
        let c = &w.contacts;
        let sys = System::new(&c.neighbours, &c.diag, &c.inv_diag, f.k_v);
        let params = SolverParams {
            tolerance: self.scene.solver.tolerance,
            max_iterations: self.scene.solver.max_iterations,
        };
        let solve = w.solver.solve_started(&sys, &c.rhs, &mut b.vel, params);
        self.phases.add(Phase::Solve, t0);
        let stats = &mut st.stats;
        stats.solves += 1;
        stats.cg_iterations += solve.iterations as u64;
        stats.worst_relative_residual = stats.worst_relative_residual.max(solve.relative_residual);
        if !solve.converged {
            stats.unconverged_solves += 1;
        }
        w.last_solve = solve;
        st.solved_speed = Some(solve.max_norm);
        solve.max_norm
    }

    fn diverged(&self, what: String, cause: &str) -> SimError {
        SimError::Diverged {
            frame: self.state.next_frame,
            time_s: self.state.time_s,
            what,
            cause: cause.to_string(),
        }
    }

    /// One step of at most `dt_max`: neighbour search → forces → velocity solve →
    /// integrate → rupture and creation. Returns the step taken.
    fn step(&mut self, dt_max: f64) -> Result<f64, SimError> {
        // The frame just written already solved for these positions: reuse it.
        let vmax = match self.state.solved_speed {
            Some(vmax) => vmax,
            None => self.evaluate(self.state.time_s, Evaluation::StepStart),
        };
        if !vmax.is_finite() {
            return Err(self.diverged(
                format!(
                    "non-finite velocity (solver residual {:.3e})",
                    self.work.last_solve.relative_residual
                ),
                "a coefficient far out of scale (k_air too small next to k_r, k_a or gravity)",
            ));
        }
        let tm = &self.scene.time;
        let mut dt = dt_max.min(tm.max_step_s);
        if vmax > 0.0 && !self.state.bubbles.is_empty() {
            dt = dt.min(tm.cfl * self.r_min() / vmax);
        }
        let integrator = tm.integrator;
        let n = self.state.bubbles.len();
        let st = &mut self.state;
        let (b, refs) = (&mut st.bubbles, reference(&st.lists));
        let w = &mut self.work;
        match integrator {
            Integrator::Euler => {
                let vel = &b.vel;
                w.moved = move_bubbles(&mut b.pos, refs, |i, p| p + vel[i] * dt);
            }
            Integrator::Midpoint => {
                let start = b.pos.clone();
                let vel = &b.vel;
                w.moved = move_bubbles(&mut b.pos, refs, |i, p| p + vel[i] * (0.5 * dt));
                let v_half = self.evaluate(self.state.time_s + 0.5 * dt, Evaluation::HalfStep);
                if !v_half.is_finite() {
                    return Err(self.diverged(
                        "non-finite velocity at a half step".into(),
                        "k_air too small",
                    ));
                }
                let st = &mut self.state;
                let (b, refs) = (&mut st.bubbles, reference(&st.lists));
                let vel = &b.vel;
                self.work.moved = move_bubbles(&mut b.pos, refs, |i, _| start[i] + vel[i] * dt);
            }
        }
        let st = &mut self.state;
        st.solved_speed = None;
        st.time_s += dt;
        st.stats.substeps += 1;
        st.stats.bubble_steps += n as u64;
        self.run_events(self.state.time_s);
        Ok(dt)
    }

    /// Advances to the next frame's time and returns that frame (rows sorted by id).
    /// Frame 0 is the state at `t = 0`.
    pub fn next_frame(&mut self) -> Result<BubbleFrame, SimError> {
        // Run the frame's substeps on a worker of the pool: each substep makes a few dozen
        // parallel passes, and a pass started from outside the pool parks the calling
        // thread on a lock and wakes it again (tens of µs of futex calls a pass). The
        // other workers are kept awake meanwhile (see `keep_awake`).
        let done = &AtomicBool::new(false);
        rayon::scope(|s| {
            let frame_thread = rayon::current_thread_index();
            for _ in 1..rayon::current_num_threads() {
                s.spawn(move |_| keep_awake(done, frame_thread));
            }
            let _stop = Stop(done);
            self.advance_frame()
        })
    }

    fn advance_frame(&mut self) -> Result<BubbleFrame, SimError> {
        let index = self.state.next_frame;
        let target = self.scene.time.frame_time(index);
        let mut substeps = 0u64;
        while self.state.time_s < target {
            let remaining = target - self.state.time_s;
            let dt = self.step(remaining)?;
            if remaining - dt <= remaining * 1e-12 {
                self.state.time_s = target; // land exactly on the frame time
            }
            substeps += 1;
            if substeps > MAX_SUBSTEPS_PER_FRAME {
                let vmax = self
                    .state
                    .bubbles
                    .vel
                    .iter()
                    .map(|v| v.norm())
                    .fold(0.0, f64::max);
                return Err(self.diverged(
                    format!("more than {MAX_SUBSTEPS_PER_FRAME} substeps in one frame (fastest bubble {vmax:.3e} units/s)"),
                    "the step is limited by a runaway velocity: k_air too small, or k_r / gravity too large for the bubble size",
                ));
            }
        }
        if index > 0 && (self.scene.aging.is_on() || self.scene.films.is_on()) {
            self.age(target - self.scene.time.frame_time(index - 1));
        }
        // The velocities belonging to the frame's positions.
        if self.state.solved_speed.is_none() {
            let vmax = self.evaluate(self.state.time_s, Evaluation::FrameBoundary);
            if !vmax.is_finite() {
                return Err(self.diverged(
                    "non-finite velocity".into(),
                    "k_air too small next to the other coefficients",
                ));
            }
        }
        let b = &self.state.bubbles;
        if let Some(i) = b.pos.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(self.diverged(
                format!("bubble {} has a non-finite position", b.id[i]),
                "a step too large (lower time.cfl or time.max_step_s)",
            ));
        }
        debug_assert!(
            self.work.candidates.patches == 0,
            "between frames the workspace's lists are a fresh build at State::lists"
        );
        self.state.next_frame += 1;
        Ok(self.frame_table(index))
    }

    /// The current state as a frame table, rows sorted by id.
    fn frame_table(&mut self, index: u32) -> BubbleFrame {
        let b = &self.state.bubbles;
        let w = &mut self.work;
        // The order changes only when the bubbles are reordered, created or removed: most
        // frames reuse the last sort.
        let spare = &mut w.spare;
        if spare.sorted_ids != b.id {
            spare.by_id.clear();
            spare.by_id.extend(0..b.len());
            spare.by_id.sort_unstable_by_key(|&i| b.id[i]);
            spare.sorted_ids.clone_from(&b.id);
        }
        let order = &spare.by_id;
        let contacts = &w.contacts;
        BubbleFrame {
            frame: index,
            time_s: self.state.time_s,
            id: order.iter().map(|&i| b.id[i]).collect(),
            pos: order.iter().map(|&i| b.pos[i]).collect(),
            radius: order.iter().map(|&i| b.radius[i]).collect(),
            vel: order.iter().map(|&i| b.vel[i]).collect(),
            neighbours: order.iter().map(|&i| contacts.neighbour_count(i)).collect(),
            contacts: order.iter().map(|&i| contacts.contacts[i]).collect(),
            films: self.scene.films.is_on().then(|| FilmColumns {
                thickness_nm: order.iter().map(|&i| b.film_nm[i] as f32).collect(),
                parent_a: order.iter().map(|&i| b.parents[i][0]).collect(),
                parent_b: order.iter().map(|&i| b.parents[i][1]).collect(),
            }),
        }
    }
}
