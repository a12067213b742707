//! Time to a given error, uniform against adaptive sampling: the 3000-bubble synthetic
//! frame of the render benchmark with the physical model, rendered once at twice the
//! resolution with many uniform samples and halved as the reference (so it shares no
//! random stream with the images), then at several sample counts uniformly and at several
//! noise thresholds adaptively (16 to 1024 samples). Each image's error against the
//! reference: the relative RMS error (the brightness error over the reference's
//! brightness, held at `DARK_FLOOR` from below, as the threshold measures it) and the 99th
//! percentile of the pixels' relative errors (the noisiest pixels, which a threshold is
//! for). The uniform points are fitted as error = a · time^b, which gives the time uniform
//! sampling needs for each adaptive image's error.
//!
//! Times are the process's CPU seconds (all threads), so that other jobs on a shared
//! machine count less.
//!
//! Run: `cargo run --release --example adaptive_error -- [WIDTH HEIGHT REFERENCE_SAMPLES]
//! [lamps|sky]` (default 64 50 4096, both lightings; set `RAYON_NUM_THREADS` to pin the
//! thread count).

use foam_optics::{render, RenderOutput, DARK_FLOOR};
use foam_scene::{Adaptive, Shader, View};
use foam_testkit::synthetic::{foam_view, halved, jammed_foam, relative_rmse};

/// User and system time of this process so far, seconds (Linux: `/proc/self/stat`, in
/// clock ticks of 1/100 s).
fn cpu_s() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").expect("/proc/self/stat");
    // Fields after the command name's closing parenthesis: utime and stime are the 12th
    // and 13th.
    let rest = &stat[stat.rfind(')').expect("a command name") + 2..];
    let f: Vec<f64> = rest
        .split(' ')
        .skip(11)
        .take(2)
        .map(|x| x.parse().expect("a tick count"))
        .collect();
    (f[0] + f[1]) / 100.0
}

/// The most samples an adaptive pixel takes: a quarter of the reference's.
const MAX: u32 = 1024;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (size, only) = match args.last().map(String::as_str) {
        Some(l @ ("lamps" | "sky")) => (&args[..args.len() - 1], Some(l.to_string())),
        _ => (&args[..], None),
    };
    let size: Vec<u32> = size
        .iter()
        .map(|a| a.parse().expect("WIDTH HEIGHT REFERENCE_SAMPLES: integers"))
        .collect();
    let (w, h, reference_spp) = match size[..] {
        [] => (64, 50, 4096),
        [w, h, r] => (w, h, r),
        _ => panic!("usage: adaptive_error [WIDTH HEIGHT REFERENCE_SAMPLES] [lamps|sky]"),
    };
    let geom = jammed_foam(3000, 7);
    let shader = Shader::parse(
        "format = \"foam.shader/1\"\nmodel = \"physical\"\n",
        "adaptive_error.toml",
    )
    .expect("valid shader");
    // CPU seconds of the process (all threads): on a shared machine, what the render
    // cost rather than how long others made it wait.
    let timed = |view: &View| {
        let t = cpu_s();
        let out = render(&geom, view, &shader, &|_, _| {});
        (out, cpu_s() - t)
    };
    // The benchmark's two lights (of the default size), and a bright sky alone.
    let lamps = |v: View| v;
    let sky = |v: View| View {
        lights: vec![],
        environment: [0.8, 0.85, 0.9],
        ..v
    };
    for (name, lit) in [("lamps", &lamps as &dyn Fn(View) -> View), ("sky", &sky)] {
        if only.as_ref().is_some_and(|o| o != name) {
            continue;
        }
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
            "| sampling | samples/px | CPU s/frame | relative RMSE | 99th percentile | \
             uniform's CPU time at that RMSE | at that 99th percentile |"
        );
        println!("|---|---:|---:|---:|---:|---:|---:|");
        let errors = |img: &RenderOutput| {
            let rmse = relative_rmse(&img.rgb, &reference, DARK_FLOOR);
            let mut e: Vec<f64> = (0..img.rgb.len())
                .map(|i| relative_rmse(&img.rgb[i..=i], &reference[i..=i], DARK_FLOOR))
                .collect();
            e.sort_by(f64::total_cmp);
            (rmse, e[(e.len() * 99) / 100])
        };
        let mut uniform = vec![];
        for spp in [16, 32, 64, 128, 256, 512] {
            let (img, s) = timed(&lit(foam_view(w, h, spp)));
            let (e, p99) = errors(&img);
            println!("| uniform | {spp} | {s:.2} | {e:.4} | {p99:.4} | | |");
            uniform.push((s.ln(), e.ln(), p99.ln()));
        }
        // Least squares of ln e = ln a + b ln t, for the RMSE and the 99th percentile.
        let fit = |y: fn(&(f64, f64, f64)) -> f64| {
            let n = uniform.len() as f64;
            let mx = uniform.iter().map(|p| p.0).sum::<f64>() / n;
            let my = uniform.iter().map(y).sum::<f64>() / n;
            let b = uniform
                .iter()
                .map(|p| (p.0 - mx) * (y(p) - my))
                .sum::<f64>()
                / uniform.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
            move |e: f64| ((e.ln() - my) / b + mx).exp()
        };
        let (time_for, time_for_p99) = (fit(|p| p.1), fit(|p| p.2));
        for threshold in [0.2, 0.1, 0.05, 0.03, 0.02] {
            let view = View {
                adaptive: Adaptive {
                    noise_threshold: threshold,
                    min_samples: 16,
                },
                ..lit(foam_view(w, h, MAX))
            };
            let (img, s) = timed(&view);
            let (e, p99) = errors(&img);
            let spp = img.stats.primary_rays as f64 / px;
            let (tu, tp) = (time_for(e), time_for_p99(p99));
            println!(
                "| adaptive {threshold} | {spp:.1} | {s:.2} | {e:.4} | {p99:.4} | {tu:.2} ({:.1}×) \
                 | {tp:.2} ({:.1}×) |",
                tu / s,
                tp / s
            );
        }
    }
}
