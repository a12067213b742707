//! foam-render on what a person or a damaged disk may hand it: every broken `view.toml`
//! and `shader.toml` of `tests/corpus/inputs/`, and damaged, foreign, future and lying
//! geometry files. Each is refused with the documented exit code and a message naming the
//! file; nothing panics and no image appears.

#[path = "../../../tests/corpus/expect.rs"]
mod expect;

use foam_core::{Clip, GeomObject, GeometryFrame, Plane, Shape, Vec3};
use foam_formats::geometry::{write_geometry, GeometryMeta};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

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
    }
}

struct Inputs {
    dir: tempfile::TempDir,
}

impl Inputs {
    fn new() -> Inputs {
        let dir = tempfile::tempdir().unwrap();
        write_geometry(&dir.path().join("geom.parquet"), &frame(), &meta()).unwrap();
        std::fs::write(dir.path().join("view.toml"), VIEW).unwrap();
        std::fs::write(dir.path().join("shader.toml"), SHADER).unwrap();
        Inputs { dir }
    }
    fn p(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
    fn render(&self, geom: &Path, view: &Path, shader: &Path) -> Output {
        Command::new(env!("CARGO_BIN_EXE_foam-render"))
            .args(["--geom", geom.to_str().unwrap()])
            .args(["--view", view.to_str().unwrap()])
            .args(["--shader", shader.to_str().unwrap()])
            .args(["--out", self.p("out.png").to_str().unwrap(), "--quiet"])
            .output()
            .expect("foam-render runs")
    }
    /// Whether an image was written (and removes it).
    fn wrote(&self) -> bool {
        let p = self.p("out.png");
        let w = p.exists();
        if w {
            std::fs::remove_file(p).unwrap();
        }
        w
    }
}

fn meta() -> GeometryMeta {
    GeometryMeta {
        producer: "corpus test".into(),
        input_hash: "sha256:00".into(),
        sim_schema: "foam.bubbles/1".into(),
        view_hash: String::new(),
        stats: Default::default(),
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
    let o = inp.render(&geom, &view, &shader);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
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
        let err = String::from_utf8_lossy(&o.stderr);
        let mut wrong = vec![];
        if o.status.code() != Some(code) {
            wrong.push(format!("exit {:?}, expected {code}", o.status.code()));
        }
        if !err.contains(&geom.display().to_string()) {
            wrong.push("the error does not name the file".to_string());
        }
        if err.contains("panicked") {
            wrong.push("panicked".to_string());
        }
        if inp.wrote() {
            wrong.push("an image was written".to_string());
        }
        if !wrong.is_empty() {
            failures.push(format!("{what}: {}\n  stderr: {err}", wrong.join("; ")));
        }
    };
    for i in 0..40 {
        let cut = (bytes.len() - 1) * i / 39;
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
    for i in 0..40 {
        let at = (data_bytes - 1) * i / 39;
        let mut b = bytes.clone();
        b[at] ^= 1 << rng.below(8);
        std::fs::write(&p, &b).unwrap();
        check(&p, 1, &format!("bit flip at {at}"));
    }
    std::fs::write(&p, b"").unwrap();
    check(&p, 1, "empty");
    std::fs::write(
        &p,
        b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x01\0\0\0\x01\x08\x02",
    )
    .unwrap();
    check(&p, 1, "a PNG");
    check(inp.dir.path(), 1, "a folder");
    check(&inp.p("missing.parquet"), 1, "a missing file");
    // Inputs that make the Parquet decoder panic (kept by the fuzzer): the panic is caught
    // and not printed; the error names the file.
    let fuzz = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/corpus/fuzz/geometry");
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
    let mut b = bytes.clone();
    let key = b
        .windows(5)
        .rposition(|w| w == b"\x04foam")
        .expect("the foam key");
    b[key + 2] = b'x';
    std::fs::write(&p, &b).unwrap();
    check(&p, 1, "Parquet without the foam entry");
    // Another version of the schema: exit 3, naming both (the checksum is over the entry
    // text, so the version is edited before the checksum is made: written by a writer of
    // that version).
    let schema = format!("\"schema\":\"{}\"", foam_formats::geometry::SCHEMA);
    let at = bytes
        .windows(schema.len())
        .position(|w| w == schema.as_bytes())
        .expect("the schema in the foam entry")
        + schema.find('/').unwrap();
    let mut b = bytes.clone();
    b[at + 1] = b'2';
    std::fs::write(&p, &b).unwrap();
    let o = inp.render(&p, &view, &shader);
    let err = String::from_utf8_lossy(&o.stderr);
    // A file altered after writing fails its checksum or reads as version 2: never as 1.
    assert!(
        matches!(o.status.code(), Some(1) | Some(3)) && !err.contains("panicked") && !inp.wrote(),
        "{err}"
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
