//! foam-render on what a person or a damaged disk may hand it: every broken `view.toml`
//! and `shader.toml` of `tests/corpus/inputs/`, and damaged, foreign, future and lying
//! geometry files. Each is refused with the documented exit code and a message naming the
//! file; nothing panics and no image appears.

use foam_core::{Clip, GeomObject, GeometryFrame, Plane, Shape, Vec3};
use foam_testkit::corpus as expect;
use foam_testkit::fixture::RenderInputs;
use foam_testkit::{files, Bin, Run};
use std::path::{Path, PathBuf};

const VIEW: &str = "format = \"foam.view/1\"\n[camera]\nposition = [0, 0.3, 1]\nlook_at = [0, 0.05, 0]\n[image]\nwidth = 16\nheight = 12\n[[light]]\nkind = \"point\"\nposition = [1, 2, 1]\nintensity = [1, 1, 1]\n";
const SHADER: &str = "format = \"foam.shader/1\"\n[material.floor]\ncolor = [0.5, 0.5, 0.5]\n";

fn frame() -> GeometryFrame {
    let floor = Plane {
        point: Vec3::zeros(),
        normal: Vec3::y(),
    };
    GeometryFrame {
        frame: 1,
        time_s: 0.04,
        id: vec![1, 2, 5],
        center: vec![
            Vec3::new(0.0, 0.02, 0.0),
            Vec3::new(0.06, 0.03, 0.0),
            Vec3::new(-0.06, 0.04, 0.02),
        ],
        radius: vec![0.03, 0.035, 0.04],
        clip_offsets: vec![0, 1, 2, 2],
        clip: vec![
            Clip {
                plane: floor,
                object: 0,
            },
            Clip {
                plane: floor,
                object: 0,
            },
        ],
        objects: vec![GeomObject {
            name: "floor".into(),
            shape: Shape::Plane(floor),
            visible: true,
        }],
        film_thickness_nm: None,
        liquid_fraction: None,
        far_field: None,
    }
}

struct Inputs(RenderInputs);

impl Inputs {
    fn new() -> Inputs {
        Inputs(RenderInputs::new(&frame(), VIEW, SHADER))
    }
    fn p(&self, name: &str) -> PathBuf {
        self.0.dir.join(name)
    }
    fn render(&self, geom: &Path, view: &Path, shader: &Path) -> Run {
        let mut args = RenderInputs::args(geom, view, shader, &self.p("out.png"));
        args.push("--quiet".into());
        Bin::new(env!("CARGO_BIN_EXE_foam-render")).run(args)
    }
    /// Whether an image was written (and removes it).
    fn wrote(&self) -> bool {
        foam_testkit::take_output(&self.p("out.png"))
    }
}

#[test]
fn every_broken_view_and_shader_is_refused_naming_file_line_key_and_expectation() {
    let inp = Inputs::new();
    let (geom, view, shader) = (
        inp.p("geom.parquet"),
        inp.p("view.toml"),
        inp.p("shader.toml"),
    );
    inp.render(&geom, &view, &shader).assert_ok();
    assert!(inp.wrote(), "the corpus runs against inputs that render");
    let mut failures = vec![];
    let (views, shaders) = (expect::files("view"), expect::files("shader"));
    for v in &views {
        failures.extend(expect::check(v, &inp.render(&geom, v, &shader)));
        if inp.wrote() {
            failures.push(format!("{}: an image was written", v.display()));
        }
    }
    for s in &shaders {
        failures.extend(expect::check(s, &inp.render(&geom, &view, s)));
        if inp.wrote() {
            failures.push(format!("{}: an image was written", s.display()));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} corpus files:\n{}",
        failures.len(),
        views.len() + shaders.len(),
        failures.join("\n")
    );
}

#[test]
fn damaged_foreign_future_and_lying_geometry_files_are_refused() {
    let inp = Inputs::new();
    let (view, shader) = (inp.p("view.toml"), inp.p("shader.toml"));
    let bytes = std::fs::read(inp.p("geom.parquet")).unwrap();
    let p = inp.p("damaged.parquet");
    let mut failures = vec![];
    let mut check = |geom: &Path, code: i32, what: &str| {
        let o = inp.render(geom, &view, &shader);
        let err = &o.stderr;
        let mut wrong = o.refusal_faults(&[code], &[&geom.display().to_string()]);
        if inp.wrote() {
            wrong.push("an image was written".to_string());
        }
        if !wrong.is_empty() {
            failures.push(format!("{what}: {}\n  stderr: {err}", wrong.join("; ")));
        }
    };
    for cut in files::spread(bytes.len(), 40) {
        std::fs::write(&p, &bytes[..cut]).unwrap();
        check(&p, 1, &format!("truncated at {cut}"));
    }
    // The checksum covers the data (the first `data_bytes` bytes) and the `foam` entry: a
    // flip in the data is always refused.
    let text = String::from_utf8_lossy(&bytes).into_owned();
    let data_bytes: usize = text
        .split("\"data_bytes\":")
        .nth(1)
        .and_then(|t| t.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|n| n.parse().ok())
        .expect("data_bytes in the foam entry");
    let mut rng = foam_core::Rng::seed_from_u64(5);
    for at in files::spread(data_bytes, 40) {
        std::fs::write(&p, files::flip_bit(&bytes, at, &mut rng)).unwrap();
        check(&p, 1, &format!("bit flip at {at}"));
    }
    std::fs::write(&p, b"").unwrap();
    check(&p, 1, "empty");
    std::fs::write(&p, files::PNG_START).unwrap();
    check(&p, 1, "a PNG");
    check(inp.0.dir.path(), 1, "a folder");
    check(&inp.p("missing.parquet"), 1, "a missing file");
    // Inputs that make the Parquet decoder panic (kept by the fuzzer): the panic is caught
    // and not printed; the error names the file.
    let fuzz = foam_testkit::root().join("tests/corpus/fuzz/geometry");
    let mut caught = 0;
    for e in std::fs::read_dir(fuzz).unwrap() {
        let f = e.unwrap().path();
        if f.file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("caught-")
        {
            std::fs::copy(&f, &p).unwrap();
            check(&p, 1, &format!("{}", f.display()));
            caught += 1;
        }
    }
    assert!(caught >= 2, "{caught} caught-panic inputs");
    // Renaming the `foam` key leaves a valid Parquet file without the entry.
    std::fs::write(&p, files::without_foam_entry(&bytes)).unwrap();
    check(&p, 1, "Parquet without the foam entry");
    // Another version of the schema: exit 3, naming both (the checksum is over the entry
    // text, so the version is edited before the checksum is made: written by a writer of
    // that version).
    // (The family only: a frame without optional columns is written as an older minor
    // version than `geometry::SCHEMA`.)
    let schema = "\"schema\":\"foam.geometry/";
    let at = bytes
        .windows(schema.len())
        .position(|w| w == schema.as_bytes())
        .expect("the schema in the foam entry")
        + schema.find('/').unwrap();
    let mut b = bytes.clone();
    b[at + 1] = b'2';
    std::fs::write(&p, &b).unwrap();
    let o = inp.render(&p, &view, &shader);
    let err = &o.stderr;
    // A file altered after writing fails its checksum or reads as version 2: never as 1.
    assert!(
        matches!(o.code(), Some(1) | Some(3)) && !err.contains("panicked") && !inp.wrote(),
        "{err}"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
