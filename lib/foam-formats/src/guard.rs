//! The backstop for damaged files: decoding runs under [`catch`], which turns a panic
//! inside a decoder (parquet-rs and mcap panic on some malformed inputs instead of
//! returning an error) into a [`FormatError`] that names the file.
//!
//! A caught panic is not printed: the first [`catch`] installs a panic hook that stays
//! silent while the panicking thread is inside a [`catch`] and otherwise calls the hook
//! that was installed before (the default one prints as usual). Panics anywhere else, and
//! in other threads, print as they always did. A program that installs its own hook after
//! a file was read replaces this filter; caught panics are then printed by that hook, and
//! still caught.

use crate::error::FormatError;
use std::cell::Cell;
use std::path::Path;
use std::sync::Once;

thread_local! {
    /// How many [`catch`] calls this thread is inside.
    static DEPTH: Cell<u32> = const { Cell::new(0) };
}

static HOOK: Once = Once::new();

fn install_quiet_hook() {
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if DEPTH.with(Cell::get) == 0 {
                previous(info);
            }
        }));
    });
}

/// Leaves the quiet section even when `f` unwinds.
struct Inside;

impl Inside {
    fn enter() -> Inside {
        DEPTH.with(|d| d.set(d.get() + 1));
        Inside
    }
}

impl Drop for Inside {
    fn drop(&mut self) {
        DEPTH.with(|d| d.set(d.get().saturating_sub(1)));
    }
}

/// Runs one decoding step over `path`. A panic inside becomes
/// `"<step> (the decoder failed on malformed data: <panic message>)"`, naming the file.
pub fn catch<T>(
    path: &Path,
    step: &str,
    f: impl FnOnce() -> Result<T, FormatError>,
) -> Result<T, FormatError> {
    install_quiet_hook();
    let result = {
        let _inside = Inside::enter();
        // Readers hold no state that a panic could leave half-updated: the file is only
        // read, and the result is dropped.
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(f))
    };
    match result {
        Ok(r) => r,
        Err(payload) => {
            let why = payload
                .downcast_ref::<String>()
                .map(String::as_str)
                .or_else(|| payload.downcast_ref::<&str>().copied())
                .unwrap_or("no message");
            Err(FormatError::invalid(
                path,
                format!("{step} (the decoder failed on malformed data: {why})"),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_an_error_naming_the_file_and_depth_unwinds() {
        let p = Path::new("/data/broken.parquet");
        let e = catch::<()>(p, "cannot decode", || panic!("index out of bounds")).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("/data/broken.parquet")
                && msg.contains("cannot decode")
                && msg.contains("index out of bounds"),
            "{msg}"
        );
        assert_eq!(e.exit_code(), 1);
        assert_eq!(
            DEPTH.with(Cell::get),
            0,
            "the quiet section ends after a panic"
        );
        // Errors and values pass through unchanged.
        assert_eq!(catch(p, "x", || Ok(7)).unwrap(), 7);
        let e = catch::<()>(p, "x", || Err(FormatError::invalid(p, "plain"))).unwrap_err();
        assert_eq!(e.to_string(), "plain: /data/broken.parquet");
    }
}
