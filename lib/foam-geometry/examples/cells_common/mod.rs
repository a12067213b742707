//! The foams the cell benchmarks and tests share (frames of spheres, walled boxes,
//! lattices), and voro++'s side of them.

use foam_core::{Clip, GeomObject, GeometryFrame, Plane, Rng, Shape, Vec3};
use voro_rs::prelude::*;

/// A frame of the given spheres (ids `10 + 3 k`, so that ids and rows differ), with no
/// objects.
pub fn frame(spheres: &[(Vec3, f64)]) -> GeometryFrame {
    GeometryFrame {
        frame: 0,
        time_s: 0.0,
        id: (0..spheres.len() as u64).map(|k| 10 + 3 * k).collect(),
        center: spheres.iter().map(|s| s.0).collect(),
        radius: spheres.iter().map(|s| s.1).collect(),
        clip_offsets: vec![0; spheres.len() + 1],
        clip: vec![],
        objects: vec![],
        film_thickness_nm: None,
        liquid_fraction: None,
        far_field: None,
    }
}

/// The frame inside the box `[0, l]³` made of six plane objects in voro++'s wall order
/// (x min, x max, y min, y max, z min, z max: codes -1 to -6, voro++'s wall ids), every
/// bubble cut by all six.
pub fn in_box(spheres: &[(Vec3, f64)], l: f64) -> GeometryFrame {
    let mut g = frame(spheres);
    let planes: Vec<Plane> = (0..6)
        .map(|k| {
            let mut normal = Vec3::zeros();
            normal[k / 2] = if k % 2 == 0 { 1.0 } else { -1.0 };
            let mut point = Vec3::zeros();
            point[k / 2] = if k % 2 == 0 { 0.0 } else { l };
            Plane { point, normal }
        })
        .collect();
    g.objects = planes
        .iter()
        .enumerate()
        .map(|(k, p)| GeomObject {
            name: format!("wall{k}"),
            shape: Shape::Plane(*p),
            visible: true,
        })
        .collect();
    for k in 0..spheres.len() {
        g.clip.extend(planes.iter().enumerate().map(|(o, p)| Clip {
            plane: *p,
            object: o as u32,
        }));
        g.clip_offsets[k + 1] = g.clip.len() as u32;
    }
    g
}

/// Lattice points `(i, j, k) + basis` for `i, j, k` in `0..m`, radius `r`.
pub fn lattice(basis: &[[f64; 3]], m: usize, r: f64) -> Vec<(Vec3, f64)> {
    let mut s = vec![];
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                for b in basis {
                    let p = Vec3::new(i as f64 + b[0], j as f64 + b[1], k as f64 + b[2]);
                    s.push((p, r));
                }
            }
        }
    }
    s
}

/// `n` random overlapping spheres in the unit box (radii 0.6 to 1.4 times 0.75 of the
/// mean spacing), and their frame with the box's six walls as plane objects cutting every
/// bubble ([`in_box`]).
pub fn dense_foam(n: usize, seed: u64) -> (Vec<(Vec3, f64)>, GeometryFrame) {
    let mut rng = Rng::seed_from_u64(seed);
    let r0 = 0.75 / (n as f64).cbrt();
    let spheres: Vec<(Vec3, f64)> = (0..n)
        .map(|_| {
            let c = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64());
            (c, r0 * rng.uniform(0.6, 1.4))
        })
        .collect();
    let g = in_box(&spheres, 1.0);
    (spheres, g)
}

/// voro++'s radical container of the spheres in the box from `lo` to `hi`, in blocks of
/// about five spheres (its advice), each sphere's particle id its index.
pub fn voro_container(spheres: &[(Vec3, f64)], lo: [f64; 3], hi: [f64; 3]) -> ContainerRad<'_> {
    let volume: f64 = (0..3).map(|k| hi[k] - lo[k]).product();
    let block = (5.0 * volume / spheres.len().max(1) as f64).cbrt();
    let blocks = [0, 1, 2].map(|k| (((hi[k] - lo[k]) / block).ceil() as i32).max(1));
    let mut con = ContainerRad::new(lo, hi, blocks, [false; 3]);
    for (k, (c, r)) in spheres.iter().enumerate() {
        con.put(k as i32, [c.x, c.y, c.z], *r);
    }
    con
}

/// voro++'s radical cells in the box from `lo` to `hi` ([`voro_container`]): the number
/// of cells and the sum of their volumes and neighbour counts.
pub fn voro_cells_in(spheres: &[(Vec3, f64)], lo: [f64; 3], hi: [f64; 3]) -> (usize, f64, usize) {
    let mut con = voro_container(spheres, lo, hi);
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
