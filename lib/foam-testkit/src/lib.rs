//! What the stage programs' end-to-end tests (`bins/*/tests/`) share, so each test says
//! only what it checks:
//!
//! - [`run`]: a binary run by path with arguments ([`Bin`]), its exit code, stdout and
//!   stderr ([`Run`]), and the checks every refused run must pass
//!   ([`Run::refusal_faults`]: the exit code, the words the message must hold, no panic).
//! - [`fixture`]: the repository's test scenes, a small simulation run through a test's own
//!   foam-sim ([`simulate`]), hand-made bubble and geometry frames written as stage files,
//!   a folder of render inputs, a scratch folder ([`Workdir`]).
//! - [`corpus`]: the `# expect:` headers of the broken-input corpus (`tests/corpus/inputs/`)
//!   and the check of a binary's run on each file.
//! - [`files`]: what a folder holds ([`names`]), whether an output appeared
//!   ([`take_output`]), and damaged copies of a file (truncations, bit flips, foreign bytes).
//! - [`synthetic`]: a jammed foam on a floor and a view of it, made in memory, for the
//!   renderer's tests, examples and benchmarks.
//!
//! Paths of binaries come from each test's `env!("CARGO_BIN_EXE_<name>")`: cargo sets it
//! only for the tested crate's own binaries (and builds only those), so a test that needs
//! another stage's output runs that stage in process through its library (see
//! [`simulate`]), never a binary that may be stale.
//!
//! Dev-only: a `[dev-dependencies]` entry of the binaries and of foam-optics, never
//! published.

pub mod corpus;
pub mod files;
pub mod fixture;
pub mod run;
pub mod synthetic;

pub use files::{names, take_output};
pub use fixture::{root, simulate, Workdir};
pub use run::{arg, Bin, Run};
