//! The opaque scene objects the renderer draws: every visible object of the frame is an
//! opaque surface with a Lambertian material; invisible objects are ignored.
//!
//! How each shape is drawn: a plane is the whole plane (either side); a sphere obstacle its
//! sphere; a box container its closed faces as rectangles, seen from both sides (an open
//! face is simply not there, so an open-topped box shows its foam from above); a convex
//! container the boundary of its polytope (from outside its near side, from inside its far
//! side).

use foam_core::{ray_sphere, GeomObject, Ray, Shape, Vec3};

/// A visible object, ready to trace.
#[derive(Clone, Debug)]
pub struct Opaque {
    pub shape: Shape,
    /// Linear RGB albedo, from the shader's material of this object's name.
    pub albedo: [f64; 3],
}

/// A ray's hit on an opaque object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectHit {
    pub t: f64,
    /// Unit normal facing the ray's origin side.
    pub normal: Vec3,
    /// Index into the renderer's object list.
    pub object: usize,
}

/// The visible objects of a frame with their materials, in frame order.
pub fn opaque_objects(objects: &[GeomObject], shader: &foam_scene::Shader) -> Vec<Opaque> {
    objects
        .iter()
        .filter(|o| o.visible)
        .map(|o| Opaque {
            shape: o.shape.clone(),
            albedo: shader.material(&o.name).color,
        })
        .collect()
}

/// The nearest hit of `ray` on `shape` with `t` in `(t_min, t_max)`, with the surface's
/// normal (either orientation).
pub fn intersect_shape(shape: &Shape, ray: &Ray, t_min: f64, t_max: f64) -> Option<(f64, Vec3)> {
    let inside = |t: f64| t > t_min && t < t_max;
    match shape {
        Shape::Plane(pl) => {
            let denom = ray.dir.dot(&pl.normal);
            if denom == 0.0 {
                return None;
            }
            let t = (pl.point - ray.origin).dot(&pl.normal) / denom;
            inside(t).then_some((t, pl.normal))
        }
        Shape::Sphere { center, radius } => {
            let (t0, t1) = ray_sphere(ray, center, *radius)?;
            let t = if inside(t0) {
                t0
            } else if inside(t1) {
                t1
            } else {
                return None;
            };
            Some((t, (ray.at(t) - center) / *radius))
        }
        Shape::Box { min, max, open } => {
            let mut best: Option<(f64, Vec3)> = None;
            for face in foam_core::Face::ALL {
                if open.contains(&face) {
                    continue;
                }
                let a = face.axis();
                if ray.dir[a] == 0.0 {
                    continue;
                }
                let v = if face.is_max_side() { max[a] } else { min[a] };
                let t = (v - ray.origin[a]) / ray.dir[a];
                if !inside(t) || best.is_some_and(|(bt, _)| t >= bt) {
                    continue;
                }
                let p = ray.at(t);
                let (b, c) = ((a + 1) % 3, (a + 2) % 3);
                if p[b] >= min[b] && p[b] <= max[b] && p[c] >= min[c] && p[c] <= max[c] {
                    let mut n = Vec3::zeros();
                    n[a] = 1.0;
                    best = Some((t, n));
                }
            }
            best
        }
        Shape::Convex { planes } => {
            // The line's interval inside the intersection of the half-spaces.
            let open = |t| foam_core::SurfaceHit {
                t,
                normal: Vec3::zeros(),
                plane: None,
            };
            let (a, b) = foam_core::clip_to_half_spaces(
                ray,
                planes,
                open(f64::NEG_INFINITY),
                open(f64::INFINITY),
            )?;
            let (t_in, n_in, t_out, n_out) = (a.t, -a.normal, b.t, -b.normal);
            if t_in.is_finite() && inside(t_in) {
                Some((t_in, n_in))
            } else if t_out.is_finite() && inside(t_out) {
                Some((t_out, n_out))
            } else {
                None
            }
        }
    }
}

/// The nearest hit on any of `objects` in `(t_min, t_max)`.
pub fn nearest(objects: &[Opaque], ray: &Ray, t_min: f64, t_max: f64) -> Option<ObjectHit> {
    let mut best: Option<ObjectHit> = None;
    for (k, o) in objects.iter().enumerate() {
        let limit = best.map_or(t_max, |b| b.t);
        if let Some((t, n)) = intersect_shape(&o.shape, ray, t_min, limit) {
            let normal = if n.dot(&ray.dir) > 0.0 { -n } else { n };
            best = Some(ObjectHit {
                t,
                normal,
                object: k,
            });
        }
    }
    best
}

/// Is anything opaque between `ray.origin` and `t_max` along `ray`?
pub fn occluded(objects: &[Opaque], ray: &Ray, t_min: f64, t_max: f64) -> bool {
    objects
        .iter()
        .any(|o| intersect_shape(&o.shape, ray, t_min, t_max).is_some())
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::{Face, Plane};

    #[test]
    fn plane_sphere_box_and_convex_hits() {
        let down = Ray::new(Vec3::new(0.2, 5.0, 0.1), -Vec3::y());
        let floor = Shape::Plane(Plane {
            point: Vec3::zeros(),
            normal: Vec3::y(),
        });
        let (t, n) = intersect_shape(&floor, &down, 0.0, f64::INFINITY).unwrap();
        assert!((t - 5.0).abs() < 1e-12 && n == Vec3::y());
        assert!(intersect_shape(&floor, &down, 0.0, 4.0).is_none());

        let ball = Shape::Sphere {
            center: Vec3::new(0.2, 1.0, 0.1),
            radius: 0.5,
        };
        let (t, n) = intersect_shape(&ball, &down, 0.0, f64::INFINITY).unwrap();
        assert!((t - 3.5).abs() < 1e-12 && (n - Vec3::y()).norm() < 1e-12);

        // An open-topped box seen from above: the ray enters through the opening and hits
        // the bottom face.
        let tank = Shape::Box {
            min: Vec3::new(-1.0, 0.0, -1.0),
            max: Vec3::new(1.0, 2.0, 1.0),
            open: vec![Face::PosY],
        };
        let (t, _) = intersect_shape(&tank, &down, 0.0, f64::INFINITY).unwrap();
        assert!((t - 5.0).abs() < 1e-12);
        let closed = Shape::Box {
            min: Vec3::new(-1.0, 0.0, -1.0),
            max: Vec3::new(1.0, 2.0, 1.0),
            open: vec![],
        };
        let (t, _) = intersect_shape(&closed, &down, 0.0, f64::INFINITY).unwrap();
        assert!((t - 3.0).abs() < 1e-12);

        // A convex container (the unit cube) from outside and from inside.
        let cube = Shape::Convex {
            planes: (0..3)
                .flat_map(|a| {
                    let mut n = Vec3::zeros();
                    n[a] = 1.0;
                    [
                        Plane {
                            point: -n,
                            normal: n,
                        },
                        Plane {
                            point: n,
                            normal: -n,
                        },
                    ]
                })
                .collect(),
        };
        let (t, n) = intersect_shape(
            &cube,
            &Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::z()),
            0.0,
            f64::INFINITY,
        )
        .unwrap();
        assert!((t - 4.0).abs() < 1e-12 && n == Vec3::z());
        let (t, n) = intersect_shape(
            &cube,
            &Ray::new(Vec3::zeros(), Vec3::x()),
            0.0,
            f64::INFINITY,
        )
        .unwrap();
        assert!((t - 1.0).abs() < 1e-12 && n == -Vec3::x());
        assert!(intersect_shape(
            &cube,
            &Ray::new(Vec3::new(0.0, 3.0, -5.0), Vec3::z()),
            0.0,
            f64::INFINITY
        )
        .is_none());
    }

    #[test]
    fn nearest_faces_the_ray_and_picks_the_closest() {
        let objs = vec![
            Opaque {
                shape: Shape::Plane(Plane {
                    point: Vec3::zeros(),
                    normal: Vec3::y(),
                }),
                albedo: [1.0; 3],
            },
            Opaque {
                shape: Shape::Sphere {
                    center: Vec3::new(0.0, 1.0, 0.0),
                    radius: 0.5,
                },
                albedo: [0.5; 3],
            },
        ];
        let up = Ray::new(Vec3::new(0.0, -3.0, 0.0), Vec3::y());
        let h = nearest(&objs, &up, 0.0, f64::INFINITY).unwrap();
        assert_eq!(h.object, 0);
        assert_eq!(h.normal, -Vec3::y(), "seen from below");
        assert!(occluded(&objs, &up, 0.0, 10.0));
        assert!(!occluded(&objs, &up, 0.0, 2.0));
    }
}
