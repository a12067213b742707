//! Fuzzing the stage-file readers: proptest mutates valid files (bit flips, truncations,
//! inserted bytes, splices of the file into itself, overwritten integers) and every
//! reader must return `Ok` or an error that names the file with exit code 1 or 3 (never a
//! panic, never an allocation over `common::ALLOC_LIMIT`).
//!
//! The valid files are the seeds `tests/corpus/fuzz/<target>/seed-valid*`: foam-testkit's
//! sample files of every version (`seed-valid-1.<minor>`, with all that version's columns;
//! rewrite them with `FOAM_FUZZ_WRITE_SEEDS=1`) and older files kept as they were. Each
//! must read before it is mutated. Every other file of the corpus is replayed first.
//!
//! CI runs 512 cases per seed; `FOAM_FUZZ_CASES=200000` runs a long campaign.
//! `FOAM_FUZZ_SAVE=DIR` keeps inputs that made a decoder panic (caught by the reader) in
//! DIR, to add to `tests/corpus/fuzz/` by hand.

mod common;

use common::*;
use foam_formats::bubbles::{read_seed_table, BubblesReader};
use foam_formats::geometry::{read_geometry, read_geometry_with_optional};
use foam_testkit::files::entry_schema;
use foam_testkit::fixture::{
    sample_geometry, sample_geometry_columns, sample_run, schema_id, write_sample_geometry,
    write_sample_run, BUBBLES_MINORS, GEOMETRY_MINORS,
};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed, TestRunner};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

#[global_allocator]
static ALLOC: Bounded = Bounded;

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
        .unwrap_or(512)
}

#[derive(Clone, Debug)]
enum Mutation {
    Flip {
        at: usize,
        bit: u8,
    },
    Truncate {
        at: usize,
    },
    Insert {
        at: usize,
        bytes: Vec<u8>,
    },
    /// Copy `len` bytes from `from` over `to` (moves real structure around).
    Splice {
        from: usize,
        to: usize,
        len: usize,
    },
    /// Overwrite with an integer that headers like: 0, 1, -1, 2^31, 2^40, u64::MAX.
    Integer {
        at: usize,
        which: u8,
        width: u8,
    },
    Remove {
        at: usize,
        len: usize,
    },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        4 => (any::<usize>(), 0u8..8).prop_map(|(at, bit)| Mutation::Flip { at, bit }),
        1 => any::<usize>().prop_map(|at| Mutation::Truncate { at }),
        2 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        2 => (any::<usize>(), any::<usize>(), 1usize..64)
            .prop_map(|(from, to, len)| Mutation::Splice { from, to, len }),
        2 => (any::<usize>(), 0u8..6, 0u8..3)
            .prop_map(|(at, which, width)| Mutation::Integer { at, which, width }),
        1 => (any::<usize>(), 1usize..32).prop_map(|(at, len)| Mutation::Remove { at, len }),
    ]
}

fn apply(base: &[u8], ms: &[Mutation]) -> Vec<u8> {
    let mut b = base.to_vec();
    for m in ms {
        if b.is_empty() {
            break;
        }
        let n = b.len();
        match m {
            Mutation::Flip { at, bit } => b[at % n] ^= 1 << bit,
            Mutation::Truncate { at } => b.truncate(at % n),
            Mutation::Insert { at, bytes } => {
                let at = at % (n + 1);
                b.splice(at..at, bytes.iter().copied());
            }
            Mutation::Splice { from, to, len } => {
                let (from, to) = (from % n, to % n);
                let len = (*len).min(n - from).min(n - to);
                let piece = b[from..from + len].to_vec();
                b[to..to + len].copy_from_slice(&piece);
            }
            Mutation::Integer { at, which, width } => {
                let v: u64 = [0, 1, u64::MAX, 1 << 31, 1 << 40, u64::MAX >> 1][*which as usize];
                let w = [2usize, 4, 8][*width as usize];
                let at = at % n;
                let w = w.min(n - at);
                b[at..at + w].copy_from_slice(&v.to_le_bytes()[..w]);
            }
            Mutation::Remove { at, len } => {
                let at = at % n;
                let end = (at + len).min(n);
                b.drain(at..end);
            }
        }
    }
    b
}

fn corpus_dir(target: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/corpus/fuzz")
        .join(target)
}

static SAVED: AtomicUsize = AtomicUsize::new(0);

/// Keeps an input whose error says a decoder panicked (when `FOAM_FUZZ_SAVE` is set).
fn maybe_save(target: &str, bytes: &[u8], error: &str) {
    let Some(dir) = std::env::var_os("FOAM_FUZZ_SAVE") else {
        return;
    };
    if !error.contains("the decoder failed on malformed data") || bytes.len() > 16 << 10 {
        return;
    }
    let k = SAVED.fetch_add(1, Ordering::Relaxed);
    if k < 200 {
        let dir = Path::new(&dir).join(target);
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join(format!("caught-{k:03}")), bytes).unwrap();
        std::fs::write(dir.join(format!("caught-{k:03}.why")), error).unwrap();
    }
}

/// The seeds of `target`'s corpus, the valid files the fuzzer mutates: its `seed-valid*`
/// files, by name.
fn seeds(target: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(corpus_dir(target))
        .unwrap_or_else(|e| panic!("tests/corpus/fuzz/{target}: {e}"))
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with("seed-valid")
        })
        .collect();
    v.sort();
    v
}

/// Replays the corpus of `target` (no panic), checks that each of its seeds reads, then
/// fuzzes each seed with `cases()` cases; `read` returns the error text of a refusal
/// (after checking it), or `None` for a file that read.
fn fuzz(target: &str, ext: &str, read: &dyn Fn(&Path) -> Option<String>) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(format!("fuzzed.{ext}"));
    let mut replayed = 0;
    for e in std::fs::read_dir(corpus_dir(target)).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".why") || name.ends_with(".md") {
            continue;
        }
        std::fs::copy(e.path(), &p).unwrap();
        no_panic(&format!("corpus file {name}"), || read(&p));
        replayed += 1;
    }
    let seeds = seeds(target);
    assert!(!seeds.is_empty(), "tests/corpus/fuzz/{target}/ has no seed");
    let mut runner = TestRunner::new(Config {
        cases: cases(),
        failure_persistence: None,
        rng_seed: rng_seed(),
        ..Config::default()
    });
    let started = std::time::Instant::now();
    for seed in &seeds {
        let base = std::fs::read(seed).unwrap();
        std::fs::write(&p, &base).unwrap();
        if let Some(e) = read(&p) {
            panic!("the seed {} does not read: {e}", seed.display());
        }
        runner
            .run(&prop::collection::vec(mutation(), 1..6), |ms| {
                let b = apply(&base, &ms);
                std::fs::write(&p, &b).unwrap();
                if let Some(e) = read(&p) {
                    maybe_save(target, &b, &e);
                }
                Ok(())
            })
            .unwrap();
    }
    eprintln!(
        "fuzz {target}: {replayed} corpus files, {} seeds of {} cases in {:.1} s",
        seeds.len(),
        cases(),
        started.elapsed().as_secs_f64()
    );
}

fn refusal(p: &Path, e: foam_formats::FormatError) -> Option<String> {
    check_error(p, &e, "fuzzed");
    Some(e.to_string())
}

fn read_bubbles(p: &Path) -> Option<String> {
    let r = match foam_formats::bubbles::BubblesReader::open(p) {
        Ok(r) => r,
        Err(e) => return refusal(p, e),
    };
    let first = r.first_frame();
    for k in first..first.saturating_add(r.frame_count().min(64)) {
        if let Err(e) = r.read_frame(k) {
            return refusal(p, e);
        }
    }
    None
}

#[test]
fn fuzz_bubbles_parquet() {
    fuzz("bubbles-parquet", "parquet", &read_bubbles);
}

#[test]
fn fuzz_bubbles_mcap() {
    fuzz("bubbles-mcap", "mcap", &read_bubbles);
}

#[test]
fn fuzz_geometry() {
    fuzz("geometry", "parquet", &|p| {
        read_geometry(p).err().and_then(|e| refusal(p, e))
    });
}

#[test]
fn fuzz_seed_table() {
    fuzz("seed-table", "parquet", &|p| {
        read_seed_table(p, None).err().and_then(|e| refusal(p, e))
    });
}

/// The seed `tests/corpus/fuzz/<target>/<name>`, with `FOAM_FUZZ_WRITE_SEEDS=1` first
/// copied from `fresh`.
fn seed_file(target: &str, name: &str, fresh: &Path) -> PathBuf {
    let seed = corpus_dir(target).join(name);
    if std::env::var_os("FOAM_FUZZ_WRITE_SEEDS").is_some() {
        std::fs::create_dir_all(corpus_dir(target)).unwrap();
        std::fs::copy(fresh, &seed).unwrap();
    }
    assert!(seed.is_file(), "{} is missing", seed.display());
    seed
}

/// The seeds are foam-testkit's sample files of every version, with their values
/// (`seed-valid-1.<minor>`; written from the samples with `FOAM_FUZZ_WRITE_SEEDS=1`), and
/// every seed, those and older ones, is of the version its name says.
#[test]
fn seeds_of_the_fuzz_corpus() {
    let dir = tempfile::tempdir().unwrap();
    for minor in BUBBLES_MINORS {
        let (pq, mc) = write_sample_run(dir.path(), minor);
        for (target, fresh) in [("bubbles-parquet", pq), ("bubbles-mcap", mc)] {
            let seed = seed_file(target, &format!("seed-valid-1.{minor}"), &fresh);
            let r = BubblesReader::open(&seed).unwrap();
            for f in sample_run(minor) {
                let read = r.read_frame(f.frame).unwrap();
                assert_eq!(read, f, "{}, frame {}", seed.display(), f.frame);
            }
        }
    }
    let g = dir.path().join("g.parquet");
    for minor in GEOMETRY_MINORS {
        write_sample_geometry(&g, minor);
        let seed = seed_file("geometry", &format!("seed-valid-1.{minor}"), &g);
        let (read, _, extra) = read_geometry_with_optional(&seed).unwrap();
        assert_eq!(read, sample_geometry(minor), "{}", seed.display());
        assert_eq!(extra, sample_geometry_columns(minor), "{}", seed.display());
    }
    // The seed table was uncompressed before snappy and lz4 were read; both are kept.
    let s = dir.path().join("seed.parquet");
    write_seed_sample(&s);
    let seed = seed_file("seed-table", "seed-valid-snappy", &s);
    assert_eq!(
        read_seed_table(&seed, None).unwrap(),
        read_seed_table(&s, None).unwrap()
    );
    for (target, family) in [
        ("bubbles-parquet", "foam.bubbles"),
        ("bubbles-mcap", "foam.bubbles"),
        ("geometry", "foam.geometry"),
    ] {
        for seed in seeds(target) {
            let name = seed.file_name().unwrap().to_string_lossy().into_owned();
            let minor = name
                .strip_prefix("seed-valid-1.")
                .and_then(|m| m.parse().ok())
                .unwrap_or_else(|| panic!("{}: expected seed-valid-1.<minor>", seed.display()));
            let bytes = std::fs::read(&seed).unwrap();
            assert_eq!(
                entry_schema(&bytes),
                Some(schema_id(family, minor).as_str()),
                "{}",
                seed.display()
            );
        }
    }
}
