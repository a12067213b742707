//! Prints the render benchmark table of BENCHMARKS.md:
//! `cargo run --release -p foam-optics --example render_table`.
//!
//! The synthetic jammed foam (`foam_optics::synthetic`) of 700, 3 000 and 30 000 bubbles,
//! 800×630, at 1 and 4 samples per pixel, fully shaded with the default kueck2002 shader;
//! best of two runs after a warm-up. Reports camera rays and sphere events per second.

use foam_optics::render;
use foam_optics::synthetic::{foam_view, jammed_foam};
use foam_scene::Shader;
use std::time::Instant;

fn main() {
    let shader =
        Shader::parse("format = \"foam.shader/1\"\n", "bench-shader.toml").expect("valid shader");
    println!(
        "foam-optics render benchmark, {} threads, 800x630",
        rayon::current_num_threads()
    );
    println!(
        "| bubbles | samples/px | s/frame | camera rays/s | sphere events/ray | sphere events/s |"
    );
    println!("|---:|---:|---:|---:|---:|---:|");
    for bubbles in [700usize, 3_000, 30_000] {
        let geom = jammed_foam(bubbles, 7);
        for spp in [1u32, 4] {
            let view = foam_view(800, 630, spp);
            render(&geom, &view, &shader, &|_, _| {});
            let mut best = f64::INFINITY;
            let mut stats = None;
            for _ in 0..2 {
                let t = Instant::now();
                let out = render(&geom, &view, &shader, &|_, _| {});
                best = best.min(t.elapsed().as_secs_f64());
                stats = Some(out.stats);
            }
            let s = stats.expect("ran");
            println!(
                "| {bubbles} | {spp} | {best:.3} | {:.2e} | {:.1} | {:.2e} |",
                s.primary_rays as f64 / best,
                s.sphere_events as f64 / s.primary_rays as f64,
                s.sphere_events as f64 / best
            );
        }
    }
}
