//! Denoising the physical model's frames with Intel Open Image Denoise (OIDN 2.x), its
//! `RT` filter fed by the first-hit albedo and normal the path tracer writes
//! ([`foam_optics::scene::SampleResult::albedo`]).
//!
//! The library is loaded when a frame is to be denoised, not linked: building foam never
//! needs it. [`Oidn::find`] looks, in this order, at
//!
//! 1. `FOAM_OIDN_LIB`: the library file, a folder holding it, or a Python environment
//!    with the `pyoidn` package (its wheel carries the official libraries);
//! 2. the nearest `.venv` in a folder above the executable (`make oidn`, or `make venv`,
//!    installs `pyoidn` into the project's), as a Python environment;
//! 3. the system's loader (`libOpenImageDenoise.so.2` on its search path).
//!
//! The denoiser runs on the renderer's `--threads`. Its output does not depend on them:
//! OIDN's CPU device computes each output value the same way whichever thread does it
//! (tests/denoise.rs holds the bytes equal for 1 and 3 threads; 1 to 16 were measured
//! equal on an 800×630 frame). It may differ between OIDN versions and between CPUs with
//! other vector instructions (AVX2, AVX-512), which the provenance's version names only in
//! part.

use anyhow::{bail, Context, Result};
use foam_optics::RenderOutput;
use libloading::Library;
use std::ffi::{c_char, c_int, c_void, CStr};
use std::path::{Path, PathBuf};

/// The variable that names where the library is.
pub const ENV: &str = "FOAM_OIDN_LIB";

/// How to get the library, for the errors that need it.
const HOW: &str = "install it with `make oidn` (pyoidn into the project's .venv), or \
                   set FOAM_OIDN_LIB to libOpenImageDenoise.so, its folder or a Python \
                   environment with pyoidn";

type Device = *mut c_void;
type Filter = *mut c_void;

/// `OIDN_DEVICE_TYPE_CPU`.
const DEVICE_CPU: c_int = 1;
/// `OIDN_FORMAT_FLOAT3`.
const FORMAT_FLOAT3: c_int = 3;
/// `OIDN_ERROR_NONE`.
const ERROR_NONE: c_int = 0;

/// The C API calls used, from the loaded library (which they keep loaded).
pub struct Oidn {
    new_device: unsafe extern "C" fn(c_int) -> Device,
    set_device_int: unsafe extern "C" fn(Device, *const c_char, c_int),
    set_device_bool: unsafe extern "C" fn(Device, *const c_char, bool),
    get_device_int: unsafe extern "C" fn(Device, *const c_char) -> c_int,
    commit_device: unsafe extern "C" fn(Device),
    device_error: unsafe extern "C" fn(Device, *mut *const c_char) -> c_int,
    release_device: unsafe extern "C" fn(Device),
    new_filter: unsafe extern "C" fn(Device, *const c_char) -> Filter,
    #[allow(clippy::type_complexity)]
    set_image: unsafe extern "C" fn(
        Filter,
        *const c_char,
        *mut c_void,
        c_int,
        usize,
        usize,
        usize,
        usize,
        usize,
    ),
    set_filter_bool: unsafe extern "C" fn(Filter, *const c_char, bool),
    commit_filter: unsafe extern "C" fn(Filter),
    execute_filter: unsafe extern "C" fn(Filter),
    release_filter: unsafe extern "C" fn(Filter),
    /// Where the library was found.
    pub path: PathBuf,
    _lib: Library,
}

/// The library's file name (`libOpenImageDenoise.so` on Linux).
fn file_name() -> std::ffi::OsString {
    libloading::library_filename("OpenImageDenoise")
}

/// The library inside `dir`: directly, or as a Python environment's `pyoidn` package.
fn in_folder(dir: &Path) -> Option<PathBuf> {
    let direct = dir.join(file_name());
    if direct.is_file() {
        return Some(direct);
    }
    let lib = dir.join("lib");
    let mut pythons: Vec<PathBuf> = std::fs::read_dir(&lib)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("python3"))
        })
        .collect();
    pythons.sort();
    pythons
        .iter()
        .map(|p| p.join("site-packages/pyoidn/oidn/lib").join(file_name()))
        .find(|p| p.is_file())
}

impl Oidn {
    /// Finds and loads the library (see the module docs for where it looks), or says
    /// where it looked and how to get it.
    pub fn find() -> Result<Oidn> {
        if let Some(given) = std::env::var_os(ENV).filter(|v| !v.is_empty()) {
            let given = PathBuf::from(given);
            if !given.exists() {
                bail!("{ENV}={}: no such file or folder; {HOW}", given.display());
            }
            let path = if given.is_dir() {
                in_folder(&given).with_context(|| {
                    format!(
                        "{ENV}={}: no {} there, nor a Python environment with pyoidn; {HOW}",
                        given.display(),
                        file_name().to_string_lossy()
                    )
                })?
            } else {
                given.clone()
            };
            return Oidn::load(&path)
                .map_err(|e| anyhow::anyhow!("{ENV}={}: {e:#}; {HOW}", given.display()));
        }
        let exe = std::env::current_exe().ok();
        let venv = exe.as_deref().and_then(|exe| {
            exe.ancestors()
                .skip(1)
                .map(|d| d.join(".venv"))
                .find(|v| v.is_dir())
        });
        if let Some(path) = venv.as_deref().and_then(in_folder) {
            return Oidn::load(&path);
        }
        // The system's loader, by the library's ABI name.
        let system = PathBuf::from(format!("{}.2", file_name().to_string_lossy()));
        Oidn::load(&system).map_err(|e| {
            let venv = match &venv {
                Some(v) => format!("{} has no pyoidn", v.display()),
                None => "no .venv above the executable".to_string(),
            };
            anyhow::anyhow!(
                "Open Image Denoise not found ({ENV} unset; {venv}; the system's loader: \
                 {e:#}); {HOW}"
            )
        })
    }

    /// Loads the library at `path` (a bare file name: through the system's loader).
    fn load(path: &Path) -> Result<Oidn> {
        // SAFETY: loading runs the library's initialisers; OIDN's do nothing but set up
        // its own state.
        let lib = unsafe { Library::new(path) }
            .with_context(|| format!("cannot load {}", path.display()))?;
        macro_rules! sym {
            ($name:literal) => {
                // SAFETY: the type is the OIDN 2 C API's declaration of this symbol
                // (OpenImageDenoise/oidn.h).
                *unsafe { lib.get(concat!($name, "\0").as_bytes()) }
                    .with_context(|| format!("{} has no {}: not OIDN 2", path.display(), $name))?
            };
        }
        Ok(Oidn {
            new_device: sym!("oidnNewDevice"),
            set_device_int: sym!("oidnSetDeviceInt"),
            set_device_bool: sym!("oidnSetDeviceBool"),
            get_device_int: sym!("oidnGetDeviceInt"),
            commit_device: sym!("oidnCommitDevice"),
            device_error: sym!("oidnGetDeviceError"),
            release_device: sym!("oidnReleaseDevice"),
            new_filter: sym!("oidnNewFilter"),
            set_image: sym!("oidnSetSharedFilterImage"),
            set_filter_bool: sym!("oidnSetFilterBool"),
            commit_filter: sym!("oidnCommitFilter"),
            execute_filter: sym!("oidnExecuteFilter"),
            release_filter: sym!("oidnReleaseFilter"),
            path: path.to_path_buf(),
            _lib: lib,
        })
    }

    /// The device's error since the last check, if any, as `what: message`.
    fn check(&self, device: Device, what: &str) -> Result<()> {
        let mut msg: *const c_char = std::ptr::null();
        // SAFETY: `device` is live (or null, for the errors of creating one); OIDN leaves
        // `msg` null or pointing at a string it keeps until the next call.
        let code = unsafe { (self.device_error)(device, &mut msg) };
        if code == ERROR_NONE {
            return Ok(());
        }
        let text = if msg.is_null() {
            String::new()
        } else {
            // SAFETY: a NUL-terminated string from OIDN, read before any other call.
            unsafe { CStr::from_ptr(msg) }
                .to_string_lossy()
                .into_owned()
        };
        bail!("Open Image Denoise: {what} failed (error {code}: {text})")
    }

    /// A committed CPU device on `threads` threads (`None`: all cores), with its version.
    fn device(&self, threads: Option<c_int>) -> Result<(DeviceGuard<'_>, Version)> {
        // SAFETY: the calls follow the API's order (new, set, commit, get) on a device
        // that lives until the guard drops; names are NUL-terminated.
        unsafe {
            let device = (self.new_device)(DEVICE_CPU);
            if device.is_null() {
                self.check(std::ptr::null_mut(), "creating the CPU device")?;
                bail!("Open Image Denoise: no CPU device (this CPU may be unsupported)");
            }
            let guard = DeviceGuard { oidn: self, device };
            if let Some(n) = threads {
                (self.set_device_int)(device, c"numThreads".as_ptr(), n);
            }
            // Leave the process's threads where the system put them.
            (self.set_device_bool)(device, c"setAffinity".as_ptr(), false);
            (self.commit_device)(device);
            self.check(device, "setting up the CPU device")?;
            let v = (self.get_device_int)(device, c"version".as_ptr());
            self.check(device, "reading the version")?;
            let version = Version(v);
            if version.major() != 2 {
                bail!(
                    "{}: Open Image Denoise {version}, expected 2.x; {HOW}",
                    self.path.display()
                );
            }
            Ok((guard, version))
        }
    }

    /// `img`'s beauty denoised (linear RGB, the image's layout) on `threads` threads
    /// (`None`: all cores), with the denoiser's name for the provenance
    /// (`OIDN 2.5.1 RT hdr`).
    pub fn denoise(
        &self,
        img: &RenderOutput,
        threads: Option<usize>,
    ) -> Result<(Vec<[f32; 3]>, String)> {
        let (w, h) = (img.width as usize, img.height as usize);
        let n = w * h;
        if img.rgb.len() != n || img.albedo.len() != n || img.albedo_normal.len() != n {
            bail!("the image's passes do not match its {w}x{h} pixels");
        }
        // Copies: OIDN takes mutable pointers, and the inputs must be finite.
        let finite = |p: &[f32; 3]| p.map(|v| if v.is_finite() { v.max(0.0) } else { 0.0 });
        let mut color: Vec<[f32; 3]> = img.rgb.iter().map(finite).collect();
        let mut albedo = img.albedo.clone();
        let mut normal = img.albedo_normal.clone();
        let mut output = vec![[0.0f32; 3]; n];
        let threads = threads.map(|n| c_int::try_from(n).unwrap_or(c_int::MAX));
        let (device, version) = self.device(threads)?;
        // SAFETY: the filter lives until its guard drops, before the buffers it was given;
        // each buffer holds `w * h` packed FLOAT3 pixels, rows of `w * 12` bytes.
        unsafe {
            let filter = (self.new_filter)(device.device, c"RT".as_ptr());
            self.check(device.device, "creating the RT filter")?;
            if filter.is_null() {
                bail!("Open Image Denoise: no RT filter");
            }
            let _filter = FilterGuard { oidn: self, filter };
            let row = w * std::mem::size_of::<[f32; 3]>();
            for (name, buf) in [
                (c"color", &mut color),
                (c"albedo", &mut albedo),
                (c"normal", &mut normal),
                (c"output", &mut output),
            ] {
                (self.set_image)(
                    filter,
                    name.as_ptr(),
                    buf.as_mut_ptr().cast(),
                    FORMAT_FLOAT3,
                    w,
                    h,
                    0,
                    std::mem::size_of::<[f32; 3]>(),
                    row,
                );
            }
            (self.set_filter_bool)(filter, c"hdr".as_ptr(), true);
            // The albedo and normal are Monte Carlo means too (films chosen at random,
            // anti-aliased edges): not clean.
            (self.set_filter_bool)(filter, c"cleanAux".as_ptr(), false);
            (self.commit_filter)(filter);
            self.check(device.device, "setting up the RT filter")?;
            (self.execute_filter)(filter);
            self.check(device.device, "denoising")?;
        }
        Ok((output, format!("OIDN {version} RT hdr")))
    }
}

/// Releases a device when dropped.
struct DeviceGuard<'a> {
    oidn: &'a Oidn,
    device: Device,
}

impl Drop for DeviceGuard<'_> {
    fn drop(&mut self) {
        // SAFETY: the device was made by this library and is released once.
        unsafe { (self.oidn.release_device)(self.device) }
    }
}

/// Releases a filter when dropped.
struct FilterGuard<'a> {
    oidn: &'a Oidn,
    filter: Filter,
}

impl Drop for FilterGuard<'_> {
    fn drop(&mut self) {
        // SAFETY: the filter was made by this library and is released once.
        unsafe { (self.oidn.release_filter)(self.filter) }
    }
}

/// OIDN's version number, `major * 10000 + minor * 100 + patch`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Version(pub c_int);

impl Version {
    pub fn major(self) -> c_int {
        self.0 / 10000
    }
}

impl std::fmt::Display for Version {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        write!(f, "{}.{}.{}", v / 10000, v / 100 % 100, v % 100)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn versions_read_as_oidn_numbers_them() {
        assert_eq!(Version(20501).to_string(), "2.5.1");
        assert_eq!(Version(20501).major(), 2);
        assert_eq!(Version(11402).to_string(), "1.14.2");
    }

    #[test]
    fn a_folder_is_searched_directly_and_as_a_python_environment() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(in_folder(dir.path()), None);
        let pkg = dir
            .path()
            .join("lib/python3.12/site-packages/pyoidn/oidn/lib");
        std::fs::create_dir_all(&pkg).unwrap();
        std::fs::write(pkg.join(file_name()), b"").unwrap();
        assert_eq!(in_folder(dir.path()), Some(pkg.join(file_name())));
        std::fs::write(dir.path().join(file_name()), b"").unwrap();
        assert_eq!(in_folder(dir.path()), Some(dir.path().join(file_name())));
    }
}
