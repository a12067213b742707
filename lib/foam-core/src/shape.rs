//! Scene-object shapes: what foam may not enter, and where it touches them.
//!
//! Every shape reduces, for contact and for flattening, to a few [`ContactPlane`]s: the
//! tangent plane at the closest surface point, with the normal pointing into the side where
//! foam is allowed (MODEL.md §1, §3). A new kind needs only that.

use crate::Vec3;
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
    /// A container: foam lives inside. Open faces exert nothing.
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

    /// Is foam allowed at `p` (the signed distance of every surface is positive)?
    pub fn allows(&self, p: &Vec3) -> bool {
        let mut ok = true;
        self.for_each_contact(p, f64::INFINITY, |c| ok &= c.distance > 0.0);
        ok
    }

    /// Calls `f` for every surface of this shape whose signed distance from `p` is below
    /// `reach` (for contacts: the bubble radius). A box's face counts only while `p`
    /// projects onto the face rectangle, so foam can spill over an open box's rim; a convex
    /// container's planes are unbounded.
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
                    let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                    if p[b] < min[b] || p[b] > max[b] || p[c] < min[c] || p[c] > max[c] {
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

/// How an object moves: a function of time shared by every stage (PIPELINE.md).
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
