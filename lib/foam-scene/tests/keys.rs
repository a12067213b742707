//! `docs/inputs.md` and the readers accept the same keys, in both directions.
//!
//! The readers have no list of keys besides their own code: a key is accepted where the
//! reader asks for it, and every other key is refused as unknown. So this test reads
//! documents through a [`Doc::with_key_log`], which records every key asked, and compares
//! that with the keys of the reference page's tables, per file kind:
//!
//! - a key the reader asks for that the page does not list fails (tables and arrays of
//!   tables need no row of their own when the page lists what is inside them);
//! - a key the page lists that the reader never asks for fails.
//!
//! What a reader asks depends on what it reads (a box region asks for `min` and `max`, a
//! sphere for `center` and `radius`), so the documents read here must reach every part of
//! the reader, and the test checks that they do: every option of every choice key is met,
//! and every key asked is set in some document (so every table is opened and the keys
//! inside it are asked too). The documents are the repository's own inputs
//! (`pipelines/`, `tests/scenes/`) and those below, which together set every key.

use foam_scene::reader::{Doc, KeyLog};
use foam_scene::{Scene, Shader, View};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A scene that sets every key and meets every choice.
const EVERY_SCENE_KEY: &str = r#"
format = "foam.scene/1"
seed = 3
[time]
fps = 24
frames = 2
max_step_s = 0.02
cfl = 0.2
integrator = "midpoint"
[foam]
k_r = 1
k_a = 0.2
k_v = 0.4
k_air = 0.1
gravity = [0, -1, 0]
[solver]
tolerance = 1e-6
max_iterations = 50
[rupture]
rate = 1
[aging]
model = "diffusion"
surface_tension = 0.03
permeability = 0.001
rate = 0.001
ambient_pressure = 1
exposed = true
min_radius = 0.001
[films]
model = "drainage"
initial_thickness_nm = 2000
critical_thickness_nm = 50
viscosity_pa_s = 0.001
capillary_pressure_pa = 100
liquid_density_kg_m3 = 1000
length_unit_m = 1
[liquid]
viscosity_pa_s = 0.001
surface_tension_n_m = 0.035
density_kg_m3 = 1000
length_unit_m = 1
gravity_m_s2 = [0, -9.81, 0]
[[source]]
name = "a"
count = 10
rate = 2
start_s = 0
stop_s = 1
region = { kind = "box", min = [0, 0, 0], max = [1, 1, 1] }
radius = { kind = "fixed", value = 0.05 }
velocity = [0, 0, 0]
[[source]]
count = 5
region = { kind = "sphere", center = [0, 1, 0], radius = 0.5 }
radius = { kind = "uniform", min = 0.03, max = 0.06 }
[[source]]
count = 5
region = { kind = "box", min = [0, 0, 0], max = [1, 1, 1] }
radius = { kind = "lognormal", mean = 0.05, sigma = 0.2 }
[[source]]
file = "start.parquet"
frame = 4
[[object]]
name = "floor"
kind = "plane"
point = [0, 0, 0]
normal = [0, 1, 0]
k_r = 2
k_a = 0.1
k_of = 0.5
velocity = [0.1, 0, 0]
visible = false
[[object]]
name = "rock"
kind = "sphere"
center = [0, 0, 0]
radius = 0.3
[[object]]
name = "tub"
kind = "box"
min = [-1, -1, -1]
max = [1, 1, 1]
open = ["+y"]
[[object]]
name = "wedge"
kind = "convex"
planes = [{ point = [0, 0, 0], normal = [0, 1, 0] }]
"#;

/// A view that sets every key and meets every choice.
/// The other choices of `[aging]` and `[films]`, and `[drainage]`'s.
const OTHER_AGING_MODELS: [&str; 5] = [
    r#"
format = "foam.scene/1"
[aging]
model = "lemlich"
rate = 0.002
[films]
model = "none"
"#,
    r#"
format = "foam.scene/1"
[aging]
model = "none"
"#,
    r#"
format = "foam.scene/1"
[films]
model = "drainage"
[drainage]
model = "channel"
initial_liquid_fraction = 0.2
bottom = "pool"
inflow_m_s = 0.001
resistance = 50
cells = 100
"#,
    r#"
format = "foam.scene/1"
[drainage]
model = "node"
bottom = "wall"
"#,
    r#"
format = "foam.scene/1"
[drainage]
model = "none"
"#,
];

const EVERY_VIEW_KEY: &str = r#"
format = "foam.view/1"
[camera]
position = [0, 1, 4]
look_at = [0, 0, 0]
up = [0, 1, 0]
fov_y_deg = 40
[[camera.key]]
frame = 10
position = [0, 2, 8]
look_at = [0, 0.5, 0]
[[camera.key]]
frame = 20
position = [1, 1, 4]
[image]
width = 32
height = 24
samples = 2
noise_threshold = 0.05
min_samples = 2
denoise = false
view = "agx"
exposure = 1.5
[[light]]
kind = "point"
position = [2, 3, 2]
intensity = [1, 1, 1]
radius = 0.1
[[light]]
kind = "directional"
direction = [0, -1, 0]
intensity = [0.5, 0.5, 0.5]
angle = 0.27
[environment]
color = [0.1, 0.1, 0.1]
[lod]
min_pixels = 1.5
band = 3
"#;

/// The environment keys that go with a map instead of `color` (the reader refuses both at
/// once, so they need a view of their own).
const EVERY_VIEW_MAP_KEY: &str = r#"
format = "foam.view/1"
[camera]
position = [0, 1, 4]
look_at = [0, 0, 0]
[image]
view = "standard"
[environment]
map = "studio.exr"
intensity = 2
rotation_deg = 90
"#;

/// Shaders that together set every key and meet every choice.
const EVERY_SHADER_KEY: [&str; 3] = [
    r#"
format = "foam.shader/1"
model = "kueck2002"
[foam]
ior = 1.33
plateau_width = 0.004
plateau_exponent = 20
diffusion = 0.3
plateau_opacity = 0.3
plateau_color = [1, 1, 1]
film_tint = [1, 1, 1]
interference = true
film_thickness_nm = 400
liquid_fraction = 0.05
[material.floor]
color = [0.5, 0.5, 0.5]
"#,
    "format = \"foam.shader/1\"\nmodel = \"classify\"\n",
    "format = \"foam.shader/1\"\nmodel = \"normals\"\n",
];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Scene,
    View,
    Shader,
}

impl Kind {
    const ALL: [Kind; 3] = [Kind::Scene, Kind::View, Kind::Shader];

    fn file(self) -> &'static str {
        match self {
            Kind::Scene => "scene.toml",
            Kind::View => "view.toml",
            Kind::Shader => "shader.toml",
        }
    }

    fn format(self) -> &'static str {
        match self {
            Kind::Scene => foam_scene::scene::FORMAT,
            Kind::View => foam_scene::view::FORMAT,
            Kind::Shader => foam_scene::shader::FORMAT,
        }
    }

    /// Reads `text` through the reader of this kind and returns what it asked.
    fn read(self, text: &str, file: &str) -> KeyLog {
        let doc = Doc::with_key_log(file, text);
        let read = match self {
            Kind::Scene => Scene::read(&doc, None).map(drop),
            Kind::View => View::read(&doc).map(drop),
            Kind::Shader => Shader::read(&doc).map(drop),
        };
        if let Err(e) = read {
            panic!("{file} must read: {e}");
        }
        doc.key_log().expect("a logging document has a log")
    }
}

/// The repository's input files of `kind`, by their `format` line.
fn repository_inputs(kind: Kind) -> Vec<(String, String)> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|e| e == "toml") {
                out.push(p);
            }
        }
    }
    let mut files = vec![];
    for dir in ["pipelines", "tests/scenes"] {
        walk(&root().join(dir), &mut files);
    }
    let line = format!("format = \"{}\"", kind.format());
    let found: Vec<_> = files
        .into_iter()
        .filter_map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            text.lines()
                .any(|l| l.trim() == line)
                .then(|| (p.display().to_string(), text))
        })
        .collect();
    assert!(!found.is_empty(), "no {} in the repository", kind.file());
    found
}

/// Everything the reader of `kind` asked, over every document of the test.
fn asked(kind: Kind) -> KeyLog {
    let mut log = KeyLog::default();
    for (file, text) in repository_inputs(kind) {
        log.merge(kind.read(&text, &file));
    }
    let own: Vec<&str> = match kind {
        Kind::Scene => [EVERY_SCENE_KEY]
            .into_iter()
            .chain(OTHER_AGING_MODELS)
            .collect(),
        Kind::View => vec![EVERY_VIEW_KEY, EVERY_VIEW_MAP_KEY],
        Kind::Shader => EVERY_SHADER_KEY.to_vec(),
    };
    for text in own {
        log.merge(kind.read(text, kind.file()));
    }
    log
}

/// The keys of the `## \`FILE\`` section's table in docs/inputs.md. A row's first cell
/// holds a key path (`object[i].kind`) and maybe more keys beside the first, written from
/// its last dot (`object[i].point`, `.normal`); any index letter is read as `[i]`.
fn documented(kind: Kind) -> BTreeSet<String> {
    let page = std::fs::read_to_string(root().join("docs/inputs.md")).unwrap();
    let heading = format!("## `{}`", kind.file());
    let section: Vec<&str> = page
        .lines()
        .skip_while(|l| !l.starts_with(&heading))
        .skip(1)
        .take_while(|l| !l.starts_with("## "))
        .collect();
    assert!(
        !section.is_empty(),
        "docs/inputs.md has no section {heading}"
    );
    let mut keys = BTreeSet::new();
    for row in section.iter().filter(|l| l.starts_with("| `")) {
        let cell = row.split('|').nth(1).unwrap();
        let names: Vec<&str> = cell.split('`').skip(1).step_by(2).collect();
        let first = names[0];
        let stem = &first[..first.rfind('.').unwrap_or(0)];
        for name in names {
            let key = if name.starts_with('.') {
                format!("{stem}{name}")
            } else {
                name.to_string()
            };
            let key = ["[j]", "[k]"]
                .iter()
                .fold(key, |k, letter| k.replace(letter, "[i]"));
            assert!(
                keys.insert(key.clone()),
                "docs/inputs.md lists `{key}` twice"
            );
        }
    }
    keys
}

/// The asked keys that hold no other asked key: what a person sets to a value.
fn leaves(asked: &BTreeSet<String>) -> BTreeSet<String> {
    asked
        .iter()
        .filter(|k| {
            !asked.iter().any(|o| {
                o.len() > k.len()
                    && o.starts_with(k.as_str())
                    && ".[".contains(&o[k.len()..k.len() + 1])
            })
        })
        .cloned()
        .collect()
}

#[test]
fn the_documents_reach_every_part_of_the_readers() {
    for kind in Kind::ALL {
        let log = asked(kind);
        for (key, c) in &log.choices {
            for option in &c.options {
                assert!(
                    c.chosen.contains(option),
                    "{}: no document of this test sets `{key}` = \"{option}\": add one to lib/foam-scene/tests/keys.rs, so that the keys that go with it are checked",
                    kind.file()
                );
            }
        }
        for key in &log.asked {
            assert!(
                log.present.contains(key),
                "{}: the reader asks for `{key}` but no document of this test sets it: add it to lib/foam-scene/tests/keys.rs, so that what goes with it is checked",
                kind.file()
            );
        }
    }
}

#[test]
fn every_key_read_is_documented_and_every_key_documented_is_read() {
    for kind in Kind::ALL {
        let asked = asked(kind).asked;
        let doc = documented(kind);
        let undocumented: Vec<_> = leaves(&asked).difference(&doc).cloned().collect();
        assert!(
            undocumented.is_empty(),
            "{}: the reader accepts {undocumented:?}, which docs/inputs.md does not list",
            kind.file()
        );
        let unread: Vec<_> = doc.difference(&asked).cloned().collect();
        assert!(
            unread.is_empty(),
            "{}: docs/inputs.md lists {unread:?}, which the reader does not accept",
            kind.file()
        );
    }
}

#[test]
fn the_key_log_writes_indices_and_free_names_as_patterns() {
    let text = "format = \"foam.shader/1\"\n[material.rock]\ncolor = [1, 0, 0]\n";
    let doc = Doc::with_key_log("sh.toml", text);
    Shader::read(&doc).unwrap();
    let log = doc.key_log().unwrap();
    assert!(log.asked.contains("material.NAME.color"), "{log:?}");
    assert!(!log.asked.iter().any(|k| k.contains("rock")), "{log:?}");
    assert!(log.asked.contains("foam") && !log.present.contains("foam"));
    let log = Kind::Scene.read(EVERY_SCENE_KEY, "s.toml");
    assert!(log.asked.contains("object[i].planes[i].normal"), "{log:?}");
    assert!(log.asked.contains("source[i].radius.sigma"), "{log:?}");
    assert_eq!(
        leaves(&["a".into(), "a.b".into(), "a[i]".into(), "ab".into()].into()),
        ["a.b".into(), "a[i]".into(), "ab".into()].into()
    );
    // A document made without a log records nothing.
    assert!(Doc::new("x", "").key_log().is_none());
}
