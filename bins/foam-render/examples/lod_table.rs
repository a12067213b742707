//! Level of detail against explicit bubbles as the bubbles grow on screen (BENCHMARKS.md,
//! "Level of detail"): the 204 800-bubble block of the agreement test seen from distances
//! where a bubble is 0.5 to 4 pixels across, rendered explicitly and with every bubble in
//! the far field, with the mean radiance, the tiles' disagreement beyond 5 % against the
//! explicit renders' own noise, and both render times.
//!
//! `cargo run --release -p foam-render --example lod_table -- [--samples N]`

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let samples: u32 = args
        .iter()
        .position(|a| a == "--samples")
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("--samples takes a number"))
        .unwrap_or(64);
    let frame = common::block(80, 32, 80);
    println!(
        "{} bubbles, 96 x 96 pixels, {samples} samples a pixel, physical model",
        frame.len()
    );
    println!("| bubble, px | foam pixels | explicit | medium | difference | tiles' excess beyond 5 % / noise | explicit render | medium render | speed-up |");
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    // A bubble is 0.65 px across from the base view (scale 1).
    for px in [0.5, 1.0, 2.0, 4.0] {
        let scale = 0.65 / px;
        // Every bubble in the far field: min_pixels far above any bubble's size.
        let a = common::compare(&frame, scale, 1000.0, samples);
        println!(
            "| {px} | {} | {:.4} | {:.4} | {:+.1} % | {:.2} | {:.2} s | {:.2} s | {:.1}x |",
            a.foam_pixels,
            a.explicit,
            a.lod,
            100.0 * (a.lod / a.explicit - 1.0),
            a.excess / a.noise,
            a.explicit_s,
            a.lod_s,
            a.explicit_s / a.lod_s
        );
    }
}
