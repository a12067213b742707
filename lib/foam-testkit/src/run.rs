//! Running a stage binary and looking at what it did.

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Output};

/// A binary under test, by path: `Bin::new(env!("CARGO_BIN_EXE_foam-geom"))`.
#[derive(Clone, Debug)]
pub struct Bin {
    path: PathBuf,
}

impl Bin {
    pub fn new(path: impl Into<PathBuf>) -> Bin {
        Bin { path: path.into() }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A command for the binary, for what [`Bin::run`] does not cover (a child to signal,
    /// piped stderr).
    pub fn command(&self) -> Command {
        Command::new(&self.path)
    }

    /// Runs the binary with `args` to its end and captures its exit code and output.
    #[track_caller]
    pub fn run<I, S>(&self, args: I) -> Run
    where
        I: IntoIterator<Item = S>,
        S: AsRef<OsStr>,
    {
        let output = self
            .command()
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", self.path.display()));
        Run::from(output)
    }
}

/// A path as a command-line argument (the tests' temporary paths are UTF-8).
#[track_caller]
pub fn arg(p: &Path) -> &str {
    p.to_str()
        .unwrap_or_else(|| panic!("{} is not UTF-8", p.display()))
}

/// A finished run: its exit status and its output (stdout and stderr as text, lossily).
#[derive(Clone, Debug)]
pub struct Run {
    pub status: ExitStatus,
    pub stdout: String,
    pub stderr: String,
}

impl From<Output> for Run {
    fn from(o: Output) -> Run {
        Run {
            status: o.status,
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        }
    }
}

impl Run {
    /// The exit code; `None` when a signal ended the process.
    pub fn code(&self) -> Option<i32> {
        self.status.code()
    }

    pub fn success(&self) -> bool {
        self.status.success()
    }

    /// The last line of stderr (a stage's summary line), or "".
    pub fn last_line(&self) -> &str {
        self.stderr.lines().last().unwrap_or("")
    }

    /// Fails the test, showing stderr, unless the run exited 0.
    #[track_caller]
    pub fn assert_ok(&self) -> &Run {
        assert!(
            self.success(),
            "exit {:?}, expected 0; stderr:\n{}",
            self.code(),
            self.stderr
        );
        self
    }

    /// Fails the test, showing stderr, unless the run exited with `code`.
    #[track_caller]
    pub fn assert_exit(&self, code: i32) -> &Run {
        assert_eq!(
            self.code(),
            Some(code),
            "exit code; stderr:\n{}",
            self.stderr
        );
        self
    }

    /// What is wrong with a run that should have been refused: an exit code not in `codes`,
    /// a needle that stderr lacks, a panic. Empty when nothing is.
    pub fn refusal_faults(&self, codes: &[i32], needles: &[&str]) -> Vec<String> {
        let mut wrong = vec![];
        match self.code() {
            Some(c) if codes.contains(&c) => {}
            c => wrong.push(format!("exit {c:?}, expected {codes:?}")),
        }
        for n in needles {
            if !self.stderr.contains(n) {
                wrong.push(format!("stderr lacks {n:?}"));
            }
        }
        if self.stderr.contains("panicked") {
            wrong.push("stderr says panicked".into());
        }
        wrong
    }

    /// Fails the test unless the run exited with `code`, its stderr holds every needle and
    /// it did not panic.
    #[track_caller]
    pub fn assert_refused(&self, code: i32, needles: &[&str]) -> &Run {
        let wrong = self.refusal_faults(&[code], needles);
        assert!(
            wrong.is_empty(),
            "{}; stderr:\n{}",
            wrong.join("; "),
            self.stderr
        );
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str) -> Run {
        Bin::new("sh").run(["-c", script])
    }

    #[test]
    fn a_run_captures_code_and_both_streams() {
        let r = sh("echo out; echo first >&2; echo last >&2; exit 3");
        assert_eq!(r.code(), Some(3));
        assert_eq!(r.stdout, "out\n");
        assert_eq!(r.last_line(), "last");
        r.assert_exit(3);
        assert!(r.refusal_faults(&[3], &["first", "last"]).is_empty());
    }

    #[test]
    fn refusal_faults_name_each_fault() {
        let r = sh("echo \"thread 'main' panicked at x\" >&2; exit 1");
        let f = r.refusal_faults(&[2], &["scene.toml"]);
        assert_eq!(f.len(), 3, "{f:?}");
        assert!(f[0].contains("exit Some(1), expected [2]"));
        assert!(f[1].contains("scene.toml") && f[2].contains("panicked"));
    }

    #[test]
    #[should_panic(expected = "expected 0")]
    fn assert_ok_fails_on_a_failed_run() {
        sh("exit 1").assert_ok();
    }
}
