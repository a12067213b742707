//! The HDR environment map as a light of the physical model (docs/model.md §10): its
//! sampling distribution against its own density, a small bright sun over a diffuse floor
//! against the irradiance the map's texels give, with and without sampling the map, the
//! furnace under a map of one value, and the same bytes for any thread count.

use foam_core::{GeomObject, GeometryFrame, Plane, Ray, Shape, Vec3};
use foam_optics::environment::{Environment, LatLongMap, MapDistribution};
use foam_optics::integrator::physical::PathTracer;
use foam_optics::integrator::Integrator;
use foam_optics::scene::Scratch;
use foam_optics::{render_in, RenderOutput, RenderScene};
use foam_scene::{Light, Shader, View};
use foam_testkit::synthetic::{floor_view, foam_view, jammed_foam};
use std::f64::consts::{PI, TAU};

fn shader(text: &str) -> Shader {
    Shader::parse(
        &format!("format = \"foam.shader/1\"\nmodel = \"physical\"\n{text}"),
        "test-shader.toml",
    )
    .unwrap()
}

/// A map with no pattern: smooth variation, a black patch (cells with four black corners
/// are never drawn) and a bright spot.
fn patchy_map() -> LatLongMap {
    let (w, h) = (24, 13);
    let texels = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| {
            if (3..7).contains(&i) && (4..8).contains(&j) {
                return [0.0; 3];
            }
            let v = 1.0 + 0.5 * ((i * 7 + j * 3) % 5) as f32;
            let spot = if (i, j) == (15, 3) { 200.0 } else { 0.0 };
            [v + spot, 0.5 * v, 2.0 * v + spot]
        })
        .collect();
    LatLongMap::new(w, h, texels).unwrap()
}

/// The world direction with `cos θ` from +y and longitude `φ`.
fn direction(cos_t: f64, phi: f64) -> Vec3 {
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    Vec3::new(phi.sin() * sin_t, cos_t, -phi.cos() * sin_t)
}

/// The density's integral over the sphere on an equal-area grid of `n × 2n` points
/// (uniform in `cos θ` and `φ`) over the cells `[c0, c1] × [p0, p1]`.
fn integral(d: &MapDistribution, (c0, c1): (f64, f64), (p0, p1): (f64, f64), n: usize) -> f64 {
    let (dc, dp) = ((c1 - c0) / n as f64, (p1 - p0) / (2 * n) as f64);
    let mut sum = 0.0;
    for a in 0..n {
        for b in 0..2 * n {
            let dir = direction(c0 + (a as f64 + 0.5) * dc, p0 + (b as f64 + 0.5) * dp);
            sum += d.pdf(&dir);
        }
    }
    sum * dc * dp
}

/// The density is one over the sphere, and directions are drawn by it: a chi-square test of
/// 400 000 draws in 512 bins of equal solid angle in the world (not aligned with the map's
/// texels, which are turned by 30°), against the bins' integrals of the density. Each draw
/// also gives its own density and the map's radiance along it.
#[test]
fn the_map_is_sampled_by_its_own_density() {
    let env = Environment::with_map(patchy_map(), 2.0, 30.0);
    let m = env.map.as_ref().unwrap();
    let d = MapDistribution::new(m).unwrap();
    let whole = integral(&d, (-1.0, 1.0), (0.0, TAU), 1000);
    eprintln!("the density over the sphere: {whole}");
    assert!((whole - 1.0).abs() < 2e-3, "{whole}");
    // The black patch (map frame: columns 3-6, rows 4-7; the cells between columns 3 and
    // 6, rows 4 and 7) is never drawn.
    let (ncos, nphi) = (16, 32);
    let mut counts = vec![0u64; ncos * nphi];
    let mut rng = foam_core::Rng::seed_from_u64(5);
    let draws = 400_000;
    for _ in 0..draws {
        let s = d.sample(rng.next_f64(), rng.next_f64());
        assert!((s.dir.norm() - 1.0).abs() < 1e-12);
        let again = d.pdf(&s.dir);
        assert!((s.pdf - again).abs() <= 1e-9 * again, "{s:?} vs {again}");
        assert_eq!(s.radiance, env.radiance(&s.dir));
        assert!(s.pdf > 0.0);
        let a = (((1.0 - s.dir.y) / 2.0 * ncos as f64) as usize).min(ncos - 1);
        let phi = s.dir.x.atan2(-s.dir.z).rem_euclid(TAU);
        let b = ((phi / TAU * nphi as f64) as usize).min(nphi - 1);
        counts[a * nphi + b] += 1;
    }
    let (mut chi2, mut bins) = (0.0, 0);
    let (mut pooled_count, mut pooled_expected) = (0.0, 0.0);
    for a in 0..ncos {
        for b in 0..nphi {
            let cos = (
                1.0 - 2.0 * (a + 1) as f64 / ncos as f64,
                1.0 - 2.0 * a as f64 / ncos as f64,
            );
            let phi = (
                TAU * b as f64 / nphi as f64,
                TAU * (b + 1) as f64 / nphi as f64,
            );
            let expected = draws as f64 * integral(&d, cos, phi, 24);
            let count = counts[a * nphi + b] as f64;
            // Bins expected to hold few draws are pooled (the chi-square needs about 5).
            if expected < 20.0 {
                pooled_count += count;
                pooled_expected += expected;
                continue;
            }
            chi2 += (count - expected).powi(2) / expected;
            bins += 1;
        }
    }
    if pooled_expected > 0.0 {
        chi2 += (pooled_count - pooled_expected).powi(2) / pooled_expected.max(1.0);
        bins += 1;
    }
    // Mean `bins - 1`, standard deviation `√(2 (bins - 1))`: a 6 σ bound.
    let dof = (bins - 1) as f64;
    eprintln!("chi-square {chi2:.1} over {dof} degrees of freedom");
    assert!(bins > 400, "{bins}");
    assert!(chi2 < dof + 6.0 * (2.0 * dof).sqrt(), "{chi2} over {dof}");
    // A black map has nothing to draw.
    let black = LatLongMap::new(4, 3, vec![[0.0; 3]; 12]).unwrap();
    let black = Environment::with_map(black, 1.0, 0.0);
    assert!(MapDistribution::new(black.map.as_ref().unwrap()).is_none());
}

const W: usize = 64;
/// Odd, so that a row of texels lies on the horizon and no cell straddles it.
const H: usize = 33;

/// A small bright sun (2 × 2 texels, about 0.01 sr) 37° from the zenith in a dim sky
/// over a dimmer ground; colours differ per channel.
fn sun_map() -> LatLongMap {
    let texels = (0..H)
        .flat_map(|j| (0..W).map(move |i| (i, j)))
        .map(|(i, j)| {
            if (10..12).contains(&i) && (6..8).contains(&j) {
                [3000.0, 2800.0, 2500.0]
            } else if j <= H / 2 {
                [0.04, 0.05, 0.08]
            } else {
                [0.02, 0.02, 0.02]
            }
        })
        .collect();
    LatLongMap::new(W, H, texels).unwrap()
}

/// The irradiance the map gives a surface facing +y, `∫ L cos θ dω` over the upper
/// hemisphere, exactly for the map's bilinear blend of its texels: on the cell between
/// rows `θ₀` and `θ₁` (`t` from 0 to 1 across it) the radiance is `(1 - t) L₀ + t L₁`,
/// `L₀`, `L₁` linear in `φ` along the rows, so a row of cells gives
/// `Δφ Σᵢ (A₀ (L₀ᵢ + L₀ᵢ₊₁)/2 + A₁ (L₁ᵢ + L₁ᵢ₊₁)/2)` with `A₁ = ∫ t cos θ sin θ dθ` and
/// `A₀ = ∫ (1 - t) cos θ sin θ dθ`. The sum over `i` of each pair is twice the row's sum.
/// A turn about +y does not change it.
fn irradiance_from_texels(map: &LatLongMap) -> [f64; 3] {
    let dt = PI / (H - 1) as f64;
    let dp = TAU / W as f64;
    let row_sum = |j: usize| -> [f64; 3] {
        let mut s = [0.0; 3];
        for t in &map.texels()[j * W..(j + 1) * W] {
            for k in 0..3 {
                s[k] += t[k] as f64;
            }
        }
        s
    };
    // ∫ cos sin dθ = sin²/2; ∫ θ cos sin dθ = sin(2θ)/8 - θ cos(2θ)/4.
    let i0 = |a: f64, b: f64| 0.5 * (b.sin().powi(2) - a.sin().powi(2));
    let i1 = |x: f64| (2.0 * x).sin() / 8.0 - x * (2.0 * x).cos() / 4.0;
    let mut e = [0.0; 3];
    for j in 0..(H - 1) / 2 {
        let (a, b) = (dt * j as f64, dt * (j + 1) as f64);
        let whole = i0(a, b);
        let a1 = (i1(b) - i1(a) - a * whole) / dt;
        let a0 = whole - a1;
        let (r0, r1) = (row_sum(j), row_sum(j + 1));
        for k in 0..3 {
            e[k] += dp * (a0 * r0[k] + a1 * r1[k]);
        }
    }
    e
}

/// A white (or `albedo`) Lambertian floor through the origin, facing +y, nothing else.
fn floor_only() -> GeometryFrame {
    GeometryFrame {
        clip_offsets: vec![0],
        objects: vec![GeomObject {
            name: "floor".into(),
            shape: Shape::Plane(Plane {
                point: Vec3::zeros(),
                normal: Vec3::y(),
            }),
            visible: true,
        }],
        ..Default::default()
    }
}

/// `pixels` pixels of `samples` paths each, every path from straight above a point of the
/// floor: each pixel's mean radiance (red, green, blue).
fn floor_pixels(tracer: &PathTracer, pixels: u64, samples: u64) -> Vec<[f64; 3]> {
    let mut s = Scratch::default();
    (0..pixels)
        .map(|p| {
            let mut sum = [0.0; 3];
            for k in 0..samples {
                let x = (p % 64) as f64 * 0.01 + k as f64 * 1e-4;
                let z = (p / 64) as f64 * 0.01;
                let ray = Ray::new(Vec3::new(x, 1.0, z), -Vec3::y());
                let out = tracer.trace(&ray, (p << 20) ^ k, &mut s);
                for (acc, c) in sum.iter_mut().zip(out.rgb.0) {
                    *acc += c;
                }
            }
            sum.map(|c| c / samples as f64)
        })
        .collect()
}

/// The mean of the pixels and its standard error, and the pixels' variance, per channel.
fn statistics(px: &[[f64; 3]]) -> [(f64, f64, f64); 3] {
    let n = px.len() as f64;
    std::array::from_fn(|c| {
        let mean = px.iter().map(|p| p[c]).sum::<f64>() / n;
        let var = px.iter().map(|p| (p[c] - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, (var / n).sqrt(), var)
    })
}

/// A small bright sun in a dim map over a white diffuse floor: the floor shows the
/// irradiance the map's texels give it, over π, whether next-event estimation samples the
/// map or not (both unbiased: within 4 standard errors of the mean over 16 384 paths, and
/// 1 % of the value, the sun is most of it), and sampling the map makes each pixel's
/// variance at least 10 times smaller. Beside a lamp, the floor shows the sum of both.
#[test]
fn a_small_sun_lights_a_diffuse_floor_with_the_maps_irradiance() {
    let env = Environment::with_map(sun_map(), 1.0, 25.0);
    let e = irradiance_from_texels(&sun_map());
    let want = e.map(|x| x / PI);
    let g = floor_only();
    let sh = shader("[material.floor]\ncolor = [1.0, 1.0, 1.0]\n");
    let view = floor_view(vec![], 16, 16);
    let scene = RenderScene::new(&g, &view, &sh, env.clone());
    let sampled = statistics(&floor_pixels(&PathTracer::new(&scene, &sh), 256, 64));
    let blind = PathTracer::new(&scene, &sh).without_environment_sampling();
    let blind = statistics(&floor_pixels(&blind, 256, 64));
    for c in 0..3 {
        for (how, (mean, se, _)) in [("sampled", sampled[c]), ("not sampled", blind[c])] {
            let error = (mean - want[c]) / want[c];
            eprintln!(
                "channel {c}, map {how}: {mean:.4} ± {se:.4} against {:.4} ({:+.3} %)",
                want[c],
                100.0 * error
            );
            assert!(
                (mean - want[c]).abs() < 4.0 * se,
                "channel {c}, {how}: {mean} ± {se} vs {}",
                want[c]
            );
        }
        assert!(((sampled[c].0 - want[c]) / want[c]).abs() < 0.01);
        let ratio = blind[c].2 / sampled[c].2;
        eprintln!("channel {c}: the pixels' variance is {ratio:.0} times lower sampled");
        assert!(ratio >= 10.0, "channel {c}: {ratio}");
    }
    // With a lamp of intensity I at 30° from the zenith the floor shows I cos 30° more.
    let tilt = 30f64.to_radians();
    let lamp = vec![Light::Directional {
        direction: Vec3::new(tilt.sin(), -tilt.cos(), 0.0),
        intensity: [20.0, 10.0, 5.0],
        angle_deg: None,
    }];
    let view = floor_view(lamp, 16, 16);
    let scene = RenderScene::new(&g, &view, &sh, env);
    let both = statistics(&floor_pixels(&PathTracer::new(&scene, &sh), 256, 64));
    for (c, i) in [20.0, 10.0, 5.0].into_iter().enumerate() {
        let want = want[c] + i * tilt.cos();
        let (mean, se, _) = both[c];
        eprintln!("channel {c}, map and lamp: {mean:.4} ± {se:.4} against {want:.4}");
        assert!((mean - want).abs() < 4.0 * se, "{mean} ± {se} vs {want}");
    }
}

/// The mean of `out`'s pixels where `keep(alpha)`, its standard error, and how many.
fn mean_where(out: &RenderOutput, keep: impl Fn(f32) -> bool) -> ([f64; 3], [f64; 3], usize) {
    let px: Vec<[f64; 3]> = out
        .rgb
        .iter()
        .zip(&out.alpha)
        .filter(|(_, &a)| keep(a))
        .map(|(p, _)| p.map(|c| c as f64))
        .collect();
    let s = statistics(&px);
    (s.map(|x| x.0), s.map(|x| x.1), px.len())
}

/// The furnace under a map of one value: the foam and a white floor vanish into it, as
/// under the constant environment (docs/model.md §10), now through next-event estimation
/// of the map and the paths that leave, shared by the balance heuristic: the sum is the
/// environment on average (no longer exactly per path: a shadow ray brings part of it). A
/// camera ray that leaves at once brings exactly the environment.
#[test]
fn furnace_a_foam_vanishes_under_a_uniform_map() {
    let env = [0.3, 0.5, 0.8];
    let map = LatLongMap::new(8, 5, vec![env.map(|c| c as f32); 40]).unwrap();
    let g = jammed_foam(700, 3);
    let sh = shader("[material.floor]\ncolor = [1.0, 1.0, 1.0]\n");
    let view = View {
        lights: vec![],
        ..foam_view(40, 40, 4)
    };
    let out = render_in(
        &g,
        &view,
        &sh,
        Environment::with_map(map, 1.0, 40.0),
        &|_, _| {},
    );
    // No lights: every shadow ray went to the map.
    assert!(out.stats.shadow_rays > 1000, "{:?}", out.stats);
    assert!(out.stats.plateau_borders > 100 && out.stats.object_hits > 0);
    assert_eq!(out.stats.paths_cut, 0);
    let (sky, _, n) = mean_where(&out, |a| a == 0.0);
    assert!(n > 20, "some pixels see the sky: {n}");
    for k in 0..3 {
        assert!((sky[k] - env[k]).abs() < 1e-6, "{sky:?}");
    }
    let (m, se, n) = mean_where(&out, |a| a > 0.0);
    assert!(n > 800, "the foam and floor fill the frame: {n}");
    for k in 0..3 {
        eprintln!("channel {k}: {:.5} ± {:.5} against {}", m[k], se[k], env[k]);
        assert!((m[k] - env[k]).abs() < 4.0 * se[k], "{m:?} ± {se:?}");
        assert!(se[k] < 0.01 * env[k], "{se:?}");
    }
}

#[test]
fn the_map_lit_image_is_bit_identical_for_any_thread_count() {
    let g = jammed_foam(400, 11);
    let view = foam_view(48, 32, 2);
    let sh = shader("[foam]\ninterference = true\n");
    let run = |threads| {
        let env = Environment::with_map(sun_map(), 0.5, 70.0);
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render_in(&g, &view, &sh, env, &|_, _| {}))
    };
    let (a, b) = (run(1), run(3));
    let bits =
        |o: &RenderOutput| -> Vec<u32> { o.rgb.iter().flatten().map(|x| x.to_bits()).collect() };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.stats, b.stats);
    assert!(a.stats.shadow_rays > 0);
}
