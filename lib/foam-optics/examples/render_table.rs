//! Prints the render benchmark tables of BENCHMARKS.md:
//! `cargo run --release -p foam-optics --example render_table [-- OPTIONS]`.
//!
//! The synthetic jammed foam (`foam_testkit::synthetic`) of 700, 3 000 and 30 000 bubbles,
//! 800×630.
//!
//! 1. The default kueck2002 shader at 1 and 4 samples per pixel, best of two runs after a
//!    warm-up: camera rays and sphere events per second.
//! 2. The physical model (`model = "physical"`, its defaults) on the same frames at 1 and
//!    16 samples per pixel: camera samples per second, scatterings per path and rays
//!    walked per second. 1 sample: best of two after a warm-up; 16 samples: one run (the
//!    1-sample runs warmed up the same frame), since a run is long. The 30 000-bubble
//!    frame at 16 samples, the longest (BENCHMARKS.md), runs only with `--full`.
//!
//! Options: `--full` adds that row; `--quick` runs the physical model at 1 sample only;
//! `--physical-only` prints only the second table; `--bubbles N` (700, 3000 or 30000)
//! runs only that frame, as when timing it beside another renderer.

use foam_optics::{render, RenderStats};
use foam_scene::Shader;
use foam_testkit::synthetic::{foam_view, jammed_foam};
use std::time::Instant;

const BUBBLES: [usize; 3] = [700, 3_000, 30_000];

/// The best wall time of `runs` renders (after one unmeasured render if `warm_up`) and the
/// stats of the last (every run gives the same stats: rendering is deterministic).
fn time_render(
    bubbles: usize,
    spp: u32,
    shader: &Shader,
    warm_up: bool,
    runs: usize,
) -> (f64, RenderStats) {
    let geom = jammed_foam(bubbles, 7);
    let view = foam_view(800, 630, spp);
    if warm_up {
        render(&geom, &view, shader, &|_, _| {});
    }
    let mut best = f64::INFINITY;
    let mut stats = RenderStats::default();
    for _ in 0..runs {
        let t = Instant::now();
        let out = render(&geom, &view, shader, &|_, _| {});
        best = best.min(t.elapsed().as_secs_f64());
        stats = out.stats;
    }
    (best, stats)
}

/// The command line: which rows to run.
struct Options {
    quick: bool,
    full: bool,
    physical_only: bool,
    bubbles: Vec<usize>,
}

fn options() -> Result<Options, String> {
    let mut o = Options {
        quick: false,
        full: false,
        physical_only: false,
        bubbles: BUBBLES.to_vec(),
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--quick" => o.quick = true,
            "--full" => o.full = true,
            "--physical-only" => o.physical_only = true,
            "--bubbles" => {
                let v = args.next().unwrap_or_default();
                match v.parse::<usize>() {
                    Ok(n) if BUBBLES.contains(&n) => o.bubbles = vec![n],
                    _ => return Err(format!("--bubbles: expected one of {BUBBLES:?}, got {v:?}")),
                }
            }
            other => {
                return Err(format!(
                "unknown option {other:?} (expected --full, --quick, --physical-only, --bubbles N)"
            ))
            }
        }
    }
    Ok(o)
}

fn main() {
    let opts = match options() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("render_table: {e}");
            std::process::exit(2);
        }
    };
    let paper =
        Shader::parse("format = \"foam.shader/1\"\n", "bench-shader.toml").expect("valid shader");
    let physical = Shader::parse(
        "format = \"foam.shader/1\"\nmodel = \"physical\"\n",
        "bench-physical.toml",
    )
    .expect("valid shader");
    println!(
        "foam-optics render benchmark, {} threads, 800x630",
        rayon::current_num_threads()
    );
    if !opts.physical_only {
        paper_table(&opts.bubbles, &paper);
        println!();
    }
    physical_table(&opts, &physical);
}

/// The first table: the kueck2002 shader.
fn paper_table(frames: &[usize], paper: &Shader) {
    println!(
        "| bubbles | samples/px | s/frame | camera rays/s | sphere events/ray | sphere events/s |"
    );
    println!("|---:|---:|---:|---:|---:|---:|");
    for &bubbles in frames {
        for spp in [1u32, 4] {
            let (best, s) = time_render(bubbles, spp, paper, true, 2);
            println!(
                "| {bubbles} | {spp} | {best:.3} | {:.2e} | {:.1} | {:.2e} |",
                s.primary_rays as f64 / best,
                s.sphere_events as f64 / s.primary_rays as f64,
                s.sphere_events as f64 / best
            );
        }
    }
}

/// The second table: the physical model.
fn physical_table(opts: &Options, physical: &Shader) {
    println!(
        "model = \"physical\" (max_depth {})",
        physical.physical.max_depth
    );
    println!(
        "| bubbles | samples/px | runs | s/frame | camera samples/s | scatterings/path | rays walked/path | rays walked/s |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    for &bubbles in &opts.bubbles {
        for spp in [1u32, 16] {
            if spp == 16 && opts.quick {
                continue;
            }
            if spp == 16 && bubbles == 30_000 && !opts.full {
                println!("| {bubbles} | {spp} | skipped (minutes; --full runs it) | | | | | |");
                continue;
            }
            let (warm_up, runs) = if spp == 1 { (true, 2) } else { (false, 1) };
            let (best, s) = time_render(bubbles, spp, physical, warm_up, runs);
            let paths = s.primary_rays as f64;
            println!(
                "| {bubbles} | {spp} | {runs} | {best:.3} | {:.2e} | {:.2} | {:.2} | {:.2e} |",
                paths / best,
                s.scatterings as f64 / paths,
                s.rays_walked as f64 / paths,
                s.rays_walked as f64 / best
            );
        }
    }
}
