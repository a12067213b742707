//! Plateau-border geometry and lighting (docs/model.md §9, paper §5.2).
//!
//! A Plateau border is the liquid channel where films meet. Seen from far away it is a thin
//! cylinder along its principal direction `d`; light scattered by a cylinder leaves on the
//! cone of directions that make the same angle with `d` as the incoming light.

use foam_core::Vec3;
use nalgebra::Matrix3;

/// The unit vector closest to perpendicular to all `normals` (the border's axis).
///
/// For two normals it is their normalised cross product. In general (and when the two
/// normals are parallel, where the cross product vanishes) it is the eigenvector of the
/// smallest eigenvalue of `sum n nᵀ`, the direction that minimises `sum (n·d)²`. The sign
/// is not meaningful: the lighting below depends only on the line. Returns `None` for an
/// empty list.
pub fn principal_direction(normals: &[Vec3]) -> Option<Vec3> {
    if normals.len() == 2 {
        let x = normals[0].cross(&normals[1]);
        let len = x.norm();
        if len > 1e-9 * normals[0].norm() * normals[1].norm() {
            return Some(x / len);
        }
    }
    if normals.is_empty() {
        return None;
    }
    let mut m = Matrix3::<f64>::zeros();
    for n in normals {
        m += n * n.transpose();
    }
    Some(smallest_eigenvector(&m))
}

/// The unit eigenvector of the smallest eigenvalue of a symmetric 3×3 matrix (nalgebra's
/// symmetric QR iteration). Ties pick the lowest eigenvalue index, so the answer is
/// deterministic.
pub fn smallest_eigenvector(m: &Matrix3<f64>) -> Vec3 {
    let eig = m.symmetric_eigen();
    let mut k = 0;
    for i in 1..3 {
        if eig.eigenvalues[i] < eig.eigenvalues[k] {
            k = i;
        }
    }
    let v: Vec3 = eig.eigenvectors.column(k).into_owned();
    v.normalize()
}

/// `cos(theta)` of the smallest angle between the camera direction `c` and the cone of
/// directions `{ s : s·d = l·d }` around the border axis `d` (all unit):
/// `theta = |acos(l·d) - acos(c·d)|`, computed without `acos` as
/// `cos(a - b) = cos a cos b + sin a sin b` (both angles lie in `[0, pi]`, so the sines are
/// non-negative). Independent of the sign of `d`.
pub fn cone_cos_theta(l: &Vec3, c: &Vec3, d: &Vec3) -> f64 {
    let ld = l.dot(d).clamp(-1.0, 1.0);
    let cd = c.dot(d).clamp(-1.0, 1.0);
    ld * cd + ((1.0 - ld * ld) * (1.0 - cd * cd)).sqrt()
}

/// The lobe `cos^n(theta)` of one light, 0 when `theta >= 90°`: `l` the direction the
/// light travels, `c` the direction from the border to the camera (docs/model.md §9).
pub fn border_lobe(l: &Vec3, c: &Vec3, d: &Vec3, exponent: f64) -> f64 {
    let ct = cone_cos_theta(l, c, d);
    if ct > 0.0 {
        ct.min(1.0).powf(exponent)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hand-worked: a border along z, lit by a light that travels down at 45° to the axis
    /// (`l·d = -cos 45°`). Scattering keeps the component along the axis, so the light
    /// leaves on the cone of directions 135° from +z: a camera below the border, seen
    /// along a direction on that cone, gets the full lobe; one above, on the light's side,
    /// sees the cone at 90° and gets nothing.
    #[test]
    fn the_lobe_points_the_way_the_light_goes_on() {
        let d = Vec3::z();
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let l = Vec3::new(h, 0.0, -h);
        let to_camera_below = Vec3::new(0.0, h, -h);
        let to_camera_above = Vec3::new(0.0, h, h);
        assert!((border_lobe(&l, &to_camera_below, &d, 30.0) - 1.0).abs() < 1e-12);
        assert!(border_lobe(&l, &to_camera_above, &d, 30.0) < 1e-12);
    }

    #[test]
    fn two_normals_give_the_perpendicular() {
        let a = Vec3::new(1.0, 0.2, 0.0).normalize();
        let b = Vec3::new(-0.3, 1.0, 0.4).normalize();
        let d = principal_direction(&[a, b]).unwrap();
        assert!((d.norm() - 1.0).abs() < 1e-12);
        assert!(d.dot(&a).abs() < 1e-12 && d.dot(&b).abs() < 1e-12);
    }

    #[test]
    fn three_normals_give_the_smallest_eigenvector() {
        // Three normals in the xy-plane (a border along z), slightly tilted.
        let ns = [
            Vec3::new(1.0, 0.0, 0.05),
            Vec3::new(-0.5, 0.866, -0.02),
            Vec3::new(-0.5, -0.866, 0.01),
        ]
        .map(|n| n.normalize());
        let d = principal_direction(&ns).unwrap();
        assert!(d.z.abs() > 0.999, "{d}");
        // It minimises sum (n·d)² over unit vectors: no random direction does better.
        let f = |v: &Vec3| ns.iter().map(|n| n.dot(v).powi(2)).sum::<f64>();
        let mut rng = foam_core::Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let v = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
            assert!(f(&d) <= f(&v) + 1e-12);
        }
        // The matrix's eigen-equation holds.
        let mut m = Matrix3::zeros();
        for n in &ns {
            m += n * n.transpose();
        }
        let md = m * d;
        let lambda = d.dot(&md);
        assert!((md - d * lambda).norm() < 1e-12);
    }

    #[test]
    fn parallel_normals_fall_back_to_some_perpendicular() {
        let d = principal_direction(&[Vec3::x(), Vec3::x()]).unwrap();
        assert!(d.dot(&Vec3::x()).abs() < 1e-12 && (d.norm() - 1.0).abs() < 1e-12);
        assert!(principal_direction(&[]).is_none());
    }

    #[test]
    fn cone_angle_matches_the_acos_form() {
        let mut rng = foam_core::Rng::seed_from_u64(5);
        let mut unit = || Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        for _ in 0..1000 {
            let (l, c, d) = (unit(), unit(), unit());
            let theta = (l.dot(&d).acos() - c.dot(&d).acos()).abs();
            assert!((cone_cos_theta(&l, &c, &d) - theta.cos()).abs() < 1e-9);
            assert!((cone_cos_theta(&l, &c, &-d) - theta.cos()).abs() < 1e-9);
            let lobe = border_lobe(&l, &c, &d, 20.0);
            if theta >= std::f64::consts::FRAC_PI_2 {
                assert_eq!(lobe, 0.0);
            } else {
                assert!((lobe - theta.cos().powf(20.0)).abs() < 1e-9);
            }
        }
        // The camera on the cone sees the full intensity.
        let d = Vec3::z();
        let l = Vec3::new(1.0, 0.0, 1.0).normalize();
        let c = Vec3::new(0.0, -1.0, 1.0).normalize();
        assert!((border_lobe(&l, &c, &d, 50.0) - 1.0).abs() < 1e-12);
    }
}
