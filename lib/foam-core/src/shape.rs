//! Scene-object shapes: what foam may not enter, and where it touches them.
//!
//! Every shape reduces, for contact and for flattening, to a few [`ContactPlane`]s: the
//! tangent plane at the closest surface point, with the normal pointing into the side where
//! foam is allowed (docs/model.md §1, §3). That is all the dynamics needs of a kind. A new
//! kind also needs, beyond this file ([`Shape::for_each_contact`], [`Shape::translated`]):
//! its keys in the scene reader (`foam-scene`, and `docs/inputs.md`), its cut in flattening
//! where the contact plane is not the cut (`foam-geometry`, as for sphere obstacles), its
//! ray intersection to be drawn (`foam-optics`' objects), its Foxglove primitive
//! (`foam-formats`' MCAP writer) and its entry in the geometry schema's `objects`
//! (`schemas/foam.geometry.md`).

use crate::{Ray, Vec3};
use serde::{Deserialize, Serialize};

/// An oriented plane: `normal` is unit length and points into the allowed side.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plane {
    pub point: Vec3,
    pub normal: Vec3,
}

impl Plane {
    /// Signed distance of `p`, positive on the side the normal points to.
    #[inline]
    pub fn signed_distance(&self, p: &Vec3) -> f64 {
        (p - self.point).dot(&self.normal)
    }
    /// The plane as `n·x = offset`.
    pub fn offset(&self) -> f64 {
        self.normal.dot(&self.point)
    }
}

/// An axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY),
        max: Vec3::new(f64::NEG_INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY),
    };
    pub fn grow_point(&mut self, p: &Vec3) {
        self.min = self.min.inf(p);
        self.max = self.max.sup(p);
    }
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb {
            min: self.min.inf(&o.min),
            max: self.max.sup(&o.max),
        }
    }
    pub fn of_sphere(c: &Vec3, r: f64) -> Aabb {
        let e = Vec3::new(r, r, r);
        Aabb {
            min: c - e,
            max: c + e,
        }
    }
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }
    pub fn surface_area(&self) -> f64 {
        let e = self.extent();
        if e.x < 0.0 {
            return 0.0;
        }
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }
    pub fn is_empty(&self) -> bool {
        !(self.min.x <= self.max.x && self.min.y <= self.max.y && self.min.z <= self.max.z)
    }

    /// The part `[t0, t1]` of `ray` within `[0, t_max]` that lies in the box (slab test),
    /// `None` when the ray misses it there.
    pub fn ray_span(&self, ray: &Ray, t_max: f64) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (0.0f64, t_max);
        for a in 0..3 {
            let inv = 1.0 / ray.dir[a];
            let (mut n, mut f) = (
                (self.min[a] - ray.origin[a]) * inv,
                (self.max[a] - ray.origin[a]) * inv,
            );
            if n > f {
                std::mem::swap(&mut n, &mut f);
            }
            // NaN (origin on a slab face, direction along it) leaves the bound as is.
            t0 = t0.max(n);
            t1 = t1.min(f);
        }
        (t0 <= t1).then_some((t0, t1))
    }
}

/// One face of a box, named as in scene files (`"+x"` is the face at `max.x`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Face {
    #[serde(rename = "-x")]
    NegX,
    #[serde(rename = "+x")]
    PosX,
    #[serde(rename = "-y")]
    NegY,
    #[serde(rename = "+y")]
    PosY,
    #[serde(rename = "-z")]
    NegZ,
    #[serde(rename = "+z")]
    PosZ,
}

impl Face {
    pub const ALL: [Face; 6] = [
        Face::NegX,
        Face::PosX,
        Face::NegY,
        Face::PosY,
        Face::NegZ,
        Face::PosZ,
    ];
    pub fn axis(self) -> usize {
        self as usize / 2
    }
    pub fn is_max_side(self) -> bool {
        self as usize % 2 == 1
    }
    pub fn name(self) -> &'static str {
        ["-x", "+x", "-y", "+y", "-z", "+z"][self as usize]
    }
    /// The face across `axis` (0, 1, 2 for x, y, z) at `max` (or `min`) of the box.
    pub fn of(axis: usize, max_side: bool) -> Face {
        Face::ALL[2 * axis + max_side as usize]
    }
    pub fn parse(s: &str) -> Option<Face> {
        Face::ALL.into_iter().find(|f| f.name() == s)
    }
}

/// The shape of a scene object at one instant.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Shape {
    /// A half-space: foam lives on the side the normal points to.
    Plane(Plane),
    /// An obstacle: foam lives outside.
    Sphere { center: Vec3, radius: f64 },
    /// A container: foam lives inside. Closed, it is the convex container of its six face
    /// planes; open faces exert nothing, and foam spilling over an open face's rim is free
    /// of the faces that meet there ([`Shape::for_each_contact`]).
    Box {
        min: Vec3,
        max: Vec3,
        open: Vec<Face>,
    },
    /// A container: the intersection of the half-spaces of `planes` (normals inward).
    Convex { planes: Vec<Plane> },
}

/// A contact candidate: the tangent plane at the closest surface point of one face or
/// surface of an object. `plane.signed_distance(p)` is the bubble centre's `s_ik`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPlane {
    pub plane: Plane,
    pub distance: f64,
}

impl Shape {
    /// The same shape moved by `offset`.
    pub fn translated(&self, offset: &Vec3) -> Shape {
        match self {
            Shape::Plane(p) => Shape::Plane(Plane {
                point: p.point + offset,
                normal: p.normal,
            }),
            Shape::Sphere { center, radius } => Shape::Sphere {
                center: center + offset,
                radius: *radius,
            },
            Shape::Box { min, max, open } => Shape::Box {
                min: min + offset,
                max: max + offset,
                open: open.clone(),
            },
            Shape::Convex { planes } => Shape::Convex {
                planes: planes
                    .iter()
                    .map(|p| Plane {
                        point: p.point + offset,
                        normal: p.normal,
                    })
                    .collect(),
            },
        }
    }

    /// Is foam allowed at `p` (the signed distance of every surface that
    /// [`Shape::for_each_contact`] counts there is positive)? False anywhere outside a
    /// closed box or a convex container; true over an open box's open rims.
    pub fn allows(&self, p: &Vec3) -> bool {
        let mut ok = true;
        self.for_each_contact(p, f64::INFINITY, |c| ok &= c.distance > 0.0);
        ok
    }

    /// Calls `f` for every surface of this shape whose signed distance from `p` is below
    /// `reach` (for contacts: the bubble radius), in a fixed order (a box's faces in
    /// [`Face::ALL`] order, a convex container's planes in theirs).
    ///
    /// A closed box face's plane is unbounded, like a convex container's planes: a centre
    /// pressed past two faces at an edge, or three at a corner, is pushed back by each.
    /// A face does not count where `p` lies beyond its rectangle across an edge it shares
    /// with an open face: foam spills over an open box's rim, past the walls' planes.
    pub fn for_each_contact(&self, p: &Vec3, reach: f64, mut f: impl FnMut(ContactPlane)) {
        match self {
            Shape::Plane(pl) => {
                let d = pl.signed_distance(p);
                if d < reach {
                    f(ContactPlane {
                        plane: *pl,
                        distance: d,
                    });
                }
            }
            Shape::Sphere { center, radius } => {
                let off = p - center;
                let len = off.norm();
                let d = len - radius;
                if d < reach {
                    // At the exact centre any direction is as good: pick +y deterministically.
                    let normal = if len > 0.0 { off / len } else { Vec3::y() };
                    f(ContactPlane {
                        plane: Plane {
                            point: center + normal * *radius,
                            normal,
                        },
                        distance: d,
                    });
                }
            }
            Shape::Box { min, max, open } => {
                for face in Face::ALL {
                    if open.contains(&face) {
                        continue;
                    }
                    let a = face.axis();
                    // Past the face's rectangle across the rim it shares with an open face:
                    // foam spilling over that rim, which this face does not reach. Past an
                    // edge it shares with a closed face, its plane still holds the foam in.
                    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                    let over_open_rim = |k: usize| {
                        (p[k] < min[k] && open.contains(&Face::of(k, false)))
                            || (p[k] > max[k] && open.contains(&Face::of(k, true)))
                    };
                    if over_open_rim(b) || over_open_rim(c) {
                        continue;
                    }
                    let (d, sign) = if face.is_max_side() {
                        (max[a] - p[a], -1.0)
                    } else {
                        (p[a] - min[a], 1.0)
                    };
                    if d < reach {
                        let mut normal = Vec3::zeros();
                        normal[a] = sign;
                        let mut point = *p;
                        point[a] = if face.is_max_side() { max[a] } else { min[a] };
                        f(ContactPlane {
                            plane: Plane { point, normal },
                            distance: d,
                        });
                    }
                }
            }
            Shape::Convex { planes } => {
                for pl in planes {
                    let d = pl.signed_distance(p);
                    if d < reach {
                        f(ContactPlane {
                            plane: *pl,
                            distance: d,
                        });
                    }
                }
            }
        }
    }

    /// True for containers (foam inside), false for obstacles and planes.
    pub fn is_container(&self) -> bool {
        matches!(self, Shape::Box { .. } | Shape::Convex { .. })
    }
}

/// How an object moves: a function of time shared by every stage (docs/model.md §1).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Motion {
    /// Translation at a constant velocity from its scene-file pose at `t = 0`.
    Constant { velocity: Vec3 },
}

impl Motion {
    pub const STILL: Motion = Motion::Constant {
        velocity: Vec3::new(0.0, 0.0, 0.0),
    };

    /// The object's displacement from its `t = 0` pose.
    pub fn offset_at(&self, t: f64) -> Vec3 {
        match self {
            Motion::Constant { velocity } => velocity * t,
        }
    }
    /// The velocity of the object's surface at time `t` (the same everywhere: translation).
    pub fn velocity_at(&self, _t: f64) -> Vec3 {
        match self {
            Motion::Constant { velocity } => *velocity,
        }
    }
    /// `shape` (its `t = 0` pose) moved to time `t`.
    pub fn shape_at(&self, shape: &Shape, t: f64) -> Shape {
        let off = self.offset_at(t);
        if off == Vec3::zeros() {
            shape.clone()
        } else {
            shape.translated(&off)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contacts(s: &Shape, p: Vec3, reach: f64) -> Vec<ContactPlane> {
        let mut v = vec![];
        s.for_each_contact(&p, reach, |c| v.push(c));
        v
    }

    #[test]
    fn sphere_obstacle_distance_and_normal() {
        let s = Shape::Sphere {
            center: Vec3::zeros(),
            radius: 1.0,
        };
        let c = contacts(&s, Vec3::new(0.0, 1.2, 0.0), 0.5);
        assert_eq!(c.len(), 1);
        assert!((c[0].distance - 0.2).abs() < 1e-12);
        assert_eq!(c[0].plane.normal, Vec3::y());
        assert!(contacts(&s, Vec3::new(0.0, 2.0, 0.0), 0.5).is_empty());
    }

    #[test]
    fn box_faces_point_inward_and_open_faces_are_skipped() {
        let s = Shape::Box {
            min: Vec3::zeros(),
            max: Vec3::new(1.0, 1.0, 1.0),
            open: vec![Face::PosY],
        };
        let c = contacts(&s, Vec3::new(0.05, 0.97, 0.5), 0.1);
        assert_eq!(c.len(), 1, "only -x: +y is open");
        assert_eq!(c[0].plane.normal, Vec3::x());
        // Above the open rim, beside the box: the -x wall does not reach out there.
        assert!(contacts(&s, Vec3::new(-0.05, 1.5, 0.5), 0.1).is_empty());
        assert!(s.allows(&Vec3::new(0.5, 0.5, 0.5)));
        assert!(!s.allows(&Vec3::new(0.5, -0.5, 0.5)));
    }

    /// The 26 directions from a box's centre to its faces (one nonzero component), edges
    /// (two) and corners (three).
    fn face_edge_corner_directions() -> Vec<[i32; 3]> {
        let mut out = vec![];
        for x in -1..=1 {
            for y in -1..=1 {
                for z in -1..=1 {
                    if [x, y, z] != [0, 0, 0] {
                        out.push([x, y, z]);
                    }
                }
            }
        }
        out
    }

    /// The point `eps` out of (or, negative, into) the box along each nonzero component of
    /// `dir`, on the box's mid-plane along the others.
    fn beside(min: Vec3, max: Vec3, dir: [i32; 3], eps: f64) -> Vec3 {
        let mut p = (min + max) * 0.5;
        for a in 0..3 {
            match dir[a] {
                1 => p[a] = max[a] + eps,
                -1 => p[a] = min[a] - eps,
                _ => {}
            }
        }
        p
    }

    #[test]
    fn a_closed_box_pushes_back_from_every_face_edge_and_corner() {
        // Unequal extents, off the origin: an axis mix-up shows.
        let (min, max) = (Vec3::new(-1.0, 0.0, 2.0), Vec3::new(1.0, 0.5, 3.0));
        let s = Shape::Box {
            min,
            max,
            open: vec![],
        };
        let dirs = face_edge_corner_directions();
        assert_eq!(dirs.len(), 6 + 12 + 8);
        for dir in dirs {
            for eps in [0.01, -0.01] {
                let p = beside(min, max, dir, eps);
                let got = contacts(&s, p, 0.1);
                let want: Vec<usize> = (0..3).filter(|&a| dir[a] != 0).collect();
                assert_eq!(got.len(), want.len(), "{dir:?} at {eps}: contacts {got:?}");
                // Faces come in Face::ALL order, which is axis order.
                for (c, &a) in got.iter().zip(&want) {
                    let mut inward = Vec3::zeros();
                    inward[a] = -dir[a] as f64;
                    assert_eq!(c.plane.normal, inward, "{dir:?} at {eps}: axis {a}");
                    assert!((c.distance + eps).abs() < 1e-12, "{dir:?}: {c:?}");
                    assert!((c.plane.signed_distance(&p) - c.distance).abs() < 1e-12);
                    let wall = if dir[a] > 0 { max[a] } else { min[a] };
                    assert_eq!(c.plane.point[a], wall, "{dir:?}: the plane is the face's");
                }
                assert_eq!(s.allows(&p), eps < 0.0, "{dir:?} at {eps}");
            }
        }
    }

    #[test]
    fn a_closed_box_allows_exactly_its_interior() {
        let (min, max) = (Vec3::new(-1.0, 0.0, 2.0), Vec3::new(1.0, 0.5, 3.0));
        let s = Shape::Box {
            min,
            max,
            open: vec![],
        };
        // A grid reaching well past every face, edge and corner, with points on the faces.
        let steps = |lo: f64, hi: f64| {
            let pad = 0.5 * (hi - lo);
            (0..=16).map(move |k| lo - pad + k as f64 * (hi - lo + 2.0 * pad) / 16.0)
        };
        let mut outside = 0;
        for x in steps(min.x, max.x) {
            for y in steps(min.y, max.y) {
                for z in steps(min.z, max.z) {
                    let p = Vec3::new(x, y, z);
                    let inside = (0..3).all(|a| min[a] < p[a] && p[a] < max[a]);
                    assert_eq!(s.allows(&p), inside, "{p:?}");
                    outside += usize::from(!inside);
                }
            }
        }
        assert!(outside > 17 * 17 * 17 / 2);
    }

    #[test]
    fn foam_spills_over_every_edge_and_corner_of_an_open_face() {
        let s = Shape::Box {
            min: Vec3::zeros(),
            max: Vec3::new(1.0, 1.0, 1.0),
            open: vec![Face::PosY],
        };
        let eps = 0.05;
        for dir in face_edge_corner_directions() {
            let over = beside(Vec3::zeros(), Vec3::new(1.0, 1.0, 1.0), dir, eps);
            if dir[1] == 1 {
                // Above the open face, past its edge (or corner) with the walls dir names:
                // nothing holds the foam.
                assert!(contacts(&s, over, 0.1).is_empty(), "{dir:?}: {over:?}");
                assert!(s.allows(&over), "{dir:?}: {over:?}");
                // Just below the rim, the walls do.
                let below = over - Vec3::y() * (2.0 * eps);
                let walls = dir[0].abs() + dir[2].abs();
                assert_eq!(contacts(&s, below, 0.1).len(), walls as usize, "{dir:?}");
                assert_eq!(s.allows(&below), walls == 0, "{dir:?}");
            } else {
                // Every other face, edge and corner is closed.
                assert!(!s.allows(&over), "{dir:?}: {over:?}");
                let got = contacts(&s, over, 0.1);
                assert_eq!(got.len(), dir.iter().filter(|d| **d != 0).count());
                assert!(got.iter().all(|c| c.distance < 0.0), "{dir:?}: {got:?}");
            }
        }
        // Two open faces meeting at an edge: past that edge nothing holds the foam, and
        // the closed faces' planes do not reach around it.
        let s = Shape::Box {
            min: Vec3::zeros(),
            max: Vec3::new(1.0, 1.0, 1.0),
            open: vec![Face::PosY, Face::PosX],
        };
        // Out through the open +x face, foam falls freely, past the floor's level too.
        for p in [
            Vec3::new(1.05, 1.05, 0.5),
            Vec3::new(1.05, 0.5, 0.5),
            Vec3::new(1.05, 0.05, 0.05),
            Vec3::new(1.05, -0.05, 0.5),
        ] {
            assert!(contacts(&s, p, 0.1).is_empty(), "{p:?}");
            assert!(s.allows(&p), "{p:?}");
        }
        // Under the floor, inside the walls' span: the floor's plane counts.
        assert!(!s.allows(&Vec3::new(0.95, -0.05, 0.5)));
        // Past the -x wall, just under the open top: the wall holds the foam in.
        assert_eq!(contacts(&s, Vec3::new(-0.05, 0.95, 0.5), 0.1).len(), 1);
    }

    #[test]
    fn faces_name_their_axis_and_side() {
        for face in Face::ALL {
            assert_eq!(Face::of(face.axis(), face.is_max_side()), face);
            assert_eq!(Face::parse(face.name()), Some(face));
        }
    }

    #[test]
    fn motion_moves_shapes() {
        let m = Motion::Constant {
            velocity: Vec3::new(1.0, 0.0, 0.0),
        };
        let s = Shape::Sphere {
            center: Vec3::zeros(),
            radius: 1.0,
        };
        assert_eq!(
            m.shape_at(&s, 2.0),
            Shape::Sphere {
                center: Vec3::new(2.0, 0.0, 0.0),
                radius: 1.0
            }
        );
    }

    #[test]
    fn ray_sphere_hits_both_sides() {
        let r = crate::Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::z());
        let (t0, t1) = crate::ray_sphere(&r, &Vec3::zeros(), 1.0).unwrap();
        assert!((t0 - 4.0).abs() < 1e-12 && (t1 - 6.0).abs() < 1e-12);
    }
}
