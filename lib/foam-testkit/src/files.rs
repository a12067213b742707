//! What a folder holds after a run, and damaged copies of stage files.

use std::path::Path;

/// The names in `dir`, sorted; empty when `dir` does not exist. Fails the test on any
/// other error.
#[track_caller]
pub fn names(dir: &Path) -> Vec<String> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return vec![],
        Err(e) => panic!("{}: {e}", dir.display()),
    };
    let mut v: Vec<String> = rd
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Whether `path` (a file or a folder) exists; removes it if it does, so the next case of
/// a loop starts clean.
#[track_caller]
pub fn take_output(path: &Path) -> bool {
    let Ok(m) = std::fs::symlink_metadata(path) else {
        return false;
    };
    let removed = if m.is_dir() {
        std::fs::remove_dir_all(path)
    } else {
        std::fs::remove_file(path)
    };
    removed.unwrap_or_else(|e| panic!("cannot remove {}: {e}", path.display()));
    true
}

/// The start of a PNG (signature and the first bytes of its header chunk): a foreign file
/// under a stage file's name.
pub const PNG_START: &[u8] = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\0\x01\0\0\0\x01\x08\x02";

/// `count` offsets spread evenly over `0..len`, the first and the last byte included:
/// where a test cuts or flips a file of `len` bytes (`len >= 1`, `count >= 2`).
pub fn spread(len: usize, count: usize) -> impl Iterator<Item = usize> {
    assert!(len >= 1 && count >= 2, "spread({len}, {count})");
    (0..count).map(move |i| (len - 1) * i / (count - 1))
}

/// `bytes` with one bit of byte `at` flipped, the bit drawn from `rng`.
pub fn flip_bit(bytes: &[u8], at: usize, rng: &mut foam_core::Rng) -> Vec<u8> {
    let mut b = bytes.to_vec();
    b[at] ^= 1 << rng.below(8);
    b
}

/// A Parquet stage file with its `foam` key-value key renamed: still valid Parquet, with no
/// `foam` entry.
#[track_caller]
pub fn without_foam_entry(parquet: &[u8]) -> Vec<u8> {
    let mut b = parquet.to_vec();
    let key = b
        .windows(5)
        .rposition(|w| w == b"\x04foam")
        .expect("the foam key in the Parquet footer");
    b[key + 2] = b'x';
    b
}

/// The schema id that a stage file's `foam` entry names, found in its bytes (the entry is
/// JSON text, uncompressed in a Parquet footer), e.g. `foam.geometry/1.3`; `None` if there
/// is none. Whether a file is of the version it should be, whatever a reader makes of it.
pub fn entry_schema(bytes: &[u8]) -> Option<&str> {
    let key = b"\"schema\":\"";
    let start = bytes.windows(key.len()).position(|w| w == key)? + key.len();
    let len = bytes[start..].iter().position(|&b| b == b'"')?;
    std::str::from_utf8(&bytes[start..start + len]).ok()
}

/// Sets `path`'s modification time to `t` (make's and the farm's up-to-date rule read it).
pub fn set_modified(path: &Path, t: std::time::SystemTime) {
    std::fs::File::options()
        .write(true)
        .open(path)
        .unwrap()
        .set_modified(t)
        .unwrap();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_covers_both_ends_evenly() {
        assert_eq!(spread(11, 3).collect::<Vec<_>>(), [0, 5, 10]);
        assert_eq!(spread(1, 2).collect::<Vec<_>>(), [0, 0]);
    }

    #[test]
    fn names_and_take_output() {
        let d = tempfile::tempdir().unwrap();
        assert!(names(&d.path().join("none")).is_empty());
        std::fs::write(d.path().join("b"), "").unwrap();
        std::fs::create_dir(d.path().join("a")).unwrap();
        std::fs::write(d.path().join("a/x"), "").unwrap();
        assert_eq!(names(d.path()), ["a", "b"]);
        assert!(take_output(&d.path().join("a")) && take_output(&d.path().join("b")));
        assert!(!take_output(&d.path().join("b")));
        assert!(names(d.path()).is_empty());
    }

    #[test]
    fn a_flip_changes_one_bit_and_the_foam_key_is_renamed() {
        let mut rng = foam_core::Rng::seed_from_u64(1);
        let b = flip_bit(&[0u8; 4], 2, &mut rng);
        assert_eq!(b[2].count_ones(), 1);
        assert_eq!(b.iter().map(|x| x.count_ones()).sum::<u32>(), 1);
        assert_eq!(without_foam_entry(b"..\x04foam.."), b"..\x04fxam..");
    }

    #[test]
    fn the_entry_schema_is_the_schema_key_not_the_simulation_s() {
        let entry = br#"{"sim_schema":"foam.bubbles/1","schema":"foam.geometry/1.3","x":1}"#;
        assert_eq!(entry_schema(entry), Some("foam.geometry/1.3"));
        assert_eq!(entry_schema(br#"{"sim_schema":"foam.bubbles/1"}"#), None);
        assert_eq!(entry_schema(br#""schema":"unterminated"#), None);
    }
}
