//! The cost of the spectrally averaged film reflectance (`foam_optics::spectral`, used with
//! `[foam] interference = true`), for BENCHMARKS.md:
//! `cargo run --release -p foam-optics --example film_cost [-- --rounds N]`.
//!
//! The first call builds the coherence table (timed once); then calls on films of
//! 100–1 100 nm at three spreads of angle, in rounds of 10 000 calls: the best of `N`
//! rounds (default 200) each, since a round of about a millisecond mostly runs
//! undisturbed even on a shared machine.

use foam_optics::spectral::film_reflectance_rgb;
use std::hint::black_box;
use std::time::Instant;

const CALLS: usize = 10_000;

/// Nanoseconds per call with `cos θ = cos_of(i)`, best of `rounds` rounds.
fn per_call(rounds: usize, cos_of: &dyn Fn(usize) -> f64) -> f64 {
    (0..rounds)
        .map(|_| {
            let start = Instant::now();
            for i in 0..CALLS {
                let h = 100.0 + (i % 1009) as f64;
                black_box(film_reflectance_rgb(black_box(cos_of(i)), 1.33, h));
            }
            start.elapsed().as_secs_f64() * 1e9 / CALLS as f64
        })
        .fold(f64::INFINITY, f64::min)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rounds: usize = args
        .iter()
        .position(|a| a == "--rounds")
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("--rounds takes a number"))
        .unwrap_or(200);
    let start = Instant::now();
    black_box(film_reflectance_rgb(1.0, 1.33, 500.0));
    let table = start.elapsed().as_secs_f64();
    let near_normal = per_call(rounds, &|i| 0.9 + 0.1 * (i % 997) as f64 / 997.0);
    let at_60_degrees = per_call(rounds, &|_| 0.5);
    let uniform = per_call(rounds, &|i| (i % 997) as f64 / 996.0);
    println!(
        "film_reflectance_rgb, water films of 100..1100 nm, ns per call: best of {rounds} rounds of {CALLS} calls"
    );
    println!("| first call (builds the table) | cos θ in [0.9, 1] | cos θ = 0.5 | cos θ uniform in [0, 1] |");
    println!("|---:|---:|---:|---:|");
    println!("| {table:.3} s | {near_normal:.0} ns | {at_60_degrees:.0} ns | {uniform:.0} ns |");
}
