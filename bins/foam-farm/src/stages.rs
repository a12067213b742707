//! The shot's stages, written once: what each makes, from what, and its command line, as
//! `pipelines/common.mk`'s rules have them. [`crate::shot::Shot::plan`] (what a submit
//! has to do) reads the outputs and inputs, [`crate::script`] writes each task's
//! up-to-date check and command line from them, and `tests/common_mk.rs` holds the table
//! equal to common.mk's recipes and prerequisites (by `make -n`).

use crate::shot::{Shot, Variant};
use std::path::PathBuf;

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
    inputs: &[Geom, ShotFile("view.toml"), Shader],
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
            Sim | Geom | Png | Exr | Pngs | Sheet => files(shot, v, frame, w)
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
