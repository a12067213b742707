//! The camera's view frustum, for culling spheres no camera ray can reach.
//!
//! The camera model (the one the renderer must use for culling to be conservative): a
//! pinhole at `camera.position` looking along `forward = normalize(look_at - position)`,
//! `right = normalize(forward × up)`, `up' = right × forward`. `fov_y_deg` is the full
//! angle between the top and the bottom image edge; the image rectangle is
//! `forward + sx * tan_half_x * right + sy * tan_half_y * up'` for `sx, sy` in `[-1, 1]`,
//! with `tan_half_x = tan_half_y * width / height` (square pixels). Every camera ray, for
//! any pixel and any sample position inside a pixel, goes through that rectangle.

use foam_core::{Plane, Ray, Vec3};
use foam_scene::{Camera, CameraFrame, View};

/// The four side planes of the camera's view pyramid (normals pointing inward) and the
/// plane through the eye facing forward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frustum {
    /// The camera convention shared with the renderer.
    pub frame: CameraFrame,
    /// Left, right, bottom, top: each through the eye, normal pointing into the pyramid.
    pub sides: [Plane; 4],
}

/// Relative slack of the culling tests: a sphere is dropped only when it is outside a
/// plane by more than this fraction of its size and distance, so rounding never drops a
/// sphere a ray grazes.
const SLACK: f64 = 1e-9;

impl Frustum {
    /// The frustum of `view`'s camera and image aspect.
    pub fn from_view(view: &View) -> Frustum {
        Frustum::new(&view.camera, view.width, view.height)
    }

    /// The frustum of `camera` for an image of `width × height` pixels. The camera must be
    /// valid (`foam_scene::View` checks: a direction, and `up` not parallel to it).
    pub fn new(camera: &Camera, width: u32, height: u32) -> Frustum {
        let frame = camera.frame(width, height);
        let CameraFrame {
            eye,
            forward,
            right,
            up,
            tan_half_x,
            tan_half_y,
        } = frame;
        let side = |n: Vec3| Plane {
            point: eye,
            normal: n.normalize(),
        };
        let sides = [
            side(forward * tan_half_x + right),
            side(forward * tan_half_x - right),
            side(forward * tan_half_y + up),
            side(forward * tan_half_y - up),
        ];
        Frustum { frame, sides }
    }

    /// The camera ray through the image point `(sx, sy)`, both in `[-1, 1]` (`sx` to the
    /// right, `sy` up; `(0, 0)` is the image centre).
    pub fn ray(&self, sx: f64, sy: f64) -> Ray {
        let f = &self.frame;
        Ray::new(
            f.eye,
            f.forward + f.right * (sx * f.tan_half_x) + f.up * (sy * f.tan_half_y),
        )
    }

    /// False only when the sphere is certainly outside the frustum: entirely outside one
    /// side plane, or entirely behind the eye. Conservative: a sphere that straddles an
    /// edge or corner of the pyramid outside the rectangle may be kept.
    pub fn may_see_sphere(&self, center: &Vec3, radius: f64) -> bool {
        let rel = center - self.frame.eye;
        let slack = SLACK * (radius + rel.norm());
        if rel.dot(&self.frame.forward) + radius < -slack {
            return false;
        }
        self.sides
            .iter()
            .all(|p| rel.dot(&p.normal) + radius >= -slack)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Frustum {
        let c = Camera {
            position: Vec3::zeros(),
            look_at: -Vec3::z(),
            up: Vec3::y(),
            fov_y_deg: 90.0,
        };
        Frustum::new(&c, 200, 100)
    }

    #[test]
    fn basis_and_corner_rays() {
        let f = cam();
        let fr = &f.frame;
        assert!((fr.right - Vec3::x()).norm() < 1e-15 && (fr.up - Vec3::y()).norm() < 1e-15);
        assert!((fr.tan_half_y - 1.0).abs() < 1e-12 && (fr.tan_half_x - 2.0).abs() < 1e-12);
        // A corner ray lies on two side planes.
        let r = f.ray(1.0, 1.0);
        assert!(f.sides[1].normal.dot(&r.dir).abs() < 1e-12);
        assert!(f.sides[3].normal.dot(&r.dir).abs() < 1e-12);
        assert!(f.sides[0].normal.dot(&r.dir) > 0.0 && f.sides[2].normal.dot(&r.dir) > 0.0);
    }

    #[test]
    fn spheres_inside_touching_and_outside() {
        let f = cam();
        assert!(f.may_see_sphere(&Vec3::new(0.0, 0.0, -5.0), 0.1));
        // Behind the eye.
        assert!(!f.may_see_sphere(&Vec3::new(0.0, 0.0, 5.0), 1.0));
        assert!(
            f.may_see_sphere(&Vec3::new(0.0, 0.0, 0.5), 1.0),
            "contains the eye"
        );
        // The top plane is y = z·(-1) i.e. y = -z... at z = -1 the top edge is y = 1.
        // Plane normal (0, -1, -1)/√2; a sphere at (0, 1 + a, -1) is a/√2 outside.
        let a = 0.3;
        let out = a / 2f64.sqrt();
        assert!(!f.may_see_sphere(&Vec3::new(0.0, 1.0 + a, -1.0), out * 0.99));
        assert!(f.may_see_sphere(&Vec3::new(0.0, 1.0 + a, -1.0), out * 1.01));
        // Right edge at z = -1 is x = 2.
        assert!(!f.may_see_sphere(&Vec3::new(2.5, 0.0, -1.0), 0.2));
        assert!(f.may_see_sphere(&Vec3::new(2.5, 0.0, -1.0), 0.3));
    }
}
