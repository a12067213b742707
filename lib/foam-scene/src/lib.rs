//! The inputs a person writes: `scene.toml` (`foam.scene/1`), `view.toml` (`foam.view/1`)
//! and `shader.toml` (`foam.shader/1`), read into typed, validated structs.
//!
//! Every error names the file, the key path (`source[1].radius.value`), the line and what
//! was expected. Defaults live in [`defaults`], the one place they are written down; the
//! reference page `docs/inputs.md` lists them with units.

pub mod defaults;
pub mod liquid;
pub mod reader;
pub mod scene;
pub mod shader;
pub mod view;

pub use liquid::{Drainage, DrainageBottom, DrainageModel, Liquid};
pub use scene::{
    Aging, AgingModel, FilmModel, Films, FoamParams, Integrator, ObjectCoefficients, RadiusDist,
    Region, Scene, SceneObject, SolverSettings, Source, SourceKind, TimeParams,
};
pub use shader::{Material, PhysicalParams, Shader, ShaderModel, ShadingParams};
pub use view::{
    Adaptive, Camera, CameraFrame, CameraKey, Display, EnvironmentMap, Light, Lod, View,
    ViewTransform,
};

use std::fmt;
use std::path::Path;

/// What kind of input error: the binaries map these to exit codes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputErrorKind {
    /// The file could not be read.
    Io,
    /// Syntax, type, range or consistency error.
    Invalid,
    /// A `format` of this family with a major version this build does not read (exit 3).
    UnsupportedVersion,
}

/// An error in an input file, with where it is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InputError {
    pub kind: InputErrorKind,
    pub file: String,
    /// 1-based line, when the error has a place in the file.
    pub line: Option<usize>,
    /// The key path, e.g. `time.fps` or `object[2].radius`; empty for the whole file.
    pub key: String,
    pub message: String,
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        if !self.key.is_empty() {
            write!(f, ": `{}`", self.key)?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for InputError {}

/// Reads a whole input file, turning I/O failures into an [`InputError`] naming it.
pub fn read_text(path: &Path) -> Result<String, InputError> {
    let io = |message: String| InputError {
        kind: InputErrorKind::Io,
        file: path.display().to_string(),
        line: None,
        key: String::new(),
        message,
    };
    if path.is_dir() {
        return Err(io("is a directory, expected a TOML file".into()));
    }
    let bytes = std::fs::read(path).map_err(|e| io(format!("cannot read: {e}")))?;
    String::from_utf8(bytes).map_err(|e| {
        io(format!(
            "not UTF-8 text (byte {}): not a TOML file",
            e.utf8_error().valid_up_to()
        ))
    })
}
