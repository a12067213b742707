//! The shared geometry kernel of foam: vectors, rays, planes, boxes, the shapes of scene
//! objects with their signed distances and prescribed motion, and the one seeded random
//! generator. No I/O and no threads: every stage can depend on it.

pub mod frame;
pub mod geometry;
pub mod rng;
pub mod shape;

pub use nalgebra;
pub use frame::BubbleFrame;
pub use geometry::{Clip, GeomObject, GeometryFrame};
pub use rng::Rng;
pub use shape::{Aabb, ContactPlane, Face, Motion, Plane, Shape};

/// A point or direction in scene units.
pub type Vec3 = nalgebra::Vector3<f64>;

/// A half-line `origin + t * dir`, `t >= 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: Vec3,
    /// Unit length.
    pub dir: Vec3,
}

impl Ray {
    pub fn new(origin: Vec3, dir: Vec3) -> Self {
        Self { origin, dir: dir.normalize() }
    }
    pub fn at(&self, t: f64) -> Vec3 {
        self.origin + self.dir * t
    }
}

/// Both parameters where the ray's line crosses a sphere, `t0 <= t1`, or `None` when it
/// misses. Uses the numerically stable form (no cancellation for distant spheres).
pub fn ray_sphere(ray: &Ray, center: &Vec3, radius: f64) -> Option<(f64, f64)> {
    let oc = ray.origin - center;
    let b = oc.dot(&ray.dir);
    // Distance² from the centre to the line, computed without subtracting large numbers.
    let perp = oc - ray.dir * b;
    let h = radius * radius - perp.norm_squared();
    if h < 0.0 {
        return None;
    }
    let s = h.sqrt();
    Some((-b - s, -b + s))
}

/// Returns `v` with a unit length, or `None` for a zero or non-finite vector.
pub fn try_normalize(v: Vec3) -> Option<Vec3> {
    let n = v.norm();
    (n.is_finite() && n > 0.0).then(|| v / n)
}
