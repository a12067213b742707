//! Prints the simulation benchmark table of BENCHMARKS.md:
//! `cargo run --release -p foam-dynamics --example bench_table [-- --quick] [--only NAME]
//! [--tolerance T] [--baseline-isa] [--repeat N]` (`--quick` skips the 300 000-bubble foam
//! and shortens the paper scenes; `--tolerance` overrides every scene's `solver.tolerance`;
//! `--only` runs just the scene of that name, e.g. `--only "dense 3000"` under
//! `valgrind --tool=callgrind`; `--baseline-isa` turns off the inner loops' AVX2
//! versions, `foam_dynamics::isa`, to measure what they bring; `--repeat N` runs every
//! scene N times, round after round, and prints the fastest run with the median rate of
//! all, for a shared machine).
//!
//! Dense foams (jittered lattices of overlapping bubbles on a floor, under gravity) of
//! 3 000, 30 000 and 300 000 bubbles (the first two also aging: `[aging] model =
//! "diffusion"` and `[films] model = "drainage"` at their defaults; and both again with
//! `[drainage] model = "channel"`, the liquid drained beside the rest), and the paper's two scene sizes (700 and 3 000
//! bubbles at 25 fps). Reports bubble-steps per second and time per output frame, after
//! one warm-up frame.

use foam_core::{Rng, Vec3};
use foam_dynamics::{Phase, Seeded, Simulation};
use foam_scene::Scene;
use std::collections::BTreeMap;
use std::time::Instant;

/// `n` bubbles of radius ~`r` on a jittered cubic lattice with spacing 1.7 r: each
/// overlaps its six face neighbours, as in a wet, jammed foam.
fn lattice(n: usize, r: f64, seed: u64) -> Vec<Seeded> {
    let side = (n as f64).cbrt().ceil() as usize;
    let h = 1.7 * r;
    let mut rng = Rng::seed_from_u64(seed);
    (0..n)
        .map(|k| {
            let (i, j, l) = (k % side, (k / side) % side, k / (side * side));
            let jitter = Vec3::new(
                rng.uniform(-0.1, 0.1),
                rng.uniform(-0.1, 0.1),
                rng.uniform(-0.1, 0.1),
            ) * r;
            Seeded {
                pos: Vec3::new(i as f64 * h, r + l as f64 * h, j as f64 * h) + jitter,
                radius: r * rng.uniform(0.85, 1.15),
                vel: Vec3::zeros(),
            }
        })
        .collect()
}

/// The dense foam, aging (`aged`: gas diffusion through films and film drainage, at the
/// keys' defaults) or not, with its liquid drained (`drained`: the channel model at the
/// keys' defaults, the bubbles 3 cm across in a foam about 50 cm tall) or not.
fn dense_scene(frames: u32, aged: bool, drained: bool) -> Scene {
    let mut aging = if aged {
        "[aging]\nmodel = \"diffusion\"\n[films]\nmodel = \"drainage\"\n".to_string()
    } else {
        String::new()
    };
    if drained {
        aging.push_str("[drainage]\nmodel = \"channel\"\n");
    }
    let text = format!(
        "format = \"foam.scene/1\"\n[time]\nfps = 25\nframes = {frames}\nmax_step_s = 0.01\ncfl = 0.2\n\
         [foam]\nk_r = 1.0\nk_a = 0.3\nk_v = 0.5\nk_air = 0.5\ngravity = [0, -0.05, 0]\n\
         [[source]]\nname = \"packing\"\nfile = \"generated\"\n\
         [[object]]\nname = \"floor\"\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]\nk_r = 2.0\nk_of = 0.5\n{aging}"
    );
    Scene::parse(&text, "dense", None).expect("valid scene")
}

struct Row {
    name: String,
    bubbles: usize,
    frames: u32,
    substeps: u64,
    cg_per_solve: f64,
    secs: f64,
    bubble_steps: u64,
    builds_per_substep: f64,
    /// Percent of the time in neighbour search, contacts (with the system's rows), solve.
    split: [f64; 3],
}

fn measure(name: &str, scene: &Scene, seeds: BTreeMap<usize, Vec<Seeded>>) -> Row {
    let mut sim = Simulation::new(scene, seeds).expect("valid");
    sim.next_frame().expect("frame 0");
    sim.next_frame().expect("warm-up frame");
    let before = sim.stats();
    let phases0 = sim.phase_times();
    let t0 = Instant::now();
    let mut frames = 0;
    while !sim.is_done() {
        sim.next_frame().expect("frame");
        frames += 1;
    }
    let secs = t0.elapsed().as_secs_f64();
    let phases1 = sim.phase_times();
    let share = |p: Phase| {
        100.0 * (phases1.get(p) - phases0.get(p)).as_secs_f64() / secs.max(f64::MIN_POSITIVE)
    };
    let split = [Phase::NeighbourSearch, Phase::Contacts, Phase::Solve].map(share);
    let st = sim.stats();
    let solves = (st.solves - before.solves).max(1);
    Row {
        name: name.to_string(),
        bubbles: sim.bubbles().len(),
        frames,
        substeps: st.substeps - before.substeps,
        cg_per_solve: (st.cg_iterations - before.cg_iterations) as f64 / solves as f64,
        secs,
        bubble_steps: st.bubble_steps - before.bubble_steps,
        builds_per_substep: (st.neighbour_builds - before.neighbour_builds) as f64
            / (st.substeps - before.substeps).max(1) as f64,
        split,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let baseline_isa = args.iter().any(|a| a == "--baseline-isa");
    foam_dynamics::isa::force_baseline(baseline_isa);
    let only = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|k| args.get(k + 1))
        .cloned()
        .unwrap_or_default();
    let tolerance: Option<f64> = args.iter().position(|a| a == "--tolerance").map(|k| {
        args.get(k + 1)
            .and_then(|t| t.parse().ok())
            .filter(|t: &f64| *t > 0.0)
            .expect("--tolerance needs a number > 0")
    });
    let with_tolerance = |mut scene: Scene| {
        if let Some(t) = tolerance {
            scene.solver.tolerance = t;
        }
        scene
    };
    let repeat: usize = args.iter().position(|a| a == "--repeat").map_or(1, |k| {
        args.get(k + 1)
            .and_then(|t| t.parse().ok())
            .filter(|&n: &usize| n > 0)
            .expect("--repeat needs a whole number > 0")
    });
    let threads = rayon::current_num_threads();
    // The scenes to run: name, scene, seeded bubbles.
    let mut cases = vec![];
    for (n, frames, aged, drained) in [
        (3_000usize, 40u32, false, false),
        (3_000, 40, false, true),
        (3_000, 40, true, false),
        (3_000, 40, true, true),
        (30_000, 12, false, false),
        (30_000, 12, false, true),
        (30_000, 12, true, false),
        (30_000, 12, true, true),
        (300_000, 6, false, false),
    ] {
        let name = format!(
            "dense {n}{}{}",
            if aged { " aging" } else { "" },
            if drained { " drainage" } else { "" }
        );
        if (quick && n > 30_000) || !(only.is_empty() || name == only) {
            continue;
        }
        let seeds = BTreeMap::from([(0, lattice(n, 0.03, 1))]);
        cases.push((
            name,
            with_tolerance(dense_scene(frames, aged, drained)),
            seeds,
        ));
    }
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../pipelines");
    for (name, file) in [
        ("paper 700 (slant)", "slant/scene.toml"),
        ("paper 3000 (glass)", "glass/scene.toml"),
    ] {
        if !(only.is_empty() || name == only) {
            continue;
        }
        let path = std::path::Path::new(root).join(file);
        match Scene::from_file(&path) {
            Ok(mut scene) => {
                scene.time.frames = scene.time.frames.min(if quick { 6 } else { 27 });
                cases.push((name.to_string(), with_tolerance(scene), BTreeMap::new()));
            }
            Err(e) => eprintln!("skipping {name}: {e}"),
        }
    }
    // Round after round over all the scenes, so that a burst of load on a shared machine
    // spoils one run of each rather than every run of one.
    let mut runs: Vec<Vec<Row>> = cases.iter().map(|_| vec![]).collect();
    for _ in 0..repeat {
        for ((name, scene, seeds), runs) in cases.iter().zip(&mut runs) {
            runs.push(measure(name, scene, seeds.clone()));
        }
    }
    let tol = tolerance.map_or("each scene's".to_string(), |t| format!("{t:e}"));
    let isa = if foam_dynamics::isa::uses_avx2() {
        "AVX2"
    } else {
        "baseline x86-64"
    };
    println!(
        "foam-dynamics simulation benchmark, {threads} threads, solver tolerance {tol}, {isa} inner loops"
    );
    println!(
        "| scene | bubbles | frames | substeps/frame | CG it/solve | rebuilds/substep | ms/frame | bubble-steps/s | median of {repeat} | search/contacts/solve % |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    let rate = |r: &Row| r.bubble_steps as f64 / r.secs;
    for mut runs in runs {
        // The fastest run, and the median rate of all.
        runs.sort_by(|a, b| rate(b).total_cmp(&rate(a)));
        let m = runs.len() / 2;
        let median = if runs.len() % 2 == 1 {
            rate(&runs[m])
        } else {
            0.5 * (rate(&runs[m - 1]) + rate(&runs[m]))
        };
        let r = &runs[0];
        let f = r.frames.max(1) as f64;
        println!(
            "| {} | {} | {} | {:.1} | {:.1} | {:.2} | {:.1} | {:.2e} | {:.2e} | {:.0}/{:.0}/{:.0} |",
            r.name,
            r.bubbles,
            r.frames,
            r.substeps as f64 / f,
            r.cg_per_solve,
            r.builds_per_substep,
            1e3 * r.secs / f,
            rate(r),
            median,
            r.split[0],
            r.split[1],
            r.split[2]
        );
    }
}
