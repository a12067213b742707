//! The far field's medium takes its constants from two foams the slab program measured
//! (`foam_optics::medium::MEASURED`; docs/model.md §10 and §12): their transport mean free
//! path `l*` and the Plateau borders a straight line meets per spacing. Here both are
//! measured again with the same machinery, on the same foams and slabs, with other seeds,
//! and must agree with the constants within the statistical error of the two
//! measurements: a change in the tracer, the decision or the border's scattering that
//! moves the explicit foam's light diffusion fails here instead of drifting the medium
//! away from the foam it stands for.
//!
//! The error of each measurement comes from the measurement itself: the paths (rays) are
//! split into [`BATCHES`] independent batches, and the spread of the batches gives one
//! standard error σ (for `l*`, which is a fit, by the jackknife over batches). An agreement
//! is asserted within [`K`] σ of the difference, both measurements' errors and the
//! constant's rounding combined.

use foam_optics::medium::{MeasuredFoam, MEASURED};
use foam_optics::slab::{border_rate, fit_transport, measure, SlabFoam};
use foam_scene::Shader;

/// Independent batches per measurement.
const BATCHES: u64 = 16;

/// Agreement within this many standard errors: a false alarm once in about 370 draws of
/// the seeds for a normal error. With the errors below (about 1.5 % of `l*`, 1 % of a
/// border rate), a drift of `l*` by more than about 6 % or of a border rate by more than
/// about 3 % fails.
const K: f64 = 3.0;

/// The slab program's settings for each measured foam (`examples/slab.rs`): the border
/// width, in lattice spacings, and the seed of the foam's lattice.
fn plateau_width(foam: &MeasuredFoam) -> f64 {
    match foam.name {
        "dry" => 0.01,
        "wet" => 0.08,
        other => panic!("no slab settings for the measured foam {other:?}"),
    }
}

const LATTICE_SEED: u64 = 1;

fn shader(plateau_width: f64) -> Shader {
    Shader::parse(
        &format!(
            "format = \"foam.shader/1\"\nmodel = \"physical\"\n[foam]\nplateau_width = {plateau_width}\n[physical]\nmax_depth = 1000000\n"
        ),
        "test-shader.toml",
    )
    .unwrap()
}

fn foam(name: &str) -> MeasuredFoam {
    *MEASURED.iter().find(|f| f.name == name).unwrap()
}

/// Mean and standard error of the mean of independent batch values.
fn mean_and_error(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Slab thicknesses (bubble centres' span, in mean bubble diameters) and width of the
/// slab program's diffusion table, which the constants come from.
const THICKNESSES: [f64; 6] = [4.0, 8.0, 16.0, 32.0, 64.0, 128.0];
const WIDTH_DIAMETERS: f64 = 8.0;

/// Paths a slab the constants were measured with: the slab program's default, with which
/// (and its seed, 7) it gives the dry foam's 6.50 today.
const CONSTANT_PATHS: u64 = 20_000;

/// Paths a slab and batch here: 16 × 500 = 8 000 a slab.
const PATHS_PER_BATCH: u64 = 500;

/// `l*/d` of `foam` measured again: the slab program's diffusion table (the same slabs,
/// `1/T` fitted against `L`), its paths in batches; returns the fit of all paths and its
/// standard error by the jackknife over batches.
fn l_star_over_d(foam: &MeasuredFoam) -> (f64, f64) {
    let base = SlabFoam::lattice(foam.radius, LATTICE_SEED);
    let d = base.diameter();
    let sh = shader(plateau_width(foam) * base.spacing);
    // [thickness][batch]: (extent, T, error of T).
    let slabs: Vec<Vec<(f64, f64, f64)>> = THICKNESSES
        .iter()
        .map(|&l| {
            let slab = SlabFoam {
                thickness: l * d,
                width: WIDTH_DIAMETERS * d,
                ..base
            };
            (0..BATCHES)
                .map(|b| {
                    let m = measure(&slab, &sh, PATHS_PER_BATCH, 1000 + b);
                    assert_eq!(m.paths_cut, 0);
                    (slab.extent(), m.transmittance, m.transmittance_error)
                })
                .collect()
        })
        .collect();
    // The fit of the batches `keep` admits, each slab's T and its error pooled over them
    // (equal batches: the mean of the batch means, errors added in quadrature).
    let fit_of = |keep: &dyn Fn(usize) -> bool| {
        let pts: Vec<(f64, f64, f64)> = slabs
            .iter()
            .map(|batches| {
                let kept: Vec<_> = (0..batches.len())
                    .filter(|&b| keep(b))
                    .map(|b| batches[b])
                    .collect();
                let n = kept.len() as f64;
                let t = kept.iter().map(|p| p.1).sum::<f64>() / n;
                let e = kept.iter().map(|p| p.2 * p.2).sum::<f64>().sqrt() / n;
                (kept[0].0, t, e)
            })
            .collect();
        fit_transport(&pts).l_star / d
    };
    let all = fit_of(&|_| true);
    let leave_out: Vec<f64> = (0..BATCHES as usize)
        .map(|out| fit_of(&|b| b != out))
        .collect();
    let b = BATCHES as f64;
    let mean = leave_out.iter().sum::<f64>() / b;
    let jackknife =
        ((b - 1.0) / b * leave_out.iter().map(|x| (x - mean).powi(2)).sum::<f64>()).sqrt();
    (all, jackknife)
}

/// `l*/d` within `K` σ of the constant. The constant's own error is this measurement's
/// scaled to its paths (the same slabs, so the error falls as one over the root of the
/// paths), and its rounding to 0.1 (uniform: 0.1/√12).
fn assert_l_star_agrees(name: &str) {
    let f = foam(name);
    let (got, error) = l_star_over_d(&f);
    let paths = (BATCHES * PATHS_PER_BATCH) as f64;
    let constant_error = error * (paths / CONSTANT_PATHS as f64).sqrt();
    let rounding = 0.1 / 12f64.sqrt();
    let sigma = (error.powi(2) + constant_error.powi(2) + rounding.powi(2)).sqrt();
    eprintln!(
        "{name}: l*/d {got:.3} ± {error:.3} (constant {} ± {constant_error:.3}), σ of the difference {sigma:.3}",
        f.l_star_over_d
    );
    // Precise enough to tell a drift of a few percent.
    assert!(error < 0.03 * got, "{name}: too noisy to tell: ± {error}");
    assert!(
        (got - f.l_star_over_d).abs() <= K * sigma,
        "{name}: l*/d measured {got:.3} ± {error:.3}, the medium's constant {} (K σ = {:.3})",
        f.l_star_over_d,
        K * sigma
    );
}

#[test]
fn the_dry_foams_transport_mean_free_path_is_the_mediums() {
    assert_l_star_agrees("dry");
}

#[test]
fn the_wet_foams_transport_mean_free_path_is_the_mediums() {
    assert_l_star_agrees("wet");
}

/// Rays and length of the slab program's border table (`--only borders`), and its slab.
const BORDER_RAYS: u64 = 20_000;
const BORDER_RAY_LENGTH: f64 = 3.0;
const BORDER_SLAB: f64 = 12.0;

/// The borders a straight line meets per spacing, in both foams, within `K` σ of the
/// constants: as many rays as the constant's measurement, in batches, so the constant's
/// error is this measurement's; its rounding (to 10⁻⁴) is negligible beside it.
#[test]
fn the_border_rates_are_the_mediums() {
    for f in MEASURED {
        let slab = SlabFoam {
            thickness: BORDER_SLAB,
            width: BORDER_SLAB,
            ..SlabFoam::lattice(f.radius, LATTICE_SEED)
        };
        let sh = shader(plateau_width(&f) * slab.spacing);
        let rates: Vec<f64> = (0..BATCHES)
            .map(|b| {
                border_rate(
                    &slab,
                    &sh,
                    BORDER_RAYS / BATCHES,
                    BORDER_RAY_LENGTH,
                    2000 + b,
                )
            })
            .collect();
        let (got, error) = mean_and_error(&rates);
        let sigma = error * 2f64.sqrt();
        eprintln!(
            "{}: borders per spacing {got:.4} ± {error:.4} (constant {})",
            f.name, f.borders_per_spacing
        );
        assert!(
            error < 0.015 * got,
            "{}: too noisy to tell: ± {error}",
            f.name
        );
        assert!(
            (got - f.borders_per_spacing).abs() <= K * sigma,
            "{}: borders per spacing measured {got:.4} ± {error:.4}, the medium's constant {} (K σ = {:.4})",
            f.name,
            f.borders_per_spacing,
            K * sigma
        );
    }
}
