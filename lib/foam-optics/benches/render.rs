//! Rendering a synthetic jammed foam (700 and 3000 bubbles) fully shaded (`kueck2002`,
//! two lights, 1 sample per pixel). Throughput is in camera rays, so criterion reports
//! rays/s. The first two sizes are at a quarter of the 800×630 resolution of the target
//! (3000 bubbles, 800×630, 1 sample: BENCHMARKS.md, Rendering); the last is the target
//! itself.
//!
//! Run: `cargo bench -p foam-optics --bench render` (set `RAYON_NUM_THREADS` to pin the
//! thread count).

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use foam_optics::{render, RenderStats};
use foam_scene::Shader;
use foam_testkit::synthetic::{foam_view, jammed_foam};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let shader = Shader::parse(
        "format = \"foam.shader/1\"\nmodel = \"kueck2002\"\n",
        "bench-shader.toml",
    )
    .expect("valid shader");
    let mut group = c.benchmark_group("render");
    for (bubbles, w, h) in [(700, 200, 158), (3000, 200, 158), (3000, 800, 630)] {
        let geom = jammed_foam(bubbles, 7);
        let view = foam_view(w, h, 1);
        let rays = (w * h) as u64;
        let stats: RenderStats = render(&geom, &view, &shader, &|_, _| {}).stats;
        eprintln!(
            "{bubbles} bubbles {w}x{h}: {:.1} sphere events/ray, {:.1} shaded/ray, {:.0} BVH nodes/ray, {:.1} spheres tested/ray, {} early exits",
            stats.sphere_events as f64 / rays as f64,
            stats.shaded_events as f64 / rays as f64,
            stats.bvh_nodes_visited as f64 / rays as f64,
            stats.spheres_tested as f64 / rays as f64,
            stats.early_exits
        );
        group.throughput(Throughput::Elements(rays));
        group.sample_size(10);
        group.bench_function(format!("{bubbles}_bubbles_{w}x{h}"), |b| {
            b.iter(|| black_box(render(&geom, &view, &shader, &|_, _| {})))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
