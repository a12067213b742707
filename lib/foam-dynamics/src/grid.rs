//! The broad phase: a uniform cell grid and Verlet candidate lists with a skin.
//!
//! Candidates of bubble `i` are all `j` with `|p_i - p_j| < r_i + r_j + skin` at build
//! time. While no bubble has moved more than `skin / 2` since, every overlapping pair is
//! still among the candidates, so the list is reused (the modern form of the paper's
//! temporal coherence, docs/model.md §6); more generally while every displacement lies within
//! `skin / 2` of one common vector, which keeps the lists of a foam that moves as a whole
//! ([`Displacement`]). Building also yields a cell order of the bubbles, which
//! the simulation applies to its arrays so that neighbours sit close in memory.

use crate::par::{Csr, BLOCK};
use foam_core::Vec3;
use rayon::prelude::*;

/// Cells are `1/SPAN` of the largest reach wide and the search scans `SPAN` cells each
/// way: two (a 5×5×5 block) tests fewer bubbles than one (3×3×3 of wider cells), whose
/// corners lie farther out of reach.
const SPAN: usize = 2;

#[derive(Default)]
pub struct CandidateList {
    /// One row per bubble. The positions the rows were built at (their reference, which
    /// the staleness tests measure from) are the caller's: the simulation keeps them in
    /// its state, patched along with the lists.
    pub pairs: Csr,
    pub skin: f64,
    /// Bubbles created or removed since the last build, patched into the lists (see
    /// [`CandidateList::add_last`]) instead of searched anew.
    pub patches: u32,
    bins: CellBins,
    spare: Csr,
    near: Vec<bool>,
    moved: Vec<u32>,
}

/// Bubbles binned into a uniform grid by a stable counting sort: the bubbles of cell `c`
/// are `members[start[c]..start[c+1]]`, in index order.
#[derive(Default)]
struct CellBins {
    lo: Vec3,
    h: f64,
    d: [usize; 3],
    start: Vec<u32>,
    members: Vec<u32>,
    cell: Vec<u32>,
}

/// The grid of cells `cell` wide over the bounding box of `pos`, the cells grown if the
/// box would need more than ~4 cells a bubble.
fn cell_layout(pos: &[Vec3], cell: f64) -> (Vec3, f64, [usize; 3]) {
    // Minimum and maximum do not depend on the order of the blocks.
    let (lo, hi) = pos
        .par_chunks(BLOCK)
        .map(|ps| {
            ps.iter().fold(
                (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
                |(lo, hi), p| (lo.inf(p), hi.sup(p)),
            )
        })
        .reduce(
            || (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY)),
            |(lo, hi), (l, h)| (lo.inf(&l), hi.sup(&h)),
        );
    let mut h = cell;
    let budget = 4 * pos.len() + 64;
    loop {
        // Saturating: a huge extent gives usize::MAX cells, over budget, so coarser cells.
        let d = ((hi - lo) / h).map(|x| (x.floor() as usize).saturating_add(1));
        if d.x.saturating_mul(d.y).saturating_mul(d.z) <= budget {
            return (lo, h, [d.x, d.y, d.z]);
        }
        h *= 1.5;
    }
}

impl CellBins {
    fn cell_of(&self, p: &Vec3) -> [usize; 3] {
        let c = (p - self.lo) / self.h;
        [
            (c.x as usize).min(self.d[0] - 1),
            (c.y as usize).min(self.d[1] - 1),
            (c.z as usize).min(self.d[2] - 1),
        ]
    }

    /// Cells are numbered z, then y, then x.
    fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.d[1] + c[1]) * self.d[0] + c[0]
    }

    fn bin(&mut self, pos: &[Vec3], cell: f64) {
        (self.lo, self.h, self.d) = cell_layout(pos, cell);
        let ncell = self.d[0] * self.d[1] * self.d[2];
        let mut cells = std::mem::take(&mut self.cell);
        pos.par_iter()
            .with_min_len(BLOCK)
            .map(|p| self.index(self.cell_of(p)) as u32)
            .collect_into_vec(&mut cells);
        self.start.clear();
        self.start.resize(ncell + 1, 0);
        for &c in &cells {
            self.start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.start[c + 1] += self.start[c];
        }
        self.members.resize(pos.len(), 0);
        let mut fill: Vec<u32> = self.start[..ncell].to_vec();
        for (i, &c) in cells.iter().enumerate() {
            let slot = &mut fill[c as usize];
            self.members[*slot as usize] = i as u32;
            *slot += 1;
        }
        self.cell = cells;
    }
}

impl CandidateList {
    /// Rebuilds the candidate lists for the current positions.
    pub fn build(&mut self, pos: &[Vec3], radius: &[f64], skin: f64) {
        self.bin(pos, radius, skin);
        self.search(pos, radius);
    }

    /// The first half of a rebuild that puts the bubbles in cell order (z, then y, then
    /// x; stable within a cell) so that neighbours sit close in memory: bins the bubbles
    /// and returns the order. The caller reorders every per-bubble array so that new
    /// bubble `k` is old bubble `order[k]`, then calls [`CandidateList::build_sorted`].
    pub fn cell_order(&mut self, pos: &[Vec3], radius: &[f64], skin: f64) -> &[u32] {
        self.bin(pos, radius, skin);
        &self.bins.members
    }

    /// The second half of a reordering rebuild, with the reordered arrays.
    pub fn build_sorted(&mut self, pos: &[Vec3], radius: &[f64]) {
        assert_eq!(pos.len(), self.bins.members.len(), "binned another foam");
        // Sorted bubbles are their own cell order.
        self.bins
            .members
            .iter_mut()
            .enumerate()
            .for_each(|(k, m)| *m = k as u32);
        self.search(pos, radius);
    }

    fn bin(&mut self, pos: &[Vec3], radius: &[f64], skin: f64) {
        self.skin = skin;
        if pos.is_empty() {
            self.bins.members.clear();
            return;
        }
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        self.bins.bin(pos, (2.0 * r_max + skin) / SPAN as f64);
    }

    /// The candidate rows from the binned bubbles: every `j` within `r_i + r_j + skin`,
    /// ascending.
    fn search(&mut self, pos: &[Vec3], radius: &[f64]) {
        self.patches = 0;
        let skin = self.skin;
        let g = &self.bins;
        assert!(
            radius.len() == pos.len() && g.members.iter().all(|&j| (j as usize) < pos.len()),
            "binned another foam"
        );
        self.pairs.build_with(
            pos.len(),
            &mut Vec::<()>::new(),
            #[inline(always)]
            |i, out| {
                let p = pos[i];
                let reach_i = radius[i] + skin;
                let c = g.cell_of(&p);
                let first = out.len();
                let d = &g.d;
                // The x-runs of cells to scan, one per (y, z) row of the block; then one
                // resize for them all.
                let mut runs = [(0usize, 0usize); (2 * SPAN + 1) * (2 * SPAN + 1)];
                let mut nruns = 0;
                let mut total = 0;
                let (x0, x1) = (c[0].saturating_sub(SPAN), (c[0] + SPAN).min(d[0] - 1));
                let start = &g.start[..];
                for z in c[2].saturating_sub(SPAN)..=(c[2] + SPAN).min(d[2] - 1) {
                    // The first cell of each (y, z) row, stepping one row at a time.
                    let mut line = g.index([0, c[1].saturating_sub(SPAN), z]);
                    for _ in c[1].saturating_sub(SPAN)..=(c[1] + SPAN).min(d[1] - 1) {
                        let run = (start[line + x0] as usize, start[line + x1 + 1] as usize);
                        total += run.1 - run.0;
                        runs[nruns] = run;
                        nruns += 1;
                        line += d[0];
                    }
                }
                out.resize(first + total, 0);
                let slots = &mut out[first..];
                let mut end = 0;
                for &(a, b) in &runs[..nruns] {
                    // Branch-free, as in the contact pass: most bubbles scanned are out
                    // of reach. The bubble itself is among them, and kept: it is
                    // dropped below, out of this loop.
                    for &j in &g.members[a..b] {
                        // SAFETY: every member is below `pos.len() == radius.len()`
                        // (asserted above), and `end` counts at most the members seen,
                        // fewer than the `total` slots. This is the search's inner loop.
                        unsafe {
                            let (pj, rj) = (
                                *pos.get_unchecked(j as usize),
                                *radius.get_unchecked(j as usize),
                            );
                            let reach = reach_i + rj;
                            *slots.get_unchecked_mut(end) = j;
                            end += usize::from((pj - p).norm_squared() < reach * reach);
                        }
                    }
                }
                if let Some(me) = slots[..end].iter().position(|&j| j as usize == i) {
                    slots.copy_within(me + 1..end, me);
                    end -= 1;
                }
                out.truncate(first + end);
                // Bubbles in cell order (every reordering rebuild) come out ascending.
                if !out[first..].is_sorted() {
                    out[first..].sort_unstable();
                }
            },
        );
    }

    /// The bubble just appended at the end of `pos` joins the lists without a rebuild.
    ///
    /// Its candidates are every bubble within `r_b + r_j + 2 skin` now (a brute-force
    /// scan, far cheaper than a rebuild), and its reference position (the caller's to
    /// append) is its position now.
    /// The doubled skin keeps the Verlet guarantee. Bubbles are created between a step's
    /// integration and the next staleness check, which sees these very positions (the new
    /// bubble with a zero displacement: the caller adds it to the integration's
    /// [`Displacement`]); so at every later use of the lists (else they are rebuilt) there
    /// is a `c` with every displacement `d_i` within `skin/2` of it, a `c_now` now and a
    /// `c_then` then, and `|c_now| <= skin/2` (the new bubble's `d = 0` is among them).
    /// From now to then a pair `(b, j)` closes in by at most `|d_b(then) - d_j(then) +
    /// d_j(now)|`, each term within `skin/2` of `c_then`, `c_then` and `c_now`, plus
    /// `|c_now|`: `2 skin` in all. A pair left out, at least `2 skin` beyond contact now, is
    /// still beyond contact then.
    pub fn add_last(&mut self, pos: &[Vec3], radius: &[f64]) {
        let b = pos.len() - 1;
        assert_eq!(self.pairs.rows(), b, "the lists do not fit the foam");
        let (p, rb, skin) = (pos[b], radius[b], self.skin);
        self.near.clear();
        self.near.extend((0..b).map(|j| {
            let reach = rb + radius[j] + 2.0 * skin;
            (pos[j] - p).norm_squared() < reach * reach
        }));
        let near = &self.near;
        self.pairs.rewrite(&mut self.spare, b + 1, |i, old, out| {
            out.extend_from_slice(old);
            if i == b {
                out.extend((0..b as u32).filter(|&j| near[j as usize]));
            } else if near[i] {
                out.push(b as u32);
            }
        });
        self.patches += 1;
    }

    /// Bubble `v` was removed by `swap_remove` (the last bubble now sits at `v`): drops
    /// it from the lists and renames the moved bubble, without a rebuild.
    pub fn swap_remove(&mut self, v: usize) {
        let rows = self.pairs.rows();
        assert!(v < rows, "no bubble {v} in lists of {rows}");
        let last = rows - 1;
        let (v32, last32) = (v as u32, last as u32);
        let mut moved = std::mem::take(&mut self.moved);
        moved.clear();
        moved.extend_from_slice(self.pairs.row(last));
        self.pairs.rewrite(&mut self.spare, last, |i, old, out| {
            let row = if i == v { &moved[..] } else { old };
            out.extend(
                row.iter()
                    .filter(|&&j| j != v32)
                    .map(|&j| if j == last32 { v32 } else { j }),
            );
        });
        self.moved = moved;
        self.patches += 1;
    }

    /// True when the bubbles at `pos` have moved from the lists' reference positions
    /// `ref_pos`, relative to one another, far enough that a pair might overlap without
    /// being a candidate (see [`Displacement`]).
    pub fn is_stale(&self, ref_pos: &[Vec3], pos: &[Vec3], grown: f64) -> bool {
        if ref_pos.len() != pos.len() {
            return true;
        }
        let moved = pos
            .par_chunks(BLOCK)
            .zip(ref_pos.par_chunks(BLOCK))
            .map(|(p, r)| {
                let mut d = Displacement::default();
                p.iter().zip(r).for_each(|(p, r)| d.add(p - r));
                d
            })
            .reduce(Displacement::default, Displacement::merge);
        self.is_stale_after(pos.len(), &moved, grown)
    }

    /// [`CandidateList::is_stale`] for `n` bubbles whose displacements from their
    /// reference positions `moved` summarises (as an integration pass measured them), and
    /// whose radii have grown by at most `grown` since the build (aging): a pair's gap
    /// closes by at most `|d_i − d_j| + 2 grown`, so the lists hold while every
    /// `|d_i − c| <= skin / 2 − grown`.
    pub fn is_stale_after(&self, n: usize, moved: &Displacement, grown: f64) -> bool {
        let spread2 = moved.spread2();
        let reach = 0.5 * self.skin - grown;
        self.pairs.rows() != n || spread2.is_nan() || reach < 0.0 || spread2 > reach * reach
    }
}

/// The displacements `d_i` of the bubbles from their reference positions, as the
/// staleness test needs them. A pair's distance changes by at most `|d_i - d_j|`, and that
/// is `|(d_i - c) - (d_j - c)|` for any one vector `c`: the lists stay valid while every
/// `|d_i - c| <= skin / 2`. With `c = 0` that is the usual Verlet test; with `c` the centre
/// of the displacements' bounding box it forgives a foam that moves as a whole (settling,
/// sliding down a slope, carried by a moving container). The test takes the better of the
/// two.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Displacement {
    /// The largest `|d_i|²` (NaN if any is).
    max2: f64,
    /// Per coordinate, the smallest and largest `d_i` (`+inf` and `-inf` for none).
    lo: Vec3,
    hi: Vec3,
}

impl Default for Displacement {
    /// No bubble.
    fn default() -> Self {
        Displacement {
            max2: 0.0,
            lo: Vec3::repeat(f64::INFINITY),
            hi: Vec3::repeat(f64::NEG_INFINITY),
        }
    }
}

impl Displacement {
    /// Adds one bubble's displacement (a bubble just placed at its reference adds zero).
    #[inline(always)]
    pub fn add(&mut self, d: Vec3) {
        // Plain comparisons, cheaper than NaN-aware ones in the integration pass: a NaN
        // in `d` leaves the box alone but makes `max2` NaN, and a NaN `max2` stays.
        let d2 = d.norm_squared();
        if d2 > self.max2 || d2.is_nan() {
            self.max2 = d2;
        }
        for c in 0..3 {
            self.lo[c] = if d[c] < self.lo[c] { d[c] } else { self.lo[c] };
            self.hi[c] = if d[c] > self.hi[c] { d[c] } else { self.hi[c] };
        }
    }

    /// Both sets of bubbles (the result does not depend on the order).
    pub fn merge(self, o: Displacement) -> Displacement {
        Displacement {
            max2: crate::par::nan_max(self.max2, o.max2),
            lo: self.lo.inf(&o.lo),
            hi: self.hi.sup(&o.hi),
        }
    }

    /// A bound on `max_i |d_i - c|²` for the better `c` of `0` and the bounding box's centre
    /// (half the box's diagonal, squared); NaN if any displacement is.
    pub fn spread2(&self) -> f64 {
        if self.max2.is_nan() {
            return f64::NAN;
        }
        let half = (self.hi - self.lo) * 0.5;
        // An empty box (no bubble) has negative sides.
        let boxed = if half.min() >= 0.0 {
            half.norm_squared()
        } else {
            0.0
        };
        self.max2.min(boxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::Rng;

    /// `n` bubbles placed uniformly in a slab `depth` deep (z) of the unit square, with
    /// radii uniform in `radii`, drawn from `rng` (which the caller goes on using).
    fn random_foam(
        rng: &mut Rng,
        n: usize,
        depth: f64,
        radii: (f64, f64),
    ) -> (Vec<Vec3>, Vec<f64>) {
        let pos = (0..n)
            .map(|_| Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64() * depth))
            .collect();
        let radius = (0..n).map(|_| rng.uniform(radii.0, radii.1)).collect();
        (pos, radius)
    }

    #[test]
    fn candidates_match_brute_force_for_polydisperse_bubbles() {
        let n = 800;
        let (pos, radius) = random_foam(&mut Rng::seed_from_u64(3), n, 0.3, (0.01, 0.06));
        let mut cl = CandidateList::default();
        cl.build(&pos, &radius, 0.01);
        for i in 0..n {
            let want: Vec<u32> = (0..n)
                .filter(|&j| j != i && (pos[i] - pos[j]).norm() < radius[i] + radius[j] + 0.01)
                .map(|j| j as u32)
                .collect();
            assert_eq!(cl.pairs.row(i), &want[..], "bubble {i}");
        }
    }

    /// Every overlapping pair of the current positions is in the lists, both ways, with
    /// no self entries, duplicates or indices out of range.
    fn assert_covers(cl: &CandidateList, pos: &[Vec3], radius: &[f64], what: &str) {
        let n = pos.len();
        assert_eq!(cl.pairs.rows(), n, "{what}");
        for i in 0..n {
            let row = cl.pairs.row(i);
            let mut sorted = row.to_vec();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), row.len(), "{what}: duplicate in row {i}");
            assert!(
                row.iter().all(|&j| (j as usize) < n && j as usize != i),
                "{what}"
            );
            for j in 0..n {
                if j != i && (pos[i] - pos[j]).norm() < radius[i] + radius[j] {
                    assert!(row.contains(&(j as u32)), "{what}: overlap {i}-{j} missing");
                }
            }
        }
    }

    #[test]
    fn patched_lists_keep_every_contact_while_bubbles_come_and_go_and_move() {
        let mut rng = Rng::seed_from_u64(11);
        let (mut pos, mut radius) = random_foam(&mut rng, 400, 0.2, (0.02, 0.05));
        let skin = 0.02;
        let mut cl = CandidateList::default();
        cl.build(&pos, &radius, skin);
        // The reference positions, patched along with the lists as the simulation does.
        let mut refs = pos.clone();
        let mut patches = 0;
        for round in 0..200 {
            // Move every bubble a little, as far as the lists stay fresh.
            let step: Vec<Vec3> = (0..pos.len())
                .map(|_| Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.002)
                .collect();
            let moved: Vec<Vec3> = pos.iter().zip(&step).map(|(p, s)| p + s).collect();
            if cl.is_stale(&refs, &moved, 0.0) {
                cl.build(&pos, &radius, skin);
                refs.clone_from(&pos);
                patches = 0;
            } else {
                pos = moved;
            }
            if rng.next_f64() < 0.5 {
                pos.push(Vec3::new(
                    rng.next_f64(),
                    rng.next_f64(),
                    rng.next_f64() * 0.2,
                ));
                radius.push(rng.uniform(0.02, 0.05));
                cl.add_last(&pos, &radius);
                refs.push(pos[pos.len() - 1]);
            } else {
                let v = rng.below(pos.len() as u64) as usize;
                pos.swap_remove(v);
                radius.swap_remove(v);
                cl.swap_remove(v);
                refs.swap_remove(v);
            }
            patches += 1;
            assert_eq!(cl.patches, patches);
            assert_covers(&cl, &pos, &radius, &format!("round {round}"));
        }
    }

    #[test]
    fn lists_stay_fresh_while_the_foam_moves_as_a_whole_and_go_stale_when_it_deforms() {
        let mut rng = Rng::seed_from_u64(21);
        let n = 600;
        let (pos, radius) = random_foam(&mut rng, n, 0.3, (0.02, 0.05));
        let skin = 0.02;
        let mut cl = CandidateList::default();
        cl.build(&pos, &radius, skin);
        let shifted = |jitter: f64, rng: &mut Rng| -> Vec<Vec3> {
            pos.iter()
                .map(|p| {
                    let own = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * jitter;
                    p + Vec3::new(0.2, -0.1, 0.05) + own
                })
                .collect()
        };
        // Carried ten skins along with a little jitter: not stale, and every contact is
        // covered.
        let carried = shifted(0.0005, &mut rng);
        assert!(!cl.is_stale(&pos, &carried, 0.0));
        assert_covers(&cl, &carried, &radius, "carried");
        // Whenever the test says fresh, every contact is covered, whatever the jitter.
        let mut fresh = 0;
        for round in 0..40 {
            let moved = shifted(0.0002 * round as f64, &mut rng);
            if !cl.is_stale(&pos, &moved, 0.0) {
                fresh += 1;
                assert_covers(&cl, &moved, &radius, &format!("round {round}"));
            }
        }
        assert!(
            fresh > 5 && fresh < 40,
            "{fresh} fresh rounds: the test tested both"
        );
        // One bubble moved by 1.2 skins against the others: stale.
        let mut deformed = carried.clone();
        deformed[17] += Vec3::new(1.2 * skin, 0.0, 0.0);
        assert!(cl.is_stale(&pos, &deformed, 0.0));
        // The measure of an integration pass agrees; a created bubble's zero displacement
        // counts (a carried foam with a new bubble at its reference is stale), and so does
        // a NaN.
        let mut moved = Displacement::default();
        carried.iter().zip(&pos).for_each(|(p, r)| moved.add(p - r));
        assert!(!cl.is_stale_after(n, &moved, 0.0));
        let mut created = moved;
        created.add(Vec3::zeros());
        assert!(cl.is_stale_after(n, &created, 0.0));
        moved.add(Vec3::new(f64::NAN, 0.0, 0.0));
        assert!(cl.is_stale_after(n, &moved, 0.0));
    }

    #[test]
    fn a_foam_spread_over_a_huge_extent_still_gets_a_grid() {
        // 10^18 units wide in 0.01-unit cells: the cell count overflows unless saturated.
        let pos = [
            Vec3::zeros(),
            Vec3::new(1e18, 0.0, 0.0),
            Vec3::new(0.015, 0.0, 0.0),
        ];
        let radius = [0.01; 3];
        let mut cl = CandidateList::default();
        cl.build(&pos, &radius, 0.005);
        assert_eq!(cl.pairs.row(0), &[2]);
        assert_eq!(cl.pairs.row(1), &[] as &[u32]);
    }
}
