//! Renders a frame: the scene built once, the model chosen once, pixels in parallel tiles.
//!
//! Image formation: every pixel is computed on its own from `samples` stratified, hashed
//! sample positions (one sample: the pixel centre) and reconstructed with a **box filter**
//! (the plain mean of its samples, all inside the pixel). The `classify` model always uses
//! one ray through the pixel centre. With adaptive sampling ([`Sampling::Adaptive`], the
//! physical model's `image.noise_threshold`) a pixel takes its samples in batches, each
//! stratified on its own, and stops once the relative error of its mean is below the
//! threshold. Pixels are rendered in 16×16 tiles in parallel (rayon); nothing is
//! accumulated across pixels, and a pixel's stopping decision reads only its own samples,
//! so the output is bit-identical for any thread count.

use crate::camera::{batch_offset, sample_offset, PinholeCamera};
use crate::color::Rgb;
use crate::environment::Environment;
use crate::integrator::debug::{Classify, Normals};
use crate::integrator::paper::PaperShader;
use crate::integrator::physical::PathTracer;
use crate::integrator::Integrator;
use crate::scene::{RenderScene, SampleResult, Scratch};
use crate::stats::RenderStats;
use foam_core::GeometryFrame;
use foam_core::Vec3;
use foam_scene::{Shader, ShaderModel, View};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Tile edge in pixels: the unit of parallel work and of progress.
pub const TILE: u32 = 16;

/// Samples an adaptive pixel takes between two looks at its error after the first
/// `min_samples`: one 4 × 4 grid of strata.
pub const ADAPTIVE_STEP: u32 = 16;

/// The brightness (mean of the channels, linear) below which adaptive sampling holds a
/// pixel's absolute error rather than its relative one: the threshold times this. Below
/// it an sRGB display steps more per unit of linear value, so a relative error would buy
/// samples nobody sees; at about 0.03 a dark pixel's displayed error stays at most a bright
/// pixel's.
pub const DARK_FLOOR: f64 = 0.03;

/// How many samples each pixel takes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Sampling {
    /// This many (at least 1) at the stratified positions of [`sample_offset`].
    Uniform(u32),
    /// Batches until the pixel's relative error (its channels' mean standard error over
    /// its brightness, held at [`DARK_FLOOR`] from below) is below `threshold`: first `min` samples, then [`ADAPTIVE_STEP`] at a time, at most `max`
    /// in all. Each batch is stratified over the pixel on its own ([`batch_offset`]), so a
    /// pixel stopped after any batch is still evenly covered.
    Adaptive { threshold: f64, min: u32, max: u32 },
}

impl Sampling {
    /// The view's sampling: adaptive when `image.noise_threshold` is set, `min_samples`
    /// held to at most `samples` (which `foam-render --samples` may have lowered).
    pub fn of(view: &View) -> Sampling {
        let max = view.samples.max(1);
        let a = &view.adaptive;
        if a.is_on() {
            Sampling::Adaptive {
                threshold: a.noise_threshold,
                min: a.min_samples.clamp(1, max),
                max,
            }
        } else {
            Sampling::Uniform(max)
        }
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
    /// The normal (see [`crate::scene::SampleResult::normal`]) of the sample that gave
    /// `depth` (the first such sample on ties); zero where nothing was met.
    pub normal: Vec<[f32; 3]>,
    /// Mean count of shaded events per sample.
    pub events: Vec<f32>,
    /// The samples the pixel took (all the same without adaptive sampling).
    pub samples: Vec<u32>,
    /// The estimated variance of each channel of `rgb` (the sample variance over the
    /// sample count); 0 for a single sample.
    pub variance: Vec<[f32; 3]>,
    /// The mean of the samples' [`crate::scene::SampleResult::albedo`]: the denoiser's
    /// albedo (zero but for the physical model).
    pub albedo: Vec<[f32; 3]>,
    /// The mean of the samples' [`crate::scene::SampleResult::albedo_normal`].
    pub albedo_normal: Vec<[f32; 3]>,
    pub stats: RenderStats,
}

/// One pixel's values, as [`RenderOutput`] holds them.
struct Pixel {
    rgb: [f32; 3],
    alpha: f32,
    depth: f32,
    normal: [f32; 3],
    events: f32,
    samples: u32,
    variance: [f32; 3],
    albedo: [f32; 3],
    albedo_normal: [f32; 3],
}

impl RenderOutput {
    fn new(width: u32, height: u32) -> Self {
        let n = (width as usize) * (height as usize);
        RenderOutput {
            width,
            height,
            rgb: vec![[0.0; 3]; n],
            alpha: vec![0.0; n],
            depth: vec![f32::INFINITY; n],
            normal: vec![[0.0; 3]; n],
            events: vec![0.0; n],
            samples: vec![0; n],
            variance: vec![[0.0; 3]; n],
            albedo: vec![[0.0; 3]; n],
            albedo_normal: vec![[0.0; 3]; n],
            stats: RenderStats::default(),
        }
    }

    fn set(&mut self, i: usize, p: &Pixel) {
        self.rgb[i] = p.rgb;
        self.alpha[i] = p.alpha;
        self.depth[i] = p.depth;
        self.normal[i] = p.normal;
        self.events[i] = p.events;
        self.samples[i] = p.samples;
        self.variance[i] = p.variance;
        self.albedo[i] = p.albedo;
        self.albedo_normal[i] = p.albedo_normal;
    }
}

struct TilePixels {
    x0: u32,
    y0: u32,
    w: u32,
    /// Row-major within the tile.
    pixels: Vec<Pixel>,
    stats: RenderStats,
}

/// Renders `geom` as seen by `view` with `shader`.
///
/// `progress(done, total)` is called once each time a tile finishes (from the rendering
/// threads, in completion order), with the count of finished tiles and the total: enough
/// for a progress bar.
///
/// # Panics
/// On a malformed frame (see [`crate::bvh::Bvh::build`]).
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
///
/// Only the physical model samples adaptively; the others ignore `image.noise_threshold`
/// and take `image.samples` everywhere (their images keep their bytes).
pub fn render_in(
    geom: &GeometryFrame,
    view: &View,
    shader: &Shader,
    environment: Environment,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> RenderOutput {
    let scene = RenderScene::new(geom, view, shader, environment);
    let uniform = Sampling::Uniform(view.samples.max(1));
    match shader.model {
        ShaderModel::Kueck2002 => {
            let paper = PaperShader::new(&scene, &view.lights);
            render_with(&paper, view, uniform, progress)
        }
        ShaderModel::Physical => render_with(
            &PathTracer::new(&scene, shader),
            view,
            Sampling::of(view),
            progress,
        ),
        // One ray through the pixel centre.
        ShaderModel::Classify => render_with(
            &Classify { scene: &scene },
            view,
            Sampling::Uniform(1),
            progress,
        ),
        ShaderModel::Normals => render_with(&Normals { scene: &scene }, view, uniform, progress),
    }
}

/// [`render_in`] with the chosen model (or one the caller built, as the benchmarks do):
/// generic, so each model's loop is compiled on its own.
pub fn render_with<I: Integrator>(
    model: &I,
    view: &View,
    sampling: Sampling,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> RenderOutput {
    let camera = PinholeCamera::new(view);
    let (w, h) = (view.width, view.height);
    let (tx, ty) = (w.div_ceil(TILE), h.div_ceil(TILE));
    let total = (tx * ty) as usize;
    let done = AtomicUsize::new(0);
    let tiles: Vec<TilePixels> = (0..total)
        .into_par_iter()
        .map_init(Scratch::default, |scratch, k| {
            let t = render_tile(
                model,
                &camera,
                w,
                h,
                sampling,
                k as u32 % tx,
                k as u32 / tx,
                scratch,
            );
            progress(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            t
        })
        .collect();
    let mut out = RenderOutput::new(w, h);
    for t in &tiles {
        out.stats.add(&t.stats);
        for (j, row) in t.pixels.chunks(t.w as usize).enumerate() {
            let start = (t.y0 as usize + j) * w as usize + t.x0 as usize;
            for (i, p) in row.iter().enumerate() {
                out.set(start + i, p);
            }
        }
    }
    out
}

/// The seed of sample `k` of `pixel`'s random numbers (the physical model's): one stream
/// per sample, so a pixel's value does not depend on which thread renders it.
fn sample_stream(pixel: u64, k: u32) -> u64 {
    (pixel << 16) | k as u64
}

/// What a pixel's samples add up to so far.
struct PixelSum {
    n: u32,
    rgb: Rgb,
    /// For the variance: Σ and Σ² of each channel's difference from the first sample's,
    /// exact for a pixel of one value and without cancellation for a bright one.
    first: Rgb,
    dev: [f64; 3],
    dev2: [f64; 3],
    hits: u32,
    shaded: u64,
    depth: f64,
    normal: Vec3,
    albedo: Rgb,
    albedo_normal: Vec3,
}

impl PixelSum {
    fn new() -> Self {
        PixelSum {
            n: 0,
            rgb: Rgb::BLACK,
            first: Rgb::BLACK,
            dev: [0.0; 3],
            dev2: [0.0; 3],
            hits: 0,
            shaded: 0,
            depth: f64::INFINITY,
            normal: Vec3::zeros(),
            albedo: Rgb::BLACK,
            albedo_normal: Vec3::zeros(),
        }
    }

    fn add(&mut self, r: &SampleResult) {
        if self.n == 0 {
            self.first = r.rgb;
        }
        self.n += 1;
        self.rgb += r.rgb;
        for c in 0..3 {
            let d = r.rgb[c] - self.first[c];
            self.dev[c] += d;
            self.dev2[c] += d * d;
        }
        self.hits += u32::from(r.hit);
        self.shaded += r.shaded as u64;
        self.albedo += r.albedo;
        self.albedo_normal += r.albedo_normal;
        if r.depth < self.depth {
            self.depth = r.depth;
            self.normal = r.normal;
        }
    }

    /// Each channel's variance of the mean: the unbiased sample variance over `n`; 0 for
    /// fewer than two samples.
    fn variance(&self) -> [f64; 3] {
        if self.n < 2 {
            return [0.0; 3];
        }
        let n = self.n as f64;
        std::array::from_fn(|c| {
            let d = self.dev[c];
            ((self.dev2[c] - d * d / n) / (n - 1.0)).max(0.0) / n
        })
    }

    /// The relative error of the pixel's mean: its channels' mean standard error over its
    /// brightness (the channels' mean), or over [`DARK_FLOOR`] for a darker pixel. For a
    /// grey pixel it is the standard error over the value; infinite before two samples.
    fn relative_error(&self) -> f64 {
        if self.n < 2 {
            return f64::INFINITY;
        }
        let error = self.variance().iter().map(|v| v.sqrt()).sum::<f64>() / 3.0;
        error / (self.rgb.mean() / self.n as f64).max(DARK_FLOOR)
    }

    fn pixel(&self) -> Pixel {
        let inv = 1.0 / self.n as f64;
        let (n, an) = (&self.normal, self.albedo_normal * inv);
        Pixel {
            rgb: self.rgb.0.map(|v| (v * inv) as f32),
            alpha: (self.hits as f64 * inv) as f32,
            depth: self.depth as f32,
            normal: [n.x as f32, n.y as f32, n.z as f32],
            events: (self.shaded as f64 * inv) as f32,
            samples: self.n,
            variance: self.variance().map(|v| v as f32),
            albedo: self.albedo.0.map(|v| (v * inv) as f32),
            albedo_normal: [an.x as f32, an.y as f32, an.z as f32],
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn render_tile<I: Integrator>(
    model: &I,
    camera: &PinholeCamera,
    w: u32,
    h: u32,
    sampling: Sampling,
    tx: u32,
    ty: u32,
    scratch: &mut Scratch,
) -> TilePixels {
    scratch.stats = RenderStats::default();
    let (x0, y0) = (tx * TILE, ty * TILE);
    let (tw, th) = (TILE.min(w - x0), TILE.min(h - y0));
    let mut pixels = Vec::with_capacity((tw * th) as usize);
    for y in y0..y0 + th {
        for x in x0..x0 + tw {
            let pixel = y as u64 * w as u64 + x as u64;
            let mut sum = PixelSum::new();
            // Sample `k` of the pixel at offset `(dx, dy)` in it.
            let mut sample = |k: u32, (dx, dy): (f64, f64), sum: &mut PixelSum| {
                let ray = camera.ray(x as f64 + dx, y as f64 + dy);
                scratch.stats.primary_rays += 1;
                sum.add(&model.trace(&ray, sample_stream(pixel, k), scratch));
            };
            match sampling {
                Sampling::Uniform(n) => {
                    for k in 0..n {
                        sample(k, sample_offset(pixel, k, n), &mut sum);
                    }
                }
                Sampling::Adaptive {
                    threshold,
                    min,
                    max,
                } => {
                    let mut batch = min;
                    loop {
                        let (first, size) = (sum.n, batch.min(max - sum.n));
                        for i in 0..size {
                            sample(first + i, batch_offset(pixel, first + i, i, size), &mut sum);
                        }
                        if sum.n == max || sum.relative_error() < threshold {
                            break;
                        }
                        batch = ADAPTIVE_STEP;
                    }
                }
            }
            pixels.push(sum.pixel());
        }
    }
    TilePixels {
        x0,
        y0,
        w: tw,
        pixels,
        stats: scratch.stats,
    }
}
