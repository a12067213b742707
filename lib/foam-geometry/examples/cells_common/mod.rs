//! The foam the cell benchmarks share, and voro++'s side of them.

use foam_core::{Clip, GeomObject, GeometryFrame, Plane, Rng, Shape, Vec3};
use voro_rs::prelude::*;

/// `n` random overlapping spheres in the unit box (radii 0.6 to 1.4 times 0.75 of the
/// mean spacing), and their frame with the box's six walls as plane objects cutting every
/// bubble.
pub fn dense_foam(n: usize, seed: u64) -> (Vec<(Vec3, f64)>, GeometryFrame) {
    let mut rng = Rng::seed_from_u64(seed);
    let r0 = 0.75 / (n as f64).cbrt();
    let spheres: Vec<(Vec3, f64)> = (0..n)
        .map(|_| {
            let c = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64());
            (c, r0 * rng.uniform(0.6, 1.4))
        })
        .collect();
    let planes: Vec<Plane> = (0..6)
        .map(|k| {
            let mut normal = Vec3::zeros();
            normal[k / 2] = if k % 2 == 0 { 1.0 } else { -1.0 };
            let mut point = Vec3::zeros();
            point[k / 2] = (k % 2) as f64;
            Plane { point, normal }
        })
        .collect();
    let mut clip = Vec::with_capacity(6 * n);
    for _ in 0..n {
        clip.extend((0..6).map(|o| Clip {
            plane: planes[o],
            object: o as u32,
        }));
    }
    let g = GeometryFrame {
        frame: 0,
        time_s: 0.0,
        id: (0..n as u64).collect(),
        center: spheres.iter().map(|s| s.0).collect(),
        radius: spheres.iter().map(|s| s.1).collect(),
        clip_offsets: (0..=n as u32).map(|k| 6 * k).collect(),
        clip,
        objects: planes
            .iter()
            .map(|p| GeomObject {
                name: "wall".into(),
                shape: Shape::Plane(*p),
                visible: true,
            })
            .collect(),
        film_thickness_nm: None,
        far_field: None,
    };
    (spheres, g)
}

/// voro++'s radical cells in the box from `lo` to `hi` (blocks of about five spheres, its
/// advice): the number of cells and the sum of their volumes and neighbour counts.
pub fn voro_cells_in(spheres: &[(Vec3, f64)], lo: [f64; 3], hi: [f64; 3]) -> (usize, f64, usize) {
    let volume: f64 = (0..3).map(|k| hi[k] - lo[k]).product();
    let block = (5.0 * volume / spheres.len().max(1) as f64).cbrt();
    let blocks = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / block).ceil() as i32).max(1));
    let mut con = ContainerRad::new(lo, hi, blocks, [false; 3]);
    for (k, (c, r)) in spheres.iter().enumerate() {
        con.put(k as i32, [c.x, c.y, c.z], *r);
    }
    let (mut cells, mut volume, mut neighbours) = (0, 0.0, 0);
    let mut lp = LoopAll::of_container_rad(&mut con);
    if lp.start() {
        loop {
            let cell: Option<VoroCellNbr> = con.compute_cell(&mut lp);
            if let Some(mut cell) = cell {
                cells += 1;
                volume += cell.volume();
                neighbours += cell.neighbors().len();
            }
            if !lp.inc() {
                break;
            }
        }
    }
    (cells, volume, neighbours)
}
