//! Power cells of a dense polydisperse foam in a box: ours (every core) against voro++
//! alone (`voro_rs`, one thread), each returning every cell's volume and neighbours.
//!
//! `cargo bench -p foam-geometry --bench cells`; the example `cells_vs_voro` times larger
//! foams once.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use foam_geometry::cells::power_cells;
use std::hint::black_box;

#[allow(dead_code)] // the shared foams this program does not use
#[path = "../examples/cells_common/mod.rs"]
mod common;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("cells");
    group.sample_size(10);
    for n in [3_000, 30_000] {
        let (spheres, g) = common::dense_foam(n, 7);
        group.bench_with_input(BenchmarkId::new("ours", n), &g, |b, g| {
            b.iter(|| black_box(power_cells(g).unwrap().cells.len()))
        });
        group.bench_with_input(BenchmarkId::new("voro++", n), &spheres, |b, s| {
            b.iter(|| black_box(common::voro_cells_in(s, [0.0; 3], [1.0; 3])))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
