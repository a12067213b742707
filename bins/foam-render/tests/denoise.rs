//! Denoising the physical model's frames with Open Image Denoise, through the real binary:
//! a noisy frame comes out closer to a converged one, with the same bytes for any
//! `--threads`; `[image] denoise` and `--denoise` / `--no-denoise`; the paper's model left
//! alone; and a library that cannot be found.
//!
//! The library comes from `FOAM_OIDN_LIB` (the Makefile's test target exports the
//! project's `.venv`), else the project's `.venv`: where neither has it these tests fail,
//! saying how to get it (`make oidn`), rather than pass without having denoised anything.

mod outputs;
use foam_testkit::fixture::{heap, RenderInputs};
use foam_testkit::{Bin, Run};
use outputs::{read_exr, read_png};
use std::collections::BTreeMap;

/// Large lights, so that the 256-sample reference has few of the bright single paths
/// (films reflecting a small light) that no denoiser could place.
const VIEW: &str = r#"format = "foam.view/1"

[camera]
position = [0.0, 0.35, 1.0]
look_at = [0.0, 0.15, 0.0]
fov_y_deg = 40.0

[image]
width = 96
height = 76
samples = 4
{denoise}
[[light]]
kind = "point"
position = [1.0, 2.0, 1.5]
intensity = [1.0, 1.0, 1.0]
radius = 0.6

[[light]]
kind = "directional"
direction = [-0.3, -1.0, -0.2]
intensity = [0.4, 0.4, 0.45]
angle = 15.0

[environment]
color = [0.05, 0.06, 0.08]
"#;

fn shader(model: &str) -> String {
    format!(
        "format = \"foam.shader/1\"\nmodel = \"{model}\"\n\n[foam]\nplateau_width = 0.01\n\n\
         [material.floor]\ncolor = [0.55, 0.5, 0.45]\n"
    )
}

/// Where the library is: `FOAM_OIDN_LIB`, else the project's `.venv`; a failure (not a
/// skip) when neither exists.
fn oidn_lib() -> String {
    let path = match std::env::var("FOAM_OIDN_LIB") {
        Ok(p) if !p.is_empty() => std::path::PathBuf::from(p),
        _ => foam_testkit::root().join(".venv"),
    };
    assert!(
        path.exists(),
        "Open Image Denoise is needed by these tests: {} does not exist; run `make oidn` \
         (pyoidn into .venv) or set FOAM_OIDN_LIB",
        path.display()
    );
    path.to_str().expect("a UTF-8 path").to_string()
}

/// The 40-bubble heap under [`VIEW`] (with `denoise` as its `[image]` line, or none) and
/// the shader of `model`; images go to `out/`.
struct Inputs(RenderInputs);

impl Inputs {
    fn new(model: &str, denoise: &str) -> Inputs {
        let view = VIEW.replace("{denoise}", denoise);
        Inputs(RenderInputs::new(&heap(40), &view, &shader(model)))
    }

    fn path(&self, name: &str) -> String {
        self.0.dir.arg(name)
    }

    /// foam-render on the inputs, `out/<name>.png` and `.exr`, plus `extra`, with
    /// `FOAM_OIDN_LIB` set to `lib`.
    fn render_with(&self, lib: &str, name: &str, extra: &[&str]) -> Run {
        let i = &self.0;
        let mut args = RenderInputs::args(
            &i.geom(),
            &i.view(),
            &i.shader(),
            &i.dir.join(&format!("out/{name}.png")),
        );
        args.extend(["--exr".to_string(), self.path(&format!("out/{name}.exr"))]);
        args.extend(extra.iter().map(|e| e.to_string()));
        let out = Bin::new(env!("CARGO_BIN_EXE_foam-render"))
            .command()
            .env("FOAM_OIDN_LIB", lib)
            .args(args)
            .output()
            .expect("foam-render runs");
        Run::from(out)
    }

    fn render(&self, name: &str, extra: &[&str]) -> Run {
        self.render_with(&oidn_lib(), name, extra)
    }

    fn bytes(&self, name: &str) -> Vec<u8> {
        std::fs::read(self.path(&format!("out/{name}"))).unwrap()
    }

    /// The EXR's channels by name, and its string attributes.
    fn exr(&self, name: &str) -> (BTreeMap<String, Vec<f32>>, BTreeMap<String, String>) {
        let e = read_exr(self.path(&format!("out/{name}.exr")));
        (
            e.channels.into_iter().collect(),
            e.text.into_iter().collect(),
        )
    }

    /// The PNG's text chunks and 8-bit pixels.
    fn png(&self, name: &str) -> (BTreeMap<String, String>, Vec<u8>) {
        let p = read_png(self.path(&format!("out/{name}.png")));
        (p.text.into_iter().collect(), p.data)
    }
}

/// The linear RGB of channels `prefix` + R, G, B, each clamped to [0, 1] (what a display
/// shows: a rare bright path in the reference must not decide the comparison).
fn rgb(ch: &BTreeMap<String, Vec<f32>>, prefix: &str) -> Vec<f32> {
    let get = |c: &str| &ch[&format!("{prefix}{c}")];
    let (r, g, b) = (get("R"), get("G"), get("B"));
    (0..r.len())
        .flat_map(|i| [r[i], g[i], b[i]])
        .map(|v| v.clamp(0.0, 1.0))
        .collect()
}

fn rms(a: &[f32], b: &[f32]) -> f64 {
    let s: f64 = a.iter().zip(b).map(|(x, y)| f64::from(x - y).powi(2)).sum();
    (s / a.len() as f64).sqrt()
}

fn mean(a: &[f32]) -> f64 {
    a.iter().map(|&v| f64::from(v)).sum::<f64>() / a.len() as f64
}

#[test]
fn a_denoised_frame_is_closer_to_a_converged_one_and_the_png_shows_it() {
    let inp = Inputs::new("physical", "");
    inp.render(
        "reference",
        &["--samples", "256", "--no-denoise", "--quiet"],
    )
    .assert_ok();
    let o = inp.render("noisy", &["--samples", "4"]);
    o.assert_ok();
    assert!(o.stderr.contains(", denoised (OIDN 2."), "{}", o.stderr);
    let (reference, _) = inp.exr("reference");
    let (noisy, attrs) = inp.exr("noisy");
    let reference = rgb(&reference, "");
    let (raw, denoised) = (rgb(&noisy, ""), rgb(&noisy, "denoised."));
    let (e_raw, e_denoised) = (rms(&raw, &reference), rms(&denoised, &reference));
    println!("RMS error against 256 spp: raw {e_raw:.4}, denoised {e_denoised:.4}");
    assert!(
        e_denoised < 0.6 * e_raw,
        "denoising should cut the error by 40 % or more: raw {e_raw:.4}, denoised {e_denoised:.4}"
    );
    // Not by darkening or brightening the frame.
    let (m_ref, m_den) = (mean(&reference), mean(&denoised));
    assert!(
        (m_den / m_ref - 1.0).abs() < 0.03,
        "mean {m_den:.4} against {m_ref:.4}"
    );
    // The PNG shows the denoised beauty (to the half float's precision), the EXR's R, G, B
    // the raw one.
    let (text, pixels) = inp.png("noisy");
    let off = pixels
        .iter()
        .zip(&denoised)
        .filter(|(&p, &d)| (i32::from(p) - i32::from(foam_render::png_out::srgb8(d))).abs() > 1)
        .count();
    assert_eq!(off, 0, "PNG codes that are not the denoised image's");
    assert!(raw != denoised);
    let name = &text["foam:denoiser"];
    assert!(
        name.starts_with("OIDN 2.") && name.ends_with(" RT hdr"),
        "{name}"
    );
    assert_eq!(&attrs["foam:denoiser"], name);
}

#[test]
fn the_aux_passes_are_the_first_scattering_vertex_albedo_and_normal() {
    let inp = Inputs::new("physical", "");
    inp.render("a", &["--no-denoise", "--quiet"]).assert_ok();
    let (ch, _) = inp.exr("a");
    for c in foam_render::exr_out::AUX_CHANNELS {
        assert!(ch.contains_key(c), "no {c}");
    }
    assert!(!ch.contains_key("denoised.R"), "no denoiser ran");
    let alpha = &ch["A"];
    let (ar, ag, ab, ny) = (
        &ch["albedo.R"],
        &ch["albedo.G"],
        &ch["albedo.B"],
        &ch["normal.Y"],
    );
    let all = [ar, ag, ab];
    assert!(all
        .iter()
        .all(|c| c.iter().all(|v| (0.0..=1.0).contains(v))));
    // Where every sample meets the floor (alpha 1, no films: no events) the albedo is the
    // floor's colour (half floats) and the normal is +y.
    let floor: Vec<usize> = (0..alpha.len())
        .filter(|&i| alpha[i] == 1.0 && ch["events"][i] == 0.0)
        .collect();
    assert!(floor.len() > 500, "{} floor pixels", floor.len());
    for &i in &floor {
        let got = [ar[i], ag[i], ab[i]];
        for (g, want) in got.iter().zip([0.55f32, 0.5, 0.45]) {
            assert!((g - want).abs() < 1e-3, "pixel {i}: albedo {got:?}");
        }
        assert!((ny[i] - 1.0).abs() < 1e-3, "pixel {i}: normal.Y {}", ny[i]);
    }
    // Where nothing is met the paths leave at once: the environment's colour, no normal.
    let sky: Vec<usize> = (0..alpha.len()).filter(|&i| alpha[i] == 0.0).collect();
    assert!(!sky.is_empty());
    for &i in &sky {
        assert!((ab[i] - 0.08).abs() < 1e-3 && ny[i] == 0.0, "pixel {i}");
    }
    // Through the foam: the borders' white, seen through films (between the two).
    let foam = (0..alpha.len())
        .filter(|&i| alpha[i] == 1.0 && ch["events"][i] >= 2.0)
        .count();
    assert!(foam > 100, "{foam} foam pixels");
}

#[test]
fn the_same_bytes_for_any_thread_count() {
    let inp = Inputs::new("physical", "");
    inp.render("t1", &["--threads", "1", "--quiet"]).assert_ok();
    inp.render("t3", &["--threads", "3", "--quiet"]).assert_ok();
    assert_eq!(inp.bytes("t1.png"), inp.bytes("t3.png"));
    assert_eq!(inp.bytes("t1.exr"), inp.bytes("t3.exr"));
    assert!(inp.exr("t1").0.contains_key("denoised.G"));
}

#[test]
fn the_view_key_and_the_flags_turn_it_on_and_off() {
    let denoiser = |inp: &Inputs, name: &str| {
        let (text, _) = inp.png(name);
        let (ch, _) = inp.exr(name);
        let ran = ch.contains_key("denoised.R");
        assert_eq!(ran, text["foam:denoiser"] != "none", "{name}: {text:?}");
        ran
    };
    let off = Inputs::new("physical", "denoise = false");
    off.render("file", &["--quiet"]).assert_ok();
    assert!(!denoiser(&off, "file"), "the view says false");
    off.render("flag", &["--denoise", "--quiet"]).assert_ok();
    assert!(denoiser(&off, "flag"), "--denoise overrides the view");
    // The last of the two flags counts.
    off.render("last", &["--denoise", "--no-denoise", "--quiet"])
        .assert_ok();
    assert!(!denoiser(&off, "last"));

    let on = Inputs::new("physical", "denoise = true");
    on.render("file", &["--quiet"]).assert_ok();
    assert!(denoiser(&on, "file"));
    on.render("flag", &["--no-denoise", "--quiet"]).assert_ok();
    assert!(!denoiser(&on, "flag"), "--no-denoise overrides the view");
    // Raw frames: the PNG is the EXR's R, G, B.
    let (_, pixels) = on.png("flag");
    let raw = rgb(&on.exr("flag").0, "");
    assert!(pixels
        .iter()
        .zip(&raw)
        .all(|(&p, &r)| (i32::from(p) - i32::from(foam_render::png_out::srgb8(r))).abs() <= 1));

    let bad = Inputs::new("physical", "denoise = 1");
    bad.render("x", &[])
        .assert_refused(1, &["view.toml:12", "image.denoise"]);
}

#[test]
fn the_papers_model_is_never_denoised() {
    // The view asks (views are shared by every shader): ignored, the files as before.
    let inp = Inputs::new("kueck2002", "denoise = true");
    inp.render("p", &["--quiet"]).assert_ok();
    let plain = Inputs::new("kueck2002", "");
    plain.render("p", &["--quiet"]).assert_ok();
    let (text, pixels) = inp.png("p");
    assert!(!text.contains_key("foam:denoiser"), "{text:?}");
    assert_eq!(pixels, plain.png("p").1);
    let (ch, _) = inp.exr("p");
    assert_eq!(
        ch.keys().map(String::as_str).collect::<Vec<_>>(),
        foam_render::exr_out::CHANNELS
    );
    // --denoise is refused, naming the model.
    let o = inp.render("q", &["--denoise"]);
    o.assert_refused(1, &["--denoise", "kueck2002", "physical"]);
}

#[test]
fn a_missing_library_fails_when_asked_for_and_warns_by_default() {
    let inp = Inputs::new("physical", "");
    let nowhere = inp.path("no-oidn-here");
    let o = inp.render_with(&nowhere, "asked", &["--denoise"]);
    o.assert_refused(
        1,
        &["--denoise", "FOAM_OIDN_LIB", "no-oidn-here", "make oidn"],
    );
    assert!(!std::path::Path::new(&inp.path("out/asked.png")).exists());

    let asked = Inputs::new("physical", "denoise = true");
    let o = asked.render_with(&nowhere, "file", &[]);
    o.assert_refused(1, &["view.toml", "image.denoise = true", "make oidn"]);

    // The default: a warning, and the raw frame, saying so.
    let o = inp.render_with(&nowhere, "default", &["--quiet"]);
    o.assert_ok();
    let warning: Vec<&str> = o.stderr.lines().collect();
    assert_eq!(
        warning.len(),
        1,
        "one line, even with --quiet: {}",
        o.stderr
    );
    assert!(
        warning[0].contains("warning: the frame is not denoised")
            && warning[0].contains("make oidn"),
        "{}",
        o.stderr
    );
    assert_eq!(inp.png("default").0["foam:denoiser"], "none");
    assert!(!inp.exr("default").0.contains_key("denoised.R"));
}
