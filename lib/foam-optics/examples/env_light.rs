//! Prints the environment-sampling table of BENCHMARKS.md:
//! `cargo run --release --example env_light [-- SAMPLES]`.
//!
//! The synthetic jammed foam of 700 bubbles (`foam_testkit::synthetic`) on its floor,
//! 400×315, lit only by a synthetic 1024 × 513 HDR sky: a dim gradient, a dimmer ground
//! and a sun of 2 × 2 texels that gives the floor about five times the sky's light. The
//! physical model with next-event estimation sampling the map, and without (paths find
//! the map only where they leave, as before it was sampled), best of two runs each after
//! a warm-up, alternating, at 1 and SAMPLES (default 4) samples per pixel. Each render
//! includes building the map's distribution. The images' means say how noisy each is
//! (the same expectation): the noise itself is measured by `tests/environment_light.rs`
//! on a diffuse floor, since here the sun seen in the films after mirror reflections
//! (which no shadow ray can find) brings rare samples of 10⁴ times a pixel's mean to both.

use foam_optics::environment::{Environment, LatLongMap};
use foam_optics::integrator::physical::PathTracer;
use foam_optics::{render_with, RenderOutput, RenderScene, Sampling};
use foam_scene::{Shader, View};
use foam_testkit::synthetic::{foam_view, jammed_foam};
use std::time::Instant;

fn sky() -> LatLongMap {
    let (w, h) = (1024, 513);
    let texels = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| {
            let up = 1.0 - j as f32 / (h / 2) as f32;
            if (300..302).contains(&i) && (150..152).contains(&j) {
                [60_000.0, 55_000.0, 48_000.0]
            } else if up >= 0.0 {
                let v = 0.3 + 0.7 * up;
                [0.25 * v, 0.35 * v, 0.6 * v]
            } else {
                [0.05, 0.05, 0.05]
            }
        })
        .collect();
    LatLongMap::new(w, h, texels).expect("a valid map")
}

fn main() {
    let samples: u32 = match std::env::args().nth(1).map(|a| a.parse()) {
        None => 4,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("env_light: the argument is the samples per pixel (a whole number > 0)");
            std::process::exit(2);
        }
    };
    let shader = Shader::parse(
        "format = \"foam.shader/1\"\nmodel = \"physical\"\n",
        "bench-physical.toml",
    )
    .expect("valid shader");
    let geom = jammed_foam(700, 7);
    let map = sky();
    println!(
        "foam-optics environment sampling, {} threads, 400x315, 700 bubbles, a {}x{} map",
        rayon::current_num_threads(),
        map.width(),
        map.height()
    );
    println!("| samples/px | map sampled | s/frame | shadow rays/path | mean red | mean blue |");
    println!("|---:|---|---:|---:|---:|---:|");
    for spp in [1, samples] {
        let view = View {
            lights: vec![],
            ..foam_view(400, 315, spp)
        };
        let env = Environment::with_map(map.clone(), 1.0, 0.0);
        let scene = RenderScene::new(&geom, &view, &shader, env);
        let run = |sampled: bool| -> (f64, RenderOutput) {
            let t = Instant::now();
            let tracer = PathTracer::new(&scene, &shader);
            let tracer = if sampled {
                tracer
            } else {
                tracer.without_environment_sampling()
            };
            let out = render_with(&tracer, &view, Sampling::Uniform(spp), &|_, _| {});
            (t.elapsed().as_secs_f64(), out)
        };
        run(true);
        run(false);
        let mut best = [f64::INFINITY; 2];
        let mut outs = [None, None];
        for _ in 0..2 {
            for (k, sampled) in [true, false].into_iter().enumerate() {
                let (t, out) = run(sampled);
                best[k] = best[k].min(t);
                outs[k] = Some(out);
            }
        }
        for (k, sampled) in ["yes", "no"].into_iter().enumerate() {
            let out = outs[k].as_ref().expect("rendered");
            let n = out.rgb.len() as f64;
            let mean = |c: usize| out.rgb.iter().map(|p| p[c] as f64).sum::<f64>() / n;
            println!(
                "| {spp} | {sampled} | {:.3} | {:.2} | {:.4} | {:.4} |",
                best[k],
                out.stats.shadow_rays as f64 / out.stats.primary_rays as f64,
                mean(0),
                mean(2)
            );
        }
    }
}
