//! foam-render as a user runs it: the real binary on a geometry file written here, the
//! PNG and EXR read back with independent decoders (the `png` and `exr` crates), exit codes
//! and messages, and a golden image compared by PSNR.

use exr::prelude::{ReadChannels, ReadLayers};
use foam_core::{Clip, GeomObject, GeometryFrame, Plane, Shape, Vec3};
use foam_formats::geometry::{write_geometry, GeometryMeta};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn foam_render(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foam-render"))
        .args(args)
        .output()
        .expect("foam-render runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A fixed small foam: `count` bubbles in a loose heap on a visible floor (object 0,
/// `"floor"`), flattened where they reach below it. Not a simulation; a hash of the index
/// places each bubble, so the frame never changes (the golden image depends on it).
fn heap(count: usize) -> GeometryFrame {
    let floor = Plane {
        point: Vec3::zeros(),
        normal: Vec3::y(),
    };
    let mut g = GeometryFrame {
        frame: 3,
        time_s: 0.125,
        clip_offsets: vec![0],
        objects: vec![GeomObject {
            name: "floor".into(),
            shape: Shape::Plane(floor),
            visible: true,
        }],
        ..Default::default()
    };
    let unit = |i: usize, salt: u64| {
        let mut x = (i as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ salt;
        x ^= x >> 31;
        x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        x ^= x >> 29;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let per_layer = 16;
    for i in 0..count {
        let (layer, k) = (i / per_layer, i % per_layer);
        let (gx, gz) = ((k % 4) as f64, (k / 4) as f64);
        let shift = 0.06 * (layer % 2) as f64;
        let c = Vec3::new(
            -0.18 + gx * 0.12 + shift + (unit(i, 1) - 0.5) * 0.03,
            0.06 + layer as f64 * 0.1 + (unit(i, 2) - 0.5) * 0.02,
            -0.18 + gz * 0.12 + shift + (unit(i, 3) - 0.5) * 0.03,
        );
        let r = 0.07 + 0.02 * unit(i, 4);
        g.id.push(10 + 2 * i as u64);
        g.center.push(c);
        g.radius.push(r);
        if c.y - r < 0.0 {
            g.clip.push(Clip {
                plane: floor,
                object: 0,
            });
        }
        g.clip_offsets.push(g.clip.len() as u32);
    }
    g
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

/// A folder with `geom.parquet`, `view.toml` and `shader.toml`, and `out/` for images.
struct Inputs {
    dir: tempfile::TempDir,
}

impl Inputs {
    fn new(model: &str) -> Inputs {
        let dir = tempfile::tempdir().unwrap();
        let meta = GeometryMeta {
            producer: "cli test".into(),
            input_hash: "sha256:00".into(),
            sim_schema: "foam.bubbles/1".into(),
            view_hash: String::new(),
            stats: Default::default(),
        };
        write_geometry(&dir.path().join("geom.parquet"), &heap(40), &meta).unwrap();
        std::fs::write(dir.path().join("view.toml"), VIEW).unwrap();
        std::fs::write(dir.path().join("shader.toml"), shader(model)).unwrap();
        Inputs { dir }
    }
    fn path(&self, name: &str) -> String {
        self.dir.path().join(name).display().to_string()
    }
    /// Runs foam-render on the inputs, with `out/<name>` as the PNG, plus `extra`.
    fn render(&self, name: &str, extra: &[&str]) -> Output {
        let (g, v, s, o) = (
            self.path("geom.parquet"),
            self.path("view.toml"),
            self.path("shader.toml"),
            self.path(&format!("out/{name}")),
        );
        let mut args = vec!["--geom", &g, "--view", &v, "--shader", &s, "--out", &o];
        args.extend_from_slice(extra);
        foam_render(&args)
    }
    fn out_names(&self) -> Vec<String> {
        let Ok(rd) = std::fs::read_dir(self.dir.path().join("out")) else {
            return vec![];
        };
        let mut names: Vec<String> = rd
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        names
    }
}

struct Png {
    width: u32,
    height: u32,
    bits: u8,
    /// 8-bit: one byte per sample; 16-bit: big-endian pairs.
    data: Vec<u8>,
    text: Vec<(String, String)>,
}

fn read_png(path: &str) -> Png {
    let bytes = std::fs::read(path).unwrap();
    let mut r = png::Decoder::new(std::io::Cursor::new(bytes))
        .read_info()
        .unwrap();
    let mut data = vec![0; r.output_buffer_size().unwrap()];
    let frame = r.next_frame(&mut data).unwrap();
    assert_eq!(frame.color_type, png::ColorType::Rgb);
    let info = r.info();
    let mut text: Vec<(String, String)> = info
        .uncompressed_latin1_text
        .iter()
        .map(|t| (t.keyword.clone(), t.text.clone()))
        .collect();
    for t in &info.utf8_text {
        text.push((t.keyword.clone(), t.get_text().unwrap()));
    }
    Png {
        width: info.width,
        height: info.height,
        bits: info.bit_depth as u8,
        data,
        text,
    }
}

fn text<'a>(p: &'a Png, key: &str) -> &'a str {
    p.text
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
        .unwrap_or_else(|| panic!("no {key} chunk in {:?}", p.text))
}

#[test]
fn png_and_exr_carry_the_image_its_aovs_and_provenance() {
    let inp = Inputs::new("kueck2002");
    let o = inp.render("0003.png", &["--exr", &inp.path("out/0003.exr")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    let last = err.lines().last().unwrap_or("");
    assert!(
        last.starts_with("foam-render: 160x126, 4 samples/px, 40 bubbles,")
            && last.contains("M camera rays/s")
            && last.contains("M sphere events/s")
            && last.contains("0003.png")
            && last.contains("0003.exr"),
        "{err}"
    );
    assert_eq!(inp.out_names(), ["0003.exr", "0003.png"], "no temp files");

    let p = read_png(&inp.path("out/0003.png"));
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

    let exr = exr::prelude::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(inp.path("out/0003.exr"))
        .unwrap();
    let layer = &exr.layer_data;
    assert_eq!(layer.size, exr::prelude::Vec2(160, 126));
    let ch = |n: &str| -> Vec<f32> {
        layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == n)
            .unwrap_or_else(|| panic!("no channel {n}"))
            .sample_data
            .values_as_f32()
            .collect()
    };
    let names: Vec<String> = layer
        .channel_data
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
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
    let attr = |k: &str| -> String {
        let v = layer
            .attributes
            .other
            .get(&exr::meta::attribute::Text::from(k))
            .or_else(|| {
                exr.attributes
                    .other
                    .get(&exr::meta::attribute::Text::from(k))
            })
            .unwrap_or_else(|| panic!("no attribute {k}"));
        match v {
            exr::meta::attribute::AttributeValue::Text(t) => t.to_string(),
            other => panic!("{k} is {other:?}"),
        }
    };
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
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(
            o.stderr.is_empty(),
            "--quiet prints nothing: {}",
            stderr(&o)
        );
        let o = inp.render(
            &format!("t{threads}-16.png"),
            &["--threads", threads, "--quiet", "--png-depth", "16"],
        );
        assert!(o.status.success(), "{}", stderr(&o));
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
        read_png(&inp.path("out/t1.png")),
        read_png(&inp.path("out/t1-16.png")),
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
    assert!(o.status.success(), "{}", stderr(&o));
    let p = read_png(&inp.path("out/c.png"));
    assert!(p.data.iter().all(|&v| v == 0 || v == 255));
    assert!(p.data.contains(&255) && p.data.contains(&0));
    assert_eq!(text(&p, "foam:model"), "classify");
    assert_eq!(text(&p, "foam:samples"), "1");
}

/// The run failed with `code`, said `needles` on stderr, did not panic, wrote nothing.
fn refused(inp: &Inputs, o: &Output, code: i32, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(code), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(inp.out_names().is_empty(), "{:?}", inp.out_names());
}

#[test]
fn an_unknown_geometry_version_exits_3_naming_both_versions() {
    let inp = Inputs::new("kueck2002");
    let p = inp.path("geom.parquet");
    let mut bytes = std::fs::read(&p).unwrap();
    let (from, to) = (
        b"\"schema\":\"foam.geometry/1\"",
        b"\"schema\":\"foam.geometry/2\"",
    );
    let at = bytes
        .windows(from.len())
        .position(|w| w == from)
        .expect("the schema entry is in the footer");
    bytes[at..at + to.len()].copy_from_slice(to);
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
    let o = foam_render(&[
        "--geom", &missing, "--view", &v, "--shader", &s, "--out", &out,
    ]);
    refused(&inp, &o, 1, &["nope.parquet"]);
    std::fs::write(inp.path("geom.parquet"), b"not parquet at all").unwrap();
    let o = inp.render("x.png", &[]);
    refused(&inp, &o, 1, &["geom.parquet", "not a Parquet file"]);
}

#[test]
fn usage_errors_exit_2() {
    let o = foam_render(&["--geom", "g.parquet"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--view"));
    let inp = Inputs::new("kueck2002");
    let o = inp.render("x.png", &["--png-depth", "12"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = inp.render("x.png", &["--threads", "0"]);
    refused(&inp, &o, 1, &["--threads"]);
    let same = inp.path("out/x.png");
    let o = inp.render("x.png", &["--exr", &same]);
    refused(&inp, &o, 1, &["same file"]);
    let o = inp.render("x.png", &["--exr", &inp.dir.path().display().to_string()]);
    refused(&inp, &o, 1, &["is a directory"]);
    assert!(
        stderr(&o).lines().count() == 1,
        "refused before rendering: {}",
        stderr(&o)
    );
}

#[test]
fn help_explains_flags_outputs_and_exit_codes() {
    let o = foam_render(&["--help"]);
    assert!(o.status.success());
    let help = String::from_utf8_lossy(&o.stdout);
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
    assert!(o.status.success(), "{}", stderr(&o));
    let golden = root().join("tests/golden/foam-render-heap.png");
    if std::env::var_os("FOAM_REGENERATE_GOLDEN").is_some() {
        std::fs::copy(inp.path("out/golden.png"), &golden).unwrap();
        eprintln!("regenerated {}", golden.display());
    }
    let got = read_png(&inp.path("out/golden.png"));
    let want = read_png(golden.to_str().unwrap());
    assert_eq!((want.width, want.height, want.bits), (160, 126, 8));
    let db = psnr(&got.data, &want.data);
    assert!(
        db > 40.0,
        "PSNR {db:.1} dB against {}: the render changed (see tests/golden/README.md)",
        golden.display()
    );
    assert!(std::fs::metadata(&golden).unwrap().len() < 100_000);
}
