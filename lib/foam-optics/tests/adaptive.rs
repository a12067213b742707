//! Adaptive sampling (`image.noise_threshold`): a pixel's stopping decision reads only its
//! own samples (the same bytes for any thread count), noisy pixels take more samples than
//! flat ones, the error it leaves is the threshold's, and with the threshold off, or for
//! the paper's model, the image keeps its bytes.

use foam_core::GeometryFrame;
use foam_optics::{render, RenderOutput, DARK_FLOOR};
use foam_scene::{Adaptive, Shader, View};
use foam_testkit::synthetic::{foam_view, halved, jammed_foam, relative_rmse};

fn shader(model: &str) -> Shader {
    Shader::parse(
        &format!("format = \"foam.shader/1\"\nmodel = \"{model}\"\n"),
        "test-shader.toml",
    )
    .unwrap()
}

fn adaptive_view(w: u32, h: u32, max: u32, noise_threshold: f64, min_samples: u32) -> View {
    View {
        adaptive: Adaptive {
            noise_threshold,
            min_samples,
        },
        ..foam_view(w, h, max)
    }
}

/// [`foam_view`] lit by a bright sky alone: no light whose highlight in a film a few paths
/// in thousands find (those carry most of such a pixel, and neither a sample variance of
/// a few dozen paths nor a reference of thousands settles them; BENCHMARKS.md).
fn sky_view(w: u32, h: u32, samples: u32) -> View {
    View {
        lights: vec![],
        environment: [0.8, 0.85, 0.9],
        ..foam_view(w, h, samples)
    }
}

fn on_threads(threads: usize, f: impl FnOnce() -> RenderOutput + Send) -> RenderOutput {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

fn mean_samples(img: &RenderOutput, keep: impl Fn(usize) -> bool) -> f64 {
    let kept: Vec<u32> = (0..img.samples.len())
        .filter(|&i| keep(i))
        .map(|i| img.samples[i])
        .collect();
    kept.iter().map(|&n| n as f64).sum::<f64>() / kept.len() as f64
}

#[test]
fn adaptive_images_are_bit_identical_for_any_thread_count() {
    let g = jammed_foam(400, 11);
    let view = adaptive_view(40, 30, 128, 0.05, 8);
    let sh = shader("physical");
    let run = |threads| on_threads(threads, || render(&g, &view, &sh, &|_, _| {}));
    let (a, b) = (run(1), run(3));
    assert_eq!(a, b, "every AOV, the sample counts, variances and stats");
    let (lo, hi) = (a.samples.iter().min(), a.samples.iter().max());
    assert_eq!(
        (lo, hi),
        (Some(&8), Some(&128)),
        "some stop at once, some never"
    );
    assert_eq!(
        a.stats.primary_rays,
        a.samples.iter().map(|&n| n as u64).sum::<u64>()
    );
}

/// Pixels that see the constant environment straight away have no variance and stop at
/// `min_samples`; pixels of foam take many more.
#[test]
fn noisy_pixels_take_more_samples_than_flat_ones() {
    let g = jammed_foam(700, 3);
    let out = render(
        &g,
        &adaptive_view(48, 36, 512, 0.05, 16),
        &shader("physical"),
        &|_, _| {},
    );
    let sky: Vec<usize> = (0..out.alpha.len())
        .filter(|&i| out.alpha[i] == 0.0)
        .collect();
    assert!(
        sky.len() > 20,
        "some pixels see only the sky: {}",
        sky.len()
    );
    for &i in &sky {
        assert_eq!(out.samples[i], 16, "pixel {i}");
        assert_eq!(out.variance[i], [0.0; 3], "pixel {i}");
    }
    let foam = mean_samples(&out, |i| out.alpha[i] == 1.0);
    eprintln!("foam pixels: {foam:.1} samples on average, the sky 16");
    assert!(foam > 4.0 * 16.0, "{foam}");
}

/// Against a reference of 4096 uniform samples a pixel (on streams of its own, its own
/// relative error about 0.015), under a bright sky, the adaptive image's relative RMS error
/// is below the threshold and not far below (the threshold bounds each pixel's estimated
/// standard error, which overestimates its channels' mean's and what stratification
/// leaves; the sky's pixels have none), and below uniform sampling's with the same number
/// of samples in all.
#[test]
fn the_error_left_is_the_thresholds_and_below_uniform_sampling_at_equal_cost() {
    let g = jammed_foam(700, 3);
    let (w, h) = (24, 18);
    let sh = Shader::parse(
        "format = \"foam.shader/1\"\nmodel = \"physical\"\n[foam]\ninterference = true\n",
        "test-shader.toml",
    )
    .unwrap();
    let fine = render(&g, &sky_view(2 * w, 2 * h, 1024), &sh, &|_, _| {});
    let reference = halved(&fine.rgb, w, h);
    for threshold in [0.1, 0.05] {
        let view = View {
            adaptive: Adaptive {
                noise_threshold: threshold,
                min_samples: 16,
            },
            ..sky_view(w, h, 1024)
        };
        let img = render(&g, &view, &sh, &|_, _| {});
        let error = relative_rmse(&img.rgb, &reference, DARK_FLOOR);
        let spp = img.stats.primary_rays as f64 / (w * h) as f64;
        let uniform = render(&g, &sky_view(w, h, spp.round() as u32), &sh, &|_, _| {});
        let uniform_error = relative_rmse(&uniform.rgb, &reference, DARK_FLOOR);
        eprintln!(
            "threshold {threshold}: relative RMSE {error:.4} at {spp:.1} samples/px; \
             uniform at as many {uniform_error:.4}"
        );
        assert!(
            error > 0.2 * threshold && error < threshold,
            "{error} against {threshold}"
        );
        assert!(error < uniform_error, "{error} vs {uniform_error}");
    }
}

/// Off (`noise_threshold = 0`, whatever `min_samples`), the physical model's image is the
/// one of uniform sampling, to the byte: the hash is the one the image had before adaptive
/// sampling existed (`light_size.rs` holds the same frame to it).
#[test]
fn off_the_image_keeps_its_bytes() {
    let g = jammed_foam(300, 3);
    let out = render(
        &g,
        &adaptive_view(24, 24, 4, 0.0, 2),
        &shader("physical"),
        &|_, _| {},
    );
    let hash = out
        .rgb
        .iter()
        .flatten()
        .fold(0u64, |h, x| foam_core::mix64(h ^ x.to_bits() as u64));
    assert_eq!(hash, 0x22e9_49ae_777d_2e06, "{hash:#018x}");
    assert!(out.samples.iter().all(|&n| n == 4));
}

/// The paper's shader and the debug views ignore the threshold: the same image, to the
/// byte, as without it.
#[test]
fn the_other_models_ignore_the_threshold() {
    let g: GeometryFrame = jammed_foam(300, 3);
    for model in ["kueck2002", "normals", "classify"] {
        let sh = shader(model);
        let on = render(&g, &adaptive_view(24, 24, 16, 0.5, 2), &sh, &|_, _| {});
        let off = render(&g, &foam_view(24, 24, 16), &sh, &|_, _| {});
        assert_eq!(on, off, "{model}");
    }
}
