//! The ray tracer and the foam shader of Kück, Vogelgsang & Greiner 2002, §5 (docs/model.md §9).
//!
//! [`render`] draws one [`GeometryFrame`] (bubbles: spheres clipped by half-spaces; scene
//! objects) through a [`View`] with a [`Shader`] into an in-memory [`RenderOutput`]: linear
//! RGB plus the AOVs alpha, depth, normal and shaded-event count. No file I/O here; the
//! `foam-render` binary encodes images.
//!
//! The parts, pbrt-v4's separation:
//! - [`scatter`]: pure scattering math (reflection, Fresnel, film reflectances).
//! - [`plateau`]: Plateau-border geometry (principal direction) and its cone lobe.
//! - [`state`] and [`decide`]: the ray state (the spheres a ray is inside, in entry order)
//!   and the film / Plateau-border decision, a pure function of that state and the event.
//! - [`bvh`]: the hierarchy that yields every sphere event along a ray.
//! - [`objects`]: the opaque, Lambertian scene objects.
//! - [`integrator`]: walks a ray and turns decisions into colour, per shading model.
//! - [`camera`]: the pinhole camera and the per-pixel sample positions.
//!
//! Image formation: every pixel is computed on its own from `samples` stratified, hashed
//! sample positions (one sample: the pixel centre) and reconstructed with a **box filter**
//! (the plain mean of its samples, all inside the pixel). The `classify` model always uses
//! one ray through the pixel centre. Pixels are rendered in 16×16 tiles in parallel
//! (rayon); nothing is accumulated across pixels, so the output is bit-identical for any
//! thread count.

pub mod bvh;
pub mod camera;
pub mod decide;
pub mod environment;
pub mod event;
pub mod integrator;
pub mod materials;
pub mod medium;
pub mod objects;
pub mod plateau;
pub mod prism;
pub mod scatter;
pub mod slab;
pub mod spectral;
pub mod state;
pub mod synthetic;

use camera::{sample_offset, PinholeCamera};
use environment::Environment;
use foam_core::GeometryFrame;
use foam_scene::{Shader, ShaderModel, View};
use integrator::{Scene, Scratch};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

pub use integrator::{HIGHLIGHT_EXPONENT, WEIGHT_CUTOFF};

/// Tile edge in pixels: the unit of parallel work and of progress.
pub const TILE: u32 = 16;

/// Counters over a whole image (sums of per-tile counts: exact and order-independent).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Camera rays traced (pixels × samples).
    pub primary_rays: u64,
    /// Rays walked through the foam: camera rays, the physical model's further path
    /// segments and its shadow rays.
    pub rays_walked: u64,
    /// Sphere-surface events collected along the walked rays (entries and exits).
    pub sphere_events: u64,
    /// Events that were shaded (films, separating films, borders).
    pub shaded_events: u64,
    pub films: u64,
    pub separating_films: u64,
    pub plateau_borders: u64,
    /// Camera rays that ended on an opaque object (before any cut-off).
    pub object_hits: u64,
    /// Shadow rays towards lights from opaque objects.
    pub shadow_rays: u64,
    /// Rays stopped because their weight fell below [`WEIGHT_CUTOFF`].
    pub early_exits: u64,
    /// Physical model: scatterings (film reflections, border scatterings, diffuse
    /// bounces) over all paths.
    pub scatterings: u64,
    /// Physical model: paths stopped by `[physical] max_depth` (their light is lost).
    pub paths_cut: u64,
    /// Physical model: scatterings in the far field's medium (counted in `scatterings`
    /// too).
    pub medium_scatterings: u64,
    pub bvh_nodes_visited: u64,
    pub spheres_tested: u64,
}

impl RenderStats {
    pub fn add(&mut self, o: &RenderStats) {
        self.primary_rays += o.primary_rays;
        self.rays_walked += o.rays_walked;
        self.scatterings += o.scatterings;
        self.paths_cut += o.paths_cut;
        self.medium_scatterings += o.medium_scatterings;
        self.sphere_events += o.sphere_events;
        self.shaded_events += o.shaded_events;
        self.films += o.films;
        self.separating_films += o.separating_films;
        self.plateau_borders += o.plateau_borders;
        self.object_hits += o.object_hits;
        self.shadow_rays += o.shadow_rays;
        self.early_exits += o.early_exits;
        self.bvh_nodes_visited += o.bvh_nodes_visited;
        self.spheres_tested += o.spheres_tested;
    }
}

/// A rendered image and its AOVs, row-major from the top-left pixel
/// (`index = y * width + x`).
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOutput {
    pub width: u32,
    pub height: u32,
    /// Linear RGB, the box-filtered mean of the samples.
    pub rgb: Vec<[f32; 3]>,
    /// Share of the pixel's samples that met a sphere or an object.
    pub alpha: Vec<f32>,
    /// Smallest distance over the pixel's samples from the camera to the first sphere
    /// event or object; `f32::INFINITY` when no sample met anything.
    pub depth: Vec<f32>,
    /// The normal (see [`integrator::SampleResult::normal`]) of the sample that gave
    /// `depth` (the first such sample on ties); zero where nothing was met.
    pub normal: Vec<[f32; 3]>,
    /// Mean count of shaded events per sample.
    pub events: Vec<f32>,
    pub stats: RenderStats,
}

struct TilePixels {
    x0: u32,
    y0: u32,
    w: u32,
    rgb: Vec<[f32; 3]>,
    alpha: Vec<f32>,
    depth: Vec<f32>,
    normal: Vec<[f32; 3]>,
    events: Vec<f32>,
    stats: RenderStats,
}

/// Renders `geom` as seen by `view` with `shader`.
///
/// `progress(done, total)` is called once each time a tile finishes (from the rendering
/// threads, in completion order), with the count of finished tiles and the total: enough
/// for a progress bar.
///
/// # Panics
/// On a malformed frame (see [`bvh::Bvh::build`]).
pub fn render(
    geom: &GeometryFrame,
    view: &View,
    shader: &Shader,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> RenderOutput {
    render_in(
        geom,
        view,
        shader,
        Environment::uniform(view.environment),
        progress,
    )
}

/// [`render`] under a given environment (an HDR map the caller has loaded, say).
pub fn render_in(
    geom: &GeometryFrame,
    view: &View,
    shader: &Shader,
    environment: Environment,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> RenderOutput {
    let scene = Scene::new(geom, view, shader, environment);
    let camera = PinholeCamera::new(view);
    let (w, h) = (view.width, view.height);
    let samples = if shader.model == ShaderModel::Classify {
        1
    } else {
        view.samples.max(1)
    };
    let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let total = (tx * ty) as usize;
    let done = AtomicUsize::new(0);
    let tiles: Vec<TilePixels> = (0..total)
        .into_par_iter()
        .map_init(Scratch::default, |scratch, k| {
            let t = render_tile(
                &scene,
                &camera,
                w,
                h,
                samples,
                k as u32 % tx,
                k as u32 / tx,
                scratch,
            );
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            t
        })
        .collect();
    let n = (w as usize) * (h as usize);
    let mut out = RenderOutput {
        width: w,
        height: h,
        rgb: vec![[0.0; 3]; n],
        alpha: vec![0.0; n],
        depth: vec![f32::INFINITY; n],
        normal: vec![[0.0; 3]; n],
        events: vec![0.0; n],
        stats: RenderStats::default(),
    };
    for t in &tiles {
        out.stats.add(&t.stats);
        for (j, row) in t.rgb.chunks(t.w as usize).enumerate() {
            let dst = (t.y0 as usize + j) * w as usize + t.x0 as usize;
            let src = j * t.w as usize;
            let len = row.len();
            out.rgb[dst..dst + len].copy_from_slice(row);
            out.alpha[dst..dst + len].copy_from_slice(&t.alpha[src..src + len]);
            out.depth[dst..dst + len].copy_from_slice(&t.depth[src..src + len]);
            out.normal[dst..dst + len].copy_from_slice(&t.normal[src..src + len]);
            out.events[dst..dst + len].copy_from_slice(&t.events[src..src + len]);
        }
    }
    out
}

/// The seed of sample `k` of `pixel`'s random numbers (the physical model's): one stream
/// per sample, so a pixel's value does not depend on which thread renders it.
fn sample_stream(pixel: u64, k: u32) -> u64 {
    (pixel << 16) | k as u64
}

#[allow(clippy::too_many_arguments)]
fn render_tile(
    scene: &Scene,
    camera: &PinholeCamera,
    w: u32,
    h: u32,
    samples: u32,
    tx: u32,
    ty: u32,
    scratch: &mut Scratch,
) -> TilePixels {
    scratch.stats = RenderStats::default();
    let (x0, y0) = (tx * TILE, ty * TILE);
    let (tw, th) = (TILE.min(w - x0), TILE.min(h - y0));
    let n = (tw * th) as usize;
    let mut t = TilePixels {
        x0,
        y0,
        w: tw,
        rgb: Vec::with_capacity(n),
        alpha: Vec::with_capacity(n),
        depth: Vec::with_capacity(n),
        normal: Vec::with_capacity(n),
        events: Vec::with_capacity(n),
        stats: RenderStats::default(),
    };
    let inv = 1.0 / samples as f64;
    for y in y0..y0 + th {
        for x in x0..x0 + tw {
            let pixel = y as u64 * w as u64 + x as u64;
            let mut rgb = [0.0f64; 3];
            let (mut hits, mut shaded) = (0u32, 0u64);
            let (mut depth, mut normal) = (f64::INFINITY, foam_core::Vec3::zeros());
            for k in 0..samples {
                let (dx, dy) = sample_offset(pixel, k, samples);
                let ray = camera.ray(x as f64 + dx, y as f64 + dy);
                let r = scene.trace(&ray, sample_stream(pixel, k), scratch);
                for (acc, v) in rgb.iter_mut().zip(r.rgb) {
                    *acc += v;
                }
                hits += u32::from(r.hit);
                shaded += r.shaded as u64;
                if r.depth < depth {
                    depth = r.depth;
                    normal = r.normal;
                }
            }
            t.rgb.push(rgb.map(|v| (v * inv) as f32));
            t.alpha.push((hits as f64 * inv) as f32);
            t.depth.push(depth as f32);
            t.normal
                .push([normal.x as f32, normal.y as f32, normal.z as f32]);
            t.events.push((shaded as f64 * inv) as f32);
        }
    }
    t.stats = scratch.stats;
    t
}
