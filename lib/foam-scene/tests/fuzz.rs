//! Fuzzing the input readers: proptest mutates valid and broken `scene.toml`,
//! `view.toml` and `shader.toml` texts (byte flips, truncations, deleted and duplicated
//! spans, inserted TOML tokens and edge values) and `Scene::parse`, `View::parse` and
//! `Shader::parse` must return `Ok` or an error, never panic; an error names the file it
//! was given and a line inside the text.
//!
//! CI runs 2000 cases per file kind (well under a second); `FOAM_FUZZ_CASES=200000` runs a long
//! campaign. The starting texts are `pipelines/examples/`, `tests/scenes/` and the broken
//! corpus `tests/corpus/inputs/`, plus `tests/corpus/fuzz/toml/`.

use foam_scene::{InputError, Scene, Shader, View};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use std::path::{Path, PathBuf};

/// CI runs the same cases every time (a fixed seed: no flaky failures); a long campaign
/// (`FOAM_FUZZ_CASES` set) draws new ones each run.
fn rng_seed() -> RngSeed {
    match std::env::var_os("FOAM_FUZZ_CASES") {
        Some(_) => RngSeed::Random,
        None => RngSeed::Fixed(0x_f0a3),
    }
}

fn cases() -> u32 {
    std::env::var("FOAM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000)
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Pieces a person (or a bad merge) might put anywhere in a TOML file.
const TOKENS: &[&str] = &[
    "=",
    "[",
    "]",
    "[[",
    "]]",
    "{",
    "}",
    ",",
    "\"",
    "'''",
    "\n",
    "#",
    ".",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "1e309",
    "-0",
    "0x7fffffffffffffff",
    "-9223372036854775808",
    "18446744073709551616",
    "1979-05-27T07:32:00Z",
    "true",
    "\"\"",
    "[]",
    "{}",
    "[[object]]",
    "[[source]]",
    "[[light]]",
    "[camera]",
    "[material.x]",
    "kind = \"box\"",
    "kind = \"sphere\"",
    "radius = 0",
    "count = 4294967296",
    "format = \"foam.scene/1\"",
    "format = \"foam.view/1\"",
    "format = \"foam.shader/1\"",
    "\u{feff}",
    "\u{0}",
    "é",
    "\r\n",
    "\t",
];

#[derive(Clone, Debug)]
enum Edit {
    Flip { at: usize, bit: u8 },
    Truncate { at: usize },
    Token { at: usize, token: usize },
    Delete { at: usize, len: usize },
    Duplicate { from: usize, len: usize, to: usize },
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        2 => (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Edit::Flip { at, bit }),
        1 => any::<usize>().prop_map(|at| Edit::Truncate { at }),
        4 => (any::<usize>(), 0..TOKENS.len()).prop_map(|(at, token)| Edit::Token { at, token }),
        2 => (any::<usize>(), 1usize..40).prop_map(|(at, len)| Edit::Delete { at, len }),
        2 => (any::<usize>(), 1usize..80, any::<usize>())
            .prop_map(|(from, len, to)| Edit::Duplicate { from, len, to }),
    ]
}

fn apply(base: &str, edits: &[Edit]) -> String {
    let mut b = base.as_bytes().to_vec();
    for e in edits {
        let n = b.len();
        match e {
            Edit::Flip { at, bit } if n > 0 => b[at % n] ^= 1 << bit,
            Edit::Truncate { at } if n > 0 => b.truncate(at % n),
            Edit::Token { at, token } => {
                let at = at % (n + 1);
                b.splice(at..at, TOKENS[*token].bytes());
            }
            Edit::Delete { at, len } if n > 0 => {
                let at = at % n;
                b.drain(at..(at + len).min(n));
            }
            Edit::Duplicate { from, len, to } if n > 0 => {
                let from = from % n;
                let piece = b[from..(from + len).min(n)].to_vec();
                let to = to % (n + 1);
                b.splice(to..to, piece);
            }
            _ => {}
        }
    }
    // The readers take text (a file that is not UTF-8 is refused before parsing).
    String::from_utf8_lossy(&b).into_owned()
}

fn texts(kind: &str) -> Vec<String> {
    let mut v = vec![std::fs::read_to_string(
        root().join(format!("pipelines/examples/example-{kind}.toml")),
    )
    .unwrap()];
    let mut dirs = vec![
        root().join("tests/corpus/inputs").join(kind),
        root().join("tests/corpus/fuzz/toml").join(kind),
    ];
    if kind != "shader" {
        dirs.push(root().join("tests/scenes"));
    }
    for d in dirs {
        if let Ok(entries) = std::fs::read_dir(&d) {
            let mut paths: Vec<_> = entries.flatten().map(|e| e.path()).collect();
            paths.sort();
            for p in paths {
                if p.extension().is_some_and(|x| x == "toml") {
                    if let Ok(t) = std::fs::read_to_string(&p) {
                        v.push(t);
                    }
                }
            }
        }
    }
    v
}

fn check(text: &str, r: Result<(), InputError>) {
    if let Err(e) = r {
        assert_eq!(e.file, "fuzzed.toml");
        let lines = text.split('\n').count();
        if let Some(l) = e.line {
            assert!(l >= 1 && l <= lines, "line {l} of {lines}: {e}");
        }
        let shown = e.to_string();
        assert!(shown.starts_with("fuzzed.toml"), "{shown}");
    }
}

fn fuzz(kind: &str, parse: &dyn Fn(&str) -> Result<(), InputError>) {
    let bases = texts(kind);
    assert!(bases.len() > 10, "{kind}: {} starting texts", bases.len());
    for b in &bases {
        check(b, parse(b));
    }
    let mut runner = TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        rng_seed: rng_seed(),
        ..Config::default()
    });
    let started = std::time::Instant::now();
    runner
        .run(
            &(0..bases.len(), prop::collection::vec(edit(), 1..8)),
            |(k, edits)| {
                let text = apply(&bases[k], &edits);
                check(&text, parse(&text));
                Ok(())
            },
        )
        .unwrap();
    eprintln!(
        "fuzz {kind}.toml: {} starting texts, {} cases in {:.1} s",
        bases.len(),
        cases(),
        started.elapsed().as_secs_f64()
    );
}

#[test]
fn fuzz_scene() {
    fuzz("scene", &|t| {
        Scene::parse(t, "fuzzed.toml", Some(Path::new("/base"))).map(|_| ())
    });
}

#[test]
fn fuzz_view() {
    fuzz("view", &|t| View::parse(t, "fuzzed.toml").map(|_| ()));
}

#[test]
fn fuzz_shader() {
    fuzz("shader", &|t| {
        let s = Shader::parse(t, "fuzzed.toml")?;
        s.check_materials(["floor", "rock", "glass"])
    });
}
