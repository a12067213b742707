//! Times the power cells of one dense foam in a box, once: ours (every core), the whole
//! cell network as foam-geom builds it (the cells and their counts, [`cell_network`]) and
//! voro++ alone (one thread):
//! `cargo run --release --example cells_vs_voro -- N` (default 10⁶ bubbles; our cells
//! take about a kilobyte each).

use foam_geometry::cell_network;
use foam_geometry::cells::power_cells;
use std::time::Instant;

mod cells_common;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("N: a number of bubbles"))
        .unwrap_or(1_000_000);
    let (spheres, g) = cells_common::dense_foam(n, 7);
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
    let (vc, vv, vn) = cells_common::voro_cells(&spheres, 1.0);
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
