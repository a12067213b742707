//! A uniform grid over the bubbles' centres, visited in shells around a home cell.

use foam_core::Vec3;

/// Bubble rows bucketed by grid cell (rows in increasing order within a cell), with their
/// centres and radii stored beside them in the same order, for locality.
pub struct Grid {
    min: Vec3,
    /// Cell edge.
    pub h: f64,
    dims: [usize; 3],
    start: Vec<u32>,
    rows: Vec<u32>,
    spheres: Vec<(Vec3, f64)>,
}

/// About this many centres per cell on average.
const PER_CELL: f64 = 3.0;

impl Grid {
    /// `centers` must be finite; `floor` is a length below which no extent counts (so that
    /// flat or single-point inputs still give cells of positive size).
    pub fn new(centers: &[Vec3], radii: &[f64], floor: f64) -> Grid {
        let (mut min, mut max) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
        for c in centers {
            min = min.inf(c);
            max = max.sup(c);
        }
        let n = centers.len().max(1);
        let extent = (max - min).map(|e| e.max(floor));
        let mut h = (PER_CELL * extent.x * extent.y * extent.z / n as f64).cbrt();
        let dims_for = |h: f64| [0, 1, 2].map(|a| (extent[a] / h).floor() as usize + 1);
        let mut dims = dims_for(h);
        // Long thin or scattered inputs: coarser cells, so that the grid stays within a
        // few cells per bubble.
        while dims.iter().map(|&d| d as f64).product::<f64>() > 8.0 * n as f64 + 64.0 {
            h *= 1.5;
            dims = dims_for(h);
        }
        let mut g = Grid {
            min,
            h,
            dims,
            start: vec![0; dims[0] * dims[1] * dims[2] + 1],
            rows: vec![0; centers.len()],
            spheres: vec![(Vec3::zeros(), 0.0); centers.len()],
        };
        let cell: Vec<usize> = centers.iter().map(|c| g.index(g.cell_of(c))).collect();
        for &k in &cell {
            g.start[k + 1] += 1;
        }
        for k in 0..g.start.len() - 1 {
            g.start[k + 1] += g.start[k];
        }
        let mut fill = g.start.clone();
        for (row, &k) in cell.iter().enumerate() {
            g.rows[fill[k] as usize] = row as u32;
            g.spheres[fill[k] as usize] = (centers[row], radii[row]);
            fill[k] += 1;
        }
        g
    }

    pub fn cell_of(&self, c: &Vec3) -> [usize; 3] {
        [0, 1, 2].map(|a| {
            let x = ((c[a] - self.min[a]) / self.h).floor();
            (x.max(0.0) as usize).min(self.dims[a] - 1)
        })
    }

    fn index(&self, [x, y, z]: [usize; 3]) -> usize {
        (z * self.dims[1] + y) * self.dims[0] + x
    }

    /// The largest shell index that still holds cells of the grid.
    pub fn max_shell(&self) -> usize {
        self.dims.iter().max().copied().unwrap_or(1)
    }

    /// Calls `f` with every row (and its centre and radius) whose cell is at Chebyshev distance exactly `k` from
    /// `home` (cells in a fixed order). Every centre in shell `k >= 1` is at least
    /// `(k - 1) h` from any point of the home cell.
    pub fn for_each_in_shell(
        &self,
        home: [usize; 3],
        k: usize,
        mut f: impl FnMut(u32, &Vec3, f64),
    ) {
        let k = k as i64;
        let range = |a: usize| {
            let (c, d) = (home[a] as i64, self.dims[a] as i64);
            ((c - k).max(0), (c + k).min(d - 1))
        };
        let ((x0, x1), (y0, y1), (z0, z1)) = (range(0), range(1), range(2));
        let h = [home[0] as i64, home[1] as i64, home[2] as i64];
        for z in z0..=z1 {
            for y in y0..=y1 {
                let rim = (z - h[2]).abs() == k || (y - h[1]).abs() == k;
                let mut visit = |x: i64| {
                    let c = self.index([x as usize, y as usize, z as usize]);
                    let (a, b) = (self.start[c] as usize, self.start[c + 1] as usize);
                    for (row, (center, r)) in self.rows[a..b].iter().zip(&self.spheres[a..b]) {
                        f(*row, center, *r);
                    }
                };
                if rim {
                    (x0..=x1).for_each(&mut visit);
                } else {
                    // k >= 1 here (at k = 0 every cell is on the rim).
                    for x in [h[0] - k, h[0] + k] {
                        if (x0..=x1).contains(&x) {
                            visit(x);
                        }
                    }
                }
            }
        }
    }
}
