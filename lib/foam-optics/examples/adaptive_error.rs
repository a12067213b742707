//! Time to a given error, uniform against adaptive sampling: the 3000-bubble synthetic
//! frame of the render benchmark with the physical model, rendered once at twice the
//! resolution with many uniform samples and halved as the reference (so it shares no
//! random stream with the images), then at several sample counts uniformly and at several
//! noise thresholds adaptively (16 to 1024 samples); each image's relative RMS error against the reference (the
//! brightness error over the reference's brightness, held at `DARK_FLOOR` from below, as
//! the threshold measures it). The uniform points are fitted as error = a · time^b, which
//! gives the time uniform sampling needs for each adaptive image's error.
//!
//! Run: `cargo run --release --example adaptive_error -- [WIDTH HEIGHT REFERENCE_SAMPLES]`
//! (default 64 50 4096; set `RAYON_NUM_THREADS` to pin the thread count).

use foam_optics::{render, DARK_FLOOR};
use foam_scene::{Adaptive, Shader, View};
use foam_testkit::synthetic::{foam_view, halved, jammed_foam, relative_rmse};
use std::time::Instant;

/// The most samples an adaptive pixel takes: a quarter of the reference's.
const MAX: u32 = 1024;

fn main() {
    let args: Vec<u32> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("WIDTH HEIGHT REFERENCE_SAMPLES: integers"))
        .collect();
    let (w, h, reference_spp) = match args[..] {
        [] => (64, 50, 4096),
        [w, h, r] => (w, h, r),
        _ => panic!("usage: adaptive_error [WIDTH HEIGHT REFERENCE_SAMPLES]"),
    };
    let geom = jammed_foam(3000, 7);
    let shader = Shader::parse(
        "format = \"foam.shader/1\"\nmodel = \"physical\"\n",
        "adaptive_error.toml",
    )
    .expect("valid shader");
    let timed = |view: &View| {
        let t = Instant::now();
        let out = render(&geom, view, &shader, &|_, _| {});
        (out, t.elapsed().as_secs_f64())
    };
    // The benchmark's two lights (of the default size), and a bright sky alone.
    let lamps = |v: View| v;
    let sky = |v: View| View {
        lights: vec![],
        environment: [0.8, 0.85, 0.9],
        ..v
    };
    for (name, lit) in [("lamps", &lamps as &dyn Fn(View) -> View), ("sky", &sky)] {
        // At twice the resolution, halved: four times the samples, on streams of its own.
        let (fine, ref_s) = timed(&lit(foam_view(2 * w, 2 * h, reference_spp / 4)));
        let reference = halved(&fine.rgb, w, h);
        let px = (w * h) as f64;
        // The reference's own relative error, from its pixels' variances.
        let own = (0..reference.len())
            .map(|i| {
                let (x, y) = (i % w as usize, i / w as usize);
                let var: f64 = [(0, 0), (1, 0), (0, 1), (1, 1)]
                    .iter()
                    .map(|(dx, dy)| {
                        let v = fine.variance[(2 * y + dy) * 2 * w as usize + 2 * x + dx];
                        v.iter().map(|&c| c as f64).sum::<f64>() / 3.0 / 16.0
                    })
                    .sum();
                let b = reference[i].iter().sum::<f64>() / 3.0;
                var / b.max(DARK_FLOOR).powi(2)
            })
            .sum::<f64>()
            / px;
        println!(
            "\n{name}: {w}x{h}, reference {reference_spp} samples/px in {ref_s:.1} s (its own \
             relative RMSE about {:.4}), {:.1} scatterings/path",
            own.sqrt(),
            fine.stats.scatterings as f64 / fine.stats.primary_rays as f64
        );
        println!(
            "| sampling | samples/px | s/frame | relative RMSE | uniform's time at that error |"
        );
        println!("|---|---:|---:|---:|---:|");
        let mut uniform = vec![];
        for spp in [16, 32, 64, 128, 256, 512] {
            let (img, s) = timed(&lit(foam_view(w, h, spp)));
            let e = relative_rmse(&img.rgb, &reference, DARK_FLOOR);
            println!("| uniform | {spp} | {s:.2} | {e:.4} | |");
            uniform.push((s.ln(), e.ln()));
        }
        // Least squares of ln e = ln a + b ln t.
        let n = uniform.len() as f64;
        let (mx, my) = uniform
            .iter()
            .fold((0.0, 0.0), |(x, y), p| (x + p.0 / n, y + p.1 / n));
        let b = uniform.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / uniform.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        let time_for = |e: f64| ((e.ln() - my) / b + mx).exp();
        for threshold in [0.2, 0.1, 0.05, 0.03, 0.02] {
            let view = View {
                adaptive: Adaptive {
                    noise_threshold: threshold,
                    min_samples: 16,
                },
                ..lit(foam_view(w, h, MAX))
            };
            let (img, s) = timed(&view);
            let e = relative_rmse(&img.rgb, &reference, DARK_FLOOR);
            let spp = img.stats.primary_rays as f64 / px;
            let tu = time_for(e);
            println!(
                "| adaptive {threshold} | {spp:.1} | {s:.2} | {e:.4} | {tu:.2} ({:.1}×) |",
                tu / s
            );
        }
        eprintln!("uniform: error ∝ time^{b:.3}");
    }
}
