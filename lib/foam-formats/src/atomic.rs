//! Atomic output files: written under a temporary name in the target folder, synced, then
//! renamed. Dropped without [`AtomicFile::commit`], the temporary file is removed, so a
//! failed stage leaves no final-named file and no litter (docs/robustness.md, "Outputs").

use crate::error::FormatError;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporary files being written by this process, so a signal handler can remove them
/// before the process exits ([`remove_pending_temps`]).
static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

fn register(p: &Path) {
    if let Ok(mut v) = PENDING.lock() {
        v.push(p.to_path_buf());
    }
}

fn unregister(p: &Path) {
    if let Ok(mut v) = PENDING.lock() {
        v.retain(|q| q != p);
    }
}

/// Removes every temporary file this process is still writing (for signal handlers:
/// the process is about to exit, and no final-named file is touched).
pub fn remove_pending_temps() {
    if let Ok(v) = PENDING.lock() {
        for p in v.iter() {
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Removes temporary files in `dir` left by processes that no longer run (a stage killed
/// with SIGKILL leaves its temp file; it never has a final name). Linux: checks /proc.
pub fn remove_stale_temps(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .strip_prefix('.')
            .and_then(|n| n.rsplit_once(".tmp-"))
            .map(|(_, pid)| pid.to_string())
        else {
            continue;
        };
        if pid.parse::<u32>().is_ok()
            && Path::new("/proc/self").exists()
            && !Path::new("/proc").join(&pid).exists()
        {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

pub struct AtomicFile {
    final_path: PathBuf,
    temp_path: PathBuf,
    writer: Option<BufWriter<File>>,
}

/// The temporary name used for `path`: hidden, in the same folder, with the process id.
pub fn temp_path_for(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.tmp-{}", std::process::id()))
}

impl AtomicFile {
    pub fn create(path: &Path) -> Result<AtomicFile, FormatError> {
        if path.is_dir() {
            return Err(FormatError::invalid(
                path,
                "output path is a directory, expected a file name",
            ));
        }
        let temp_path = temp_path_for(path);
        let file = File::create(&temp_path)
            .map_err(|e| FormatError::io("cannot create output file", path, e))?;
        register(&temp_path);
        Ok(AtomicFile {
            final_path: path.to_path_buf(),
            temp_path,
            writer: Some(BufWriter::with_capacity(1 << 20, file)),
        })
    }

    pub fn path(&self) -> &Path {
        &self.final_path
    }

    pub fn writer(&mut self) -> &mut BufWriter<File> {
        self.writer.as_mut().expect("writer taken only by commit")
    }

    /// Flushes, syncs and renames to the final name.
    pub fn commit(self) -> Result<(), FormatError> {
        let dest = self.final_path.clone();
        self.commit_as(&dest)
    }

    /// Like [`AtomicFile::commit`] but under another final name (a partial result).
    pub fn commit_as(mut self, dest: &Path) -> Result<(), FormatError> {
        let mut w = self.writer.take().expect("commit once");
        w.flush()
            .map_err(|e| FormatError::io("cannot write output file", dest, e))?;
        let file = w
            .into_inner()
            .map_err(|e| FormatError::io("cannot write output file", dest, e.into_error()))?;
        file.sync_all()
            .map_err(|e| FormatError::io("cannot sync output file", dest, e))?;
        drop(file);
        std::fs::rename(&self.temp_path, dest)
            .map_err(|e| FormatError::io("cannot rename output file into place", dest, e))?;
        unregister(&self.temp_path);
        if let Some(dir) = dest.parent() {
            let dir = if dir.as_os_str().is_empty() {
                Path::new(".")
            } else {
                dir
            };
            if let Ok(d) = File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.writer().flush()
    }
}

impl std::io::Seek for AtomicFile {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.writer().seek(pos)
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.writer.take().is_some() {
            let _ = std::fs::remove_file(&self.temp_path);
        }
        unregister(&self.temp_path);
    }
}

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), FormatError> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)
        .map_err(|e| FormatError::io("cannot write output file", path, e))?;
    f.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uncommitted_files_leave_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.bin");
        {
            let mut f = AtomicFile::create(&p).unwrap();
            f.write_all(b"half").unwrap();
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_atomic(&p, b"whole").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"whole");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
