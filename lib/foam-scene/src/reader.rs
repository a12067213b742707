//! A small validating reader over TOML with spans, shared by the three input files.
//!
//! Every value is read through a [`Table`] that knows the file, the key path and the line,
//! so each error names all three and what was expected. Keys a table does not ask for are
//! reported as unknown when the table is [`Table::finish`]ed.
//!
//! So the keys a reader accepts are exactly the keys it asks for: there is no list of
//! them besides the reading code itself. A [`Doc::with_key_log`] records what was asked
//! ([`KeyLog`]), which is how the tests keep `docs/inputs.md` equal to the readers.

use crate::{InputError, InputErrorKind};
use foam_core::Vec3;
use std::cell::RefCell;
use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// One input file's text, with what is needed to turn byte offsets into lines.
pub struct Doc<'s> {
    pub file: String,
    pub src: &'s str,
    /// What the reader asked of this document, when recording ([`Doc::with_key_log`]).
    log: Option<RefCell<KeyLog>>,
}

/// The keys a reader asked of a document, as key patterns: the key path with every array
/// index written `[i]` and every free table name (`[material.NAME]`) written `NAME`, e.g.
/// `source[i].radius.value`, `material.NAME.color`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct KeyLog {
    /// Every key the reader looked up (tables and arrays of tables included), present in
    /// the document or not: the keys it accepts where it looked.
    pub asked: BTreeSet<String>,
    /// The asked keys that the document held.
    pub present: BTreeSet<String>,
    /// For each key read as one of a fixed set of strings (`kind`, `model`, ...): the
    /// options, and those the document chose.
    pub choices: BTreeMap<String, ChoiceLog>,
}

/// The options of one choice key and those met.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ChoiceLog {
    pub options: Vec<String>,
    pub chosen: BTreeSet<String>,
}

impl KeyLog {
    /// Adds what `other` recorded.
    pub fn merge(&mut self, other: KeyLog) {
        self.asked.extend(other.asked);
        self.present.extend(other.present);
        for (key, c) in other.choices {
            let mine = self.choices.entry(key).or_default();
            if mine.options.is_empty() {
                mine.options = c.options;
            }
            mine.chosen.extend(c.chosen);
        }
    }
}

impl<'s> Doc<'s> {
    pub fn new(file: impl Into<String>, src: &'s str) -> Self {
        Doc {
            file: file.into(),
            src,
            log: None,
        }
    }

    /// A document that records every key a reader asks of it (see [`Doc::key_log`]).
    pub fn with_key_log(file: impl Into<String>, src: &'s str) -> Self {
        Doc {
            log: Some(RefCell::new(KeyLog::default())),
            ..Doc::new(file, src)
        }
    }

    /// What was asked so far; `None` unless made by [`Doc::with_key_log`].
    pub fn key_log(&self) -> Option<KeyLog> {
        self.log.as_ref().map(|l| l.borrow().clone())
    }

    fn record(&self, f: impl FnOnce(&mut KeyLog)) {
        if let Some(l) = &self.log {
            f(&mut l.borrow_mut());
        }
    }

    /// The 1-based line of a byte offset.
    pub fn line_of(&self, offset: usize) -> usize {
        self.src.as_bytes()[..offset.min(self.src.len())]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    }

    pub fn error(
        &self,
        span: Option<Range<usize>>,
        key: &str,
        message: impl Into<String>,
    ) -> InputError {
        InputError {
            kind: InputErrorKind::Invalid,
            file: self.file.clone(),
            line: span.map(|s| self.line_of(s.start)),
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// Parses the text and returns the root table; a syntax error names its line.
    pub fn parse(&self) -> Result<Spanned<DeTable<'s>>, InputError> {
        DeTable::parse(self.src).map_err(|e| {
            let msg = e.message().trim().to_string();
            // The offending line as written, so the error reads on its own.
            let text = e
                .span()
                .and_then(|s| {
                    let line = self.line_of(s.start);
                    self.src.lines().nth(line - 1)
                })
                .map(str::trim)
                .filter(|t| !t.is_empty())
                .map(|t| {
                    let short: String = t.chars().take(60).collect();
                    let cut = if short.len() < t.len() { "..." } else { "" };
                    format!(" in `{short}{cut}`")
                })
                .unwrap_or_default();
            self.error(e.span(), "", format!("TOML syntax error: {msg}{text}"))
        })
    }
}

/// A TOML table being read: tracks which keys were used.
pub struct Table<'d, 's> {
    doc: &'d Doc<'s>,
    path: String,
    /// `path` as a [`KeyLog`] pattern.
    pattern: String,
    table: &'d DeTable<'s>,
    span: Range<usize>,
    used: RefCell<Vec<String>>,
}

/// One value with its key path and span.
#[derive(Clone)]
pub struct Value<'d, 's> {
    pub doc: &'d Doc<'s>,
    pub path: String,
    /// `path` as a [`KeyLog`] pattern.
    pattern: String,
    pub value: &'d DeValue<'s>,
    pub span: Range<usize>,
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_string()
    } else {
        format!("{path}.{key}")
    }
}

fn type_name(v: &DeValue<'_>) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a datetime",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

impl<'d, 's> Table<'d, 's> {
    pub fn root(doc: &'d Doc<'s>, root: &'d Spanned<DeTable<'s>>) -> Self {
        Table {
            doc,
            path: String::new(),
            pattern: String::new(),
            table: root.get_ref(),
            span: root.span(),
            used: RefCell::new(vec![]),
        }
    }

    pub fn path(&self) -> &str {
        &self.path
    }

    /// The line of this table itself, for errors about the table as a whole.
    pub fn error(&self, message: impl Into<String>) -> InputError {
        self.doc.error(Some(self.span.clone()), &self.path, message)
    }

    pub fn error_at(&self, key: &str, message: impl Into<String>) -> InputError {
        let span = self
            .table
            .iter()
            .find(|(k, _)| k.get_ref() == key)
            .map(|(k, _)| k.span());
        self.doc.error(
            span.or(Some(self.span.clone())),
            &join(&self.path, key),
            message,
        )
    }

    /// The raw value at `key`, if present (marks it used). Asking is what makes a key
    /// known: [`Table::finish`] refuses the keys never asked for.
    pub fn get(&self, key: &str) -> Option<Value<'d, 's>> {
        let pattern = join(&self.pattern, key);
        let found = self.table.iter().find(|(k, _)| k.get_ref() == key);
        self.doc.record(|log| {
            if found.is_some() {
                log.present.insert(pattern.clone());
            }
            log.asked.insert(pattern.clone());
        });
        let (_, v) = found?;
        self.used.borrow_mut().push(key.to_string());
        Some(Value {
            doc: self.doc,
            path: join(&self.path, key),
            pattern,
            value: v.get_ref(),
            span: v.span(),
        })
    }

    pub fn has(&self, key: &str) -> bool {
        self.table.iter().any(|(k, _)| k.get_ref() == key)
    }

    /// The value at `key`; when it is missing, the error names the key's full path and
    /// the line of the table that should hold it (line 1 for the file's top level).
    fn required(&self, key: &str, what: &str) -> Result<Value<'d, 's>, InputError> {
        self.get(key)
            .ok_or_else(|| self.missing(key, &format!("key `{key}` ({what})")))
    }

    /// A required key or table that is absent: `what` says which (`key `x` (...)`,
    /// `table [x] (...)`).
    pub fn missing(&self, key: &str, what: &str) -> InputError {
        self.doc.error(
            Some(self.span.clone()),
            &join(&self.path, key),
            format!("missing required {what}"),
        )
    }

    /// An optional value read with `f`.
    pub fn opt<T>(
        &self,
        key: &str,
        f: impl FnOnce(&Value<'d, 's>) -> Result<T, InputError>,
    ) -> Result<Option<T>, InputError> {
        self.get(key).map(|v| f(&v)).transpose()
    }

    /// A required value read with `f`; `what` describes it for the missing-key error.
    pub fn req<T>(
        &self,
        key: &str,
        what: &str,
        f: impl FnOnce(&Value<'d, 's>) -> Result<T, InputError>,
    ) -> Result<T, InputError> {
        f(&self.required(key, what)?)
    }

    /// A sub-table (`[a.b]` or an inline table); `None` when absent.
    pub fn table(&self, key: &str) -> Result<Option<Table<'d, 's>>, InputError> {
        self.opt(key, |v| v.table())
    }

    /// An array of tables (`[[key]]`), empty when absent.
    pub fn tables(&self, key: &str) -> Result<Vec<Table<'d, 's>>, InputError> {
        match self.get(key) {
            None => Ok(vec![]),
            Some(v) => v.array()?.iter().map(|e| e.table()).collect(),
        }
    }

    /// Every key of this table, each a free name (for `[material.NAME]`): all are
    /// accepted, and their pattern is `NAME`.
    pub fn entries(&self) -> Vec<(String, Value<'d, 's>)> {
        let pattern = join(&self.pattern, "NAME");
        self.doc.record(|log| {
            if !self.table.is_empty() {
                log.present.insert(pattern.clone());
            }
            log.asked.insert(pattern.clone());
        });
        let mut out: Vec<_> = self
            .table
            .iter()
            .map(|(k, v)| {
                (
                    k.get_ref().to_string(),
                    Value {
                        doc: self.doc,
                        path: join(&self.path, k.get_ref()),
                        pattern: pattern.clone(),
                        value: v.get_ref(),
                        span: v.span(),
                    },
                )
            })
            .collect();
        out.sort_by_key(|(_, v)| v.span.start);
        self.used
            .borrow_mut()
            .extend(out.iter().map(|(k, _)| k.clone()));
        out
    }

    /// Fails on the first key (in file order) that was never asked for.
    pub fn finish(&self) -> Result<(), InputError> {
        let used = self.used.borrow();
        let mut unknown: Vec<_> = self
            .table
            .iter()
            .filter(|(k, _)| !used.iter().any(|u| u == k.get_ref().as_ref()))
            .collect();
        unknown.sort_by_key(|(k, _)| k.span().start);
        if let Some((k, _)) = unknown.first() {
            let key = join(&self.path, k.get_ref());
            return Err(self.doc.error(
                Some(k.span()),
                &key,
                format!("unknown key `{}`", k.get_ref()),
            ));
        }
        Ok(())
    }
}

impl<'d, 's> Value<'d, 's> {
    pub fn error(&self, message: impl Into<String>) -> InputError {
        self.doc.error(Some(self.span.clone()), &self.path, message)
    }

    fn expected(&self, what: &str) -> InputError {
        let found = match self.value {
            DeValue::Float(f) => format!("{} ({})", type_name(self.value), f.as_str()),
            DeValue::Integer(i) => format!("{} ({})", type_name(self.value), i.as_str()),
            DeValue::String(s) => format!("the string {s:?}"),
            DeValue::Boolean(b) => format!("the boolean {b}"),
            v => type_name(v).to_string(),
        };
        self.error(format!("expected {what}, found {found}"))
    }

    pub fn table(&self) -> Result<Table<'d, 's>, InputError> {
        match self.value {
            DeValue::Table(t) => Ok(Table {
                doc: self.doc,
                path: self.path.clone(),
                pattern: self.pattern.clone(),
                table: t,
                span: self.span.clone(),
                used: RefCell::new(vec![]),
            }),
            _ => Err(self.expected("a table")),
        }
    }

    pub fn array(&self) -> Result<Vec<Value<'d, 's>>, InputError> {
        match self.value {
            DeValue::Array(a) => Ok(a
                .iter()
                .enumerate()
                .map(|(i, e)| Value {
                    doc: self.doc,
                    path: format!("{}[{i}]", self.path),
                    pattern: format!("{}[i]", self.pattern),
                    value: e.get_ref(),
                    span: e.span(),
                })
                .collect()),
            _ => Err(self.expected("an array")),
        }
    }

    pub fn str(&self) -> Result<&'d str, InputError> {
        match self.value {
            DeValue::String(s) => Ok(s.as_ref()),
            _ => Err(self.expected("a string")),
        }
    }

    pub fn bool(&self) -> Result<bool, InputError> {
        match self.value {
            DeValue::Boolean(b) => Ok(*b),
            _ => Err(self.expected("true or false")),
        }
    }

    /// Any number (integer or float), which must be finite.
    pub fn f64(&self) -> Result<f64, InputError> {
        let x = match self.value {
            DeValue::Float(f) => parse_float(f.as_str()),
            DeValue::Integer(i) => parse_int(i.as_str(), i.radix()).map(|i| i as f64),
            _ => None,
        };
        match x {
            Some(x) if x.is_finite() => Ok(x),
            Some(x) => Err(self.error(format!("expected a finite number, found {x}"))),
            None => Err(self.expected("a number")),
        }
    }

    /// A non-negative integer that fits `u64`.
    pub fn u64(&self) -> Result<u64, InputError> {
        match self.value {
            DeValue::Integer(i) => parse_int(i.as_str(), i.radix())
                .and_then(|i| u64::try_from(i).ok())
                .ok_or_else(|| {
                    self.error(format!(
                        "expected a non-negative integer, found {}",
                        i.as_str()
                    ))
                }),
            _ => Err(self.expected("a non-negative integer")),
        }
    }

    pub fn u32(&self) -> Result<u32, InputError> {
        let x = self.u64()?;
        u32::try_from(x)
            .map_err(|_| self.error(format!("expected an integer up to {}, found {x}", u32::MAX)))
    }

    pub fn positive(&self) -> Result<f64, InputError> {
        let x = self.f64()?;
        if x > 0.0 {
            Ok(x)
        } else {
            Err(self.error(format!("expected a number > 0, found {x}")))
        }
    }

    pub fn non_negative(&self) -> Result<f64, InputError> {
        let x = self.f64()?;
        if x >= 0.0 {
            Ok(x)
        } else {
            Err(self.error(format!("expected a number >= 0, found {x}")))
        }
    }

    /// A number in `[lo, hi]`.
    pub fn in_range(&self, lo: f64, hi: f64) -> Result<f64, InputError> {
        let x = self.f64()?;
        if (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(self.error(format!("expected a number from {lo} to {hi}, found {x}")))
        }
    }

    /// Three finite numbers.
    pub fn vec3(&self) -> Result<Vec3, InputError> {
        let a = self
            .array()
            .map_err(|_| self.expected("an array of three numbers [x, y, z]"))?;
        if a.len() != 3 {
            return Err(self.error(format!(
                "expected an array of three numbers [x, y, z], found {} elements",
                a.len()
            )));
        }
        Ok(Vec3::new(a[0].f64()?, a[1].f64()?, a[2].f64()?))
    }

    /// A non-zero vector, normalised.
    pub fn direction(&self) -> Result<Vec3, InputError> {
        let v = self.vec3()?;
        foam_core::try_normalize(v)
            .ok_or_else(|| self.error("expected a non-zero direction, found [0, 0, 0]"))
    }

    /// Three numbers, each >= 0 (colours and intensities, linear RGB).
    pub fn rgb(&self) -> Result<[f64; 3], InputError> {
        let v = self.vec3()?;
        if v.iter().any(|&c| c < 0.0) {
            return Err(self.error(format!(
                "expected three numbers >= 0 (linear RGB), found [{}, {}, {}]",
                v.x, v.y, v.z
            )));
        }
        Ok([v.x, v.y, v.z])
    }

    /// One of a fixed set of strings.
    pub fn choice<T: Copy>(&self, options: &[(&str, T)]) -> Result<T, InputError> {
        let names: Vec<_> = options.iter().map(|(n, _)| format!("\"{n}\"")).collect();
        let s = self
            .str()
            .map_err(|_| self.expected(&format!("one of {}", names.join(", "))))?;
        let found = options.iter().find(|(n, _)| *n == s);
        self.doc.record(|log| {
            let c = log.choices.entry(self.pattern.clone()).or_default();
            c.options = options.iter().map(|(n, _)| n.to_string()).collect();
            if found.is_some() {
                c.chosen.insert(s.to_string());
            }
        });
        found.map(|(_, t)| *t).ok_or_else(|| {
            self.error(format!(
                "expected one of {}, found \"{s}\"",
                names.join(", ")
            ))
        })
    }
}

fn parse_float(s: &str) -> Option<f64> {
    let t: String = s.chars().filter(|&c| c != '_').collect();
    match t.trim_start_matches('+') {
        "inf" => Some(f64::INFINITY),
        "-inf" => Some(f64::NEG_INFINITY),
        "nan" | "-nan" => Some(f64::NAN),
        other => other.parse().ok(),
    }
}

fn parse_int(s: &str, radix: u32) -> Option<i64> {
    let t: String = s.chars().filter(|&c| c != '_').collect();
    let (neg, body) = match t.strip_prefix('-') {
        Some(b) => (true, b),
        None => (false, t.trim_start_matches('+')),
    };
    let body = body
        .trim_start_matches("0x")
        .trim_start_matches("0o")
        .trim_start_matches("0b");
    let v = i64::from_str_radix(body, radix).ok()?;
    Some(if neg { -v } else { v })
}

/// Checks the `format` key: missing or malformed is invalid input; a known family with
/// another major version is [`InputErrorKind::UnsupportedVersion`].
pub fn check_format(root: &Table<'_, '_>, expected: &str) -> Result<(), InputError> {
    let family = expected
        .rsplit_once('/')
        .map(|(f, _)| f)
        .unwrap_or(expected);
    let v = root.required("format", &format!("format = \"{expected}\""))?;
    let s = v.str()?;
    if s == expected {
        return Ok(());
    }
    let mut e = v.error(format!("expected format \"{expected}\", found \"{s}\""));
    if let Some((fam, ver)) = s.rsplit_once('/') {
        if fam == family && ver.parse::<u32>().is_ok() {
            e.kind = InputErrorKind::UnsupportedVersion;
            e.message = format!("unsupported version \"{s}\": this build reads \"{expected}\"");
        }
    }
    Err(e)
}
