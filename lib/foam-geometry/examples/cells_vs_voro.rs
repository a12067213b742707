//! Times the power cells of one dense foam in a box, once: ours (every core), the whole
//! cell network as foam-geom builds it (the cells and their counts, [`cell_network`]) and
//! voro++ alone (one thread):
//! `cargo run --release --example cells_vs_voro -- N` (default 10⁶ bubbles; our cells
//! take about a kilobyte each), or `-- --geom FILE` for the rows of a geometry file (voro++
//! in their bounding box, grown by two of the largest radii, without the file's objects).

use foam_geometry::cell_network;
use foam_geometry::cells::power_cells;
use std::time::Instant;

#[allow(dead_code)] // the shared foams this program does not use
mod cells_common;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (spheres, g, lo, hi) = match args.first().map(String::as_str) {
        Some("--geom") => {
            let path = args.get(1).expect("--geom FILE");
            let (g, _) = foam_formats::geometry::read_geometry(std::path::Path::new(path))
                .unwrap_or_else(|e| panic!("{e}"));
            let spheres: Vec<_> = g
                .center
                .iter()
                .copied()
                .zip(g.radius.iter().copied())
                .collect();
            let pad = 2.0 * g.radius.iter().fold(0.0f64, |m, &r| m.max(r));
            let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
            for (c, _) in &spheres {
                for k in 0..3 {
                    lo[k] = lo[k].min(c[k] - pad);
                    hi[k] = hi[k].max(c[k] + pad);
                }
            }
            (spheres, g, lo, hi)
        }
        n => {
            let n = n.map_or(1_000_000, |a| a.parse().expect("N: a number of bubbles"));
            let (spheres, g) = cells_common::dense_foam(n, 7);
            (spheres, g, [0.0; 3], [1.0; 3])
        }
    };
    let n = spheres.len();
    let t = Instant::now();
    let cells = power_cells(&g).expect("cells");
    let ours = t.elapsed().as_secs_f64();
    let volume: f64 = cells.cells.iter().map(|c| c.volume).sum();
    let faces: usize = cells.cells.iter().map(|c| c.faces()).sum();
    let (kept, empty) = (cells.cells.len() - cells.empty, cells.empty);
    drop(cells);
    let t = Instant::now();
    let (cells, stats) = cell_network(&g).expect("cells");
    let network = t.elapsed().as_secs_f64();
    drop(cells);
    let t = Instant::now();
    let (vc, vv, vn) = cells_common::voro_cells_in(&spheres, lo, hi);
    let voro = t.elapsed().as_secs_f64();
    println!(
        "n {n}, threads {}: ours {ours:.3} s ({kept} cells, {empty} empty, volume {volume:.12}, {faces} faces); \
         the network {network:.3} s ({} films, {} borders, {} nodes); \
         voro++ {voro:.3} s ({vc} cells, volume {vv:.12}, {vn} faces); ratio {:.2}, the network's {:.2}",
        rayon::current_num_threads(),
        stats.films,
        stats.borders,
        stats.nodes,
        ours / voro,
        network / voro
    );
}
