//! Measures the light diffusion of foam slabs with the physical model's path tracer
//! (`foam_optics::slab`): reflectance and transmittance against thickness, and the
//! transport mean free path `l*` read off `1/T` against `L`, for a dry and a wet foam.
//!
//! `cargo run --release -p foam-optics --example slab -- [--paths N] [--lamp-paths N]
//! [--only borders|diffusion|lamp] [--quick]`
//!
//! `borders`: the Plateau borders a straight line meets per unit length in each foam,
//! what the far-field medium's absorption is derived from (docs/model.md §12).
//!
//! The lamp table needs many paths: most of its light comes through the rare paths that
//! reach the small lamp after film reflections (default `--lamp-paths` 10 × `--paths`).

use foam_optics::environment::Environment;
use foam_optics::slab::{border_rate, fit_transport, measure, measure_under, SlabFoam};
use foam_scene::Light;
use foam_scene::Shader;

struct Foam {
    name: &'static str,
    foam: SlabFoam,
    /// Border width, in units of the lattice spacing.
    plateau_width: f64,
}

fn shader(plateau_width: f64) -> Shader {
    Shader::parse(
        &format!(
            "format = \"foam.shader/1\"\nmodel = \"physical\"\n[foam]\nplateau_width = {plateau_width}\n[physical]\nmax_depth = 1000000\n"
        ),
        "slab-shader.toml",
    )
    .expect("a valid shader")
}

fn shader_with(plateau_width: f64, absorption: f64) -> Shader {
    Shader::parse(
        &format!(
            "format = \"foam.shader/1\"\nmodel = \"physical\"\n[foam]\nplateau_width = {plateau_width}\n[physical]\nmax_depth = 1000000\nabsorption = [{absorption}, {absorption}, {absorption}]\n"
        ),
        "slab-shader.toml",
    )
    .expect("a valid shader")
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let paths: u64 = args
        .iter()
        .position(|a| a == "--paths")
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("--paths takes a number"))
        .unwrap_or(if quick { 2000 } else { 20000 });
    let lamp_paths: u64 = args
        .iter()
        .position(|a| a == "--lamp-paths")
        .and_then(|i| args.get(i + 1))
        .map(|v| v.parse().expect("--lamp-paths takes a number"))
        .unwrap_or(10 * paths);
    let only = args
        .iter()
        .position(|a| a == "--only")
        .and_then(|i| args.get(i + 1))
        .cloned();
    let base = SlabFoam::lattice(0.6, 1);
    let foams = [
        Foam {
            name: "dry",
            foam: SlabFoam {
                radius: 0.62,
                ..base
            },
            plateau_width: 0.01,
        },
        Foam {
            name: "wet",
            foam: SlabFoam {
                radius: 0.52,
                ..base
            },
            plateau_width: 0.08,
        },
    ];
    let thicknesses: &[f64] = if quick {
        &[2.0, 4.0, 8.0]
    } else {
        &[4.0, 8.0, 16.0, 32.0, 64.0, 128.0]
    };
    let phase = foam_optics::prism::BorderPhase::from_prism(1.33, 1.0, [0.0; 3]);
    println!(
        "Plateau-border phase function (n = 1.33, orientation-averaged prism): g = <cos θ> = {:.3}, mean path in liquid {:.3} a, forward half {:.3}",
        phase.mean_cosine,
        phase.mean_liquid_length,
        phase.forward_share()
    );
    println!("\nPlateau borders along straight lines inside the foam (20 000 rays of 3 spacings):");
    println!("| foam | borders per spacing | per bubble diameter |");
    println!("|---|---:|---:|");
    for f in &foams {
        let slab = SlabFoam {
            thickness: 12.0,
            width: 12.0,
            ..f.foam
        };
        let rate = border_rate(&slab, &shader(f.plateau_width), 20_000, 3.0, 11);
        println!(
            "| {} | {rate:.4} | {:.4} |",
            f.name,
            rate * f.foam.diameter()
        );
    }
    if only.as_deref() == Some("borders") {
        return;
    }
    println!("foam slabs, {paths} paths each (FCC spacing 1, laterally periodic cell of 8 d)");
    for f in foams.iter().filter(|_| only.as_deref() != Some("lamp")) {
        let d = f.foam.diameter();
        let sh = shader(f.plateau_width * f.foam.spacing);
        println!(
            "\n{} foam: bubble diameter d = {d:.3}, border width {:.3}",
            f.name, f.plateau_width
        );
        println!("| L/d | bubbles | R | T | R + T | 1/T | scatterings/path | borders/path | films/path |");
        println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
        let mut pts = vec![];
        for &l in thicknesses {
            let slab = SlabFoam {
                thickness: l * d,
                width: 8.0 * d,
                ..f.foam
            };
            let geom = slab.geometry();
            let m = measure(&slab, &sh, paths, 7);
            let extent = slab.extent();
            println!(
                "| {:.2} | {} | {:.4} ± {:.4} | {:.4} ± {:.4} | {:.4} | {:.3} | {:.1} | {:.1} | {:.1} |",
                extent / d,
                geom.len(),
                m.reflectance,
                m.reflectance_error,
                m.transmittance,
                m.transmittance_error,
                m.reflectance + m.transmittance,
                1.0 / m.transmittance,
                m.scatterings_per_path,
                m.borders_per_path,
                m.films_per_path
            );
            pts.push((extent, m.transmittance, m.transmittance_error));
        }
        let fit = fit_transport(&pts);
        println!(
            "1/T = {:.4} L + {:.3} (r² = {:.4}): l* = {:.3} = {:.2} d (with z_e = 2/3 l*); intercept's z_e = {:.3} d",
            fit.slope,
            fit.intercept,
            fit.r_squared,
            fit.l_star,
            fit.l_star / d,
            fit.z_e / d
        );
    }
    // A deep foam under a lamp beside a white diffuse plane: a directional light of
    // intensity 1 straight down, a black sky, seen from straight above. The plane shows
    // radiance 1 (foam's light convention), so the foam's radiance is its whiteness.
    if only.as_deref() == Some("diffusion") {
        return;
    }
    println!("\nUnder a lamp (straight down, intensity 1, black environment), seen from above, {lamp_paths} paths: radiance, where a white diffuse plane shows 1");
    println!("| foam | L/d | absorption (per spacing) | radiance |");
    println!("|---|---:|---:|---:|");
    let deep: &[f64] = if quick { &[16.0] } else { &[64.0, 128.0] };
    for f in &foams {
        let d = f.foam.diameter();
        for &l in deep {
            for absorption in [0.0, 2.0] {
                let slab = SlabFoam {
                    thickness: l * d,
                    width: 8.0 * d,
                    ..f.foam
                };
                let lamp = vec![Light::Directional {
                    direction: -foam_core::Vec3::y(),
                    intensity: [1.0, 1.0, 1.0],
                    angle_deg: None,
                }];
                let sh = shader_with(f.plateau_width * f.foam.spacing, absorption);
                let m = measure_under(
                    &slab,
                    &sh,
                    lamp,
                    Environment::uniform([0.0; 3]),
                    lamp_paths,
                    5,
                );
                println!(
                    "| {} | {:.0} | {absorption} | {:.3} ± {:.3} |",
                    f.name,
                    slab.extent() / d,
                    m.reflectance,
                    m.reflectance_error
                );
            }
        }
    }
}
