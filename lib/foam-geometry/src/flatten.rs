//! Flattening (docs/model.md §8): where a bubble penetrates an object it is cut by a plane, and
//! the cut face is a film against the object.
//!
//! - A plane object, a box face or a convex container's plane cuts by the object's own
//!   surface plane, as [`Shape::for_each_contact`] gives it (the normal points into the
//!   foam's side; a clipping plane keeps the side its normal points to).
//! - A sphere obstacle cuts by the plane of the circle where the bubble's sphere and the
//!   obstacle's sphere meet (their radical plane), the normal pointing away from the
//!   obstacle's centre. Its point is the centre of that circle (the film disc's centre).
//!   When the two surfaces do not meet: a bubble entirely inside the obstacle
//!   (`|c - C| + r <= R`) is *swallowed* (its clip, the radical plane, or the obstacle's
//!   tangent plane when the centres coincide, leaves nothing); an obstacle entirely inside
//!   the bubble (`|c - C| + R <= r`) makes no cut: no circle, and the radical plane would
//!   not touch the bubble.
//! - A box cuts with its closed faces' planes, each unbounded except across a rim it
//!   shares with an open face ([`Shape::for_each_contact`]): a closed box cuts as the
//!   convex container of its six planes (an escaped bubble, near an edge, keeps only the
//!   part inside the box), and foam spilling over an open rim is not cut by the walls'
//!   planes.
//!
//! A bubble's geometry is its sphere intersected with the kept half-spaces of its cuts; the
//! fate of a bubble whose geometry is certainly empty is decided here too.

use foam_core::{Clip, Plane, Shape, Vec3};

/// What flattening found for one bubble.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fate {
    /// Something is left.
    Kept,
    /// Entirely inside a sphere obstacle or entirely below a plane object.
    Swallowed,
    /// Entirely outside one face plane of a container it touches.
    OutsideContainer,
    /// No single cut removes it, but together they leave nothing.
    Empty,
}

/// An object as it cuts bubbles: its shape at the frame's time.
#[derive(Clone, Debug)]
pub struct Cutter {
    shape: Shape,
}

impl Cutter {
    pub fn new(shape: &Shape) -> Cutter {
        Cutter {
            shape: shape.clone(),
        }
    }

    /// Planes and spheres swallow; containers leave bubbles outside.
    fn is_container(&self) -> bool {
        self.shape.is_container()
    }
}

/// The cut of bubble `(c, r)` by a sphere obstacle `(center, radius)` it touches, given the
/// contact's outward normal `n` (from the obstacle's centre towards `c`; any unit vector
/// when the centres coincide). `None` when the obstacle is inside the bubble.
pub fn sphere_cut(c: &Vec3, r: f64, center: &Vec3, radius: f64, n: &Vec3) -> Option<Plane> {
    let d = (c - center).norm();
    if d + radius <= r {
        return None;
    }
    if d == 0.0 {
        // Concentric and the bubble is the smaller: swallowed; the obstacle's tangent plane
        // removes all of it.
        return Some(Plane {
            point: center + n * radius,
            normal: *n,
        });
    }
    // Distance from the obstacle's centre to the radical plane, along n:
    // x = (d² + R² - r²) / (2d), written to avoid cancellation in R² - r².
    let x = 0.5 * (d + (radius - r) * (radius + r) / d);
    Some(Plane {
        point: center + n * x,
        normal: *n,
    })
}

/// Appends the cuts of bubble `(c, r)` by every object to `clips` (object order, then the
/// order of [`Shape::for_each_contact`]) and says whether anything is left.
pub fn flatten_bubble(c: &Vec3, r: f64, cutters: &[Cutter], clips: &mut Vec<Clip>) -> Fate {
    let start = clips.len();
    let mut fate = Fate::Kept;
    for (k, cut) in cutters.iter().enumerate() {
        let object = k as u32;
        match &cut.shape {
            Shape::Sphere { center, radius } => cut.shape.for_each_contact(c, r, |cp| {
                if let Some(plane) = sphere_cut(c, r, center, *radius, &cp.plane.normal) {
                    clips.push(Clip { plane, object });
                }
                if fate == Fate::Kept && (c - center).norm() + r <= *radius {
                    fate = Fate::Swallowed;
                }
            }),
            shape => shape.for_each_contact(c, r, |cp| {
                clips.push(Clip {
                    plane: cp.plane,
                    object,
                });
                if fate == Fate::Kept && cp.distance <= -r {
                    fate = if cut.is_container() {
                        Fate::OutsideContainer
                    } else {
                        Fate::Swallowed
                    };
                }
            }),
        }
    }
    if fate == Fate::Kept && clips.len() - start >= 2 {
        let planes: Vec<Plane> = clips[start..].iter().map(|k| k.plane).collect();
        if certainly_empty(c, r, &planes) {
            fate = Fate::Empty;
        }
    }
    fate
}

/// Subsets of more planes than this are not searched for emptiness certificates (beyond it
/// only single planes and pairs are tried; the test stays sound, only less complete).
const MAX_TRIPLES: usize = 8;

/// True only when the sphere `(c, r)` intersected with the kept half-spaces of `planes` is
/// certainly empty.
///
/// Sound by construction: it looks for a certificate, weights `λ >= 0` such that the
/// combined inequality `Σ λ_i n_i · x >= Σ λ_i n_i · p_i`, which every kept point
/// satisfies, fails on the whole ball: `Σ λ_i b_i > r |Σ λ_i n_i|` with
/// `b_i = -signed_distance_i(c)`, by a margin. The candidate weights are the
/// Lagrange multipliers of the nearest point of every affine intersection of up to three
/// planes (the nearest point of the polyhedron is one of those, so a certificate exists
/// among them whenever the ball misses a non-empty polyhedron), and sums of pairs (which
/// certify two opposed planes that leave no room between them).
pub fn certainly_empty(c: &Vec3, r: f64, planes: &[Plane]) -> bool {
    let b: Vec<f64> = planes.iter().map(|p| -p.signed_distance(c)).collect();
    let scale = r + b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let tol = 1e-9 * scale;
    // Certificate check for weights on a few planes.
    let certifies = |idx: &[usize], lambda: &[f64]| -> bool {
        let total: f64 = lambda.iter().sum();
        let usable = |l: &f64| l.is_finite() && *l >= 0.0;
        if !(total.is_finite() && total > 0.0 && lambda.iter().all(usable)) {
            return false;
        }
        let mut nsum = Vec3::zeros();
        let mut bsum = 0.0;
        for (&i, &l) in idx.iter().zip(lambda) {
            nsum += planes[i].normal * (l / total);
            bsum += b[i] * (l / total);
        }
        bsum - r * nsum.norm() > tol
    };
    let n = planes.len();
    for i in 0..n {
        if certifies(&[i], &[1.0]) {
            return true;
        }
    }
    for i in 0..n {
        for j in i + 1..n {
            let (ni, nj) = (planes[i].normal, planes[j].normal);
            if certifies(&[i, j], &[1.0, 1.0]) {
                return true;
            }
            // Nearest point of the line n_i·y = b_i, n_j·y = b_j: y = λ_i n_i + λ_j n_j.
            let g = ni.dot(&nj);
            let det = 1.0 - g * g;
            if det > 0.0 {
                let li = (b[i] - g * b[j]) / det;
                let lj = (b[j] - g * b[i]) / det;
                if certifies(&[i, j], &[li, lj]) {
                    return true;
                }
            }
        }
    }
    if n <= MAX_TRIPLES {
        for i in 0..n {
            for j in i + 1..n {
                for k in j + 1..n {
                    // The point y with N y = b (N's rows the three normals); its
                    // multipliers solve N Nᵀ λ = b, i.e. λ = N⁻ᵀ y.
                    let m = nalgebra_rows(&planes[i].normal, &planes[j].normal, &planes[k].normal);
                    let Some(inv) = m.try_inverse() else { continue };
                    let y = inv * Vec3::new(b[i], b[j], b[k]);
                    let lambda = inv.transpose() * y;
                    if certifies(&[i, j, k], &[lambda.x, lambda.y, lambda.z]) {
                        return true;
                    }
                }
            }
        }
    }
    false
}

fn nalgebra_rows(a: &Vec3, b: &Vec3, c: &Vec3) -> foam_core::nalgebra::Matrix3<f64> {
    foam_core::nalgebra::Matrix3::from_rows(&[a.transpose(), b.transpose(), c.transpose()])
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::Face;

    /// The six face planes of a box, normals inward, in [`Face::ALL`] order.
    fn box_planes(min: &Vec3, max: &Vec3) -> [Plane; 6] {
        Face::ALL.map(|face| {
            let a = face.axis();
            let mut normal = Vec3::zeros();
            normal[a] = if face.is_max_side() { -1.0 } else { 1.0 };
            Plane {
                point: if face.is_max_side() { *max } else { *min },
                normal,
            }
        })
    }

    fn flat(c: Vec3, r: f64, shapes: &[Shape]) -> (Fate, Vec<Clip>) {
        let cutters: Vec<Cutter> = shapes.iter().map(Cutter::new).collect();
        let mut clips = vec![];
        let fate = flatten_bubble(&c, r, &cutters, &mut clips);
        (fate, clips)
    }

    /// A closed box cuts exactly as the convex container of its six planes, inside it and
    /// outside, at its faces, edges and corners: the same fates and the same planes
    /// (normal and offset; the point on a plane may differ).
    #[test]
    fn a_closed_box_cuts_as_the_convex_container_of_its_planes() {
        let (min, max) = (Vec3::new(-1.0, 0.0, 2.0), Vec3::new(1.0, 3.0, 2.5));
        let closed = Shape::Box {
            min,
            max,
            open: vec![],
        };
        let convex = Shape::Convex {
            planes: box_planes(&min, &max).to_vec(),
        };
        let mut tried = 0;
        for i in 0..=12 {
            for j in 0..=12 {
                for k in 0..=12 {
                    let t =
                        |n: usize, lo: f64, hi: f64| lo - 0.3 + (hi - lo + 0.6) * n as f64 / 12.0;
                    let c = Vec3::new(t(i, min.x, max.x), t(j, min.y, max.y), t(k, min.z, max.z));
                    for r in [0.1, 0.4] {
                        let (fa, ca) = flat(c, r, std::slice::from_ref(&closed));
                        let (fb, cb) = flat(c, r, std::slice::from_ref(&convex));
                        assert_eq!(fa, fb, "fate at {c:?}, r {r}");
                        assert_eq!(ca.len(), cb.len(), "clips at {c:?}, r {r}");
                        for (a, b) in ca.iter().zip(&cb) {
                            assert_eq!(a.plane.normal, b.plane.normal, "at {c:?}");
                            assert_eq!(a.plane.offset(), b.plane.offset(), "at {c:?}");
                        }
                        tried += 1;
                    }
                }
            }
        }
        assert_eq!(tried, 2 * 13 * 13 * 13);
    }

    #[test]
    fn a_half_sunk_sphere_is_cut_by_the_plane_itself() {
        let floor = Plane {
            point: Vec3::new(0.3, 0.0, -2.0),
            normal: Vec3::y(),
        };
        let (fate, clips) = flat(Vec3::new(1.0, 0.0, 1.0), 0.5, &[Shape::Plane(floor)]);
        assert_eq!(fate, Fate::Kept);
        assert_eq!(
            clips,
            vec![Clip {
                plane: floor,
                object: 0
            }]
        );
        // Not touching: no cut. Entirely below: swallowed.
        assert!(flat(Vec3::new(0.0, 0.6, 0.0), 0.5, &[Shape::Plane(floor)])
            .1
            .is_empty());
        assert_eq!(
            flat(Vec3::new(0.0, -0.5, 0.0), 0.5, &[Shape::Plane(floor)]).0,
            Fate::Swallowed
        );
        assert_eq!(
            flat(Vec3::new(0.0, -0.49, 0.0), 0.5, &[Shape::Plane(floor)]).0,
            Fate::Kept
        );
    }

    /// The circle of a sphere cut lies on both spheres, and the plane keeps the bubble's
    /// side, away from the obstacle.
    fn check_circle(c: Vec3, r: f64, center: Vec3, radius: f64) {
        let (fate, clips) = flat(c, r, &[Shape::Sphere { center, radius }]);
        assert_eq!(fate, Fate::Kept);
        assert_eq!(clips.len(), 1);
        let p = clips[0].plane;
        let n = (c - center).normalize();
        assert!(
            (p.normal - n).norm() < 1e-15,
            "normal points away from the obstacle's centre"
        );
        // The point is the circle's centre on the line of centres.
        assert!((p.point - center).cross(&n).norm() < 1e-12);
        let x = (p.point - center).dot(&n);
        let rho = (radius * radius - x * x).sqrt();
        let u = n.cross(&Vec3::new(0.3, 0.9, -0.2)).normalize();
        let v = n.cross(&u);
        for k in 0..12 {
            let a = k as f64 * std::f64::consts::TAU / 12.0;
            let q = p.point + (u * a.cos() + v * a.sin()) * rho;
            assert!(
                ((q - c).norm() - r).abs() < 1e-12,
                "on the bubble: {}",
                (q - c).norm()
            );
            assert!(
                ((q - center).norm() - radius).abs() < 1e-12,
                "on the obstacle: {}",
                (q - center).norm()
            );
            assert!(p.signed_distance(&q).abs() < 1e-12);
        }
        // The bubble's far point is kept, the obstacle's centre is not.
        assert!(p.signed_distance(&(c + n * r)) > 0.0);
        assert!(p.signed_distance(&center) < 0.0);
    }

    #[test]
    fn a_sphere_cut_is_the_plane_of_the_meeting_circle() {
        // Hand-worked: d = 1.5, R = r = 1: x = (2.25 + 1 - 1) / 3 = 0.75.
        let (_, clips) = flat(
            Vec3::new(1.5, 0.0, 0.0),
            1.0,
            &[Shape::Sphere {
                center: Vec3::zeros(),
                radius: 1.0,
            }],
        );
        assert!((clips[0].plane.point - Vec3::new(0.75, 0.0, 0.0)).norm() < 1e-15);
        check_circle(Vec3::new(1.5, 0.0, 0.0), 1.0, Vec3::zeros(), 1.0);
        // Unequal radii, an oblique line of centres.
        check_circle(
            Vec3::new(0.4, 1.1, -0.3),
            0.35,
            Vec3::new(0.1, 0.2, 0.3),
            1.0,
        );
        // The bubble's centre inside the obstacle, surfaces still meeting.
        check_circle(Vec3::new(0.0, 0.9, 0.0), 0.3, Vec3::zeros(), 1.0);
        // A bubble larger than the obstacle, which pokes through its surface.
        check_circle(Vec3::new(0.0, 0.0, 1.2), 1.0, Vec3::zeros(), 0.5);
    }

    #[test]
    fn spheres_that_do_not_meet() {
        let rock = [Shape::Sphere {
            center: Vec3::zeros(),
            radius: 1.0,
        }];
        // Swallowed: entirely inside; the clip leaves nothing (also when concentric).
        for c in [Vec3::new(0.0, 0.5, 0.0), Vec3::zeros()] {
            let (fate, clips) = flat(c, 0.5, &rock);
            assert_eq!(fate, Fate::Swallowed);
            assert_eq!(clips.len(), 1);
            assert!(clips[0].plane.signed_distance(&c) <= -0.5);
        }
        assert_eq!(flat(Vec3::new(0.0, 0.51, 0.0), 0.5, &rock).0, Fate::Kept);
        // The obstacle inside the bubble: no cut.
        let (fate, clips) = flat(Vec3::new(0.0, 0.5, 0.0), 2.0, &rock);
        assert_eq!((fate, clips.len()), (Fate::Kept, 0));
        let (fate, clips) = flat(Vec3::zeros(), 2.0, &rock);
        assert_eq!((fate, clips.len()), (Fate::Kept, 0));
    }

    #[test]
    fn boxes_open_and_closed() {
        let (min, max) = (Vec3::zeros(), Vec3::new(1.0, 1.0, 1.0));
        let closed = Shape::Box {
            min,
            max,
            open: vec![],
        };
        let open = Shape::Box {
            min,
            max,
            open: vec![Face::PosY],
        };
        // In a corner: three cuts, by the faces' planes.
        let (fate, clips) = flat(
            Vec3::new(0.05, 0.05, 0.05),
            0.1,
            std::slice::from_ref(&closed),
        );
        assert_eq!((fate, clips.len()), (Fate::Kept, 3));
        assert_eq!(clips[0].plane.normal, Vec3::x());
        assert_eq!(
            clips[0].plane.signed_distance(&Vec3::new(0.05, 0.3, 0.9)),
            0.05
        );
        // Spilled over the open rim, beside the wall: not cut, not culled.
        let (fate, clips) = flat(Vec3::new(-0.05, 1.1, 0.5), 0.1, std::slice::from_ref(&open));
        assert_eq!((fate, clips.len()), (Fate::Kept, 0));
        // The same place beside a closed box: cut by the -x and +y planes.
        let (fate, clips) = flat(
            Vec3::new(-0.05, 1.05, 0.5),
            0.1,
            std::slice::from_ref(&closed),
        );
        assert_eq!((fate, clips.len()), (Fate::Kept, 2));
        // Entirely outside a closed box, past an edge: outside the container.
        assert_eq!(
            flat(
                Vec3::new(-0.2, 1.2, 0.5),
                0.1,
                std::slice::from_ref(&closed)
            )
            .0,
            Fate::OutsideContainer
        );
        // Beside an open box above its rim: kept whole.
        assert_eq!(
            flat(Vec3::new(-0.2, 1.2, 0.5), 0.1, std::slice::from_ref(&open)),
            (Fate::Kept, vec![])
        );
        // Beside an open box's wall, below the rim, entirely through it: outside.
        assert_eq!(
            flat(Vec3::new(-0.2, 0.5, 0.5), 0.1, std::slice::from_ref(&open)).0,
            Fate::OutsideContainer
        );
    }

    #[test]
    fn cuts_that_together_leave_nothing() {
        // A wedge |x| <= y; a bubble below its apex: each plane alone leaves a cap, both
        // together nothing, while a larger bubble reaches into the wedge.
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let wedge = Shape::Convex {
            planes: vec![
                Plane {
                    point: Vec3::zeros(),
                    normal: Vec3::new(s, s, 0.0),
                },
                Plane {
                    point: Vec3::zeros(),
                    normal: Vec3::new(-s, s, 0.0),
                },
            ],
        };
        let (fate, clips) = flat(Vec3::new(0.0, -1.0, 0.0), 0.8, std::slice::from_ref(&wedge));
        assert_eq!((fate, clips.len()), (Fate::Empty, 2));
        assert_eq!(
            flat(
                Vec3::new(0.0, -1.0, 0.0),
                1.01,
                std::slice::from_ref(&wedge)
            )
            .0,
            Fate::Kept
        );
        // A corner of three planes (the positive octant), the bubble off the corner.
        let octant = Shape::Convex {
            planes: box_planes(&Vec3::zeros(), &Vec3::new(9.0, 9.0, 9.0))[..5].to_vec(),
        };
        let c = Vec3::new(-0.5, -0.5, -0.5);
        let d = c.norm();
        assert_eq!(
            flat(c, 0.99 * d, std::slice::from_ref(&octant)).0,
            Fate::Empty
        );
        assert_eq!(
            flat(c, 1.01 * d, std::slice::from_ref(&octant)).0,
            Fate::Kept
        );
        // Two opposed planes with no room between them.
        let slab = [
            Plane {
                point: Vec3::new(0.0, 0.1, 0.0),
                normal: Vec3::y(),
            },
            Plane {
                point: Vec3::new(0.0, -0.1, 0.0),
                normal: -Vec3::y(),
            },
        ];
        assert!(certainly_empty(&Vec3::zeros(), 1.0, &slab));
    }
}
