//! Times the liquid of one dense foam's cells, once, for BENCHMARKS.md:
//! `cargo run --release -p foam-geometry --example liquid_cost -- N` (default 30 000
//! bubbles): the cells, the interior cells' planes and inradii ([`Liquid::new`]), one
//! liquid fraction and the radius of ε = 0.05 (a bisection over fractions).
//!
//! The foam is the cell benchmarks' (random overlapping spheres in a walled box), each
//! ball grown to `sqrt(R² + t)`, which leaves every power plane where it was, so that the
//! cells away from the walls lie within their balls and are interior.

use foam_geometry::cells::power_cells;
use foam_geometry::liquid::Liquid;
use std::time::Instant;

#[allow(dead_code)] // the shared foams and voro++'s side this program does not use
mod cells_common;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("N: a number of bubbles"))
        .unwrap_or(30_000);
    let (_, mut g) = cells_common::dense_foam(n, 7);
    let t = (3.0 / (n as f64).cbrt()).powi(2);
    for r in &mut g.radius {
        *r = (*r * *r + t).sqrt();
    }
    let clock = Instant::now();
    let cells = power_cells(&g).expect("cells");
    let t_cells = clock.elapsed().as_secs_f64();
    let clock = Instant::now();
    let liquid = Liquid::new(&g, &cells).expect("liquid");
    let t_new = clock.elapsed().as_secs_f64();
    let r = 0.5 * liquid.max_radius / 10.0;
    let clock = Instant::now();
    let eps = liquid.fraction(r);
    let t_fraction = clock.elapsed().as_secs_f64();
    let clock = Instant::now();
    let r05 = liquid.radius(0.05).expect("radius");
    let t_radius = clock.elapsed().as_secs_f64();
    println!(
        "n {n}, threads {}: {} interior cells; cells {t_cells:.3} s, planes and inradii {t_new:.3} s, \
         one fraction {t_fraction:.3} s (ε {eps:.5}), radius of ε 0.05 {t_radius:.3} s (r {r05:.5e}, \
         largest fraction {:.4})",
        rayon::current_num_threads(),
        liquid.cells.len(),
        liquid.max_fraction
    )
}
