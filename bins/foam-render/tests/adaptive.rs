//! `--noise-threshold` and `image.noise_threshold` as a user meets them: the EXR's
//! `samples` and `variance` channels, the provenance, the flag's refusals, and the paper's
//! model left as it was.

mod outputs;
use foam_testkit::fixture::{heap, RenderInputs};
use foam_testkit::Bin;
use outputs::{read_exr, Exr};

fn foam_render() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-render"))
}

fn view(image: &str) -> String {
    format!(
        "format = \"foam.view/1\"\n[camera]\nposition = [0.0, 0.35, 1.0]\n\
         look_at = [0.0, 0.15, 0.0]\nfov_y_deg = 40.0\n[image]\nwidth = 48\nheight = 36\n\
         {image}\n[[light]]\nkind = \"point\"\nposition = [1.0, 2.0, 1.5]\n\
         intensity = [1.0, 1.0, 1.0]\n"
    )
}

fn shader(model: &str) -> String {
    format!(
        "format = \"foam.shader/1\"\nmodel = \"{model}\"\n[foam]\nplateau_width = 0.01\n\
         [material.floor]\ncolor = [0.55, 0.5, 0.45]\n"
    )
}

fn render(inp: &RenderInputs, png: &str, extra: &[&str]) -> foam_testkit::Run {
    let mut args = RenderInputs::args(&inp.geom(), &inp.view(), &inp.shader(), &inp.dir.join(png));
    args.extend(extra.iter().map(|e| e.to_string()));
    foam_render().run(args)
}

#[test]
fn the_exr_holds_each_pixels_samples_and_variance() {
    let inp = RenderInputs::new(
        &heap(40),
        &view("samples = 256\nmin_samples = 8"),
        &shader("physical"),
    );
    let exr = inp.dir.join("a.exr");
    let o = render(
        &inp,
        "a.png",
        &["--noise-threshold", "0.1", "--exr", foam_testkit::arg(&exr)],
    );
    o.assert_ok();
    assert!(
        o.last_line()
            .contains("samples/px (adaptive to 0.1, 8 to 256)"),
        "{}",
        o.stderr
    );
    let Exr { channels, text, .. } = read_exr(&exr);
    let ch = |n: &str| &channels.iter().find(|c| c.0 == n).unwrap().1;
    let (samples, variance, alpha) = (ch("samples"), ch("variance.G"), ch("A"));
    assert!(samples.iter().all(|&n| (8.0..=256.0).contains(&n)));
    for i in 0..samples.len() {
        if alpha[i] == 0.0 {
            // The sky alone: no variance, the minimum.
            assert_eq!((samples[i], variance[i]), (8.0, 0.0), "pixel {i}");
        }
    }
    assert!(samples.iter().any(|&n| n > 64.0), "the foam takes more");
    assert!(variance.iter().any(|&v| v > 0.0));
    for (k, v) in [("foam:noise_threshold", "0.1"), ("foam:min_samples", "8")] {
        assert!(
            text.contains(&(k.to_string(), v.to_string())),
            "{k} in {text:?}"
        );
    }

    // From the file, the same image: the flag only stands in for the key.
    std::fs::write(
        inp.view(),
        view("samples = 256\nmin_samples = 8\nnoise_threshold = 0.1"),
    )
    .unwrap();
    let exr_file = inp.dir.join("b.exr");
    render(&inp, "b.png", &["--exr", foam_testkit::arg(&exr_file)]).assert_ok();
    assert_eq!(read_exr(&exr_file).channels, channels);
    // --noise-threshold 0 turns it off: every pixel takes `samples`.
    let off = inp.dir.join("off.exr");
    let o = render(
        &inp,
        "off.png",
        &[
            "--noise-threshold",
            "0",
            "--samples",
            "4",
            "--exr",
            foam_testkit::arg(&off),
        ],
    );
    o.assert_ok();
    let off = read_exr(&off);
    assert!(off.channel("samples").iter().all(|&n| n == 4.0));
    assert_eq!(off.get("foam:noise_threshold"), None);
}

#[test]
fn the_papers_model_ignores_the_threshold_and_bad_values_are_refused() {
    let inp = RenderInputs::new(&heap(40), &view("samples = 4"), &shader("kueck2002"));
    render(&inp, "plain.png", &[]).assert_ok();
    render(&inp, "flag.png", &["--noise-threshold", "0.05"]).assert_ok();
    let read = |n: &str| std::fs::read(inp.dir.join(n)).unwrap();
    assert!(read("plain.png") == read("flag.png"), "the same bytes");
    for bad in ["-0.1", "1.5", "nan", "x"] {
        let o = render(&inp, "bad.png", &[&format!("--noise-threshold={bad}")]);
        o.assert_exit(2);
        assert!(
            o.stderr.contains("relative error in [0, 1]"),
            "{}",
            o.stderr
        );
    }
}
