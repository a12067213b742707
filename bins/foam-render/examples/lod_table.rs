//! Level of detail against explicit bubbles as the bubbles grow on screen (BENCHMARKS.md,
//! "Level of detail"): the 204 800-bubble block of the agreement test seen from distances
//! where a bubble is 0.5 to 4 pixels across, rendered explicitly and with every bubble in
//! the far field, with the mean radiance, the tiles' disagreement beyond 5 % against the
//! explicit renders' own noise, and both render times.
//!
//! `cargo run --release -p foam-render --example lod_table -- [--samples N] [--block NX NY NZ]
//! [--px P]...` (the block's bubbles along x, up and z, default 80 32 80; the bubble sizes
//! on screen, default 0.5 1 2 4)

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
    let block: Vec<usize> = match args.iter().position(|a| a == "--block") {
        Some(i) => args[i + 1..i + 4]
            .iter()
            .map(|v| v.parse().expect("--block takes three counts"))
            .collect(),
        None => vec![80, 32, 80],
    };
    let mut sizes: Vec<f64> = args
        .windows(2)
        .filter(|w| w[0] == "--px")
        .map(|w| w[1].parse().expect("--px takes a size in pixels"))
        .collect();
    if sizes.is_empty() {
        sizes = vec![0.5, 1.0, 2.0, 4.0];
    }
    let frame = common::block(block[0], block[1], block[2]);
    println!(
        "{} bubbles, 96 x 96 pixels, {samples} samples a pixel, physical model",
        frame.len()
    );
    println!("| bubble, px | foam pixels | explicit | medium | difference | tiles' excess beyond 5 % / noise | explicit render | medium render | speed-up |");
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    // A bubble is 0.65 px across from the base view (scale 1).
    for px in sizes {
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
