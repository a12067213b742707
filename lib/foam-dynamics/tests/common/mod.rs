//! What the simulation's tests (and the `aging_laws` example) share: a simulation from
//! scene TOML with given bubbles, and a least-squares fit.
#![allow(dead_code)] // each test crate uses a part

use foam_core::Vec3;
use foam_dynamics::{Seeded, Simulation};
use foam_scene::Scene;
use std::collections::BTreeMap;

/// `bubbles` (centre, radius) at rest, as the seeds of file source 0.
pub fn seeds(bubbles: &[(Vec3, f64)]) -> BTreeMap<usize, Vec<Seeded>> {
    let given = bubbles
        .iter()
        .map(|&(pos, radius)| Seeded {
            pos,
            radius,
            vel: Vec3::zeros(),
        })
        .collect();
    BTreeMap::from([(0, given)])
}

/// The scene of [`sim`]: `toml` after the format line, and a file source when there are
/// bubbles (its path is never opened).
pub fn scene_text(toml: &str, with_bubbles: bool) -> String {
    let mut text = format!("format = \"foam.scene/1\"\n{toml}\n");
    if with_bubbles {
        text.push_str("[[source]]\nname = \"given\"\nfile = \"unused.parquet\"\n");
    }
    text
}

/// A simulation of the scene `toml` with `bubbles` as a file source.
pub fn sim(toml: &str, bubbles: &[(Vec3, f64)]) -> Simulation {
    let text = scene_text(toml, !bubbles.is_empty());
    let scene = Scene::parse(&text, "test.toml", None).unwrap_or_else(|e| panic!("{e}"));
    let seeds = if bubbles.is_empty() {
        BTreeMap::new()
    } else {
        seeds(bubbles)
    };
    Simulation::new(&scene, seeds).unwrap()
}

/// The least-squares slope of `y` on `x`.
pub fn slope(points: &[(f64, f64)]) -> f64 {
    let m = points.len() as f64;
    let (mx, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x / m, b + y / m));
    points.iter().map(|(x, y)| (x - mx) * (y - my)).sum::<f64>()
        / points.iter().map(|(x, _)| (x - mx).powi(2)).sum::<f64>()
}
