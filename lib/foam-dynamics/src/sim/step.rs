//! The step loop: [`Simulation::next_frame`] runs a frame's steps, each neighbour search
//! → forces → velocity solve ([`Simulation::evaluate`]) → integrate → events, then the
//! frame's aging, and returns the frame table.

use super::error::SimError;
use super::simulation::{Phase, Simulation};
use super::state::{reference, Evaluation};
use crate::forces::{ObjectState, PairCoefficients, SystemCoefficients};
use crate::grid::Displacement;
use crate::par::BLOCK;
use crate::solver::{SolverParams, System};
use foam_core::{BubbleFrame, FilmColumns, Vec3};
use foam_scene::Integrator;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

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

/// Substeps allowed between two frames before the run is called runaway.
const MAX_SUBSTEPS_PER_FRAME: u64 = 200_000;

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

impl Simulation {
    /// The scene's objects at time `t`, as the forces see them.
    pub(super) fn objects_at(&self, t: f64) -> Vec<ObjectState> {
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

    /// Forces and the velocity solve at the current positions and time `t`; leaves the
    /// velocities in `bubbles.vel` and returns the largest speed.
    fn evaluate(&mut self, t: f64, when: Evaluation) -> f64 {
        let t0 = Instant::now();
        self.work.refresh_candidates(&mut self.state, when);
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
            dt = dt.min(tm.cfl * self.state.bubbles.min_radius() / vmax);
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
        let since_last = if index > 0 {
            target - self.scene.time.frame_time(index - 1)
        } else {
            0.0
        };
        if self.scene.drainage.is_on() {
            self.drain(since_last)?;
        }
        if index > 0 && (self.scene.aging.is_on() || self.scene.films.is_on()) {
            self.age(since_last);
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
            liquid_fraction: self.scene.drainage.is_on().then(|| {
                let (up, liquid) = (self.scene.liquid.up(), &self.state.liquid);
                order
                    .iter()
                    .map(|&i| {
                        liquid
                            .as_ref()
                            .map_or(0.0, |l| l.fraction_at(b.pos[i].dot(&up)))
                            as f32
                    })
                    .collect()
            }),
            films: self.scene.films.is_on().then(|| FilmColumns {
                thickness_nm: order.iter().map(|&i| b.film_nm[i] as f32).collect(),
                parent_a: order.iter().map(|&i| b.parents[i][0]).collect(),
                parent_b: order.iter().map(|&i| b.parents[i][1]).collect(),
            }),
        }
    }
}
