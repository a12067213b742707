//! Running a stage binary and looking at what it did.

use std::ffi::OsStr;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Output};

/// A binary under test, by path: `Bin::new(env!("CARGO_BIN_EXE_foam-geom"))`.
#[derive(Clone, Debug)]
pub struct Bin {
    path: PathBuf,
    /// The child's address-space limit (`RLIMIT_AS`), bytes.
    address_space: Option<u64>,
}

/// An address-space limit for a stage binary run with `--threads 2` or fewer on a test's
/// small inputs, for [`Bin::address_space`]. The smallest limit such runs pass under,
/// found by bisection with `ulimit -v`, is about 290 MiB for foam-sim on two threads (the
/// program and its libraries, a stack per thread, and glibc's malloc reserving 64 MiB of
/// address space for each thread's arena) and far less for foam-geom; 1 GiB leaves room for
/// more arenas and a larger stack limit, while a reservation of what an untrusted count
/// claims (gigabytes to terabytes) fails.
pub const SMALL_RUN_ADDRESS_SPACE: u64 = 1 << 30;

impl Bin {
    pub fn new(path: impl Into<PathBuf>) -> Bin {
        Bin {
            path: path.into(),
            address_space: None,
        }
    }

    /// The binary run with its address space limited to `bytes` (`RLIMIT_AS`, set in the
    /// child before it starts): an allocation beyond it fails, and the program aborts
    /// ("memory allocation of N bytes failed"), however much memory the machine has. A
    /// reservation that is never touched costs no memory, so only this limit makes a
    /// reservation of what an input claims fail everywhere. Mapped files, thread stacks
    /// and allocator arenas count too: see [`SMALL_RUN_ADDRESS_SPACE`].
    pub fn address_space(mut self, bytes: u64) -> Bin {
        self.address_space = Some(bytes);
        self
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A command for the binary, for what [`Bin::run`] does not cover (a child to signal,
    /// piped stderr).
    pub fn command(&self) -> Command {
        let mut c = Command::new(&self.path);
        if let Some(bytes) = self.address_space {
            // SAFETY: the closure runs in the forked child before exec and makes only the
            // async-signal-safe calls getrlimit and setrlimit.
            unsafe {
                c.pre_exec(move || limit_address_space(bytes));
            }
        }
        c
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

/// Lowers this process's soft `RLIMIT_AS` to `bytes` (or to the hard limit, if that is
/// lower).
fn limit_address_space(bytes: u64) -> std::io::Result<()> {
    let mut r = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: `r` is a valid rlimit for both calls.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_AS, &mut r) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        r.rlim_cur = (bytes as libc::rlim_t).min(r.rlim_max);
        if libc::setrlimit(libc::RLIMIT_AS, &r) != 0 {
            return Err(std::io::Error::last_os_error());
        }
    }
    Ok(())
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
    fn an_address_space_limit_holds_in_the_child() {
        // `ulimit -v` prints RLIMIT_AS in KiB.
        let limited = Bin::new("sh").address_space(SMALL_RUN_ADDRESS_SPACE);
        let r = limited.run(["-c", "ulimit -v"]);
        assert_eq!(r.stdout.trim(), (SMALL_RUN_ADDRESS_SPACE >> 10).to_string());
    }

    #[test]
    #[should_panic(expected = "expected 0")]
    fn assert_ok_fails_on_a_failed_run() {
        sh("exit 1").assert_ok();
    }
}
