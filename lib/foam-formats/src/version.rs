//! Schema ids and the versioning policy of `schemas/README.md`.
//!
//! A file names its schema as `FAMILY/MAJOR` or `FAMILY/MAJOR.MINOR` (`foam.bubbles/1`,
//! `foam.geometry/1.1`); a minor version of 0 is written without it, so `foam.bubbles/1`
//! is version 1.0. [`check_schema`] applies the policy:
//!
//! - the same major version and a minor version this build knows: read;
//! - the same major version and a newer minor version: read, with one warning on stderr
//!   per file (naming the file and both versions); what this build does not know (columns,
//!   protobuf fields, metadata keys) is ignored;
//! - another major version: [`FormatError::UnsupportedVersion`] (exit code 3);
//! - another family or no version at all: not a file of this kind (exit code 1).

use crate::error::FormatError;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// A schema version: `major.minor`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Version {
    pub major: u32,
    pub minor: u32,
}

/// One decimal number without a sign or leading zeros.
fn number(s: &str) -> Option<u32> {
    let canonical =
        !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()) && (s == "0" || !s.starts_with('0'));
    canonical.then(|| s.parse().ok()).flatten()
}

/// Splits `FAMILY/MAJOR[.MINOR]` into the family and the version.
pub fn parse(id: &str) -> Option<(&str, Version)> {
    let (family, v) = id.rsplit_once('/')?;
    let (major, minor) = match v.split_once('.') {
        Some((a, b)) => (number(a)?, number(b)?),
        None => (number(v)?, 0),
    };
    (!family.is_empty()).then_some((family, Version { major, minor }))
}

/// Files already warned about in this process: each newer-minor file is named once.
static WARNED: Mutex<BTreeSet<PathBuf>> = Mutex::new(BTreeSet::new());

/// The warning for a file of a newer minor version.
pub fn newer_minor_warning(path: &Path, found: &str, supported: &str) -> String {
    format!(
        "warning: {}: schema \"{found}\" is newer than \"{supported}\", which this build reads; \
         reading it and ignoring what this build does not know",
        path.display()
    )
}

/// Whether `path` was read as a newer minor version (and warned about) in this process.
pub fn warned(path: &Path) -> bool {
    WARNED
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .contains(path)
}

/// Checks a schema id found in a file against the one this build writes (`supported`) and
/// returns the file's version. See the module documentation for the policy.
pub fn check_schema(path: &Path, found: &str, supported: &str) -> Result<Version, FormatError> {
    let (family, ours) = parse(supported).expect("this build's schema ids are well-formed");
    let not_ours = || {
        FormatError::invalid(
            path,
            format!("not a {supported} file (its schema is \"{found}\")"),
        )
    };
    let (f, v) = parse(found).ok_or_else(not_ours)?;
    if f != family {
        return Err(not_ours());
    }
    if v.major != ours.major {
        return Err(FormatError::UnsupportedVersion {
            path: path.to_path_buf(),
            found: found.to_string(),
            supported: supported.to_string(),
        });
    }
    if v.minor > ours.minor {
        let first = WARNED
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(path.to_path_buf());
        if first {
            eprintln!("{}", newer_minor_warning(path, found, supported));
        }
    }
    Ok(v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_parse_with_an_implied_minor_of_zero() {
        let v = |major, minor| Version { major, minor };
        assert_eq!(parse("foam.bubbles/1"), Some(("foam.bubbles", v(1, 0))));
        assert_eq!(parse("foam.geometry/1.1"), Some(("foam.geometry", v(1, 1))));
        assert_eq!(parse("a/b/12.30"), Some(("a/b", v(12, 30))));
        for bad in [
            "foam.bubbles",
            "foam.bubbles/",
            "/1",
            "foam.bubbles/1.",
            "foam.bubbles/.1",
            "foam.bubbles/01",
            "foam.bubbles/1.01",
            "foam.bubbles/+1",
            "foam.bubbles/1.1.1",
            "foam.bubbles/x",
            "foam.bubbles/99999999999",
        ] {
            assert_eq!(parse(bad), None, "{bad}");
        }
        assert!(v(1, 1) > v(1, 0) && v(2, 0) > v(1, 9));
    }

    #[test]
    fn the_policy() {
        let p = Path::new("/data/f.parquet");
        let ok = |found, supported| check_schema(p, found, supported).map_err(|e| e.exit_code());
        assert_eq!(ok("foam.geometry/1", "foam.geometry/1.1").unwrap().minor, 0);
        assert_eq!(
            ok("foam.geometry/1.1", "foam.geometry/1.1").unwrap().minor,
            1
        );
        assert!(!warned(p));
        assert_eq!(
            ok("foam.geometry/1.7", "foam.geometry/1.1").unwrap().minor,
            7
        );
        assert!(warned(p), "a newer minor version is warned about");
        assert_eq!(ok("foam.geometry/2", "foam.geometry/1.1"), Err(3));
        assert_eq!(ok("foam.geometry/0.4", "foam.geometry/1.1"), Err(3));
        assert_eq!(ok("foam.bubbles/1", "foam.geometry/1.1"), Err(1));
        assert_eq!(ok("foam.geometry/one", "foam.geometry/1.1"), Err(1));
        assert_eq!(ok("", "foam.geometry/1.1"), Err(1));
        let msg = newer_minor_warning(p, "foam.geometry/1.7", "foam.geometry/1.1");
        assert!(
            msg.contains("/data/f.parquet")
                && msg.contains("\"foam.geometry/1.7\"")
                && msg.contains("\"foam.geometry/1.1\""),
            "{msg}"
        );
    }
}
