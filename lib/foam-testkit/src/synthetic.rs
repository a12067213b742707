//! Synthetic render scenes for the renderer's tests, examples and benchmarks: a jammed foam
//! on a floor, and a view of it. Not a simulation: bubbles sit on a jittered lattice with radii large enough that
//! neighbours overlap, as in a foam pressed together, which gives rays the same mix of
//! films, separating films and borders at a known cost.

use foam_core::{Clip, GeomObject, GeometryFrame, Plane, Rng, Shape, Vec3};
use foam_scene::{Camera, Light, View};

/// `count` bubbles filling about `[-0.5, 0.5] × [0, 1] × [-0.5, 0.5]`, lattice spacing
/// `s = count^(-1/3)`, radii uniform in `[0.55 s, 0.7 s)`, centres jittered by up to
/// `0.1 s`; bubbles that reach below `y = 0` are cut flat by the visible floor plane
/// (object 0, named `"floor"`).
pub fn jammed_foam(count: usize, seed: u64) -> GeometryFrame {
    let mut rng = Rng::seed_from_u64(seed);
    let side = (count as f64).cbrt().ceil().max(1.0) as usize;
    let s = 1.0 / side as f64;
    let floor = Plane {
        point: Vec3::zeros(),
        normal: Vec3::y(),
    };
    let mut g = GeometryFrame {
        clip_offsets: vec![0],
        objects: vec![GeomObject {
            name: "floor".into(),
            shape: Shape::Plane(floor),
            visible: true,
        }],
        ..Default::default()
    };
    'fill: for j in 0..side {
        for i in 0..side {
            for k in 0..side {
                if g.len() == count {
                    break 'fill;
                }
                let jitter = |rng: &mut Rng| rng.uniform(-0.1, 0.1) * s;
                let c = Vec3::new(
                    -0.5 + (i as f64 + 0.5) * s + jitter(&mut rng),
                    (j as f64 + 0.5) * s + jitter(&mut rng),
                    -0.5 + (k as f64 + 0.5) * s + jitter(&mut rng),
                );
                let r = rng.uniform(0.55, 0.7) * s;
                g.id.push(g.len() as u64);
                g.center.push(c);
                g.radius.push(r);
                if c.y - r < 0.0 {
                    g.clip.push(Clip {
                        plane: floor,
                        object: 0,
                    });
                }
                g.clip_offsets.push(g.clip.len() as u32);
            }
        }
    }
    g
}

/// A `size × size` view straight down at the floor `y = 0` from 2 units above it (30°
/// field of view), lit by `lights` alone (a black environment): what a light gives a
/// diffuse floor, read pixel by pixel.
pub fn floor_view(lights: Vec<Light>, size: u32, samples: u32) -> View {
    View {
        lights,
        environment: [0.0; 3],
        camera: Camera {
            position: Vec3::new(0.0, 2.0, 0.0),
            look_at: Vec3::zeros(),
            up: Vec3::z(),
            fov_y_deg: 30.0,
        },
        ..foam_view(size, size, samples)
    }
}

/// A view of [`jammed_foam`]: the camera in front and above, a point light and a
/// directional light as in the example `view.toml`.
pub fn foam_view(width: u32, height: u32, samples: u32) -> View {
    View {
        camera: Camera {
            position: Vec3::new(0.0, 1.1, 2.2),
            look_at: Vec3::new(0.0, 0.45, 0.0),
            up: Vec3::y(),
            fov_y_deg: 35.0,
        },
        width,
        height,
        samples,
        adaptive: foam_scene::Adaptive::default(),
        denoise: None,
        lights: vec![
            Light::Point {
                position: Vec3::new(2.0, 3.0, 2.0),
                intensity: [1.0, 1.0, 1.0],
                radius: None,
            },
            Light::Directional {
                direction: Vec3::new(-0.3, -1.0, -0.2).normalize(),
                intensity: [0.4, 0.4, 0.45],
                angle_deg: None,
            },
        ],
        environment: [0.05, 0.06, 0.08],
        environment_map: None,
        display: Default::default(),
        camera_keys: vec![],
        lod: foam_scene::Lod::default(),
    }
}

/// An image of `2w × 2h` pixels box-filtered to `w × h` (each pixel the mean of the four it
/// covers): the reference of a `w × h` image that shares none of its random streams (the
/// renderer seeds a sample's stream by its pixel's index), at four times the samples.
pub fn halved(rgb: &[[f32; 3]], w: u32, h: u32) -> Vec<[f64; 3]> {
    let (w, h) = (w as usize, h as usize);
    assert_eq!(rgb.len(), 4 * w * h, "a 2w × 2h image");
    let mut out = vec![[0.0; 3]; w * h];
    for (i, p) in rgb.iter().enumerate() {
        let (x, y) = (i % (2 * w), i / (2 * w));
        let o = &mut out[(y / 2) * w + x / 2];
        for c in 0..3 {
            o[c] += p[c] as f64 / 4.0;
        }
    }
    out
}

/// The RMS over pixels of the brightness error (the channels' mean) of `img` against
/// `reference`, relative to the reference's brightness held at `floor` from below: the
/// measure adaptive sampling's noise threshold bounds.
pub fn relative_rmse(img: &[[f32; 3]], reference: &[[f64; 3]], floor: f64) -> f64 {
    assert_eq!(img.len(), reference.len());
    let sum: f64 = img
        .iter()
        .zip(reference)
        .map(|(p, r)| {
            let b = r.iter().sum::<f64>() / 3.0;
            let e = p.iter().map(|&c| c as f64).sum::<f64>() / 3.0 - b;
            (e / b.max(floor)).powi(2)
        })
        .sum();
    (sum / img.len() as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_foam_is_jammed_and_cut_by_the_floor() {
        let g = jammed_foam(700, 1);
        assert_eq!(g.len(), 700);
        assert_eq!(g.clip_offsets.len(), 701);
        assert!(!g.clip.is_empty());
        // Lattice neighbours overlap.
        let d = (g.center[0] - g.center[1]).norm();
        assert!(d < g.radius[0] + g.radius[1]);
        assert_eq!(jammed_foam(700, 1), g, "deterministic");
    }

    #[test]
    fn halving_averages_each_block_of_four() {
        let rgb: Vec<[f32; 3]> = (0..8).map(|i| [i as f32, 1.0, 0.0]).collect();
        // 4 × 2 pixels to 2 × 1: (0 + 1 + 4 + 5) / 4 and (2 + 3 + 6 + 7) / 4.
        assert_eq!(halved(&rgb, 2, 1), vec![[2.5, 1.0, 0.0], [4.5, 1.0, 0.0]]);
        let r = [[0.3, 0.3, 0.3], [0.0, 0.0, 0.0]];
        let img = [[0.33f32, 0.33, 0.33], [0.003, 0.003, 0.003]];
        // 10 % off the first, 0.003 off a black pixel held at 0.03: 10 % too.
        assert!((relative_rmse(&img, &r, 0.03) - 0.1).abs() < 1e-6);
    }
}
