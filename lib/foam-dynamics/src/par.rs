//! Deterministic parallel helpers: work is split into fixed-size blocks that do not depend
//! on the thread count, and reductions add the blocks' partial results in block order, so
//! results are bit-identical for any pool size.

use rayon::prelude::*;

/// Bubbles per parallel block. Fixed, never derived from the thread count.
pub const BLOCK: usize = 512;

/// The larger of `a` and `b`, NaN if either is (unlike `f64::max`, which drops NaN).
pub fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

/// A compressed sparse row list: the entries of row `i` are `idx[offsets[i]..offsets[i+1]]`.
/// Rebuilt every step, so it keeps its buffers (and one scratch buffer per block) to
/// avoid allocating and page-faulting hundreds of megabytes a second. The fields are
/// private so that [`Csr::bound`] stays true: the solver's unchecked gather relies on it.
#[derive(Clone, Debug, Default)]
pub struct Csr {
    offsets: Vec<u32>,
    idx: Vec<u32>,
    /// One more than the largest entry (0 when empty): lets readers check every entry
    /// against their arrays once instead of at each access.
    bound: usize,
    blocks: Vec<Vec<u32>>,
}

impl Csr {
    #[inline]
    pub fn row(&self, i: usize) -> &[u32] {
        let ends = &self.offsets[i..i + 2];
        // SAFETY: `build_with`, the only writer, makes the offsets ascend from 0 to
        // `idx.len()`. Rows are read in every inner loop, so the slice is not checked.
        unsafe { self.idx.get_unchecked(ends[0] as usize..ends[1] as usize) }
    }
    #[inline]
    pub fn len(&self, i: usize) -> usize {
        (self.offsets[i + 1] - self.offsets[i]) as usize
    }
    /// The number of rows.
    pub fn rows(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    /// One more than the largest entry of any row (0 when there are none).
    pub fn bound(&self) -> usize {
        self.bound
    }

    /// Builds rows `0..n` in parallel blocks: `fill(i, out)` pushes row `i`'s entries and
    /// returns one value for the row, stored in `extra[i]`. `out` holds the earlier rows
    /// of the block; `fill` may rewrite its own row's entries but not shorten `out` below
    /// the length it was given (checked: it panics). Blocks run through
    /// [`isa_run`](crate::isa_run): mark a hot `fill` `#[inline(always)]`, so that it is
    /// compiled into both versions (else it stays one baseline-code call from both).
    pub fn build_with<T, F>(&mut self, n: usize, extra: &mut Vec<T>, fill: F)
    where
        T: Send + Default + Clone,
        F: Fn(usize, &mut Vec<u32>) -> T + Sync,
    {
        let nblocks = n.div_ceil(BLOCK);
        self.blocks.resize_with(nblocks, Vec::new);
        // Taken out while being rewritten: should `fill` panic, the list is left empty,
        // never with offsets beyond `idx` (which `row` does not check).
        let mut offsets = std::mem::take(&mut self.offsets);
        self.bound = 0;
        offsets.resize(n + 1, 0);
        offsets[0] = 0;
        extra.resize(n, T::default());
        // Each block fills its own buffer; offsets hold row ends relative to the block.
        self.blocks
            .par_iter_mut()
            .zip(offsets[1..].par_chunks_mut(BLOCK))
            .zip(extra.par_chunks_mut(BLOCK))
            .enumerate()
            .for_each(|(b, ((buf, ends), ex))| {
                crate::isa_run!({
                    buf.clear();
                    let mut last = 0;
                    for (k, (end, e)) in ends.iter_mut().zip(ex.iter_mut()).enumerate() {
                        *e = fill(b * BLOCK + k, buf);
                        // `row` trusts the offsets to ascend: a `fill` that took back
                        // entries of earlier rows would break that.
                        assert!(buf.len() >= last, "a row removed entries of earlier rows");
                        last = buf.len();
                        *end = buf.len() as u32;
                    }
                })
            });
        let total: usize = self.blocks.iter().map(Vec::len).sum();
        assert!(
            total <= u32::MAX as usize,
            "more than 2^32 entries in one neighbour list"
        );
        if self.idx.len() != total {
            self.idx.resize(total, 0);
        }
        // Concatenate the blocks and shift their offsets, in parallel.
        let mut rest = &mut self.idx[..];
        let mut targets = Vec::with_capacity(nblocks);
        let mut base = 0u32;
        for buf in &self.blocks {
            let (head, tail) = rest.split_at_mut(buf.len());
            targets.push((head, base));
            base += buf.len() as u32;
            rest = tail;
        }
        self.bound = targets
            .into_par_iter()
            .zip(self.blocks.par_iter())
            .zip(offsets[1..].par_chunks_mut(BLOCK))
            .map(|(((dst, base), buf), ends)| {
                dst.copy_from_slice(buf);
                ends.iter_mut().for_each(|e| *e += base);
                // The largest u32, widened after: SSE2 has no 64-bit maximum.
                buf.iter().max().map_or(0, |&j| j as usize + 1)
            })
            .max()
            .unwrap_or(0);
        self.offsets = offsets;
    }

    /// Rewrites the list in place, row by row and in parallel: `edit(i, old, out)` pushes
    /// the new row `i` given the old one (empty for rows beyond the old count). `spare`
    /// holds the old rows meanwhile and keeps its buffers for the next rewrite.
    pub fn rewrite<F>(&mut self, spare: &mut Csr, rows: usize, edit: F)
    where
        F: Fn(usize, &[u32], &mut Vec<u32>) + Sync,
    {
        std::mem::swap(self, spare);
        let old: &Csr = spare;
        let old_rows = old.rows();
        self.build_with(rows, &mut Vec::<()>::new(), |i, out| {
            edit(i, if i < old_rows { old.row(i) } else { &[] }, out)
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[should_panic(expected = "removed entries of earlier rows")]
    fn a_row_that_takes_back_earlier_entries_is_refused() {
        let mut csr = Csr::default();
        csr.build_with(2, &mut Vec::<()>::new(), |i, out| {
            if i == 0 {
                out.extend([0, 0, 0]);
            } else {
                out.clear();
            }
        });
    }

    /// Row `i` of a test list: a few entries derived from `i` and a salt.
    fn row_of(i: usize, salt: usize, n: usize) -> Vec<u32> {
        (0..(i * 7 + salt) % 5)
            .map(|k| ((i * 31 + k * 17 + salt) % n) as u32)
            .collect()
    }

    #[test]
    fn rebuilt_lists_match_their_rows_whatever_the_previous_size() {
        let mut csr = Csr::default();
        let mut extra = Vec::new();
        // Grow past several blocks, shrink, grow again: stale buffers must never leak.
        for (n, salt) in [
            (3 * BLOCK + 17, 1),
            (BLOCK / 2, 2),
            (5 * BLOCK, 3),
            (0, 4),
            (9, 5),
        ] {
            csr.build_with(n, &mut extra, |i, out| {
                out.extend(row_of(i, salt, n));
                i * 2
            });
            assert_eq!(csr.rows(), n);
            assert_eq!(extra, (0..n).map(|i| i * 2).collect::<Vec<_>>());
            let mut bound = 0;
            for i in 0..n {
                let want = row_of(i, salt, n);
                assert_eq!(csr.row(i), &want[..], "n {n} row {i}");
                assert_eq!(csr.len(i), want.len());
                bound = want.iter().map(|&j| j as usize + 1).fold(bound, usize::max);
            }
            assert_eq!(csr.bound(), bound);
        }
    }
}
