//! What the stage programs share: one place that turns an outcome into an exit code, the
//! thread pool, and progress reporting (a bar on a terminal, plain lines in logs).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// The exit codes of every program (`foam-sim`, `foam-geom`, `foam-render`,
/// `foam-sheet`, `foam-export`): each exits with one of these and no other. The README
/// and each program's `--help` list the same codes.
pub mod exit {
    /// Done (also `--help` and `--version`).
    pub const OK: i32 = 0;
    /// Any other failure: an input that cannot be read or is invalid (a TOML error names
    /// `file:line: `key``), a damaged stage file, an output that cannot be written, a
    /// simulation that went numerically wrong, an option value refused after parsing
    /// (`--threads 0`).
    pub const FAILURE: i32 = 1;
    /// A command line that does not parse: an unknown or missing option, a value of the
    /// wrong type. clap prints the usage and exits with this code itself (its usage errors
    /// exit 2); the constant names it for tests and scripts.
    pub const USAGE: i32 = 2;
    /// A stage file (`foam.bubbles`, `foam.geometry`) or an input's `format` of a major
    /// version this build does not read. `foam-sheet` reads only PNGs and never returns it.
    pub const UNSUPPORTED_VERSION: i32 = 3;
    /// Stopped by SIGINT or SIGTERM (128 + SIGINT, as shells report it), temporary files
    /// removed. `foam-sim` first finishes the frame it is on, saves a checkpoint and keeps
    /// the frames done (`--resume` goes on from there); a second signal stops it at once.
    pub const INTERRUPTED: i32 = 130;
}

static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// How a stage wants SIGINT and SIGTERM handled.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OnSignal {
    /// Remove the temporary files being written and exit at once (exit code 130).
    Exit,
    /// Note it ([`interrupted`] turns true) so the stage can stop at a safe point and keep
    /// its work; a second signal exits at once.
    Note,
}

/// Installs the SIGINT/SIGTERM handler. Either way no final-named file is left half
/// written: temporary files are removed (foam_formats::atomic).
pub fn handle_signals(mode: OnSignal) -> anyhow::Result<()> {
    ctrlc::set_handler(move || {
        if mode == OnSignal::Note && !INTERRUPTED.swap(true, Ordering::SeqCst) {
            return;
        }
        foam_formats::atomic::remove_pending_temps();
        eprintln!("interrupted: temporary files removed");
        std::process::exit(exit::INTERRUPTED);
    })
    .map_err(|e| anyhow::anyhow!("cannot install the signal handler: {e}"))
}

/// True once SIGINT or SIGTERM arrived (with [`OnSignal::Note`]).
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// The error a stage returns when it stopped for a signal (exit code 130).
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted: {}", self.0)
    }
}

impl std::error::Error for Interrupted {}

/// The exit code for an error, from the first of its causes (outermost first) that is an
/// [`Interrupted`] (130), a `foam_formats::FormatError` (3 for an unsupported version,
/// else 1) or a `foam_scene::InputError` (3 for an unsupported `format` version, else 1);
/// 1 when none is.
pub fn exit_code(e: &anyhow::Error) -> i32 {
    for cause in e.chain() {
        if cause.downcast_ref::<Interrupted>().is_some() {
            return exit::INTERRUPTED;
        }
        if let Some(fe) = cause.downcast_ref::<foam_formats::FormatError>() {
            return fe.exit_code();
        }
        if let Some(ie) = cause.downcast_ref::<foam_scene::InputError>() {
            if ie.kind == foam_scene::InputErrorKind::UnsupportedVersion {
                return exit::UNSUPPORTED_VERSION;
            }
            return exit::FAILURE;
        }
    }
    exit::FAILURE
}

/// Runs a stage's `run` with SIGINT/SIGTERM handled as `on_signal` says, prints its
/// error chain once and exits with the right code.
pub fn main_with(tool: &str, on_signal: OnSignal, run: impl FnOnce() -> anyhow::Result<()>) -> ! {
    if let Err(e) = handle_signals(on_signal) {
        eprintln!("{tool}: warning: {e:#}");
    }
    match run() {
        Ok(()) => std::process::exit(exit::OK),
        Err(e) => {
            eprintln!("{tool}: error: {e:#}");
            std::process::exit(exit_code(&e))
        }
    }
}

/// Parses a frame range `A..B` or `A..=B`, both ends included. Used as the `--frames`
/// value parser, so a bad range is a usage error (exit 2) found before any work.
pub fn parse_frame_range(s: &str) -> anyhow::Result<(u32, u32)> {
    use anyhow::Context;
    let (a, b) = s
        .split_once("..=")
        .or_else(|| s.split_once(".."))
        .with_context(|| format!("--frames {s:?}: expected A..B, e.g. 0..99"))?;
    let a: u32 = a
        .trim()
        .parse()
        .with_context(|| format!("--frames {s:?}: {a:?} is not a frame number"))?;
    let b: u32 = b
        .trim()
        .parse()
        .with_context(|| format!("--frames {s:?}: {b:?} is not a frame number"))?;
    if b < a {
        anyhow::bail!("--frames {s:?}: the range is empty (B < A)");
    }
    Ok((a, b))
}

/// The `--frame N` / `--frames A..B` pair of options of the programs that read frames of
/// a simulation (flattened into their `Args`).
#[derive(Clone, Copy, Debug, clap::Args)]
pub struct FrameArgs {
    /// One frame; OUT is then the output file.
    #[arg(
        long,
        value_name = "N",
        conflicts_with = "frames",
        required_unless_present = "frames"
    )]
    pub frame: Option<u32>,
    /// A range of frames A..B, both ends included (A..=B is accepted too); OUT is then a
    /// folder of NNNN-numbered files.
    #[arg(long, value_name = "A..B", value_parser = parse_frame_range)]
    pub frames: Option<(u32, u32)>,
}

/// The frames a [`FrameArgs`] asks for, checked against the `count` frames of `file`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameSelection {
    pub first: u32,
    pub last: u32,
    /// True for `--frames`: the output is a folder of numbered files.
    pub folder: bool,
}

impl FrameSelection {
    pub fn resolve(
        args: &FrameArgs,
        count: u32,
        file: &std::path::Path,
    ) -> anyhow::Result<FrameSelection> {
        let sel = match (args.frame, args.frames) {
            (Some(f), _) => FrameSelection {
                first: f,
                last: f,
                folder: false,
            },
            (None, Some((first, last))) => FrameSelection {
                first,
                last,
                folder: true,
            },
            (None, None) => anyhow::bail!("give --frame N or --frames A..B"),
        };
        if sel.last >= count {
            anyhow::bail!(
                "{} holds frames 0..={} ({count} frames), not frame {}",
                file.display(),
                count.saturating_sub(1),
                sel.last
            );
        }
        Ok(sel)
    }

    /// Creates the folder the output goes in: `out` itself for `--frames`, else its parent.
    pub fn create_output_folder(&self, out: &std::path::Path) -> anyhow::Result<()> {
        use anyhow::Context;
        let dir = if self.folder {
            Some(out)
        } else {
            out.parent().filter(|d| !d.as_os_str().is_empty())
        };
        if let Some(dir) = dir {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
        }
        Ok(())
    }

    pub fn frames(&self) -> std::ops::RangeInclusive<u32> {
        self.first..=self.last
    }
}

/// `NNNN.ext`: the frame number in four digits (more when needed), for Make and globs.
pub fn frame_file_name(frame: u32, ext: &str) -> String {
    format!("{frame:04}.{ext}")
}

/// The `--threads` value parser: a whole number of at least 1, so that `--threads 0` is a
/// usage error (exit 2).
pub fn parse_threads(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!(
            "expected a whole number of threads >= 1, found {s:?}"
        )),
    }
}

/// Sets the global thread pool: `threads` if given, else rayon's default (all cores, or
/// `RAYON_NUM_THREADS`).
pub fn init_threads(threads: Option<usize>) -> anyhow::Result<()> {
    if let Some(n) = threads {
        if n == 0 {
            anyhow::bail!("--threads must be at least 1");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| anyhow::anyhow!("cannot start {n} threads: {e}"))?;
    }
    Ok(())
}

/// Progress of a stage: an indicatif bar when stderr is a terminal, else a plain line at
/// every tenth of the work (under `make -j` stderr is a pipe); nothing when quiet.
pub struct Progress {
    tool: String,
    total: u64,
    bar: Option<indicatif::ProgressBar>,
    quiet: bool,
    last_tenth: u64,
    pub started: Instant,
}

impl Progress {
    pub fn new(tool: &str, total: u64, unit: &str, quiet: bool) -> Progress {
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(&format!(
                    "{tool} [{{bar:40}}] {{pos}}/{{len}} {unit} {{msg}} ({{eta}} left)"
                ))
                .expect("valid template")
                .progress_chars("=> "),
            );
            b
        });
        Progress {
            tool: tool.to_string(),
            total,
            bar,
            quiet,
            last_tenth: 0,
            started: Instant::now(),
        }
    }

    /// Reports `done` units out of the total, with a short status message.
    pub fn set(&mut self, done: u64, msg: &str) {
        if let Some(b) = &self.bar {
            b.set_position(done);
            b.set_message(msg.to_string());
        } else if !self.quiet && self.total > 0 {
            let tenth = done * 10 / self.total;
            if tenth > self.last_tenth || done == self.total {
                self.last_tenth = tenth;
                eprintln!("{}: {done}/{} {msg}", self.tool, self.total);
            }
        }
    }

    /// Clears the bar; prints the closing summary line unless quiet.
    pub fn finish(self, summary: &str) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
        if !self.quiet {
            eprintln!("{}: {summary}", self.tool);
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn frame_ranges_include_both_ends() {
        assert_eq!(super::parse_frame_range("2..5").unwrap(), (2, 5));
        assert_eq!(super::parse_frame_range("2..=5").unwrap(), (2, 5));
        assert!(super::parse_frame_range("5..2").is_err());
        assert!(super::parse_frame_range("x").is_err());
        assert_eq!(super::frame_file_name(42, "png"), "0042.png");
        assert_eq!(super::frame_file_name(12345, "png"), "12345.png");
    }
}
