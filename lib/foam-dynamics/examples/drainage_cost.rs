//! What a drainage column costs (BENCHMARKS.md records the numbers): forced drainage into
//! a dry column of 40 reduced lengths fed by Q = 1, and free drainage of a wet one onto a
//! pool, each run for 20 reduced times in 400 steps, for each model and column size:
//! wall time, backward Euler steps, tries that did not converge, Newton iterations a step
//! (those of the failed tries included), and time a cell and iteration.
//!
//! `cargo run --release -p foam-dynamics --example drainage_cost -- [CELLS...]`

use foam_dynamics::drainage::{Bottom, Column, Dissipation, Top};
use std::time::Instant;

fn main() {
    let mut sizes: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("column sizes are cell counts"))
        .collect();
    if sizes.is_empty() {
        sizes = vec![1000, 10_000];
    }
    println!("| model | case | cells | steps | failed tries | Newton/step | wall | per cell and iteration |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|");
    for model in [Dissipation::Channel, Dissipation::Node] {
        for (case, start, top, bottom) in [
            ("forced", 0.0, Top::Inflow(1.0), Bottom::Wall),
            ("free", 1.0, Top::Open, Bottom::Pool(1.0)),
        ] {
            for &cells in &sizes {
                let height = 40.0;
                let mut c = Column::new(model, height, vec![start; cells], top, bottom)
                    .expect("a valid column");
                let t = Instant::now();
                let stats = c.advance(20.0, 0.05).expect("the column advances");
                let wall = t.elapsed().as_secs_f64();
                println!(
                    "| {model:?} | {case} | {cells} | {} | {} | {:.2} | {:.3} s | {:.1} ns |",
                    stats.steps,
                    stats.halvings,
                    stats.newton as f64 / stats.steps as f64,
                    wall,
                    wall * 1e9 / (cells as f64 * stats.newton as f64)
                );
            }
        }
    }
}
