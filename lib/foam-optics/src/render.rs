//! Renders a frame: the scene built once, the model chosen once, pixels in parallel tiles.
//!
//! Image formation: every pixel is computed on its own from `samples` stratified, hashed
//! sample positions (one sample: the pixel centre) and reconstructed with a **box filter**
//! (the plain mean of its samples, all inside the pixel). The `classify` model always uses
//! one ray through the pixel centre. Pixels are rendered in 16×16 tiles in parallel
//! (rayon); nothing is accumulated across pixels, so the output is bit-identical for any
//! thread count.

use crate::camera::{sample_offset, PinholeCamera};
use crate::color::Rgb;
use crate::environment::Environment;
use crate::integrator::debug::{Classify, Normals};
use crate::integrator::paper::PaperShader;
use crate::integrator::physical::PathTracer;
use crate::integrator::Integrator;
use crate::scene::{RenderScene, Scratch};
use crate::stats::RenderStats;
use foam_core::GeometryFrame;
use foam_scene::{Shader, ShaderModel, View};
use rayon::prelude::*;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Tile edge in pixels: the unit of parallel work and of progress.
pub const TILE: u32 = 16;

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
    /// The mean of the samples' [`crate::scene::SampleResult::albedo`]: the denoiser's
    /// albedo (zero but for the physical model).
    pub albedo: Vec<[f32; 3]>,
    /// The mean of the samples' [`crate::scene::SampleResult::albedo_normal`].
    pub albedo_normal: Vec<[f32; 3]>,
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
    albedo: Vec<[f32; 3]>,
    albedo_normal: Vec<[f32; 3]>,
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
pub fn render_in(
    geom: &GeometryFrame,
    view: &View,
    shader: &Shader,
    environment: Environment,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> RenderOutput {
    let scene = RenderScene::new(geom, view, shader, environment);
    let samples = view.samples.max(1);
    match shader.model {
        ShaderModel::Kueck2002 => {
            let paper = PaperShader::new(&scene, &view.lights);
            render_with(&paper, view, samples, progress)
        }
        ShaderModel::Physical => {
            render_with(&PathTracer::new(&scene, shader), view, samples, progress)
        }
        // One ray through the pixel centre.
        ShaderModel::Classify => render_with(&Classify { scene: &scene }, view, 1, progress),
        ShaderModel::Normals => render_with(&Normals { scene: &scene }, view, samples, progress),
    }
}

/// [`render_in`] with the chosen model (or one the caller built, as the benchmarks do):
/// generic, so each model's loop is compiled on its own. `samples` per pixel, at least 1.
pub fn render_with<I: Integrator>(
    model: &I,
    view: &View,
    samples: u32,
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
        albedo: vec![[0.0; 3]; n],
        albedo_normal: vec![[0.0; 3]; n],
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
            out.albedo[dst..dst + len].copy_from_slice(&t.albedo[src..src + len]);
            out.albedo_normal[dst..dst + len].copy_from_slice(&t.albedo_normal[src..src + len]);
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
fn render_tile<I: Integrator>(
    model: &I,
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
        albedo: Vec::with_capacity(n),
        albedo_normal: Vec::with_capacity(n),
        stats: RenderStats::default(),
    };
    let inv = 1.0 / samples as f64;
    for y in y0..y0 + th {
        for x in x0..x0 + tw {
            let pixel = y as u64 * w as u64 + x as u64;
            let mut rgb = Rgb::BLACK;
            let (mut hits, mut shaded) = (0u32, 0u64);
            let (mut depth, mut normal) = (f64::INFINITY, foam_core::Vec3::zeros());
            let (mut albedo, mut albedo_normal) = (Rgb::BLACK, foam_core::Vec3::zeros());
            for k in 0..samples {
                let (dx, dy) = sample_offset(pixel, k, samples);
                let ray = camera.ray(x as f64 + dx, y as f64 + dy);
                scratch.stats.primary_rays += 1;
                let r = model.trace(&ray, sample_stream(pixel, k), scratch);
                rgb += r.rgb;
                hits += u32::from(r.hit);
                shaded += r.shaded as u64;
                albedo += r.albedo;
                albedo_normal += r.albedo_normal;
                if r.depth < depth {
                    depth = r.depth;
                    normal = r.normal;
                }
            }
            t.rgb.push(rgb.0.map(|v| (v * inv) as f32));
            t.alpha.push((hits as f64 * inv) as f32);
            t.depth.push(depth as f32);
            t.normal
                .push([normal.x as f32, normal.y as f32, normal.z as f32]);
            t.events.push((shaded as f64 * inv) as f32);
            t.albedo.push(albedo.0.map(|v| (v * inv) as f32));
            let an = albedo_normal * inv;
            t.albedo_normal
                .push([an.x as f32, an.y as f32, an.z as f32]);
        }
    }
    t.stats = scratch.stats;
    t
}
