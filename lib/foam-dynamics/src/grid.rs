//! The broad phase: a uniform cell grid and Verlet candidate lists with a skin.
//!
//! Candidates of bubble `i` are all `j` with `|p_i - p_j| < r_i + r_j + skin` at build
//! time. While no bubble has moved more than `skin / 2` since, every overlapping pair is
//! still among the candidates, so the list is reused (the modern form of the paper's
//! temporal coherence, MODEL.md §6). Building also yields a cell order of the bubbles, which
//! the simulation applies to its arrays so that neighbours sit close in memory.

use crate::par::Csr;
use foam_core::Vec3;

#[derive(Default)]
pub struct CandidateList {
    pub pairs: Csr,
    /// Positions at build time.
    pub ref_pos: Vec<Vec3>,
    pub skin: f64,
    pub builds: u64,
}

/// The cell order of `pos`: indices sorted by cell (z, then y, then x), stable within a
/// cell. Cells are `cell` wide, grown if the box would need more than ~4 cells a bubble.
fn cell_layout(pos: &[Vec3], cell: f64) -> (Vec3, f64, [usize; 3]) {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for p in pos {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    let mut h = cell;
    let budget = 4 * pos.len() + 64;
    loop {
        let d = ((hi - lo) / h).map(|x| x.floor() as usize + 1);
        if d.x.saturating_mul(d.y).saturating_mul(d.z) <= budget {
            return (lo, h, [d.x, d.y, d.z]);
        }
        h *= 1.5;
    }
}

fn cell_of(p: &Vec3, lo: &Vec3, h: f64, d: &[usize; 3]) -> [usize; 3] {
    let c = (p - lo) / h;
    [
        (c.x as usize).min(d[0] - 1),
        (c.y as usize).min(d[1] - 1),
        (c.z as usize).min(d[2] - 1),
    ]
}

/// A permutation that sorts bubbles by grid cell (for memory locality).
pub fn cell_order(pos: &[Vec3], cell: f64) -> Vec<u32> {
    if pos.is_empty() {
        return vec![];
    }
    let (lo, h, d) = cell_layout(pos, cell);
    let key: Vec<usize> = pos
        .iter()
        .map(|p| {
            let c = cell_of(p, &lo, h, &d);
            (c[2] * d[1] + c[1]) * d[0] + c[0]
        })
        .collect();
    let mut order: Vec<u32> = (0..pos.len() as u32).collect();
    order.sort_by_key(|&i| key[i as usize]);
    order
}

impl CandidateList {
    /// Rebuilds the candidate lists for the current positions.
    pub fn build(&mut self, pos: &[Vec3], radius: &[f64], skin: f64) {
        let n = pos.len();
        self.skin = skin;
        self.ref_pos.clear();
        self.ref_pos.extend_from_slice(pos);
        self.builds += 1;
        if n == 0 {
            self.pairs.build_with(0, |_, _| ());
            return;
        }
        let r_max = radius.iter().cloned().fold(0.0, f64::max);
        let (lo, h, d) = cell_layout(pos, 2.0 * r_max + skin);
        // Counting sort of bubbles into cells.
        let cell_index = |p: &Vec3| {
            let c = cell_of(p, &lo, h, &d);
            (c[2] * d[1] + c[1]) * d[0] + c[0]
        };
        let ncell = d[0] * d[1] * d[2];
        let mut start = vec![0u32; ncell + 1];
        let cells: Vec<usize> = pos.iter().map(cell_index).collect();
        for &c in &cells {
            start[c + 1] += 1;
        }
        for c in 0..ncell {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut members = vec![0u32; n];
        for (i, &c) in cells.iter().enumerate() {
            members[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        self.pairs.build_with(n, |i, out| {
            let p = pos[i];
            let c = cell_of(&p, &lo, h, &d);
            let first = out.len();
            for z in c[2].saturating_sub(1)..=(c[2] + 1).min(d[2] - 1) {
                for y in c[1].saturating_sub(1)..=(c[1] + 1).min(d[1] - 1) {
                    let row = (z * d[1] + y) * d[0];
                    let x0 = row + c[0].saturating_sub(1);
                    let x1 = row + (c[0] + 1).min(d[0] - 1);
                    for &j in &members[start[x0] as usize..start[x1 + 1] as usize] {
                        let j = j as usize;
                        if j == i {
                            continue;
                        }
                        let reach = radius[i] + radius[j] + skin;
                        if (pos[j] - p).norm_squared() < reach * reach {
                            out.push(j as u32);
                        }
                    }
                }
            }
            out[first..].sort_unstable();
        });
    }

    /// True when some bubble has moved more than half the skin since the last build.
    pub fn is_stale(&self, pos: &[Vec3]) -> bool {
        if self.ref_pos.len() != pos.len() {
            return true;
        }
        let lim = 0.25 * self.skin * self.skin;
        let moved = crate::par::max(pos.len(), |i| (pos[i] - self.ref_pos[i]).norm_squared());
        moved.is_nan() || moved > lim
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::Rng;

    #[test]
    fn candidates_match_brute_force_for_polydisperse_bubbles() {
        let mut rng = Rng::seed_from_u64(3);
        let n = 800;
        let pos: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64() * 0.3))
            .collect();
        let radius: Vec<f64> = (0..n).map(|_| rng.uniform(0.01, 0.06)).collect();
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
}
