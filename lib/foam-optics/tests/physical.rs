//! The physically based model against what its physics implies: energy conservation (the
//! furnace), absorption, determinism, and the diffusion laws of light in foam slabs.

use foam_core::{GeometryFrame, Vec3};
use foam_optics::lights::light_angular_radius;
use foam_optics::slab::{fit_transport, measure, SlabFoam};
use foam_optics::{render, RenderOutput};
use foam_scene::{Light, Shader, View};
use foam_testkit::synthetic::{foam_view, jammed_foam};

fn shader(text: &str) -> Shader {
    Shader::parse(
        &format!("format = \"foam.shader/1\"\nmodel = \"physical\"\n{text}"),
        "test-shader.toml",
    )
    .unwrap()
}

/// The synthetic foam without its floor: bubbles only.
fn bare_foam(count: usize) -> GeometryFrame {
    let mut g = jammed_foam(count, 3);
    g.objects.clear();
    g.clip.clear();
    g.clip_offsets = vec![0; g.len() + 1];
    g
}

fn furnace_view(size: u32, samples: u32, environment: [f64; 3]) -> View {
    View {
        lights: vec![],
        environment,
        ..foam_view(size, size, samples)
    }
}

fn mean(out: &RenderOutput) -> [f64; 3] {
    let mut m = [0.0; 3];
    for p in &out.rgb {
        for k in 0..3 {
            m[k] += p[k] as f64 / out.rgb.len() as f64;
        }
    }
    m
}

/// The furnace: with grey films, no absorption and no lights, every interaction keeps
/// the path's weight at exactly 1 (a film's choice is drawn by its reflectance, a border's
/// albedo is 1), so every sample, and so every pixel, is the environment itself. A film,
/// border or path that lost or made light would show here at once.
#[test]
fn furnace_a_foam_vanishes_in_a_uniform_environment() {
    let env = [0.3, 0.5, 0.8];
    let g = bare_foam(700);
    let out = render(&g, &furnace_view(40, 4, env), &shader(""), &|_, _| {});
    assert!(out.stats.scatterings > 1000, "{:?}", out.stats);
    assert!(out.stats.plateau_borders > 100 && out.stats.separating_films > 100);
    assert_eq!(out.stats.paths_cut, 0);
    let covered = out.alpha.iter().filter(|&&a| a > 0.0).count();
    assert!(covered > 800, "the foam fills the frame: {covered}");
    for p in &out.rgb {
        for k in 0..3 {
            assert!((p[k] as f64 - env[k]).abs() < 1e-6, "{p:?} vs {env:?}");
        }
    }
}

/// A far field (level of detail) over the same place as the explicit foam, sharing its
/// space as in the blend band: its cells, one bubble diameter wide over the foam's box.
fn with_far_field(mut g: GeometryFrame) -> GeometryFrame {
    let h = 0.1;
    let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
    for c in &g.center {
        for a in 0..3 {
            let i = (c[a] / h).floor() as i32;
            lo[a] = lo[a].min(i);
            hi[a] = hi[a].max(i);
        }
    }
    let mut cells = vec![];
    for i in lo[0]..=hi[0] {
        for j in lo[1]..=hi[1] {
            for k in lo[2]..=hi[2] {
                cells.push(foam_core::FarCell {
                    index: [i, j, k],
                    bubbles: 8,
                    volume_fraction: 1.0,
                    sauter_diameter: 0.1,
                });
            }
        }
    }
    g.far_field = Some(foam_core::FarField {
        cell_size: h,
        cells,
    });
    g
}

/// The furnace with paths that go between explicit bubbles and the far field's medium
/// (docs/model.md §12): every medium scattering keeps the weight too (its albedo is the
/// borders' of no absorption, 1), so the foam still vanishes; with absorbing liquid the
/// medium takes light.
#[test]
fn furnace_holds_where_explicit_foam_and_medium_share_space() {
    let env = [0.3, 0.5, 0.8];
    let g = with_far_field(bare_foam(700));
    let out = render(&g, &furnace_view(40, 4, env), &shader(""), &|_, _| {});
    assert!(out.stats.medium_scatterings > 1000, "{:?}", out.stats);
    assert!(out.stats.plateau_borders > 100 && out.stats.separating_films > 100);
    assert_eq!(out.stats.paths_cut, 0);
    for p in &out.rgb {
        for k in 0..3 {
            assert!((p[k] as f64 - env[k]).abs() < 1e-6, "{p:?} vs {env:?}");
        }
    }
    let absorbing =
        shader("[foam]\nplateau_width = 0.02\n[physical]\nabsorption = [2.0, 2.0, 2.0]\n");
    let dark = render(&g, &furnace_view(40, 4, env), &absorbing, &|_, _| {});
    let m = mean(&dark);
    assert!(
        (0..3).all(|k| m[k] < 0.99 * env[k]),
        "the medium and the borders absorb: {m:?}"
    );
}

/// A white Lambertian floor under the foam keeps the furnace: it reflects all it gets.
#[test]
fn furnace_holds_with_a_white_diffuse_floor() {
    let env = [0.4, 0.4, 0.4];
    let g = jammed_foam(700, 3);
    let sh = shader("[material.floor]\ncolor = [1.0, 1.0, 1.0]\n");
    let out = render(&g, &furnace_view(32, 2, env), &sh, &|_, _| {});
    assert!(out.stats.object_hits > 0);
    for p in &out.rgb {
        for k in 0..3 {
            assert!((p[k] as f64 - env[k]).abs() < 1e-6, "{p:?}");
        }
    }
}

/// With interference the films' reflectance differs per channel: a path's weight changes
/// at each film, but its expectation does not, so the image's mean is the environment
/// within the Monte Carlo noise.
#[test]
fn furnace_with_coloured_films_holds_on_average() {
    let env = [0.5, 0.5, 0.5];
    let g = bare_foam(700);
    let sh = shader("[foam]\ninterference = true\nfilm_thickness_nm = 350\n");
    let out = render(&g, &furnace_view(48, 16, env), &sh, &|_, _| {});
    let m = mean(&out);
    for k in 0..3 {
        assert!((m[k] - env[k]).abs() < 0.01 * env[k], "mean {m:?}");
    }
}

/// Liquid that absorbs takes light: the foam turns darker than the environment, more so
/// in the channel that absorbs more, and never brighter anywhere.
#[test]
fn absorbing_liquid_darkens_the_foam() {
    let env = [0.5, 0.5, 0.5];
    let g = bare_foam(700);
    let sh = shader("[foam]\nplateau_width = 0.02\n[physical]\nabsorption = [0.0, 20.0, 200.0]\n");
    let out = render(&g, &furnace_view(32, 4, env), &sh, &|_, _| {});
    let m = mean(&out);
    assert!((m[0] - 0.5).abs() < 1e-6, "red does not absorb: {m:?}");
    assert!(m[1] < m[0] && m[2] < m[1], "{m:?}");
    for p in &out.rgb {
        assert!(p.iter().all(|&c| c as f64 <= 0.5 + 1e-6), "{p:?}");
    }
}

/// Under a lamp and nothing else, the foam is lit only through next-event estimation at
/// borders and by paths that meet the lamp after film reflections (films are mirrors): it
/// must show light, and no more than energy allows.
///
/// The bound, from the furnace: the renderer is linear in the light that arrives from
/// beyond the foam, and without absorption a uniform sky of radiance `E` gives every pixel
/// `E` (the furnace tests above): a pixel is a mean of its sky's radiance over the
/// directions its paths leave in, with weights that sum to one. So no pixel is brighter
/// than the brightest of its sky, here the lamp's disc, of the radiance `I / sin²α` that
/// gives a surface facing it the irradiance `πI` (α the lights' angular radius; the sky is
/// black elsewhere). A pixel comes near it only where most of its paths see the lamp in
/// the films (a sample that meets it after mirrors alone brings exactly that radiance:
/// its weight stays 1).
#[test]
fn a_lamp_lights_the_foam_through_its_borders() {
    let g = bare_foam(700);
    let view = View {
        lights: vec![Light::Directional {
            direction: Vec3::new(0.0, -1.0, 0.0),
            intensity: [1.0, 1.0, 1.0],
            angle_deg: None,
        }],
        environment: [0.0; 3],
        ..foam_view(32, 32, 4)
    };
    let out = render(&g, &view, &shader(""), &|_, _| {});
    let m = mean(&out);
    assert!(m[0] > 1e-3, "lit: {m:?}");
    assert!(out.stats.shadow_rays > 0);
    assert_eq!(out.stats.paths_cut, 0);
    let disc = 1.0 / light_angular_radius().sin().powi(2);
    let brightest = out
        .rgb
        .iter()
        .flatten()
        .fold(0.0f64, |b, &x| b.max(x as f64));
    eprintln!("brightest pixel {brightest}, the lamp's disc {disc}, mean {m:?}");
    assert!(brightest <= disc * (1.0 + 1e-6), "{brightest} > {disc}");
}

/// `R + T = 1` without absorption; with absorption less.
#[test]
fn a_slab_reflects_and_transmits_all_it_gets() {
    let slab = SlabFoam {
        thickness: 6.0,
        width: 6.0,
        ..SlabFoam::lattice(0.6, 2)
    };
    let clear = measure(&slab, &shader("[foam]\nplateau_width = 0.02\n"), 3000, 1);
    assert!(
        clear.reflectance > 0.05 && clear.transmittance > 0.3,
        "{clear:?}"
    );
    assert_eq!(clear.paths_cut, 0);
    assert!(
        (clear.reflectance + clear.transmittance - 1.0).abs() < 2e-3,
        "{clear:?}"
    );
    let murky = measure(
        &slab,
        &shader("[foam]\nplateau_width = 0.02\n[physical]\nabsorption = [5.0, 5.0, 5.0]\n"),
        3000,
        1,
    );
    assert!(murky.reflectance + murky.transmittance < 0.99, "{murky:?}");
}

/// Diffusion: `1/T` is linear in the thickness, and ray optics has no length scale, so
/// a foam twice the size (bubbles, border width, slab) transmits the same at the same
/// `L/d`.
#[test]
fn transmission_follows_diffusion_and_has_no_length_scale() {
    let base = SlabFoam::lattice(0.6, 4);
    let d = base.diameter();
    let sh = shader("[foam]\nplateau_width = 0.02\n");
    let mut pts = vec![];
    for l in [4.0, 8.0, 16.0, 32.0] {
        let slab = SlabFoam {
            thickness: l * d,
            width: 5.0 * d,
            ..base
        };
        let m = measure(&slab, &sh, 3000, 9);
        pts.push((slab.extent(), m.transmittance, m.transmittance_error));
    }
    let fit = fit_transport(&pts);
    assert!(fit.slope > 0.0, "{fit:?}");
    // Linear within the noise: the weighted fit explains nearly all of the variation.
    assert!(fit.r_squared > 0.98, "{fit:?} {pts:?}");
    for &(l, t, e) in &pts {
        let predicted = 1.0 / (fit.slope * l + fit.intercept);
        assert!(
            (predicted - t).abs() < 4.0 * e + 0.01,
            "L {l}: {t} vs {predicted}"
        );
    }
    // Twice the size.
    let slab = SlabFoam {
        thickness: 8.0 * d,
        width: 5.0 * d,
        ..base
    };
    let big_sh = shader("[foam]\nplateau_width = 0.04\n");
    let small = measure(&slab, &sh, 3000, 11);
    let big = measure(&slab.scaled(2.0), &big_sh, 3000, 11);
    let tol = 3.0 * (small.transmittance_error.powi(2) + big.transmittance_error.powi(2)).sqrt();
    assert!(
        (small.transmittance - big.transmittance).abs() < tol,
        "{small:?} vs {big:?}"
    );
}

/// Lights are small discs reached both by shadow rays and by paths that bounce into
/// them; the two share each light by multiple importance sampling. Under directional
/// lights of intensity `I` at angle `θ` from the vertical, a diffuse floor of albedo `a`
/// must show `a Σ I cos θ` (foam's convention: a white plane facing a light shows `I`),
/// neither twice that (both strategies counted whole) nor less.
#[test]
fn a_diffuse_floor_shows_its_albedo_times_the_light_by_both_strategies() {
    let g = GeometryFrame {
        clip_offsets: vec![0],
        objects: vec![foam_core::GeomObject {
            name: "floor".into(),
            shape: foam_core::Shape::Plane(foam_core::Plane {
                point: Vec3::zeros(),
                normal: Vec3::y(),
            }),
            visible: true,
        }],
        ..Default::default()
    };
    let tilt = 30f64.to_radians();
    let view = View {
        lights: vec![
            Light::Directional {
                direction: Vec3::new(tilt.sin(), -tilt.cos(), 0.0),
                intensity: [1.0, 0.5, 0.25],
                angle_deg: None,
            },
            // A second, weaker lamp at 60°: one light is picked per vertex, in
            // proportion to intensity, and the estimate must still be the sum.
            Light::Directional {
                direction: Vec3::new(0.0, -0.5, -(0.75f64.sqrt())),
                intensity: [0.2, 0.2, 0.2],
                angle_deg: None,
            },
        ],
        environment: [0.0; 3],
        camera: foam_scene::Camera {
            position: Vec3::new(0.0, 2.0, 0.0),
            look_at: Vec3::zeros(),
            up: Vec3::z(),
            fov_y_deg: 30.0,
        },
        ..foam_view(16, 16, 64)
    };
    let sh = shader("[material.floor]\ncolor = [0.8, 0.8, 0.8]\n");
    let out = render(&g, &view, &sh, &|_, _| {});
    let m = mean(&out);
    for (k, i) in [1.0, 0.5, 0.25].iter().enumerate() {
        let want = 0.8 * (i * tilt.cos() + 0.2 * 0.5);
        assert!(
            (m[k] - want).abs() < 0.02 * want,
            "channel {k}: {} vs {want}",
            m[k]
        );
    }
}
