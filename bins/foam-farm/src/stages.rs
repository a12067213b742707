//! The shot's stages, written once: what each makes, from what, and its command line, as
//! `pipelines/common.mk`'s rules have them. [`crate::shot::Shot::plan`] (what a submit
//! has to do) reads the outputs and inputs, [`crate::script`] writes each task's
//! up-to-date check and command line from them, and `tests/common_mk.rs` holds the table
//! equal to common.mk's recipes and prerequisites (by `make -n`).

use crate::shot::{Shot, Variant};
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// A word of a stage's command line, or one of its files.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Word {
    /// Itself.
    Lit(&'static str),
    /// A file of the shot folder, by its name there: the stages run in the shot folder,
    /// as make's recipes do.
    ShotFile(&'static str),
    /// The variant's shader file.
    Shader,
    /// The view's environment map, when it names one (an input only, as in make).
    EnvMap,
    /// The simulation's output `OUT/sim/bubbles.parquet`.
    Sim,
    /// Its folder, `OUT/sim`.
    SimDir,
    /// The frame's geometry, `OUT/geom/NNNN.parquet`.
    Geom,
    /// Which frames foam-geom makes and where: `--frame N --out OUT/geom/NNNN.parquet`
    /// for one frame (make's recipe), `--frames A..B --out OUT/geom` for a farm task's
    /// chunk (one start-up for the chunk, the same bytes a frame).
    GeomFrames,
    /// The variant's frame, `FRAMES/NNNN.png`, and its EXR.
    Png,
    Exr,
    /// Every frame's PNG of the variant, in order (the contact sheet's).
    Pngs,
    /// The variant's contact sheet.
    Sheet,
    /// The stage process's worker threads.
    Threads,
    /// `--samples N` when asked for (make's `SAMPLES`), else nothing.
    Samples,
}

/// One stage: a rule of common.mk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rule {
    /// The step name (jobs, logs, status files): `sim`, `geom`, `render`, `sheet`.
    pub step: &'static str,
    /// Its program, in the binaries' folder; an input of its outputs too, as in make.
    pub bin: &'static str,
    /// What it makes (a file per frame for [`Rule::per_frame`] stages).
    pub output: Word,
    /// What that is made from, besides the program (make's other prerequisites).
    pub inputs: &'static [Word],
    /// The program's arguments.
    pub args: &'static [Word],
}

use Word::*;

pub const SIM: Rule = Rule {
    step: "sim",
    bin: "foam-sim",
    output: Sim,
    inputs: &[ShotFile("scene.toml")],
    args: &[
        Lit("--scene"),
        ShotFile("scene.toml"),
        Lit("--out"),
        SimDir,
        Lit("--threads"),
        Threads,
    ],
};

pub const GEOM: Rule = Rule {
    step: "geom",
    bin: "foam-geom",
    output: Geom,
    inputs: &[Sim, ShotFile("view.toml")],
    args: &[
        Lit("--sim"),
        Sim,
        Lit("--view"),
        ShotFile("view.toml"),
        GeomFrames,
        Lit("--threads"),
        Threads,
        Lit("--quiet"),
    ],
};

pub const RENDER: Rule = Rule {
    step: "render",
    bin: "foam-render",
    output: Png,
    inputs: &[Geom, ShotFile("view.toml"), EnvMap, Shader],
    args: &[
        Lit("--geom"),
        Geom,
        Lit("--view"),
        ShotFile("view.toml"),
        Lit("--shader"),
        Shader,
        Samples,
        Lit("--out"),
        Png,
        Lit("--exr"),
        Exr,
        Lit("--threads"),
        Threads,
        Lit("--quiet"),
    ],
};

pub const SHEET: Rule = Rule {
    step: "sheet",
    bin: "foam-sheet",
    output: Sheet,
    inputs: &[Pngs],
    args: &[Lit("--out"), Sheet, Pngs],
};

/// The stages in order: each one's inputs hold the output of the one before it.
pub const RULES: [Rule; 4] = [SIM, GEOM, RENDER, SHEET];

impl Rule {
    /// True for the stages that make a file per frame (geometry, frames).
    pub fn per_frame(&self) -> bool {
        matches!(self.output, Geom | Png)
    }

    /// The command line, each word given by `value` (which also renders `Lit`).
    pub fn command(&self, bin: String, value: impl Fn(Word) -> Vec<String>) -> Vec<String> {
        let mut c = vec![bin];
        c.extend(self.args.iter().flat_map(|&w| value(w)));
        c
    }

    /// Make's command line for frame `frame` of variant `v` of `shot` (the frame is
    /// ignored by the stages that are not per frame): what common.mk's recipe runs.
    pub fn argv(&self, shot: &Shot, v: &Variant, frame: u32) -> Vec<String> {
        let bin = shot.bin.join(self.bin).display().to_string();
        self.command(bin, |w| match w {
            Lit(s) => vec![s.to_string()],
            ShotFile(name) => vec![name.to_string()],
            Shader => vec![v.shader_arg.clone()],
            SimDir => vec![shot.out.join("sim").display().to_string()],
            GeomFrames => vec![
                "--frame".into(),
                frame.to_string(),
                "--out".into(),
                shot.geom_file(frame).display().to_string(),
            ],
            Threads => vec![self.threads(shot).to_string()],
            Samples => match shot.samples {
                Some(n) => vec!["--samples".into(), n.to_string()],
                None => vec![],
            },
            Sim | EnvMap | Geom | Png | Exr | Pngs | Sheet => files(shot, v, frame, w)
                .iter()
                .map(|p| p.display().to_string())
                .collect(),
        })
    }

    /// The stage process's threads: `--sim-cpus` for the simulation, else `--task-cpus`.
    pub fn threads(&self, shot: &Shot) -> u32 {
        if *self == SIM {
            shot.sim_cpus
        } else {
            shot.task_cpus
        }
    }

    /// The output for frame `frame` of variant `v`.
    pub fn output(&self, shot: &Shot, v: &Variant, frame: u32) -> PathBuf {
        files(shot, v, frame, self.output).remove(0)
    }

    /// Every input of that output, the program included.
    pub fn inputs(&self, shot: &Shot, v: &Variant, frame: u32) -> Vec<PathBuf> {
        let mut i: Vec<PathBuf> = self
            .inputs
            .iter()
            .flat_map(|&w| files(shot, v, frame, w))
            .collect();
        i.push(shot.bin.join(self.bin));
        i
    }
}

/// The files a word names, as absolute paths.
fn files(shot: &Shot, v: &Variant, frame: u32, w: Word) -> Vec<PathBuf> {
    match w {
        ShotFile(name) => vec![shot.dir.join(name)],
        Shader => vec![v.shader_path.clone()],
        EnvMap => shot.env_map.iter().cloned().collect(),
        Sim => vec![shot.sim_file()],
        Geom => vec![shot.geom_file(frame)],
        Png => vec![shot.png(v, frame)],
        Exr => vec![v
            .frames_dir(&shot.out)
            .join(foam_cli::frame_file_name(frame, "exr"))],
        Pngs => (shot.first..=shot.last).map(|f| shot.png(v, f)).collect(),
        Sheet => vec![v.sheet(&shot.out)],
        Lit(_) | SimDir | GeomFrames | Threads | Samples => vec![],
    }
}

impl Shot {
    /// What is not up to date, by make's rule (a target older than any of its inputs, or
    /// missing, is made again, and so is everything made from it), by the stage table.
    pub fn plan(&self) -> Plan {
        // Whether any output of `rule` for variant `v` is stale (before rendering, the
        // stages make the same files for every variant).
        let stale_for = |rule: &Rule, v: &Variant| {
            let frames = if rule.per_frame() {
                self.first..=self.last
            } else {
                self.first..=self.first
            };
            frames
                .into_iter()
                .any(|f| stale(&rule.output(self, v, f), &rule.inputs(self, v, f)))
        };
        let v0 = &self.variants[0];
        let sim = stale_for(&SIM, v0);
        let geom = sim || stale_for(&GEOM, v0);
        let mut render = vec![];
        let mut sheet = vec![];
        for v in &self.variants {
            let r = geom || stale_for(&RENDER, v);
            render.push(r);
            sheet.push(self.whole() && (r || stale_for(&SHEET, v)));
        }
        Plan {
            sim,
            geom,
            render,
            sheet,
        }
    }
}

/// Which stages have work to do (per variant for render and sheet, in `Shot::variants`
/// order).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Plan {
    pub sim: bool,
    pub geom: bool,
    pub render: Vec<bool>,
    pub sheet: Vec<bool>,
}

impl Plan {
    pub fn nothing(&self) -> bool {
        !self.sim && !self.geom && !self.render.iter().any(|&r| r) && !self.sheet.iter().any(|&s| s)
    }
}

fn mtime(p: &Path) -> Option<SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

/// Make's rule: `target` is stale when it is missing or any existing input is newer.
pub fn stale(target: &Path, inputs: &[PathBuf]) -> bool {
    let Some(t) = mtime(target) else {
        return true;
    };
    inputs.iter().any(|i| mtime(i).is_some_and(|m| m > t))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_follows_make() {
        let dir = std::env::temp_dir().join(format!("foam-farm-stale-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (t, i) = (dir.join("t"), dir.join("i"));
        std::fs::write(&i, "in").unwrap();
        assert!(
            stale(&t, std::slice::from_ref(&i)),
            "a missing target is stale"
        );
        std::fs::write(&t, "out").unwrap();
        let f = std::fs::File::options().write(true).open(&t).unwrap();
        f.set_modified(SystemTime::now() + std::time::Duration::from_secs(5))
            .unwrap();
        assert!(!stale(&t, std::slice::from_ref(&i)), "newer than its input");
        assert!(
            !stale(&t, &[dir.join("missing")]),
            "a missing input is not newer"
        );
        let g = std::fs::File::options().write(true).open(&i).unwrap();
        g.set_modified(SystemTime::now() + std::time::Duration::from_secs(10))
            .unwrap();
        assert!(stale(&t, &[i]), "an input newer than the target");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
