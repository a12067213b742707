//! Light diffusion through slabs of foam (docs/model.md §10): the reflectance `R` and
//! transmittance `T` of a foam slab of thickness `L`, lit by a beam at normal incidence,
//! measured with the physical model's own path tracer ([`PathTracer`], exactly as it
//! renders), and the transport mean free path `l*` that diffusion theory reads off them.
//!
//! How `R` and `T` are read: the slab hangs in an environment that is red above the
//! horizon and green below it, with nothing else in the scene, and no lights. A path that
//! leaves upwards brings back red, downwards green; so the mean red of the beam's paths is
//! `R` and the mean green is `T` (with no absorption `R + T = 1`). The slab is laterally
//! periodic ([`Periodic`]): a path that reaches a side of the cell goes
//! on from the opposite side, so the slab is infinitely wide and no light leaves by its
//! sides.
//!
//! Diffusion theory (Zhu, Pine & Weitz, Phys. Rev. A 44, 1991): for `L` well above `l*`,
//! `T = (l* + z_e) / (L + 2 z_e)`, so `1/T` is linear in `L` with slope `1 / (l* + z_e)`;
//! `z_e`, the extrapolation length, is `2/3 l*` when the slab's surface has no index
//! step (a foam's surface is films and borders, not a liquid face).

use crate::decide::Shade;
use crate::environment::{Environment, LatLongMap};
use crate::integrator::physical::PathTracer;
use crate::integrator::Integrator;
use crate::periodic::Periodic;
use crate::prism::uniform_sphere;
use crate::scene::{RenderScene, Scratch};
use foam_core::{GeometryFrame, Ray, Rng, Vec3};
use foam_scene::{Camera, Light, Shader, View};

/// A foam slab: bubbles on a jittered face-centred cubic lattice (nearest-neighbour
/// distance `spacing`), with radii `radius ± polydispersity` (relative, uniform), their
/// centres in `[0, thickness]` along `y` (up), repeating along `x` and `z` with the
/// period [`period`](Self::period) (about `width`): a laterally infinite slab, so no
/// light leaves by the sides.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlabFoam {
    pub spacing: f64,
    /// Mean bubble radius, in units of `spacing`: above 0.5 neighbours overlap (films),
    /// below they leave gaps (which the decision makes borders when narrower than the
    /// border width).
    pub radius: f64,
    pub polydispersity: f64,
    /// Standard deviation of each centre's displacement from its site, in units of
    /// `spacing`.
    pub jitter: f64,
    pub thickness: f64,
    pub width: f64,
    pub seed: u64,
}

impl SlabFoam {
    /// The slab foam of the measurements in docs/model.md §10 with mean radius `radius`
    /// (in units of the spacing, which is 1): radii ±10 %, centres jittered by 0.08,
    /// thickness and period 1 (set them).
    pub fn lattice(radius: f64, seed: u64) -> SlabFoam {
        SlabFoam {
            spacing: 1.0,
            radius,
            polydispersity: 0.1,
            jitter: 0.08,
            thickness: 1.0,
            width: 1.0,
            seed,
        }
    }

    /// Mean bubble diameter in scene units.
    pub fn diameter(&self) -> f64 {
        2.0 * self.radius * self.spacing
    }

    /// The slab's thickness from the lowest to the highest bubble surface (centres span
    /// `thickness`, and the spheres reach one mean radius further on each side).
    pub fn extent(&self) -> f64 {
        self.thickness + self.diameter()
    }

    /// The same foam with every length times `s`.
    pub fn scaled(&self, s: f64) -> SlabFoam {
        SlabFoam {
            spacing: self.spacing * s,
            thickness: self.thickness * s,
            width: self.width * s,
            ..*self
        }
    }

    /// The side of the periodic cell: `width` rounded to whole FCC cubes (at least one).
    pub fn period(&self) -> f64 {
        let a = self.spacing * std::f64::consts::SQRT_2;
        (self.width / a).round().max(1.0) * a
    }

    /// The periodic cell the slab repeats in along `x` and `z`, centred on the `y` axis.
    pub fn cell(&self) -> Periodic {
        let h = self.period() / 2.0;
        let reach = self.radius * self.spacing * (1.0 + self.polydispersity);
        Periodic {
            min: [-h, -h],
            max: [h, h],
            y: [-reach, self.thickness + reach],
        }
    }

    /// The slab's bubbles (no objects), for the periodic [`cell`](Self::cell): the sites
    /// of one cell, jittered and wrapped into it, and the images (shifted by whole periods)
    /// of those that reach across a side.
    pub fn geometry(&self) -> GeometryFrame {
        let mut rng = Rng::seed_from_u64(self.seed);
        // FCC: cube edge a = spacing * √2, four sites per cube.
        let a = self.spacing * std::f64::consts::SQRT_2;
        let basis = [
            [0.0, 0.0, 0.0],
            [0.5, 0.5, 0.0],
            [0.5, 0.0, 0.5],
            [0.0, 0.5, 0.5],
        ];
        let cell = self.cell();
        let period = self.period();
        let n = (period / a).round() as i64;
        let ny = (self.thickness / a).ceil() as i64 + 1;
        let reach = self.radius * self.spacing * (1.0 + self.polydispersity);
        let mut g = GeometryFrame {
            clip_offsets: vec![0],
            ..Default::default()
        };
        let push = |g: &mut GeometryFrame, c: Vec3, r: f64| {
            g.id.push(g.len() as u64);
            g.center.push(c);
            g.radius.push(r);
            g.clip_offsets.push(0);
        };
        for j in 0..=ny {
            for i in 0..n {
                for k in 0..n {
                    for b in &basis {
                        let mut c = Vec3::new(
                            cell.min[0] + (i as f64 + b[0]) * a,
                            (j as f64 + b[1]) * a,
                            cell.min[1] + (k as f64 + b[2]) * a,
                        );
                        for x in c.iter_mut() {
                            *x += rng.normal() * self.jitter * self.spacing;
                        }
                        let r = self.radius
                            * self.spacing
                            * (1.0 + rng.uniform(-1.0, 1.0) * self.polydispersity);
                        if !(0.0..=self.thickness).contains(&c.y) {
                            continue;
                        }
                        let c = cell.wrap(c, &Vec3::x());
                        push(&mut g, c, r);
                        // Images across the sides and corners it reaches.
                        for (dx, dz) in [
                            (-1, 0),
                            (1, 0),
                            (0, -1),
                            (0, 1),
                            (-1, -1),
                            (-1, 1),
                            (1, -1),
                            (1, 1),
                        ] {
                            let img = c + Vec3::new(dx as f64 * period, 0.0, dz as f64 * period);
                            let near = |v: f64, lo: f64, hi: f64| v > lo - reach && v < hi + reach;
                            if near(img.x, cell.min[0], cell.max[0])
                                && near(img.z, cell.min[1], cell.max[1])
                            {
                                push(&mut g, img, r);
                            }
                        }
                    }
                }
            }
        }
        g
    }
}

/// Red above the horizon, green below: a latitude-longitude map one texel wide whose
/// rows switch colour at the horizon (over a tenth of a degree).
fn red_sky_green_ground() -> Environment {
    const ROWS: usize = 2048;
    let texels = (0..ROWS)
        .map(|row| {
            if row < ROWS / 2 {
                [1.0, 0.0, 0.0]
            } else {
                [0.0, 1.0, 0.0]
            }
        })
        .collect();
    let map = LatLongMap::new(1, ROWS, texels).expect("a well-formed map");
    Environment::with_map(map, 1.0, 0.0)
}

/// What [`measure`] found for one slab.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SlabLight {
    /// Share of the beam's light that left upwards (reflectance).
    pub reflectance: f64,
    /// Share that left downwards (transmittance).
    pub transmittance: f64,
    /// One standard error of each (the paths' spread).
    pub reflectance_error: f64,
    pub transmittance_error: f64,
    /// The blue channel's mean and its error (see [`measure_under`]).
    pub blue: f64,
    pub blue_error: f64,
    pub paths: u64,
    /// Mean scatterings per path.
    pub scatterings_per_path: f64,
    /// Mean Plateau borders per path (each scatters it).
    pub borders_per_path: f64,
    /// Mean films (single and separating) met per path, most of them passed straight.
    pub films_per_path: f64,
    /// Paths stopped by `max_depth` (their light is in neither `R` nor `T`).
    pub paths_cut: u64,
}

/// Traces `paths` paths of a beam falling straight down (`-y`) onto the top of `slab`,
/// spread uniformly over the periodic cell, with `shader`'s physical model; deterministic
/// in `seed`. `lights` and the environment are as [`measure_under`] says; here none and
/// the red-sky, green-ground environment.
pub fn measure(slab: &SlabFoam, shader: &Shader, paths: u64, seed: u64) -> SlabLight {
    measure_under(slab, shader, vec![], red_sky_green_ground(), paths, seed)
}

/// [`measure`] under given lights and environment: the mean radiance the beam's paths
/// bring back, per channel, is in `reflectance` (red), `transmittance` (green) and the
/// blue channel's mean in `blue`.
pub fn measure_under(
    slab: &SlabFoam,
    shader: &Shader,
    lights: Vec<Light>,
    environment: Environment,
    paths: u64,
    seed: u64,
) -> SlabLight {
    let geom = slab.geometry();
    let top = geom
        .center
        .iter()
        .zip(&geom.radius)
        .map(|(c, r)| c.y + r)
        .fold(0.0, f64::max);
    let view = beam_view(lights, top + 1.0);
    let cell = slab.cell();
    let scene = RenderScene::new(&geom, &view, shader, environment);
    // The environment reads where paths leave: next-event estimation must not sample it.
    let tracer = PathTracer::new(&scene, shader)
        .with_periodic_sides(cell)
        .without_environment_sampling();
    let mut scratch = Scratch::default();
    let mut rng = Rng::seed_from_u64(seed);
    let (mut r, mut t, mut r2, mut t2) = (0.0, 0.0, 0.0, 0.0);
    let (mut b, mut b2) = (0.0, 0.0);
    for i in 0..paths {
        let x = rng.uniform(cell.min[0], cell.max[0]);
        let z = rng.uniform(cell.min[1], cell.max[1]);
        let ray = Ray::new(Vec3::new(x, top + 1.0, z), -Vec3::y());
        let out = tracer.trace(&ray, seed ^ (i << 16), &mut scratch);
        r += out.rgb[0];
        t += out.rgb[1];
        b += out.rgb[2];
        r2 += out.rgb[0] * out.rgb[0];
        t2 += out.rgb[1] * out.rgb[1];
        b2 += out.rgb[2] * out.rgb[2];
    }
    let n = paths as f64;
    let err = |s: f64, s2: f64| ((s2 / n - (s / n).powi(2)).max(0.0) / n).sqrt();
    SlabLight {
        reflectance: r / n,
        transmittance: t / n,
        reflectance_error: err(r, r2),
        transmittance_error: err(t, t2),
        blue: b / n,
        blue_error: err(b, b2),
        paths,
        scatterings_per_path: scratch.stats.scatterings as f64 / n,
        borders_per_path: scratch.stats.plateau_borders as f64 / n,
        films_per_path: (scratch.stats.films + scratch.stats.separating_films) as f64 / n,
        paths_cut: scratch.stats.paths_cut,
    }
}

/// Plateau borders per unit length along straight lines inside `slab`'s foam: the
/// decision's borders met by `rays` straight rays of length `length`, from points spread
/// over the middle of the slab in uniformly random directions (deterministic in `seed`).
/// The slab must be thick and wide enough that the rays stay inside (at least
/// `length + 1` from its faces and sides): with the border's albedo, this rate gives how
/// much a path absorbs per unit length it travels in the foam (docs/model.md §12).
pub fn border_rate(slab: &SlabFoam, shader: &Shader, rays: u64, length: f64, seed: u64) -> f64 {
    let geom = slab.geometry();
    let view = beam_view(vec![], slab.thickness);
    let scene = RenderScene::new(&geom, &view, shader, Environment::uniform([0.0; 3]));
    let mut scratch = Scratch::default();
    let mut rng = Rng::seed_from_u64(seed);
    let half = slab.period() / 2.0 - length - 1.0;
    let (low, high) = (length + 1.0, slab.thickness - length - 1.0);
    assert!(
        half > 0.0 && high > low,
        "the slab is too small for rays of length {length}"
    );
    let mut borders = 0u64;
    for _ in 0..rays {
        let origin = Vec3::new(
            rng.uniform(-half, half),
            rng.uniform(low, high),
            rng.uniform(-half, half),
        );
        let ray = Ray::new(origin, uniform_sphere(&mut rng));
        scene.walk_ray(&ray, length, f64::INFINITY, &mut scratch, |_, shade, _| {
            borders += u64::from(matches!(shade, Shade::PlateauBorder(_)));
            true
        });
    }
    borders as f64 / (rays as f64 * length)
}

/// The view of the measurements: one pixel, a camera `height` above the slab's base looking
/// down, and `lights` (the beam's rays are made apart from the camera).
fn beam_view(lights: Vec<Light>, height: f64) -> View {
    View {
        camera: Camera {
            position: Vec3::new(0.0, height, 0.0),
            look_at: Vec3::zeros(),
            up: Vec3::z(),
            fov_y_deg: 10.0,
        },
        width: 1,
        height: 1,
        samples: 1,
        adaptive: foam_scene::Adaptive::default(),
        denoise: None,
        lights,
        environment: [0.0; 3],
        environment_map: None,
        display: Default::default(),
        camera_keys: vec![],
        lod: foam_scene::Lod::default(),
    }
}

/// The straight line `1/T = slope L + intercept` through slabs `(L, T, error of T)`, by
/// least squares weighted by the errors of `1/T`, and what diffusion theory reads off it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TransportFit {
    pub slope: f64,
    pub intercept: f64,
    /// Coefficient of determination of the weighted fit.
    pub r_squared: f64,
    /// `l*` from the slope with `z_e = 2/3 l*` (no index step at the surface):
    /// `slope = 1 / (5/3 l*)`.
    pub l_star: f64,
    /// The extrapolation length the intercept implies, `intercept / (2 slope)`, which also
    /// absorbs the uncertainty of where a foam slab's surface lies.
    pub z_e: f64,
}

pub fn fit_transport(slabs: &[(f64, f64, f64)]) -> TransportFit {
    // Weights 1/σ² of y = 1/T, σ_y = σ_T / T².
    let pts: Vec<(f64, f64, f64)> = slabs
        .iter()
        .map(|&(l, t, e)| {
            let sy = (e / (t * t)).max(1e-12);
            (l, 1.0 / t, 1.0 / (sy * sy))
        })
        .collect();
    let sw: f64 = pts.iter().map(|p| p.2).sum();
    let mx = pts.iter().map(|p| p.2 * p.0).sum::<f64>() / sw;
    let my = pts.iter().map(|p| p.2 * p.1).sum::<f64>() / sw;
    let sxx: f64 = pts.iter().map(|p| p.2 * (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| p.2 * (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| p.2 * (p.1 - my).powi(2)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    TransportFit {
        slope,
        intercept,
        r_squared: if syy > 0.0 {
            sxy * sxy / (sxx * syy)
        } else {
            1.0
        },
        l_star: 3.0 / (5.0 * slope),
        z_e: intercept / (2.0 * slope),
    }
}
