//! The films of a frame as polygons: each pair of bubbles whose cells list each other once,
//! as the face their cells share, where the gas is (docs/model.md §13).
//!
//! A film lies on the power plane of its two bubbles, within the disc their spheres' circle
//! of intersection bounds (on that plane the two balls are that disc). Where the cell of the
//! pair's first bubble lies within its ball (not [`Cell::open`]) its face is the film
//! exactly. Where the cell reaches beyond the ball (the open surface) the face is clipped
//! to the disc: the face's edges are cut where they cross the circle, and the circle's arcs
//! that bound the film instead are drawn as segments, [`ARC_SEGMENTS`] to a full circle
//! (an arc of angle `θ` gets `⌈ARC_SEGMENTS θ / 2π⌉`), their ends on the circle. So no
//! film reaches beyond the two balls, and a film's points are on its plane.
//!
//! **Winding.** Each polygon is counter-clockwise seen from the second bubble's side: its
//! right-handed normal points from `bubble_a` (the smaller id) toward `bubble_b`.

use super::{power_offset, Cell, Cells, TOLERANCE};
use crate::BLOCK;
use foam_core::{GeometryFrame, Vec3};
use rayon::prelude::*;
use std::f64::consts::TAU;

/// Segments of the circle of intersection's arcs, per full circle.
pub const ARC_SEGMENTS: usize = 64;

/// A frame's films, ordered by `bubble_a`, then `bubble_b`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Films {
    /// Per film: the smaller id of its two bubbles.
    pub bubble_a: Vec<u64>,
    /// Per film: the larger id.
    pub bubble_b: Vec<u64>,
    /// Film `k`'s polygon is `points[start[k]..start[k + 1]]` (`start` has one entry more
    /// than there are films).
    pub start: Vec<u32>,
    pub points: Vec<Vec3>,
    /// Pairs that list each other but whose film has no area left (the face only touches
    /// the ball within the cells' tolerance): not among the films.
    pub degenerate: usize,
}

impl Films {
    pub fn len(&self) -> usize {
        self.bubble_a.len()
    }
    pub fn is_empty(&self) -> bool {
        self.bubble_a.is_empty()
    }
    /// Film `k`'s polygon.
    pub fn polygon(&self, k: usize) -> &[Vec3] {
        &self.points[self.start[k] as usize..self.start[k + 1] as usize]
    }

    fn append(&mut self, other: Films) {
        let base = self.points.len() as u32;
        self.bubble_a.extend(other.bubble_a);
        self.bubble_b.extend(other.bubble_b);
        self.start
            .extend(other.start.iter().skip(1).map(|&s| base + s));
        self.points.extend(other.points);
        self.degenerate += other.degenerate;
    }
}

/// The films of `cells`, the frame's cells in its row order ([`super::power_cells`] or
/// [`super::rebuild_cells`]): for each row, its listed neighbours of larger id, each
/// from the row's face tagged with it (of several, which tolerance can split a face into,
/// the largest). Computed in fixed blocks of rows, joined in row order.
pub fn films(g: &GeometryFrame, cells: &Cells) -> Films {
    let n = g.len().min(cells.cells.len());
    let blocks: Vec<Films> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut out = Films {
                start: vec![0],
                ..Films::default()
            };
            let mut scratch = Vec::new();
            for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                row_films(g, &cells.cells[i], i, &mut scratch, &mut out);
            }
            out
        })
        .collect();
    let mut all = Films {
        start: vec![0],
        ..Films::default()
    };
    for b in blocks {
        all.append(b);
    }
    all
}

/// Row `i`'s films with the listed bubbles of larger id, appended to `out`.
fn row_films(g: &GeometryFrame, cell: &Cell, i: usize, scratch: &mut Vec<Step>, out: &mut Films) {
    let id = g.id[i];
    for &code in &cell.neighbours {
        if code < 0 || code as u64 <= id {
            continue;
        }
        let Ok(j) = g.id.binary_search(&(code as u64)) else {
            out.degenerate += 1;
            continue;
        };
        let face = (0..cell.faces())
            .filter(|&f| cell.across[f] == code)
            .max_by(|&e, &f| cell.area[e].total_cmp(&cell.area[f]).then(f.cmp(&e)));
        let before = out.points.len();
        if let Some(f) = face {
            let polygon = cell.face(f).iter().map(|&v| cell.vertices[v as usize]);
            if cell.open {
                let polygon: Vec<Vec3> = polygon.collect();
                let (ci, ri) = (g.center[i], g.radius[i]);
                clip_to_disc(
                    &polygon,
                    ci,
                    ri,
                    g.center[j],
                    g.radius[j],
                    scratch,
                    &mut out.points,
                );
                drop_repeats(&mut out.points, before, TOLERANCE * ri);
            } else {
                out.points.extend(polygon);
            }
        }
        if out.points.len() - before < 3 {
            out.points.truncate(before);
            out.degenerate += 1;
            continue;
        }
        out.bubble_a.push(id);
        out.bubble_b.push(code as u64);
        out.start.push(out.points.len() as u32);
    }
}

/// A point of a face's boundary walk: a vertex, or where an edge crosses the circle.
#[derive(Clone, Copy)]
struct Step {
    point: Vec3,
    /// In the plane's coordinates around the circle's centre.
    local: [f64; 2],
    kind: Kind,
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    Inside,
    Outside,
    Enter,
    Exit,
}

/// Appends the convex `polygon` (on the power plane of spheres `a` and `b`,
/// counter-clockwise about `c_b - c_a`) clipped to the disc of their circle of
/// intersection.
fn clip_to_disc(
    polygon: &[Vec3],
    ca: Vec3,
    ra: f64,
    cb: Vec3,
    rb: f64,
    walk: &mut Vec<Step>,
    out: &mut Vec<Vec3>,
) {
    let d = cb - ca;
    let len = d.norm();
    let n = d / len;
    let da = power_offset(len, ra, rb);
    let rho2 = (ra - da) * (ra + da);
    if !rho2.is_finite() || rho2 <= 0.0 {
        return;
    }
    let rho = rho2.sqrt();
    let centre = ca + n * da;
    // (u, v, n) right-handed, so counter-clockwise about n is counter-clockwise in (u, v).
    let axis = (0..3)
        .min_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
        .unwrap_or(0);
    let u = n.cross(&Vec3::ith(axis, 1.0)).normalize();
    let v = n.cross(&u);
    let local = |p: &Vec3| [(p - centre).dot(&u), (p - centre).dot(&v)];
    let on_circle = |t: f64| centre + (u * t.cos() + v * t.sin()) * rho;
    walk.clear();
    let m = polygon.len();
    for k in 0..m {
        let (p, q) = (polygon[k], polygon[(k + 1) % m]);
        let (lp, lq) = (local(&p), local(&q));
        let e = [lq[0] - lp[0], lq[1] - lp[1]];
        let (a, b, c) = (
            e[0] * e[0] + e[1] * e[1],
            lp[0] * e[0] + lp[1] * e[1],
            lp[0] * lp[0] + lp[1] * lp[1] - rho2,
        );
        let (p_in, q_in) = (c <= 0.0, lq[0] * lq[0] + lq[1] * lq[1] <= rho2);
        walk.push(Step {
            point: p,
            local: lp,
            kind: if p_in { Kind::Inside } else { Kind::Outside },
        });
        let root = (b * b - a * c).max(0.0).sqrt();
        let mut cross = |t: f64, kind| {
            let t = t.clamp(0.0, 1.0);
            walk.push(Step {
                point: p + (q - p) * t,
                local: [lp[0] + e[0] * t, lp[1] + e[1] * t],
                kind,
            });
        };
        match (p_in, q_in) {
            (true, false) => cross((-b + root) / a, Kind::Exit),
            (false, true) => cross((-b - root) / a, Kind::Enter),
            (false, false) if a > 0.0 && b * b - a * c > 0.0 => {
                let (t0, t1) = ((-b - root) / a, (-b + root) / a);
                if t0 > 0.0 && t1 < 1.0 {
                    cross(t0, Kind::Enter);
                    cross(t1, Kind::Exit);
                }
            }
            _ => {}
        }
    }
    let Some(first) = walk.iter().position(|s| s.kind == Kind::Enter) else {
        if walk.iter().all(|s| s.kind == Kind::Inside) {
            out.extend_from_slice(polygon);
        } else if contains_centre(walk) {
            // The whole disc lies within the face.
            out.extend((0..ARC_SEGMENTS).map(|k| on_circle(TAU * k as f64 / ARC_SEGMENTS as f64)));
        }
        return;
    };
    let w = walk.len();
    for k in 0..w {
        let s = walk[(first + k) % w];
        match s.kind {
            Kind::Inside | Kind::Enter => out.push(s.point),
            Kind::Outside => {}
            Kind::Exit => {
                out.push(s.point);
                // The arc to the next entry: the film runs along the circle through the
                // angle the boundary outside the disc turns about the centre (the region
                // between them lies outside the disc, so holds no centre).
                let mut sweep = 0.0;
                let mut prev = s.local;
                for step in (1..w).map(|l| walk[(first + k + l) % w]) {
                    sweep += turn(prev, step.local);
                    prev = step.local;
                    if step.kind == Kind::Enter {
                        break;
                    }
                }
                let sweep = sweep.clamp(0.0, TAU);
                let segments = (ARC_SEGMENTS as f64 * sweep / TAU).ceil() as usize;
                let start = s.local[1].atan2(s.local[0]);
                out.extend(
                    (1..segments).map(|l| on_circle(start + sweep * l as f64 / segments as f64)),
                );
            }
        }
    }
}

/// The angle from `p` to `q` about the origin, in (-π, π].
fn turn(p: [f64; 2], q: [f64; 2]) -> f64 {
    let cross = p[0] * q[1] - p[1] * q[0];
    let dot = p[0] * q[0] + p[1] * q[1];
    cross.atan2(dot)
}

/// Whether the origin lies within the counter-clockwise polygon of the walk's points.
fn contains_centre(walk: &[Step]) -> bool {
    let m = walk.len();
    (0..m).all(|k| {
        let (p, q) = (walk[k].local, walk[(k + 1) % m].local);
        (q[0] - p[0]) * (-p[1]) - (q[1] - p[1]) * (-p[0]) >= 0.0
    })
}

/// Removes the points from `from` on that lie within `tol` of the one before them (and
/// the last when it lies within `tol` of the first): the arc's ends where the boundary
/// only touches the circle.
fn drop_repeats(points: &mut Vec<Vec3>, from: usize, tol: f64) {
    let mut kept = from;
    for k in from..points.len() {
        if kept > from && (points[k] - points[kept - 1]).norm() <= tol {
            continue;
        }
        points[kept] = points[k];
        kept += 1;
    }
    points.truncate(kept);
    while points.len() - from > 1 && (points[points.len() - 1] - points[from]).norm() <= tol {
        points.pop();
    }
}
