//! Deterministic parallel helpers: work is split into fixed-size blocks that do not depend
//! on the thread count, and reductions add the blocks' partial results in block order, so
//! results are bit-identical for any pool size.

use rayon::prelude::*;

/// Bubbles per parallel block. Fixed, never derived from the thread count.
pub const BLOCK: usize = 512;

/// Sum of `f(i)` over `0..n`, added block by block in a fixed order.
pub fn sum<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    let parts: Vec<f64> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| (b * BLOCK..((b + 1) * BLOCK).min(n)).map(&f).sum())
        .collect();
    parts.into_iter().sum()
}

/// Three sums at once (one per coordinate), in the same fixed order.
pub fn sum3<F>(n: usize, f: F) -> [f64; 3]
where
    F: Fn(usize) -> [f64; 3] + Sync,
{
    let parts: Vec<[f64; 3]> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut s = [0.0; 3];
            for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                let v = f(i);
                s[0] += v[0];
                s[1] += v[1];
                s[2] += v[2];
            }
            s
        })
        .collect();
    parts
        .into_iter()
        .fold([0.0; 3], |a, p| [a[0] + p[0], a[1] + p[1], a[2] + p[2]])
}

/// Maximum of `f(i)` (order does not matter for max, but NaN is propagated).
pub fn max<F>(n: usize, f: F) -> f64
where
    F: Fn(usize) -> f64 + Sync,
{
    (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            (b * BLOCK..((b + 1) * BLOCK).min(n))
                .map(&f)
                .fold(0.0, nan_max)
        })
        .reduce(|| 0.0, nan_max)
}

fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// A compressed sparse row list: the entries of row `i` are `idx[offsets[i]..offsets[i+1]]`.
#[derive(Clone, Debug, Default)]
pub struct Csr {
    pub offsets: Vec<u32>,
    pub idx: Vec<u32>,
}

impl Csr {
    pub fn row(&self, i: usize) -> &[u32] {
        &self.idx[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
    pub fn len(&self, i: usize) -> usize {
        (self.offsets[i + 1] - self.offsets[i]) as usize
    }

    /// Builds rows `0..n` in parallel blocks: `fill(i, out)` pushes row `i`'s entries.
    /// Per-row extra data `T` (one value per row) is collected alongside.
    pub fn build_with<T, F>(&mut self, n: usize, fill: F) -> Vec<T>
    where
        T: Send,
        F: Fn(usize, &mut Vec<u32>) -> T + Sync,
    {
        let blocks: Vec<(Vec<u32>, Vec<u32>, Vec<T>)> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let rows = b * BLOCK..((b + 1) * BLOCK).min(n);
                let mut lens = Vec::with_capacity(rows.len());
                let mut idx = Vec::new();
                let mut extra = Vec::with_capacity(rows.len());
                for i in rows {
                    let before = idx.len();
                    extra.push(fill(i, &mut idx));
                    lens.push((idx.len() - before) as u32);
                }
                (lens, idx, extra)
            })
            .collect();
        self.offsets.clear();
        self.offsets.reserve(n + 1);
        self.offsets.push(0);
        self.idx.clear();
        let mut all_extra = Vec::with_capacity(n);
        let mut acc = 0u32;
        for (lens, idx, extra) in blocks {
            for l in lens {
                acc += l;
                self.offsets.push(acc);
            }
            self.idx.extend_from_slice(&idx);
            all_extra.extend(extra);
        }
        all_extra
    }
}
