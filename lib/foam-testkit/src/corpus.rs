//! The expectations of the broken-input corpus (`tests/corpus/inputs/`), shared by the
//! corpus tests of the three binaries (`bins/*/tests/corpus.rs`).
//!
//! Every corpus file starts with one header line:
//!
//! ```text
//! # expect: exit=1 line=4 key=time.fps msg="expected a number > 0"
//! ```
//!
//! `exit` is the exit code; `line` the 1-based line the error names (`-`: none, for errors
//! about the file as a whole); `key` the key path (`-`: none, for syntax errors); `msg` the
//! start of the message (`\"` for a quote). The binary's stderr must contain exactly
//! `PATH:LINE: `KEY`: MSG` (the error form docs/robustness.md promises: `file:line: `key.path`: message`) and no
//! "panicked".

use crate::Run;
use std::path::{Path, PathBuf};

#[derive(Debug)]
pub struct Expect {
    pub exit: i32,
    pub line: Option<usize>,
    pub key: Option<String>,
    pub msg: String,
}

fn field<'a>(header: &'a str, name: &str) -> Option<&'a str> {
    let at = header.find(&format!(" {name}="))? + name.len() + 2;
    let rest = &header[at..];
    Some(rest.split(' ').next().unwrap_or(""))
}

/// Parses the `# expect:` header of a corpus file; panics (failing the test) on a
/// malformed header, so a typo cannot turn a case into one that checks nothing.
pub fn parse(path: &Path) -> Expect {
    let bytes = std::fs::read(path).unwrap();
    let first =
        String::from_utf8_lossy(bytes.split(|&b| b == b'\n').next().unwrap_or(&[])).into_owned();
    let header = first
        .strip_prefix("# expect:")
        .unwrap_or_else(|| panic!("{}: the first line is not `# expect: ...`", path.display()));
    let header = format!(" {}", header.trim());
    let bad = |what: &str| -> ! { panic!("{}: {what} in `{first}`", path.display()) };
    let exit = field(&header, "exit")
        .and_then(|e| e.parse().ok())
        .unwrap_or_else(|| bad("no exit=N"));
    let line = match field(&header, "line") {
        Some("-") => None,
        Some(l) => Some(l.parse().unwrap_or_else(|_| bad("line= is not a number"))),
        None => bad("no line=N|-"),
    };
    let key = match field(&header, "key") {
        Some("-") => None,
        Some(k) if !k.is_empty() => Some(k.to_string()),
        _ => bad("no key=PATH|-"),
    };
    let at = header
        .find(" msg=\"")
        .unwrap_or_else(|| bad("no msg=\"...\""))
        + 6;
    let mut msg = String::new();
    let mut chars = header[at..].chars();
    loop {
        match chars.next() {
            Some('\\') => msg.push(chars.next().unwrap_or_else(|| bad("a lone \\"))),
            Some('"') => break,
            Some(c) => msg.push(c),
            None => bad("msg=\" is not closed"),
        }
    }
    if msg.is_empty() {
        bad("an empty msg");
    }
    Expect {
        exit,
        line,
        key,
        msg,
    }
}

/// The corpus files of one kind (`scene`, `view`, `shader`), sorted by name.
pub fn files(kind: &str) -> Vec<PathBuf> {
    let dir = crate::root()
        .join("tests/corpus/inputs")
        .join(kind)
        .canonicalize()
        .unwrap_or_else(|e| panic!("tests/corpus/inputs/{kind}: {e}"));
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    assert!(
        v.len() >= 10,
        "{}: only {} corpus files",
        dir.display(),
        v.len()
    );
    v
}

/// What stderr must contain for `e` about `path`.
pub fn needle(path: &Path, e: &Expect) -> String {
    let mut s = path.display().to_string();
    if let Some(l) = e.line {
        s.push_str(&format!(":{l}"));
    }
    if let Some(k) = &e.key {
        s.push_str(&format!(": `{k}`"));
    }
    s.push_str(": ");
    s.push_str(&e.msg);
    s
}

/// Checks one run of a binary on corpus file `path`; returns a description of what is
/// wrong, or `None`.
pub fn check(path: &Path, o: &Run) -> Option<String> {
    let e = parse(path);
    let wrong = o.refusal_faults(&[e.exit], &[&needle(path, &e)]);
    (!wrong.is_empty()).then(|| {
        format!(
            "{}: {}\n  stderr: {}",
            path.display(),
            wrong.join("; "),
            o.stderr
        )
    })
}
