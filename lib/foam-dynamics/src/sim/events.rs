//! What changes the foam besides its motion: the scheduled events (sources' placements
//! and emissions, random rupture; docs/model.md §7), run after each step, and a frame's
//! aging (docs/model.md §11), run once the frame's steps are done.

use super::error::SimError;
use super::simulation::Simulation;
use super::state::{Change, Evaluation};
use crate::aging::{self, Foam, Report, Rupturing};
use crate::liquid::{self, FoamLiquid};
use crate::sources::{sample_radius, sample_region, EventKind};
use foam_scene::SourceKind;

impl Simulation {
    /// Applies every scheduled event at or before `t`, in time order.
    pub(super) fn run_events(&mut self, t: f64) {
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
                        let st = &mut self.state;
                        self.work.follow(st, Change::Added);
                        let next = when + st.rng.exponential(rate);
                        st.schedule.emit[k] = if next < stop { next } else { f64::INFINITY };
                    }
                }
                EventKind::Rupture => {
                    let st = &mut self.state;
                    if !st.bubbles.is_empty() {
                        let victim = st.rng.below(st.bubbles.len() as u64) as usize;
                        st.bubbles.swap_remove(victim);
                        st.stats.ruptured += 1;
                        self.work.follow(st, Change::Removed(victim));
                    }
                    st.schedule.rupture = when + st.rng.exponential(self.scene.rupture_rate);
                }
            }
            self.state.solved_speed = None;
        }
    }

    /// A new bubble from a random source, at a random place and of a random size.
    fn create(
        &mut self,
        region: &foam_scene::Region,
        radius: &foam_scene::RadiusDist,
        velocity: foam_core::Vec3,
    ) {
        let st = &mut self.state;
        let pos = sample_region(&mut st.rng, region);
        let r = sample_radius(&mut st.rng, radius);
        st.add_bubble(pos, r, velocity, self.scene.films.initial_thickness_nm);
    }

    /// The frame's drainage over the `dt` since the last frame, with the column moved to
    /// the foam's height; the column starts, uniformly wet, at the first frame that has
    /// bubbles.
    pub(super) fn drain(&mut self, dt: f64) -> Result<(), SimError> {
        let scene = &self.scene;
        let b = &self.state.bubbles;
        let Some(extent) = liquid::extent(scene.liquid.up(), &b.pos, &b.radius) else {
            return Ok(());
        };
        let edge = liquid::edge_length(&b.radius);
        let Some(column) = &mut self.state.liquid else {
            self.state.liquid = Some(FoamLiquid::new(&scene.drainage, extent));
            return Ok(());
        };
        column
            .drain(&scene.drainage, &scene.liquid, extent, edge, dt)
            .map_err(|e| SimError::Drainage {
                frame: self.state.next_frame,
                time_s: self.state.time_s,
                why: e.to_string(),
            })
    }

    /// A frame's aging over the `dt` since the last frame, at the positions the mechanics
    /// reached: gas exchange, then film thinning and rupture. Radii that only grew keep
    /// the candidate lists while the growth fits in their skin; bubbles that went or came
    /// send them to be searched anew.
    pub(super) fn age(&mut self, dt: f64) {
        // Candidate lists current for these positions (a rebuild here may reorder).
        self.work
            .refresh_candidates(&mut self.state, Evaluation::FrameBoundary);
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
            let suction = match &st.liquid {
                Some(liquid) => {
                    let (up, edge) = (scene.liquid.up(), liquid::edge_length(&b.radius));
                    b.pos
                        .iter()
                        .map(|p| liquid.suction_pa(&scene.liquid, edge, p.dot(&up)))
                        .collect()
                }
                None => aging::hydrostatic_suction(
                    &scene.films,
                    &scene.liquid,
                    &b.pos,
                    &b.radius,
                    &alive,
                ),
            };
            aging::thin_films(
                &scene.liquid,
                &suction,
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
}
