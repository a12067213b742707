//! foam-render as a user runs it: the real binary on a geometry file written here, the
//! PNG and EXR read back with independent decoders (the `png` and `exr` crates), exit codes
//! and messages, and a golden image compared by PSNR.

mod outputs;
use foam_testkit::fixture::{heap, RenderInputs};
use foam_testkit::{Bin, Run};
use outputs::{read_exr, read_png, Png};

fn foam_render() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-render"))
}

const VIEW: &str = r#"format = "foam.view/1"

[camera]
position = [0.0, 0.35, 1.0]
look_at = [0.0, 0.15, 0.0]
fov_y_deg = 40.0

[image]
width = 160
height = 126
samples = 4

[[light]]
kind = "point"
position = [1.0, 2.0, 1.5]
intensity = [1.0, 1.0, 1.0]

[[light]]
kind = "directional"
direction = [-0.3, -1.0, -0.2]
intensity = [0.4, 0.4, 0.45]

[environment]
color = [0.05, 0.06, 0.08]
"#;

fn shader(model: &str) -> String {
    format!(
        "format = \"foam.shader/1\"\nmodel = \"{model}\"\n\n[foam]\nplateau_width = 0.01\n\n\
         [material.floor]\ncolor = [0.55, 0.5, 0.45]\n"
    )
}

/// The 40-bubble [`heap`] with [`VIEW`] and the shader of `model`; images go to `out/`.
struct Inputs(RenderInputs);

impl Inputs {
    fn new(model: &str) -> Inputs {
        Inputs(RenderInputs::new(&heap(40), VIEW, &shader(model)))
    }
    fn path(&self, name: &str) -> String {
        self.0.dir.arg(name)
    }
    /// Runs foam-render on the inputs, with `out/<name>` as the PNG, plus `extra`.
    fn render(&self, name: &str, extra: &[&str]) -> Run {
        let i = &self.0;
        let mut args = RenderInputs::args(
            &i.geom(),
            &i.view(),
            &i.shader(),
            &i.dir.join(&format!("out/{name}")),
        );
        args.extend(extra.iter().map(|e| e.to_string()));
        foam_render().run(args)
    }
    fn out_names(&self) -> Vec<String> {
        foam_testkit::names(&self.0.dir.join("out"))
    }
}

fn text<'a>(p: &'a Png, key: &str) -> &'a str {
    p.get(key)
        .unwrap_or_else(|| panic!("no {key} chunk in {:?}", p.text))
}

#[test]
fn png_and_exr_carry_the_image_its_aovs_and_provenance() {
    let inp = Inputs::new("kueck2002");
    let o = inp.render("0003.png", &["--exr", &inp.path("out/0003.exr")]);
    o.assert_ok();
    let (err, last) = (&o.stderr, o.last_line());
    assert!(
        last.starts_with("foam-render: 160x126, 4 samples/px, 40 bubbles,")
            && last.contains("M camera rays/s")
            && last.contains("M sphere events/s")
            && last.contains("0003.png")
            && last.contains("0003.exr"),
        "{err}"
    );
    assert_eq!(inp.out_names(), ["0003.exr", "0003.png"], "no temp files");

    let p = read_png(inp.path("out/0003.png"));
    assert_eq!((p.width, p.height, p.bits), (160, 126, 8));
    let geom_bytes = std::fs::read(inp.path("geom.parquet")).unwrap();
    let hash = |b: &[u8]| foam_formats::meta::content_hash(b);
    assert_eq!(text(&p, "foam:geometry_hash"), hash(&geom_bytes));
    assert_eq!(
        text(&p, "foam:view_hash"),
        hash(&std::fs::read(inp.path("view.toml")).unwrap())
    );
    assert_eq!(
        text(&p, "foam:shader_hash"),
        hash(&std::fs::read(inp.path("shader.toml")).unwrap())
    );
    assert!(text(&p, "foam:producer").starts_with("foam-render "));
    assert_eq!(text(&p, "foam:frame"), "3");
    assert_eq!(text(&p, "foam:time_s"), "0.125");
    assert_eq!(text(&p, "foam:model"), "kueck2002");
    assert_eq!(text(&p, "foam:sim_hash"), "sha256:00");
    // Not a flat image: the foam and the floor are there.
    let distinct: std::collections::BTreeSet<&[u8]> = p.data.chunks(3).collect();
    assert!(distinct.len() > 200, "{} colours", distinct.len());

    let exr = read_exr(inp.path("out/0003.exr"));
    assert_eq!((exr.width, exr.height), (160, 126));
    let ch = |n: &str| exr.channel(n);
    let names: Vec<&str> = exr.channels.iter().map(|c| c.0.as_str()).collect();
    assert_eq!(names, foam_render::exr_out::CHANNELS);
    let (a, z, ev, nz) = (ch("A"), ch("Z"), ch("events"), ch("N.Y"));
    assert!(a.iter().all(|&v| (0.0..=1.0).contains(&v)));
    assert!(a.contains(&0.0) && a.contains(&1.0));
    for i in 0..a.len() {
        assert_eq!(
            a[i] == 0.0,
            z[i] == f32::INFINITY,
            "pixel {i}: A {} Z {}",
            a[i],
            z[i]
        );
        if a[i] == 1.0 {
            assert!(z[i].is_finite() && z[i] > 0.3, "pixel {i}: Z {}", z[i]);
        }
    }
    assert!(ev.iter().any(|&v| v >= 2.0), "rays meet several films");
    assert!(nz.iter().any(|&v| v > 0.9), "the floor's normal is +y");
    // The linear R agrees with the PNG's sRGB code of the same pixel.
    let r = ch("R");
    for i in (0..r.len()).step_by(97) {
        let code = foam_render::png_out::srgb8(r[i]) as i32;
        assert!((code - p.data[3 * i] as i32).abs() <= 1, "pixel {i}");
    }
    let attr = |k: &str| exr.get(k).unwrap_or_else(|| panic!("no attribute {k}"));
    assert_eq!(attr("foam:geometry_hash"), hash(&geom_bytes));
    assert_eq!(attr("foam:frame"), "3");
    assert_eq!(attr("foam:time_s"), "0.125");
}

#[test]
fn bytes_do_not_depend_on_the_thread_count() {
    let inp = Inputs::new("kueck2002");
    for threads in ["1", "2"] {
        let o = inp.render(
            &format!("t{threads}.png"),
            &[
                "--threads",
                threads,
                "--quiet",
                "--exr",
                &inp.path(&format!("out/t{threads}.exr")),
            ],
        );
        o.assert_ok();
        assert!(o.stderr.is_empty(), "--quiet prints nothing: {}", o.stderr);
        let o = inp.render(
            &format!("t{threads}-16.png"),
            &["--threads", threads, "--quiet", "--png-depth", "16"],
        );
        o.assert_ok();
    }
    for (a, b) in [
        ("t1.png", "t2.png"),
        ("t1.exr", "t2.exr"),
        ("t1-16.png", "t2-16.png"),
    ] {
        let (x, y) = (
            std::fs::read(inp.path(&format!("out/{a}"))).unwrap(),
            std::fs::read(inp.path(&format!("out/{b}"))).unwrap(),
        );
        assert!(x.len() > 1000);
        assert!(x == y, "{a} and {b} differ");
    }
    // 16 bits: the same picture, finer steps.
    let (p8, p16) = (
        read_png(inp.path("out/t1.png")),
        read_png(inp.path("out/t1-16.png")),
    );
    assert_eq!(p16.bits, 16);
    assert_eq!(p16.data.len(), 2 * p8.data.len());
    for (k, v8) in p8.data.iter().enumerate() {
        let v16 = u16::from_be_bytes([p16.data[2 * k], p16.data[2 * k + 1]]) as f64;
        assert!((v16 / 257.0 - *v8 as f64).abs() <= 0.5 + 1e-9, "sample {k}");
    }
    assert_eq!(
        text(&p16, "foam:geometry_hash"),
        text(&p8, "foam:geometry_hash")
    );
}

#[test]
fn classify_gives_only_full_on_and_off_values() {
    let inp = Inputs::new("classify");
    let o = inp.render("c.png", &["--quiet"]);
    o.assert_ok();
    let p = read_png(inp.path("out/c.png"));
    assert!(p.data.iter().all(|&v| v == 0 || v == 255));
    assert!(p.data.contains(&255) && p.data.contains(&0));
    assert_eq!(text(&p, "foam:model"), "classify");
    assert_eq!(text(&p, "foam:samples"), "1");
}

/// The run failed with `code`, said `needles` on stderr, did not panic, wrote nothing.
#[track_caller]
fn refused(inp: &Inputs, o: &Run, code: i32, needles: &[&str]) {
    o.assert_refused(code, needles);
    assert!(inp.out_names().is_empty(), "{:?}", inp.out_names());
}

#[test]
fn an_unknown_geometry_version_exits_3_naming_both_versions() {
    let inp = Inputs::new("kueck2002");
    let p = inp.path("geom.parquet");
    let mut bytes = std::fs::read(&p).unwrap();
    // The major version digit of the schema entry (any minor version after it stays).
    let from = b"\"schema\":\"foam.geometry/1";
    let at = bytes
        .windows(from.len())
        .position(|w| w == from)
        .expect("the schema entry is in the footer");
    bytes[at + from.len() - 1] = b'2';
    std::fs::write(&p, bytes).unwrap();
    let o = inp.render("x.png", &[]);
    refused(
        &inp,
        &o,
        3,
        &["foam.geometry/2", "foam.geometry/1", "geom.parquet"],
    );
}

#[test]
fn bad_inputs_exit_1_naming_file_line_and_key() {
    let inp = Inputs::new("kueck2002");
    // An unknown key in view.toml.
    std::fs::write(
        inp.path("view.toml"),
        VIEW.replace("fov_y_deg = 40.0", "fov_y_deg = 40.0\nzoom = 2.0"),
    )
    .unwrap();
    let o = inp.render("x.png", &[]);
    refused(&inp, &o, 1, &["view.toml:7: `camera.zoom`", "unknown key"]);
    std::fs::write(inp.path("view.toml"), VIEW).unwrap();

    // A material for an object the geometry does not have.
    std::fs::write(
        inp.path("shader.toml"),
        format!(
            "{}\n[material.rock]\ncolor = [0.2, 0.2, 0.2]\n",
            shader("kueck2002")
        ),
    )
    .unwrap();
    let o = inp.render("x.png", &[]);
    refused(&inp, &o, 1, &["shader.toml:10: `material.rock`", "floor"]);

    // A bad value in shader.toml.
    std::fs::write(
        inp.path("shader.toml"),
        shader("kueck2002").replace("plateau_width = 0.01", "plateau_width = -1.0"),
    )
    .unwrap();
    let o = inp.render("x.png", &[]);
    refused(&inp, &o, 1, &["shader.toml:5: `foam.plateau_width`"]);
    std::fs::write(inp.path("shader.toml"), shader("kueck2002")).unwrap();

    // A view.toml of another major version: exit 3, as for the geometry.
    std::fs::write(
        inp.path("view.toml"),
        VIEW.replace("foam.view/1", "foam.view/2"),
    )
    .unwrap();
    let o = inp.render("x.png", &[]);
    refused(&inp, &o, 3, &["view.toml:1", "foam.view/2", "foam.view/1"]);
    std::fs::write(inp.path("view.toml"), VIEW).unwrap();

    // A geometry file that is missing, or is not one.
    let (v, s, out) = (
        inp.path("view.toml"),
        inp.path("shader.toml"),
        inp.path("out/x.png"),
    );
    let missing = inp.path("nope.parquet");
    let o = foam_render().run([
        "--geom", &missing, "--view", &v, "--shader", &s, "--out", &out,
    ]);
    refused(&inp, &o, 1, &["nope.parquet"]);
    std::fs::write(inp.path("geom.parquet"), b"not parquet at all").unwrap();
    let o = inp.render("x.png", &[]);
    refused(&inp, &o, 1, &["geom.parquet", "not a Parquet file"]);
}

#[test]
fn usage_errors_exit_2() {
    let o = foam_render().run(["--geom", "g.parquet"]);
    o.assert_exit(2);
    assert!(o.stderr.contains("--view"), "{}", o.stderr);
    let inp = Inputs::new("kueck2002");
    inp.render("x.png", &["--png-depth", "12"]).assert_exit(2);
    let o = inp.render("x.png", &["--threads", "0"]);
    refused(&inp, &o, 2, &["--threads", ">= 1"]);
    let same = inp.path("out/x.png");
    let o = inp.render("x.png", &["--exr", &same]);
    refused(&inp, &o, 1, &["same file"]);
    let o = inp.render("x.png", &["--exr", &inp.0.dir.path().display().to_string()]);
    refused(&inp, &o, 1, &["is a directory"]);
    assert!(
        o.stderr.lines().count() == 1,
        "refused before rendering: {}",
        o.stderr
    );
}

#[test]
fn help_explains_flags_outputs_and_exit_codes() {
    let o = foam_render().run(["--help"]);
    o.assert_ok();
    let help = &o.stdout;
    for needle in [
        "--geom",
        "--view",
        "--shader",
        "--out",
        "--exr",
        "--threads",
        "--quiet",
        "--png-depth",
        "foam.geometry/1",
        "Exit codes",
        "3 unsupported",
        "nothing is re-simulated",
        "foam:geometry_hash",
        "N.X",
        "+inf",
    ] {
        assert!(help.contains(needle), "{needle:?} not in --help:\n{help}");
    }
}

/// PSNR in dB of two 8-bit images of the same size (infinite when identical).
fn psnr(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len());
    let se: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum();
    let mse = se / a.len() as f64;
    10.0 * (255.0f64 * 255.0 / mse).log10()
}

/// The golden image: the 40-bubble heap, kueck2002, 160×126, 4 samples. Compared by PSNR,
/// not bytes, so small numeric changes in the renderer pass and real changes fail.
/// Regenerate (after an intended change, look at the image first) with
/// `FOAM_REGENERATE_GOLDEN=1 cargo test --release -p foam-render --test cli golden`;
/// see tests/golden/README.md.
#[test]
fn golden_image_matches_by_psnr() {
    let inp = Inputs::new("kueck2002");
    let o = inp.render("golden.png", &["--quiet"]);
    o.assert_ok();
    let golden = foam_testkit::root().join("tests/golden/foam-render-heap.png");
    if std::env::var_os("FOAM_REGENERATE_GOLDEN").is_some() {
        std::fs::copy(inp.path("out/golden.png"), &golden).unwrap();
        eprintln!("regenerated {}", golden.display());
    }
    let got = read_png(inp.path("out/golden.png"));
    let want = read_png(&golden);
    assert_eq!((want.width, want.height, want.bits), (160, 126, 8));
    let db = psnr(&got.data, &want.data);
    assert!(
        db > 40.0,
        "PSNR {db:.1} dB against {}: the render changed (see tests/golden/README.md)",
        golden.display()
    );
    assert!(std::fs::metadata(&golden).unwrap().len() < 100_000);
}

/// A frame with a far field (level of detail) is drawn by the physical model, and refused
/// by the others, saying why and how to keep every bubble explicit.
#[test]
fn a_far_field_needs_the_physical_model() {
    let with_far_field = |inp: &Inputs| {
        let p = std::path::PathBuf::from(inp.path("geom.parquet"));
        let (mut g, meta) = foam_formats::geometry::read_geometry(&p).unwrap();
        g.far_field = Some(foam_core::FarField {
            cell_size: 0.05,
            // A block of 64 cells beside the heap, in view.
            cells: (0..64)
                .map(|n| foam_core::FarCell {
                    index: [n / 16 - 2, n / 4 % 4 + 1, n % 4 - 4],
                    bubbles: 12,
                    volume_fraction: 1.1,
                    sauter_diameter: 0.02,
                })
                .collect(),
        });
        foam_formats::geometry::write_geometry(&p, &g, &meta).unwrap();
    };
    for model in ["kueck2002", "classify", "normals"] {
        let inp = Inputs::new(model);
        with_far_field(&inp);
        let o = inp.render("x.png", &[]);
        refused(
            &inp,
            &o,
            1,
            &[
                "geom.parquet",
                "far field",
                "model = \"physical\"",
                "min_pixels = 0",
                model,
            ],
        );
    }
    let inp = Inputs::new("physical");
    with_far_field(&inp);
    let o = inp.render("x.png", &["--samples", "2", "--threads", "1"]);
    o.assert_ok();
    assert!(o.stderr.contains("far field of 64 cells ("), "{}", o.stderr);
    // The same bytes on more threads.
    inp.render("y.png", &["--samples", "2", "--threads", "3"])
        .assert_ok();
    assert_eq!(inp.out_names(), ["x.png", "y.png"]);
    let read = |n: &str| std::fs::read(inp.path(&format!("out/{n}"))).unwrap();
    assert_eq!(read("x.png"), read("y.png"));
}
