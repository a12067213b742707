//! The shot as the farm sees it: its folder, frames, render variants and the stage
//! binaries, all checked (and made absolute) before anything is written or submitted;
//! and which stages' outputs are up to date.

use crate::ShotArgs;
use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The stage binaries a shot needs, in the folder given by `--bin`.
pub const STAGES: [&str; 4] = ["foam-sim", "foam-geom", "foam-render", "foam-sheet"];

/// `--sim-cpus` when not given (submit lowers it to what the cluster's nodes have).
pub const DEFAULT_SIM_CPUS: u32 = 4;

/// One render variant: a shader file and where its frames go.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Variant {
    /// `None` for the shot's own `shader.toml` (frames in `OUT/frames`), else the shader
    /// file's stem (frames in `OUT/frames/<stem>`), as `make SHADER=...` names it.
    pub name: Option<String>,
    /// The `--shader` argument of foam-render: `shader.toml` for the shot's own (the task
    /// runs in the shot folder, as make's recipe does), else the file's absolute path.
    pub shader_arg: String,
    /// The shader file, absolute (for its time).
    pub shader_path: PathBuf,
}

impl Variant {
    /// `default` for the shot's shader.toml, else the stem.
    pub fn label(&self) -> &str {
        self.name.as_deref().unwrap_or("default")
    }

    /// `OUT/frames` or `OUT/frames/<stem>`.
    pub fn frames_dir(&self, out: &Path) -> PathBuf {
        match &self.name {
            None => out.join("frames"),
            Some(n) => out.join("frames").join(n),
        }
    }

    /// `OUT/contact-sheet.png` or `OUT/contact-sheet-<stem>.png`.
    pub fn sheet(&self, out: &Path) -> PathBuf {
        match &self.name {
            None => out.join("contact-sheet.png"),
            Some(n) => out.join(format!("contact-sheet-{n}.png")),
        }
    }
}

/// A checked shot: every path absolute and UTF-8 (they go into shell scripts).
#[derive(Clone, Debug)]
pub struct Shot {
    /// The shot folder.
    pub dir: PathBuf,
    /// Its folder name (job names).
    pub name: String,
    /// Frames of the simulation (scene.toml `[time] frames`).
    pub total_frames: u32,
    /// The frames asked for, both ends included.
    pub first: u32,
    pub last: u32,
    pub chunk: u32,
    pub out: PathBuf,
    pub bin: PathBuf,
    pub variants: Vec<Variant>,
    pub samples: Option<u32>,
    /// The view's environment map (absolute), when it names one: an input of every frame.
    pub env_map: Option<PathBuf>,
    pub sim_cpus: u32,
    pub task_cpus: u32,
}

/// A path as text, refused when it is not UTF-8 (it is written into scripts).
pub fn utf8(p: &Path) -> Result<&str> {
    p.to_str()
        .with_context(|| format!("{} is not a UTF-8 path", p.display()))
}

/// An absolute form of `p` without touching the disk beyond what exists: canonical when
/// it exists, else joined to the current folder.
fn absolute(p: &Path) -> Result<PathBuf> {
    if let Ok(c) = p.canonicalize() {
        return Ok(c);
    }
    std::path::absolute(p).with_context(|| format!("cannot make {} absolute", p.display()))
}

/// The chunks `(first, last)` of frames `first..=last`, `chunk` frames each (the last one
/// may be shorter). Task `i` of a job array makes chunk `i`.
pub fn chunks(first: u32, last: u32, chunk: u32) -> Vec<(u32, u32)> {
    let chunk = chunk.max(1);
    let mut v = vec![];
    let mut a = first;
    loop {
        let b = a.saturating_add(chunk - 1).min(last);
        v.push((a, b));
        if b >= last {
            return v;
        }
        a = b + 1;
    }
}

/// A variant's name must be safe in job names, folder names and the OpenJD parameter.
fn check_stem(stem: &str, file: &Path) -> Result<()> {
    let ok = !stem.is_empty()
        && stem != "default"
        && stem
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.'));
    if !ok {
        bail!(
            "the shader file {}: its stem {stem:?} names the variant's folder frames/{stem}; \
             use letters, digits, '-', '_' or '.' (and not \"default\")",
            file.display()
        );
    }
    Ok(())
}

impl Shot {
    /// Checks the shot: its folder and the three input files (parsed and validated as the
    /// stages will), every shader, the frames asked for, the binaries.
    pub fn load(args: &ShotArgs) -> Result<Shot> {
        if !args.shot.is_dir() {
            bail!(
                "the shot folder {} does not exist (expected a folder with scene.toml, \
                 view.toml and shader.toml, such as pipelines/slant)",
                args.shot.display()
            );
        }
        let dir = args
            .shot
            .canonicalize()
            .with_context(|| format!("cannot resolve the shot folder {}", args.shot.display()))?;
        utf8(&dir)?;
        let name = dir
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("shot")
            .to_string();
        for f in ["scene.toml", "view.toml"] {
            if !dir.join(f).is_file() {
                bail!("the shot has no {}", dir.join(f).display());
            }
        }
        let scene = foam_scene::Scene::from_file(&dir.join("scene.toml"))?;
        let view = foam_scene::View::from_file(&dir.join("view.toml"))?;
        // Taken from the view file's folder, which is absolute: so is the map's path.
        let env_map = view.environment_map.map(|m| m.path);
        if let Some(map) = &env_map {
            if !map.is_file() {
                bail!(
                    "{}: environment.map {} does not exist",
                    dir.join("view.toml").display(),
                    map.display()
                );
            }
            utf8(map)?;
        }
        let total_frames = scene.time.frames;
        let (first, last) = args.frames.unwrap_or((0, total_frames.saturating_sub(1)));
        if total_frames == 0 || last >= total_frames {
            bail!(
                "--frames {first}..{last}: {} has frames 0..={} ({total_frames} frames)",
                dir.join("scene.toml").display(),
                total_frames.saturating_sub(1)
            );
        }

        let own = dir.join("shader.toml");
        let shader_files = if args.shaders.is_empty() {
            vec![own.clone()]
        } else {
            args.shaders.clone()
        };
        let mut variants: Vec<Variant> = vec![];
        for file in &shader_files {
            if !file.is_file() {
                bail!("the shader file {} does not exist", file.display());
            }
            let path = file
                .canonicalize()
                .with_context(|| format!("cannot resolve {}", file.display()))?;
            utf8(&path)?;
            foam_scene::Shader::from_file(&path)?;
            let is_own = own.canonicalize().map(|o| o == path).unwrap_or(false);
            let v = if is_own {
                Variant {
                    name: None,
                    shader_arg: "shader.toml".into(),
                    shader_path: path,
                }
            } else {
                let stem = path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .unwrap_or("")
                    .to_string();
                check_stem(&stem, file)?;
                Variant {
                    name: Some(stem),
                    shader_arg: utf8(&path)?.to_string(),
                    shader_path: path,
                }
            };
            if let Some(prev) = variants.iter().find(|p| p.name == v.name) {
                if prev.shader_path == v.shader_path {
                    continue;
                }
                bail!(
                    "the shader files {} and {} would both render into frames/{}: rename one",
                    prev.shader_path.display(),
                    v.shader_path.display(),
                    v.label()
                );
            }
            variants.push(v);
        }

        let from_env = std::env::var_os("FOAM_FARM_BIN").filter(|v| !v.is_empty());
        let bin = match (&args.bin, from_env) {
            (Some(b), _) => b.clone(),
            (None, Some(e)) => PathBuf::from(e),
            (None, None) => std::env::current_exe()
                .context("cannot find foam-farm's own path (give --bin DIR)")?
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_default(),
        };
        if !bin.is_dir() {
            bail!("the binaries' folder {} does not exist", bin.display());
        }
        let bin = absolute(&bin)?;
        utf8(&bin)?;
        for b in STAGES {
            if !bin.join(b).is_file() {
                bail!(
                    "{} does not exist: build the stages (cargo build --release --bins) or \
                     give --bin DIR",
                    bin.join(b).display()
                );
            }
        }
        let out = absolute(&args.out)?;
        utf8(&out)?;
        Ok(Shot {
            dir,
            name,
            total_frames,
            first,
            last,
            chunk: args.chunk,
            out,
            bin,
            variants,
            samples: args.samples,
            env_map,
            sim_cpus: args.sim_cpus.unwrap_or(DEFAULT_SIM_CPUS),
            task_cpus: args.task_cpus,
        })
    }

    /// The chunks of the frames asked for.
    pub fn chunks(&self) -> Vec<(u32, u32)> {
        chunks(self.first, self.last, self.chunk)
    }

    /// True when every frame of the shot is asked for (the contact sheet is made then).
    pub fn whole(&self) -> bool {
        self.first == 0 && self.last + 1 == self.total_frames
    }

    pub fn sim_file(&self) -> PathBuf {
        self.out.join("sim").join("bubbles.parquet")
    }

    pub fn geom_file(&self, frame: u32) -> PathBuf {
        self.out
            .join("geom")
            .join(foam_cli::frame_file_name(frame, "parquet"))
    }

    pub fn png(&self, v: &Variant, frame: u32) -> PathBuf {
        v.frames_dir(&self.out)
            .join(foam_cli::frame_file_name(frame, "png"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_the_range_once_in_order() {
        assert_eq!(chunks(0, 2, 1), vec![(0, 0), (1, 1), (2, 2)]);
        assert_eq!(chunks(0, 9, 4), vec![(0, 3), (4, 7), (8, 9)]);
        assert_eq!(chunks(5, 5, 10), vec![(5, 5)]);
        assert_eq!(chunks(3, 12, 5), vec![(3, 7), (8, 12)]);
        assert_eq!(chunks(0, u32::MAX, u32::MAX).len(), 2);
        for (a, b, c) in [(0, 3999, 7), (10, 99, 10), (1, 1, 1)] {
            let v = chunks(a, b, c);
            assert_eq!(v[0].0, a);
            assert_eq!(v.last().unwrap().1, b);
            for w in v.windows(2) {
                assert_eq!(w[0].1 + 1, w[1].0);
            }
            assert!(v.iter().all(|(x, y)| y - x < c));
        }
    }

    #[test]
    fn variant_names_and_places() {
        let out = Path::new("/o");
        let d = Variant {
            name: None,
            shader_arg: "shader.toml".into(),
            shader_path: "/s/shader.toml".into(),
        };
        let p = Variant {
            name: Some("shader-physical".into()),
            shader_arg: "/s/shader-physical.toml".into(),
            shader_path: "/s/shader-physical.toml".into(),
        };
        assert_eq!(d.frames_dir(out), Path::new("/o/frames"));
        assert_eq!(p.frames_dir(out), Path::new("/o/frames/shader-physical"));
        assert_eq!(d.sheet(out), Path::new("/o/contact-sheet.png"));
        assert_eq!(
            p.sheet(out),
            Path::new("/o/contact-sheet-shader-physical.png")
        );
        assert_eq!(
            (
                crate::script::Stage::Render(&d).step(),
                crate::script::Stage::Sheet(&p).step()
            ),
            ("render".into(), "sheet-shader-physical".into())
        );
        assert!(check_stem("a b", Path::new("a b.toml")).is_err());
        assert!(check_stem("default", Path::new("default.toml")).is_err());
        assert!(check_stem("glass_v2.1", Path::new("x")).is_ok());
    }
}
