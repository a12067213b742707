//! The shared geometry kernel of foam: vectors, rays, planes, boxes, the shapes of scene
//! objects with their signed distances and prescribed motion, and the one seeded random
//! generator. No I/O and no threads: every stage can depend on it.

pub mod frame;
pub mod geometry;
pub mod rng;
pub mod shape;

pub use frame::{BubbleFrame, FilmColumns};
pub use geometry::{Clip, FarCell, FarField, GeomObject, GeometryFrame};
pub use nalgebra;
pub use rng::{mix64, unit_f64, Rng, GOLDEN_GAMMA};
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
        Self {
            origin,
            dir: dir.normalize(),
        }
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

/// Where a ray crosses the surface of a convex body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    pub t: f64,
    /// Outward unit normal of the body at the hit.
    pub normal: Vec3,
    /// `Some(k)` when the hit is on clipping plane `k` (a flat cut face), `None` on the
    /// sphere.
    pub plane: Option<usize>,
}

/// The interval where the ray's line is inside a sphere clipped by half-spaces (each plane
/// keeps the side its normal points to), as entry and exit hits, `entry.t <= exit.t`;
/// `None` when the line misses the body. Parameters may be negative (behind the origin):
/// callers keep what they need.
pub fn ray_clipped_sphere(
    ray: &Ray,
    center: &Vec3,
    radius: f64,
    planes: &[Plane],
) -> Option<(SurfaceHit, SurfaceHit)> {
    let (t0, t1) = ray_sphere(ray, center, radius)?;
    let entry = SurfaceHit {
        t: t0,
        normal: (ray.at(t0) - center) / radius,
        plane: None,
    };
    let exit = SurfaceHit {
        t: t1,
        normal: (ray.at(t1) - center) / radius,
        plane: None,
    };
    clip_to_half_spaces(ray, planes, entry, exit)
}

/// Narrows the interval `entry..exit` of a ray's line to the intersection of half-spaces
/// (each plane keeps the side its normal points to): the one clipping rule of bubbles
/// (flattening cuts) and convex objects. A bound set by plane `k` gets that plane's
/// outward normal (`-normal`) and `plane: Some(k)`. `None` when nothing is left.
pub fn clip_to_half_spaces(
    ray: &Ray,
    planes: &[Plane],
    mut entry: SurfaceHit,
    mut exit: SurfaceHit,
) -> Option<(SurfaceHit, SurfaceHit)> {
    for (k, pl) in planes.iter().enumerate() {
        // Inside the kept half-space: (x - point)·n >= 0.
        let denom = ray.dir.dot(&pl.normal);
        let dist = (ray.origin - pl.point).dot(&pl.normal);
        if denom == 0.0 {
            if dist < 0.0 {
                return None;
            }
            continue;
        }
        let t = -dist / denom;
        if denom > 0.0 {
            // Entering the kept side at t.
            if t > entry.t {
                entry = SurfaceHit {
                    t,
                    normal: -pl.normal,
                    plane: Some(k),
                };
            }
        } else if t < exit.t {
            exit = SurfaceHit {
                t,
                normal: -pl.normal,
                plane: Some(k),
            };
        }
        if entry.t >= exit.t {
            return None;
        }
    }
    Some((entry, exit))
}

#[cfg(test)]
mod clipped_tests {
    use super::*;

    #[test]
    fn a_half_sunk_sphere_is_cut_flat() {
        // Unit sphere at the origin, kept above y = 0.
        let cut = [Plane {
            point: Vec3::zeros(),
            normal: Vec3::y(),
        }];
        let down = Ray::new(Vec3::new(0.0, 5.0, 0.0), -Vec3::y());
        let (a, b) = ray_clipped_sphere(&down, &Vec3::zeros(), 1.0, &cut).unwrap();
        assert!((a.t - 4.0).abs() < 1e-12 && a.plane.is_none());
        assert!((b.t - 5.0).abs() < 1e-12 && b.plane == Some(0));
        assert_eq!(b.normal, -Vec3::y());
        // A ray that passes only through the removed half misses.
        let low = Ray::new(Vec3::new(-5.0, -0.5, 0.0), Vec3::x());
        assert!(ray_clipped_sphere(&low, &Vec3::zeros(), 1.0, &cut).is_none());
    }
}
