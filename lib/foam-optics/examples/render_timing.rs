//! Times one fully shaded render of the synthetic jammed foam and prints wall and CPU
//! figures: `cargo run --release -p foam-optics --example render_timing -- [bubbles]
//! [width] [height] [samples]` (defaults: the target, 3000 bubbles at 800×630, 1 sample).
//! Thread count from `RAYON_NUM_THREADS`.

use foam_optics::render;
use foam_optics::synthetic::{foam_view, jammed_foam};
use foam_scene::Shader;
use std::time::Instant;

fn main() {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("numbers: bubbles width height samples"))
        .collect();
    let arg = |i: usize, d: u64| args.get(i).copied().unwrap_or(d);
    let (bubbles, w, h, spp) = (
        arg(0, 3000) as usize,
        arg(1, 800) as u32,
        arg(2, 630) as u32,
        arg(3, 1) as u32,
    );
    let geom = jammed_foam(bubbles, 7);
    let view = foam_view(w, h, spp);
    let shader =
        Shader::parse("format = \"foam.shader/1\"\n", "timing-shader.toml").expect("valid shader");
    render(&geom, &view, &shader, &|_, _| {});
    let runs = 3;
    let mut best = f64::INFINITY;
    let mut stats = None;
    for _ in 0..runs {
        let t = Instant::now();
        let out = render(&geom, &view, &shader, &|_, _| {});
        best = best.min(t.elapsed().as_secs_f64());
        stats = Some(out.stats);
    }
    let s = stats.expect("ran");
    println!(
        "{bubbles} bubbles {w}x{h} {spp} spp, {} threads: best of {runs} {:.3} s, {:.0} rays/s; per ray {:.1} events, {:.1} shaded, {:.0} BVH nodes",
        rayon::current_num_threads(),
        best,
        s.primary_rays as f64 / best,
        s.sphere_events as f64 / s.primary_rays as f64,
        s.shaded_events as f64 / s.primary_rays as f64,
        s.bvh_nodes_visited as f64 / s.primary_rays as f64
    );
}
