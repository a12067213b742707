//! The pinhole camera of `view.toml` and the per-pixel sample positions.

use foam_core::{mix64, unit_f64, Ray, Vec3, GOLDEN_GAMMA};
use foam_scene::View;

/// World-from-camera frame of a pinhole camera, with the image plane scaled so that pixel
/// coordinates map straight to directions.
#[derive(Clone, Copy, Debug)]
pub struct PinholeCamera {
    pub origin: Vec3,
    forward: Vec3,
    /// Image-plane step per pixel to the right and downwards.
    right_per_px: Vec3,
    down_per_px: Vec3,
    /// Direction through the image's top-left corner.
    corner: Vec3,
}

impl PinholeCamera {
    /// The camera of `view`: looking from `position` to `look_at`, `up` projected to be
    /// perpendicular, `fov_y_deg` across the image height, square pixels.
    pub fn new(view: &View) -> Self {
        let f = view.camera.frame(view.width, view.height);
        let (forward, right, up) = (f.forward, f.right, f.up);
        let (half_w, half_h) = (f.tan_half_x, f.tan_half_y);
        let right_per_px = right * (2.0 * half_w / view.width as f64);
        let down_per_px = -up * (2.0 * half_h / view.height as f64);
        let corner = forward - right * half_w + up * half_h;
        PinholeCamera {
            origin: f.eye,
            forward,
            right_per_px,
            down_per_px,
            corner,
        }
    }

    /// The ray through the continuous image position `(x, y)`, in pixels from the top-left
    /// corner (`x` rightwards, `y` downwards; pixel `(i, j)` covers `[i, i+1) × [j, j+1)`).
    pub fn ray(&self, x: f64, y: f64) -> Ray {
        Ray::new(
            self.origin,
            self.corner + self.right_per_px * x + self.down_per_px * y,
        )
    }

    pub fn forward(&self) -> Vec3 {
        self.forward
    }
}

/// A uniform number in `[0, 1)` from a pixel index, a sample index and a dimension:
/// SplitMix64's finaliser over their mix. A pure function, so every pixel's samples are the
/// same whichever thread renders it and in whatever order.
pub fn hash_uniform(pixel: u64, sample: u32, dim: u32) -> f64 {
    let z = pixel.wrapping_mul(GOLDEN_GAMMA)
        ^ (((sample as u64) << 32) | dim as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
    unit_f64(mix64(z))
}

/// Offset in the pixel, in `[0, 1)²`, of sample `k` of `n`.
///
/// One sample is the pixel centre. More are stratified: the pixel is cut into
/// `nx = ceil(sqrt(n))` columns and `ny = ceil(n / nx)` rows, sample `k` lies in cell
/// `(k mod nx, k div nx)` at a hashed jitter. When `n` is not `nx * ny` the last row is
/// only partly used (for `n` = 4, 9, 16, ... the grid is complete).
pub fn sample_offset(pixel: u64, k: u32, n: u32) -> (f64, f64) {
    if n <= 1 {
        return (0.5, 0.5);
    }
    batch_offset(pixel, k, k, n)
}

/// Offset in the pixel, in `[0, 1)²`, of sample `k` when it is sample `i` of a batch of `n`
/// stratified on its own (adaptive sampling's batches): cell `i` of [`sample_offset`]'s grid
/// for `n`, jittered by sample `k`'s hash. A batch of one is anywhere in the pixel.
pub fn batch_offset(pixel: u64, k: u32, i: u32, n: u32) -> (f64, f64) {
    let nx = (n as f64).sqrt().ceil() as u32;
    let ny = n.div_ceil(nx);
    let (cx, cy) = (i % nx, i / nx);
    let jx = hash_uniform(pixel, k, 0);
    let jy = hash_uniform(pixel, k, 1);
    ((cx as f64 + jx) / nx as f64, (cy as f64 + jy) / ny as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_scene::{Camera, View};

    fn view(w: u32, h: u32, fov: f64) -> View {
        View {
            camera: Camera {
                position: Vec3::new(0.0, 0.0, 10.0),
                look_at: Vec3::zeros(),
                up: Vec3::y(),
                fov_y_deg: fov,
            },
            width: w,
            height: h,
            samples: 1,
            adaptive: foam_scene::Adaptive::default(),
            denoise: None,
            lights: vec![],
            environment: [0.0; 3],
            environment_map: None,
            display: Default::default(),
            camera_keys: vec![],
            lod: foam_scene::Lod::default(),
        }
    }

    #[test]
    fn centre_corners_and_orientation() {
        let cam = PinholeCamera::new(&view(200, 100, 90.0));
        let c = cam.ray(100.0, 50.0);
        assert!((c.dir - -Vec3::z()).norm() < 1e-12);
        // Top edge of the image: 45° up.
        let top = cam.ray(100.0, 0.0);
        assert!((top.dir - Vec3::new(0.0, 1.0, -1.0).normalize()).norm() < 1e-12);
        // Right edge: tan = aspect (2).
        let r = cam.ray(200.0, 50.0);
        assert!((r.dir - Vec3::new(2.0, 0.0, -1.0).normalize()).norm() < 1e-12);
    }

    #[test]
    fn samples_are_stratified_and_deterministic() {
        assert_eq!(sample_offset(7, 0, 1), (0.5, 0.5));
        let pts: Vec<_> = (0..4).map(|k| sample_offset(7, k, 4)).collect();
        // One per quadrant.
        for (k, (x, y)) in pts.iter().enumerate() {
            assert_eq!(((*x >= 0.5) as usize, (*y >= 0.5) as usize), (k % 2, k / 2));
        }
        assert_eq!(
            pts,
            (0..4).map(|k| sample_offset(7, k, 4)).collect::<Vec<_>>()
        );
        assert_ne!(sample_offset(8, 0, 4), pts[0], "pixels differ");
        let mut mean = 0.0;
        for p in 0..20_000u64 {
            let u = hash_uniform(p, 3, 1);
            assert!((0.0..1.0).contains(&u));
            mean += u;
        }
        assert!((mean / 20_000.0 - 0.5).abs() < 0.01);
    }
}
