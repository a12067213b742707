//! [`FormatError`], the one error type of the crate, and [`chain`].

use std::path::{Path, PathBuf};

/// Everything that can go wrong reading or writing a stage file. Each variant names the
/// file; [`FormatError::exit_code`] maps it to the pipeline's exit codes.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error("{what}: {source}: {}", path.display())]
    Io {
        what: &'static str,
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("unsupported file version \"{found}\" (this build reads \"{supported}\"): {}", path.display())]
    UnsupportedVersion {
        path: PathBuf,
        found: String,
        supported: String,
    },
    #[error("{what}: {}", path.display())]
    Invalid { path: PathBuf, what: String },
}

impl FormatError {
    /// 3 for an unsupported version, else 1: the exit codes every program uses (README).
    pub fn exit_code(&self) -> i32 {
        match self {
            FormatError::UnsupportedVersion { .. } => 3,
            _ => 1,
        }
    }
    pub fn invalid(path: &Path, what: impl Into<String>) -> Self {
        FormatError::Invalid {
            path: path.to_path_buf(),
            what: what.into(),
        }
    }
    pub fn io(what: &'static str, path: &Path, source: std::io::Error) -> Self {
        FormatError::Io {
            what,
            path: path.to_path_buf(),
            source,
        }
    }
}

/// An error and all its causes, `: `-separated (so an OS error such as "No space left
/// on device" is never hidden behind a library's summary).
pub fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        let t = c.to_string();
        if !s.contains(&t) {
            s.push_str(": ");
            s.push_str(&t);
        }
        cur = c.source();
    }
    s
}
