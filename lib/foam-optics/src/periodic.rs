//! Laterally periodic scenes: the slab measurements of [`crate::slab`] repeat their cell of
//! foam along `x` and `z`, so that no light leaves by the slab's sides. Only the physical
//! model's segment walker follows them.

use foam_core::{Ray, Vec3};

/// A scene that repeats along `x` and `z` with period `max - min`: a ray that reaches a
/// side of the cell goes on from the opposite side. The geometry must carry the images of
/// the bubbles that cross the sides, so that the walk sees the same spheres on both.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Periodic {
    pub min: [f64; 2],
    pub max: [f64; 2],
    /// The lowest and highest `y` of the geometry: a ray beyond them that goes away from
    /// it leaves the scene.
    pub y: [f64; 2],
}

impl Periodic {
    const AXES: [usize; 2] = [0, 2];

    /// `p` moved into the cell by whole periods, for a ray going along `dir`: a point on
    /// a side belongs to the cell when the ray goes in through it, so a ray that reached
    /// a side goes on from the opposite one.
    pub fn wrap(&self, mut p: Vec3, dir: &Vec3) -> Vec3 {
        for (k, &a) in Self::AXES.iter().enumerate() {
            let w = self.max[k] - self.min[k];
            let mut x = self.min[k] + (p[a] - self.min[k]).rem_euclid(w);
            // rem_euclid can round up to w itself.
            if x >= self.max[k] {
                x = self.min[k];
            }
            if dir[a] < 0.0 && x <= self.min[k] {
                x = self.max[k];
            }
            p[a] = x;
        }
        p
    }

    /// Distance along `ray` (its origin in the cell) to the side it leaves the cell by;
    /// infinite for a ray along `y`.
    pub fn exit(&self, ray: &Ray) -> f64 {
        let mut t = f64::INFINITY;
        for (k, &a) in Self::AXES.iter().enumerate() {
            let d = ray.dir[a];
            if d > 0.0 {
                t = t.min((self.max[k] - ray.origin[a]) / d);
            } else if d < 0.0 {
                t = t.min((self.min[k] - ray.origin[a]) / d);
            }
        }
        t.max(0.0)
    }

    /// How far `ray` may run before the cell's side, with its origin moved into the cell;
    /// `f64::INFINITY` (and the ray untouched) when it is leaving the geometry's height
    /// range.
    pub fn to_side(&self, ray: &mut Ray) -> f64 {
        let (y, dy) = (ray.origin.y, ray.dir.y);
        if (y >= self.y[1] && dy >= 0.0) || (y <= self.y[0] && dy <= 0.0) {
            return f64::INFINITY;
        }
        ray.origin = self.wrap(ray.origin, &ray.dir);
        self.exit(ray)
    }
}
