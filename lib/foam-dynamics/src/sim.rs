use crate::forces::{Contacts, ObjectState, PairCoefficients, SystemCoefficients};
use crate::grid::{CandidateList, Displacement};
use crate::par::BLOCK;
use crate::solver::{SolveStats, Solver, SolverParams, System};
use crate::sources::{sample_radius, sample_region, EventKind, Schedule};
use foam_core::{BubbleFrame, Rng, Vec3};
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
/// profiling; not part of the state, so not saved in a [`Snapshot`]).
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
}

impl Bubbles {
    pub fn len(&self) -> usize {
        self.id.len()
    }
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }
    fn push(&mut self, id: u64, pos: Vec3, radius: f64, vel: Vec3) {
        self.id.push(id);
        self.pos.push(pos);
        self.radius.push(radius);
        self.vel.push(vel);
    }
    fn swap_remove(&mut self, i: usize) {
        self.id.swap_remove(i);
        self.pos.swap_remove(i);
        self.radius.swap_remove(i);
        self.vel.swap_remove(i);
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
    }
}

/// Scratch for [`Bubbles::permute`] and the frame table's id order.
#[derive(Default)]
struct Spare {
    ids: Vec<u64>,
    vectors: Vec<Vec3>,
    scalars: Vec<f64>,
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
    #[error("a file source gave bad bubbles: {0}")]
    BadSeed(String),
}

/// Everything a simulation needs to go on bit for bit from a frame boundary: the foam in
/// its internal order, the neighbour lists' reference positions (rebuild timing and the
/// cell reordering it does change summation order), the cached velocities, the schedule
/// and the generator. Scratch buffers are rebuilt from it.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Snapshot {
    pub t: f64,
    pub next_frame: u32,
    pub rng: [u64; 4],
    pub next_id: u64,
    /// The schedule's next event times; `None` = never (JSON has no infinity).
    pub next_place: Vec<Option<f64>>,
    pub next_emit: Vec<Option<f64>>,
    pub next_rupture: Option<f64>,
    pub bubbles: Bubbles,
    pub candidates_valid: bool,
    pub ref_pos: Vec<Vec3>,
    pub skin: f64,
    pub velocities_valid: bool,
    pub vmax: f64,
    pub stats: RunStats,
}

fn finite(t: f64) -> Option<f64> {
    t.is_finite().then_some(t)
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

pub struct Simulation {
    scene: Scene,
    pub bubbles: Bubbles,
    t: f64,
    next_frame: u32,
    rng: Rng,
    next_id: u64,
    schedule: Schedule,
    seeds: BTreeMap<usize, Vec<Seeded>>,
    // Scratch, rebuilt as needed.
    candidates: CandidateList,
    candidates_valid: bool,
    velocities_valid: bool,
    contacts: Contacts,
    solver: Solver,
    stats: RunStats,
    last_solve: SolveStats,
    /// The largest speed of the last evaluation (valid with `velocities_valid`).
    vmax: f64,
    /// The displacements from the candidate lists' reference positions, as the last
    /// integration pass measured them, for the next staleness check (which takes them;
    /// `None`: measure anew). A patched-in bubble adds its zero displacement; a removed
    /// one leaves a bound on the others.
    moved: Option<Displacement>,
    phases: PhaseTimes,
    spare: Spare,
}

impl Simulation {
    /// A simulation at `t = 0`, with every source that starts at 0 already placed.
    /// `seeds` holds the bubbles of each file source, by source index.
    pub fn new(scene: &Scene, seeds: BTreeMap<usize, Vec<Seeded>>) -> Result<Simulation, SimError> {
        for (k, s) in &seeds {
            for (i, b) in s.iter().enumerate() {
                if !(b.pos.iter().all(|x| x.is_finite()) && b.radius.is_finite() && b.radius > 0.0)
                {
                    return Err(SimError::BadSeed(format!(
                        "source \"{}\" row {i}: position must be finite and radius > 0, found ({}, {}, {}) radius {}",
                        scene.sources[*k].name, b.pos.x, b.pos.y, b.pos.z, b.radius
                    )));
                }
            }
        }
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
        let mut sim = Simulation {
            scene: scene.clone(),
            bubbles: Bubbles::default(),
            t: 0.0,
            next_frame: 0,
            rng,
            next_id: 0,
            schedule: Schedule {
                place,
                emit,
                rupture,
            },
            seeds,
            candidates: CandidateList::default(),
            candidates_valid: false,
            velocities_valid: false,
            contacts: Contacts::default(),
            solver: Solver::default(),
            stats: RunStats::default(),
            last_solve: SolveStats::default(),
            vmax: 0.0,
            moved: None,
            phases: PhaseTimes::default(),
            spare: Spare::default(),
        };
        sim.run_events(0.0);
        Ok(sim)
    }

    /// The state at the last frame boundary, for saving (see [`Snapshot`]).
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            t: self.t,
            next_frame: self.next_frame,
            rng: self.rng.state(),
            next_id: self.next_id,
            next_place: self.schedule.place.iter().map(|&t| finite(t)).collect(),
            next_emit: self.schedule.emit.iter().map(|&t| finite(t)).collect(),
            next_rupture: finite(self.schedule.rupture),
            bubbles: self.bubbles.clone(),
            // Frame boundaries rebuild patched lists, so this holds at every snapshot; were
            // it not so, the restored run would search anew (correct, not bit-identical).
            candidates_valid: self.candidates_valid && self.candidates.patches == 0,
            ref_pos: self.candidates.ref_pos.clone(),
            skin: self.candidates.skin,
            velocities_valid: self.velocities_valid,
            vmax: self.vmax,
            stats: self.stats,
        }
    }

    /// A simulation that goes on from `snap` exactly as the one that took it would have.
    pub fn restore(
        scene: &Scene,
        seeds: BTreeMap<usize, Vec<Seeded>>,
        snap: Snapshot,
    ) -> Result<Simulation, SimError> {
        let n = snap.bubbles.len();
        let b = &snap.bubbles;
        if [b.pos.len(), b.radius.len(), b.vel.len()]
            .iter()
            .any(|&l| l != n)
            || (snap.candidates_valid && snap.ref_pos.len() != n)
            || snap.next_place.len() != scene.sources.len()
            || snap.next_emit.len() != scene.sources.len()
        {
            return Err(SimError::BadSeed(
                "the saved state does not fit this scene".into(),
            ));
        }
        let mut sim = Simulation::new(scene, seeds)?;
        sim.t = snap.t;
        sim.next_frame = snap.next_frame;
        sim.rng = Rng::from_state(snap.rng);
        sim.next_id = snap.next_id;
        let never = |t: &Option<f64>| t.unwrap_or(f64::INFINITY);
        sim.schedule = Schedule {
            place: snap.next_place.iter().map(never).collect(),
            emit: snap.next_emit.iter().map(never).collect(),
            rupture: never(&snap.next_rupture),
        };
        sim.bubbles = snap.bubbles;
        sim.candidates_valid = snap.candidates_valid;
        if snap.candidates_valid {
            // The lists were built at ref_pos in the current order: building them again
            // there gives the same lists.
            sim.candidates
                .build(&snap.ref_pos, &sim.bubbles.radius, snap.skin);
        }
        sim.velocities_valid = snap.velocities_valid;
        sim.vmax = snap.vmax;
        sim.stats = snap.stats;
        Ok(sim)
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }
    pub fn time(&self) -> f64 {
        self.t
    }
    pub fn stats(&self) -> RunStats {
        self.stats
    }
    pub fn phase_times(&self) -> PhaseTimes {
        self.phases
    }
    pub fn last_solve(&self) -> SolveStats {
        self.last_solve
    }
    /// The frame the next [`Simulation::next_frame`] returns.
    pub fn frame_index(&self) -> u32 {
        self.next_frame
    }
    pub fn is_done(&self) -> bool {
        self.next_frame >= self.scene.time.frames
    }

    /// Applies every scheduled event at or before `t`, in time order.
    fn run_events(&mut self, t: f64) {
        while let Some((when, kind)) = self.schedule.next_until(t) {
            match kind {
                EventKind::Place(k) => {
                    self.schedule.place[k] = f64::INFINITY;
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
                            for b in self.seeds.get(&k).cloned().unwrap_or_default() {
                                let id = self.take_id();
                                self.bubbles.push(id, b.pos, b.radius, b.vel);
                                self.stats.created += 1;
                            }
                        }
                    }
                    // Many bubbles at once: search anew.
                    self.candidates_valid = false;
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
                        if self.patch_or_invalidate() {
                            let b = &self.bubbles;
                            self.candidates.add_last(&b.pos, &b.radius);
                            // At its reference position: a zero displacement, which the
                            // measure of the last integration pass has to include.
                            if let Some(moved) = &mut self.moved {
                                moved.add(Vec3::zeros());
                            }
                        }
                        let next = when + self.rng.exponential(rate);
                        self.schedule.emit[k] = if next < stop { next } else { f64::INFINITY };
                    }
                }
                EventKind::Rupture => {
                    if !self.bubbles.is_empty() {
                        let victim = self.rng.below(self.bubbles.len() as u64) as usize;
                        self.bubbles.swap_remove(victim);
                        if self.patch_or_invalidate() {
                            self.candidates.swap_remove(victim);
                        }
                        self.stats.ruptured += 1;
                    }
                    self.schedule.rupture = when + self.rng.exponential(self.scene.rupture_rate);
                }
            }
            self.velocities_valid = false;
        }
    }

    /// Whether to patch one more created or removed bubble into the candidate lists;
    /// if not, marks them for a new search. Each patch rewrites all the lists (a linear
    /// copy, without the rebuild's search), so [`MAX_PATCHES`] bounds that work between
    /// builds.
    fn patch_or_invalidate(&mut self) -> bool {
        if self.candidates_valid && self.candidates.patches < MAX_PATCHES {
            true
        } else {
            self.candidates_valid = false;
            false
        }
    }

    fn take_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    fn create(
        &mut self,
        region: &foam_scene::Region,
        radius: &foam_scene::RadiusDist,
        velocity: Vec3,
    ) {
        let pos = sample_region(&mut self.rng, region);
        let r = sample_radius(&mut self.rng, radius);
        let id = self.take_id();
        self.bubbles.push(id, pos, r, velocity);
        self.stats.created += 1;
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
        self.bubbles
            .radius
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min)
    }

    /// Neighbour search: rebuilds the candidate lists if any bubble moved more than half
    /// the skin, reordering the bubbles by cell when `when` allows it. At a frame
    /// boundary patched lists are rebuilt too, so that the state a [`Snapshot`] saves
    /// holds lists that a fresh build at the reference positions reproduces.
    fn refresh_candidates(&mut self, when: Evaluation) {
        let patched = when == Evaluation::FrameBoundary && self.candidates.patches > 0;
        let n = self.bubbles.len();
        let stale = match self.moved.take() {
            Some(moved) => self.candidates.is_stale_after(n, &moved),
            None => self.candidates.is_stale(&self.bubbles.pos),
        };
        if self.candidates_valid && !patched && !stale {
            return;
        }
        let reorder = when != Evaluation::HalfStep;
        // An empty foam has no smallest radius: no skin (nor an infinite one, which would
        // never go stale and cannot be saved in a checkpoint).
        let skin = if self.bubbles.is_empty() {
            0.0
        } else {
            SKIN_FRACTION * self.r_min()
        };
        let b = &mut self.bubbles;
        if reorder {
            let order = self.candidates.cell_order(&b.pos, &b.radius, skin);
            b.permute(order, &mut self.spare);
            self.candidates.build_sorted(&b.pos, &b.radius);
        } else {
            self.candidates.build(&b.pos, &b.radius, skin);
        }
        self.candidates_valid = true;
        self.stats.neighbour_builds += 1;
    }

    /// Forces and the velocity solve at the current positions and time `t`; leaves the
    /// velocities in `bubbles.vel` and returns the largest speed.
    fn evaluate(&mut self, t: f64, when: Evaluation) -> f64 {
        let t0 = Instant::now();
        self.refresh_candidates(when);
        let t0 = self.phases.add(Phase::NeighbourSearch, t0);
        let objects = self.objects_at(t);
        let f = &self.scene.foam;
        let b = &self.bubbles;
        self.contacts.update(
            &b.pos,
            &b.radius,
            &self.candidates.pairs,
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
            self.solver.warm_start(),
        );
        let t0 = self.phases.add(Phase::Contacts, t0);
        let c = &self.contacts;
        let sys = System::new(&c.neighbours, &c.diag, &c.inv_diag, f.k_v);
        let params = SolverParams {
            tolerance: self.scene.solver.tolerance,
            max_iterations: self.scene.solver.max_iterations,
        };
        let st = self
            .solver
            .solve_started(&sys, &c.rhs, &mut self.bubbles.vel, params);
        self.phases.add(Phase::Solve, t0);
        self.stats.solves += 1;
        self.stats.cg_iterations += st.iterations as u64;
        self.stats.worst_relative_residual =
            self.stats.worst_relative_residual.max(st.relative_residual);
        if !st.converged {
            self.stats.unconverged_solves += 1;
        }
        self.last_solve = st;
        self.velocities_valid = true;
        self.vmax = st.max_norm;
        self.vmax
    }

    fn diverged(&self, what: String, cause: &str) -> SimError {
        SimError::Diverged {
            frame: self.next_frame,
            time_s: self.t,
            what,
            cause: cause.to_string(),
        }
    }

    /// One step of at most `dt_max`: neighbour search → forces → velocity solve →
    /// integrate → rupture and creation. Returns the step taken.
    fn step(&mut self, dt_max: f64) -> Result<f64, SimError> {
        // The frame just written already solved for these positions: reuse it.
        let vmax = if self.velocities_valid {
            self.vmax
        } else {
            self.evaluate(self.t, Evaluation::StepStart)
        };
        if !vmax.is_finite() {
            return Err(self.diverged(
                format!(
                    "non-finite velocity (solver residual {:.3e})",
                    self.last_solve.relative_residual
                ),
                "a coefficient far out of scale (k_air too small next to k_r, k_a or gravity)",
            ));
        }
        let tm = &self.scene.time;
        let mut dt = dt_max.min(tm.max_step_s);
        if vmax > 0.0 && !self.bubbles.is_empty() {
            dt = dt.min(tm.cfl * self.r_min() / vmax);
        }
        let n = self.bubbles.len();
        let reference = &self.candidates.ref_pos;
        match tm.integrator {
            Integrator::Euler => {
                let vel = &self.bubbles.vel;
                self.moved = move_bubbles(&mut self.bubbles.pos, reference, |i, p| p + vel[i] * dt);
            }
            Integrator::Midpoint => {
                let start = self.bubbles.pos.clone();
                let vel = &self.bubbles.vel;
                self.moved = move_bubbles(&mut self.bubbles.pos, reference, |i, p| {
                    p + vel[i] * (0.5 * dt)
                });
                let v_half = self.evaluate(self.t + 0.5 * dt, Evaluation::HalfStep);
                if !v_half.is_finite() {
                    return Err(self.diverged(
                        "non-finite velocity at a half step".into(),
                        "k_air too small",
                    ));
                }
                let vel = &self.bubbles.vel;
                let reference = &self.candidates.ref_pos;
                self.moved = move_bubbles(&mut self.bubbles.pos, reference, |i, _| {
                    start[i] + vel[i] * dt
                });
            }
        }
        self.velocities_valid = false;
        self.t += dt;
        self.stats.substeps += 1;
        self.stats.bubble_steps += n as u64;
        self.run_events(self.t);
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
        let index = self.next_frame;
        let target = self.scene.time.frame_time(index);
        let mut substeps = 0u64;
        while self.t < target {
            let remaining = target - self.t;
            let dt = self.step(remaining)?;
            if remaining - dt <= remaining * 1e-12 {
                self.t = target; // land exactly on the frame time
            }
            substeps += 1;
            if substeps > MAX_SUBSTEPS_PER_FRAME {
                let vmax = self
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
        // The velocities belonging to the frame's positions.
        if !self.velocities_valid {
            let vmax = self.evaluate(self.t, Evaluation::FrameBoundary);
            if !vmax.is_finite() {
                return Err(self.diverged(
                    "non-finite velocity".into(),
                    "k_air too small next to the other coefficients",
                ));
            }
        }
        if let Some(i) = self
            .bubbles
            .pos
            .iter()
            .position(|p| !p.iter().all(|x| x.is_finite()))
        {
            return Err(self.diverged(
                format!("bubble {} has a non-finite position", self.bubbles.id[i]),
                "a step too large (lower time.cfl or time.max_step_s)",
            ));
        }
        self.next_frame += 1;
        Ok(self.frame_table(index))
    }

    /// The current state as a frame table, rows sorted by id.
    fn frame_table(&mut self, index: u32) -> BubbleFrame {
        let b = &self.bubbles;
        // The order changes only when the bubbles are reordered, created or removed: most
        // frames reuse the last sort.
        let spare = &mut self.spare;
        if spare.sorted_ids != b.id {
            spare.by_id.clear();
            spare.by_id.extend(0..b.len());
            spare.by_id.sort_unstable_by_key(|&i| b.id[i]);
            spare.sorted_ids.clone_from(&b.id);
        }
        let order = &spare.by_id;
        BubbleFrame {
            frame: index,
            time_s: self.t,
            id: order.iter().map(|&i| b.id[i]).collect(),
            pos: order.iter().map(|&i| b.pos[i]).collect(),
            radius: order.iter().map(|&i| b.radius[i]).collect(),
            vel: order.iter().map(|&i| b.vel[i]).collect(),
            neighbours: order
                .iter()
                .map(|&i| self.contacts.neighbour_count(i))
                .collect(),
            contacts: order.iter().map(|&i| self.contacts.contacts[i]).collect(),
        }
    }
}
