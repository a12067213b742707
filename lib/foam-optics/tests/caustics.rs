//! `[physical] caustics = false` (docs/model.md §10): a path that has bounced off an object
//! no longer takes a light it reaches through a film's mirror reflection. Those caustics
//! are all that is dropped: the same paths are walked with the same random numbers, so
//! each sample loses its last term or nothing, and the floor round a foam keeps its mean
//! but not its specks. What the furnace needs, a constant environment met after any chain,
//! stays.

use foam_core::GeometryFrame;
use foam_optics::{render, RenderOutput};
use foam_scene::{Shader, View};
use foam_testkit::synthetic::{foam_view, jammed_foam};

fn shader(caustics: bool, materials: &str) -> Shader {
    Shader::parse(
        &format!(
            "format = \"foam.shader/1\"\nmodel = \"physical\"\n\
             [physical]\ncaustics = {caustics}\n{materials}"
        ),
        "test-shader.toml",
    )
    .unwrap()
}

/// The pixels whose first hit is the floor (its normal is `+y`, exactly).
fn floor_pixels(out: &RenderOutput) -> Vec<usize> {
    (0..out.rgb.len())
        .filter(|&i| out.normal[i] == [0.0, 1.0, 0.0])
        .collect()
}

fn brightness(p: &[f32; 3]) -> f64 {
    p.iter().map(|&c| c as f64).sum::<f64>() / 3.0
}

/// The floor of the synthetic foam under its two lights, both ways. Every pixel is at most
/// what it is with caustics (exactly: a sample only loses a term), the sky is untouched,
/// and on the floor the mean drops by a few per cent while the variance of the pixels'
/// values falls many times.
#[test]
fn without_caustics_the_floor_keeps_its_mean_and_loses_its_specks() {
    let g = jammed_foam(400, 5);
    let view = foam_view(40, 40, 64);
    let on = render(&g, &view, &shader(true, ""), &|_, _| {});
    let off = render(&g, &view, &shader(false, ""), &|_, _| {});
    for (a, b) in on.rgb.iter().zip(&off.rgb) {
        for k in 0..3 {
            assert!(b[k] <= a[k], "{b:?} above {a:?}");
        }
    }
    for i in (0..on.rgb.len()).filter(|&i| on.alpha[i] == 0.0) {
        assert_eq!(on.rgb[i], off.rgb[i], "the sky at {i}");
    }
    let floor = floor_pixels(&on);
    assert_eq!(floor, floor_pixels(&off));
    assert!(floor.len() > 200, "the floor is in view: {}", floor.len());
    let mean = |o: &RenderOutput| {
        floor.iter().map(|&i| brightness(&o.rgb[i])).sum::<f64>() / floor.len() as f64
    };
    let variance = |o: &RenderOutput| {
        floor
            .iter()
            .map(|&i| brightness(&o.variance[i]))
            .sum::<f64>()
            / floor.len() as f64
    };
    let (m_on, m_off) = (mean(&on), mean(&off));
    let (v_on, v_off) = (variance(&on), variance(&off));
    assert!(m_off < m_on, "caustics were dropped: {m_off} vs {m_on}");
    // Measured: 4.9 %, of the order of this 64-sample mean's own noise; 0.42 % on the
    // slant shot's slope (BENCHMARKS.md, "Caustics off").
    assert!(
        m_off > 0.9 * m_on,
        "the bias is a few per cent: {m_off} vs {m_on}"
    );
    // Measured: 65 times lower.
    assert!(
        v_off < 0.1 * v_on,
        "the specks are gone: variance {v_off} vs {v_on}"
    );
}

/// Without lights, in a uniform environment over a white floor, the foam still vanishes
/// with caustics off: the environment a path meets after the floor and a film's
/// reflection is no light and is kept. And without films there is nothing to drop: a
/// floor alone under the lights keeps its bytes.
#[test]
fn without_caustics_the_furnace_holds_and_a_bare_floor_keeps_its_bytes() {
    let env = [0.4, 0.4, 0.4];
    let white = "[material.floor]\ncolor = [1.0, 1.0, 1.0]\n";
    let g = jammed_foam(700, 3);
    let view = View {
        lights: vec![],
        environment: env,
        ..foam_view(32, 32, 2)
    };
    let out = render(&g, &view, &shader(false, white), &|_, _| {});
    assert!(out.stats.object_hits > 0 && out.stats.scatterings > 1000);
    for p in &out.rgb {
        for k in 0..3 {
            assert!((p[k] as f64 - env[k]).abs() < 1e-6, "{p:?}");
        }
    }
    let mut bare = GeometryFrame {
        objects: g.objects.clone(),
        clip_offsets: vec![0],
        ..Default::default()
    };
    bare.objects.truncate(1);
    let view = foam_view(24, 24, 4);
    let on = render(&bare, &view, &shader(true, white), &|_, _| {});
    let off = render(&bare, &view, &shader(false, white), &|_, _| {});
    assert!(on.stats.object_hits > 0);
    assert_eq!(on.rgb, off.rgb);
}
