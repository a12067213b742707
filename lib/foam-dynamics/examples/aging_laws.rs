//! The aging laws measured over long runs (docs/model.md §11 records the numbers):
//!
//! - `lognormal`: Lemlich's mean field from a lognormal start (σ = 0.3): how far
//!   `⟨R⟩/R21` and the radius distribution get towards the self-similar (Wagner) state;
//! - `diffusion`: a closed, sphere-resolved foam coarsening by gas diffusion through its
//!   films: the exponent `β` of `⟨R⟩ ∝ t^β` over the late half of the run, and the
//!   distribution of `R/⟨R⟩` at the end.
//!
//! `cargo run --release -p foam-dynamics --example aging_laws -- [lognormal|diffusion]
//! [--side N] [--frames N]`

use foam_core::{BubbleFrame, Rng, Vec3};

#[path = "../tests/common/mod.rs"]
mod common;
use common::{sim, slope};

fn lognormal(rng: &mut Rng, mean: f64, sigma: f64) -> f64 {
    (mean.ln() - 0.5 * sigma * sigma + sigma * rng.normal()).exp()
}

fn stats(f: &BubbleFrame) -> (f64, f64) {
    let n = f.len() as f64;
    let mean = f.radius.iter().sum::<f64>() / n;
    let r21 = f.radius.iter().map(|r| r * r).sum::<f64>() / f.radius.iter().sum::<f64>();
    (mean, r21)
}

/// A histogram of `values` in `bins` bins over `[0, top)`, as fractions.
fn histogram(values: &[f64], top: f64, bins: usize) -> Vec<f64> {
    let mut h = vec![0.0; bins];
    for &v in values {
        let k = ((v / top) * bins as f64) as usize;
        if k < bins {
            h[k] += 1.0 / values.len() as f64;
        }
    }
    h
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let flag = |name: &str, default: usize| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .map_or(default, |v| v.parse().expect("a whole number"))
    };
    let case = args.first().map_or("diffusion", String::as_str);
    match case {
        "lognormal" => {
            let side = flag("--side", 28);
            let frames = flag("--frames", 400);
            let mut rng = Rng::seed_from_u64(4);
            let bubbles: Vec<(Vec3, f64)> = (0..side * side * side)
                .map(|k| {
                    let (i, j, l) = (k % side, (k / side) % side, k / (side * side));
                    let p = Vec3::new(i as f64, j as f64, l as f64) * 0.3;
                    (p, lognormal(&mut rng, 0.02, 0.3))
                })
                .collect();
            let n0 = bubbles.len();
            let mut s = sim(
                &format!("[time]\nfps = 25\nframes = {frames}\nmax_step_s = 0.04\n[foam]\ngravity = [0, 0, 0]\n[aging]\nmodel = \"lemlich\"\nrate = 0.001\nmin_radius = 0.0002"),
                &bubbles,
            );
            println!("frame  t_s  bubbles  n0/n  <R>/R21");
            while !s.is_done() {
                let f = s.next_frame().unwrap();
                if f.frame.is_multiple_of((frames as u32 / 10).max(1)) || s.is_done() {
                    let (mean, r21) = stats(&f);
                    println!(
                        "{:5} {:5.2} {:8} {:6.2} {:.4}",
                        f.frame,
                        f.time_s,
                        f.len(),
                        n0 as f64 / f.len() as f64,
                        mean / r21
                    );
                }
            }
        }
        "diffusion" => {
            let side = flag("--side", 22);
            let frames = flag("--frames", 400);
            let a = 0.85;
            let mut rng = Rng::seed_from_u64(5);
            let mut bubbles = vec![];
            for k in 0..side * side * side {
                let (i, j, l) = (k % side, (k / side) % side, k / (side * side));
                let jitter = Vec3::new(
                    rng.uniform(-0.05, 0.05),
                    rng.uniform(-0.05, 0.05),
                    rng.uniform(-0.05, 0.05),
                );
                let p = (Vec3::new(i as f64, j as f64, l as f64) + jitter) * a;
                bubbles.push((p, lognormal(&mut rng, 0.5, 0.25)));
            }
            let n0 = bubbles.len();
            let hi = (side as f64 - 0.5) * a;
            let lo = -0.5 * a;
            let mut s = sim(
                &format!("[time]\nfps = 10\nframes = {frames}\ncfl = 0.2\n[foam]\nk_r = 1.0\nk_a = 0.3\nk_v = 0.5\nk_air = 0.2\ngravity = [0, 0, 0]\n[aging]\nmodel = \"diffusion\"\npermeability = 0.2\nsurface_tension = 0.5\nmin_radius = 0.05\n[[object]]\nname = \"box\"\nkind = \"box\"\nmin = [{lo}, {lo}, {lo}]\nmax = [{hi}, {hi}, {hi}]\nk_r = 2.0\n"),
                &bubbles,
            );
            println!("frame  t_s  bubbles  n0/n  <R>  <R>/R21");
            let mut series = vec![];
            let mut last = None;
            while !s.is_done() {
                let f = s.next_frame().unwrap();
                let (mean, r21) = stats(&f);
                if f.frame > 0 {
                    series.push((f.time_s, mean));
                }
                if f.frame.is_multiple_of((frames as u32 / 20).max(1)) || s.is_done() {
                    println!(
                        "{:5} {:6.1} {:8} {:6.2} {:.4} {:.4}",
                        f.frame,
                        f.time_s,
                        f.len(),
                        n0 as f64 / f.len() as f64,
                        mean,
                        mean / r21
                    );
                }
                last = Some(f);
            }
            let late: Vec<(f64, f64)> = series[series.len() / 2..]
                .iter()
                .map(|(t, r)| (t.ln(), r.ln()))
                .collect();
            println!("beta over the late half: {:.3}", slope(&late));
            let last = last.unwrap();
            let (mean, _) = stats(&last);
            let u: Vec<f64> = last.radius.iter().map(|r| r / mean).collect();
            println!("R/<R> histogram, bins of 0.1 over [0, 2.5):");
            for (k, h) in histogram(&u, 2.5, 25).iter().enumerate() {
                println!("{:.2} {:.4}", (k as f64 + 0.5) * 0.1, h);
            }
            println!("stats: {:?}", s.stats());
        }
        other => panic!("unknown case {other}: lognormal or diffusion"),
    }
}
