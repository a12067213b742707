//! The bash of the farm's tasks. Each script is a prelude (the shot's absolute paths,
//! make's up-to-date rule as `stale`, `run` that prints a command and runs it), one
//! stage's `work FIRST LAST`, whose up-to-date checks and command line are the stage
//! table's ([`crate::stages`], the rules of `pipelines/common.mk`),
//! and a wrapper: [`slurm`] (the array task's frames, its status file, one requeue) or
//! [`openjd`] (the frames from the task's parameters).
//!
//! Every frame is checked before it is made (its file against its inputs and the stage
//! binary, as make does), so a task whose frames are all up to date does nothing.

use crate::shot::{utf8, Shot, Variant};
use crate::stages::{self, Rule, Word};
use std::fmt::Write as _;

/// What a script makes.
#[derive(Clone, Copy, Debug)]
pub enum Stage<'a> {
    /// The simulation (one task).
    Sim,
    /// Geometry, a chunk of frames per task.
    Geom,
    /// One variant's frames, a chunk per task.
    Render(&'a Variant),
    /// One variant's contact sheet (one task, the whole shot).
    Sheet(&'a Variant),
}

impl Stage<'_> {
    /// Its row of the stage table.
    pub fn rule(&self) -> Rule {
        match self {
            Stage::Sim => stages::SIM,
            Stage::Geom => stages::GEOM,
            Stage::Render(_) => stages::RENDER,
            Stage::Sheet(_) => stages::SHEET,
        }
    }

    /// `sim`, `geom`, `render[-<stem>]`, `sheet[-<stem>]`: job names, logs, status files.
    pub fn step(&self) -> String {
        match self {
            Stage::Render(Variant { name: Some(n), .. })
            | Stage::Sheet(Variant { name: Some(n), .. }) => format!("{}-{n}", self.rule().step),
            _ => self.rule().step.to_string(),
        }
    }

    /// True for the stages run as job arrays, a chunk of frames per task.
    pub fn chunked(&self) -> bool {
        self.rule().per_frame()
    }
}

/// `s` as one shell word: unchanged when it holds only safe characters, else in single
/// quotes.
pub fn quote(s: &str) -> String {
    let safe = !s.is_empty()
        && s.chars().all(|c| {
            c.is_ascii_alphanumeric()
                || matches!(c, '/' | '.' | '_' | '-' | '+' | ',' | ':' | '=' | '@' | '%')
        });
    if safe {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', r"'\''"))
    }
}

fn q(p: &std::path::Path) -> String {
    // Shot::load has refused non-UTF-8 paths.
    quote(utf8(p).unwrap_or_default())
}

fn prelude(shot: &Shot, stage: &Stage, what: &str) -> String {
    let mut s = String::new();
    let samples = match shot.samples {
        Some(n) => format!("(--samples {n})"),
        None => "()".into(),
    };
    let env_map = match &shot.env_map {
        Some(p) => format!("({})", q(p)),
        None => "()".into(),
    };
    let _ = write!(
        s,
        r#"#!/bin/bash
# {what} of the shot {dir}, written by foam-farm {version}.
# The stage command lines are those of pipelines/common.mk's recipes.
set -u
SHOT={dir_q}
BIN={bin}
OUT={out}
SIM="$OUT/sim/bubbles.parquet"
THREADS={threads}
SAMPLES_ARGS={samples}
ENV_MAP={env_map}
FIRST={first}
LAST={last}
CHUNK={chunk}
cd "$SHOT" || exit 1

# stale TARGET INPUT...: true when TARGET is missing or an input is newer (make's rule).
stale() {{
    local t=$1 i
    shift
    [ -e "$t" ] || return 0
    for i in "$@"; do
        [ "$i" -nt "$t" ] && return 0
    done
    return 1
}}

# run COMMAND...: prints the command, as make does, then runs it.
run() {{
    printf '%q ' "$@"
    printf '\n'
    "$@"
}}
"#,
        dir = shot.dir.display(),
        version = env!("CARGO_PKG_VERSION"),
        dir_q = q(&shot.dir),
        bin = q(&shot.bin),
        out = q(&shot.out),
        threads = stage.rule().threads(shot),
        first = shot.first,
        last = shot.last,
        chunk = shot.chunk,
    );
    s
}

/// `SHADER`, `FRAMES` and `SHEET` of a variant, as shell assignments.
fn variant_vars(shot: &Shot, v: &Variant) -> String {
    format!(
        "SHADER={} FRAMES={} SHEET={}",
        quote(&v.shader_arg),
        q(&v.frames_dir(&shot.out)),
        q(&v.sheet(&shot.out))
    )
}

/// A word of the stage table in the task's shell variables (the frame's four digits in
/// `n`, a chunk's stale frames in `lo` and `hi`).
fn bash(w: Word) -> Vec<String> {
    let v = |s: &str| vec![s.to_string()];
    match w {
        Word::Lit(s) | Word::ShotFile(s) => vec![quote(s)],
        Word::Shader => v("\"$SHADER\""),
        Word::EnvMap => v("\"${ENV_MAP[@]}\""),
        Word::Sim => v("\"$SIM\""),
        Word::SimDir => v("\"$OUT/sim\""),
        Word::Geom => v("\"$OUT/geom/$n.parquet\""),
        Word::GeomFrames => ["--frames", "\"$lo..$hi\"", "--out", "\"$OUT/geom\""]
            .map(String::from)
            .to_vec(),
        Word::Png => v("\"$FRAMES/$n.png\""),
        Word::Exr => v("\"$FRAMES/$n.exr\""),
        Word::Pngs => v("\"${pngs[@]}\""),
        Word::Sheet => v("\"$SHEET\""),
        Word::Threads => v("\"$THREADS\""),
        Word::Samples => v("\"${SAMPLES_ARGS[@]}\""),
    }
}

/// `stale OUTPUT INPUT...` of a stage's output (see the prelude).
fn stale_check(rule: &Rule) -> String {
    let mut w = vec!["stale".to_string()];
    w.extend(bash(rule.output));
    w.extend(rule.inputs.iter().flat_map(|&i| bash(i)));
    w.push(format!("\"$BIN/{}\"", rule.bin));
    w.join(" ")
}

/// `run COMMAND...`: the stage's command line.
fn run_command(rule: &Rule) -> String {
    format!(
        "run {}",
        rule.command(format!("\"$BIN/{}\"", rule.bin), bash)
            .join(" ")
    )
}

/// The stage's `work FIRST LAST`: makes what is not up to date of those frames.
fn work(stage: &Stage) -> String {
    let rule = stage.rule();
    let (stale, run) = (stale_check(&rule), run_command(&rule));
    match stage {
        Stage::Sim => format!(
            r#"
# work: the simulation, unless bubbles.parquet is newer than scene.toml and foam-sim.
work() {{
    if {stale}; then
        {run}
    else
        echo "foam-farm: $SIM is up to date"
    fi
}}
"#
        ),
        Stage::Geom => format!(
            r#"
# work FIRST LAST: geometry of the frames that are not up to date (one foam-geom over
# the first to the last of them, so start-up is shared).
work() {{
    local f n lo= hi=
    for ((f = $1; f <= $2; f++)); do
        n=$(printf %04d "$f")
        if {stale}; then
            [ -n "$lo" ] || lo=$f
            hi=$f
        fi
    done
    if [ -z "$lo" ]; then
        echo "foam-farm: geometry of frames $1..$2 is up to date"
        return 0
    fi
    {run}
}}
"#
        ),
        Stage::Render(_) => format!(
            r#"
# work FIRST LAST: the frames of the variant (SHADER, FRAMES) that are not up to date.
work() {{
    local f n
    mkdir -p "$FRAMES" || return 1
    for ((f = $1; f <= $2; f++)); do
        n=$(printf %04d "$f")
        if {stale}; then
            {run} || return
        else
            echo "foam-farm: $FRAMES/$n.png is up to date"
        fi
    done
}}
"#
        ),
        Stage::Sheet(_) => format!(
            r#"
# work FIRST LAST: the contact sheet (SHEET) of the variant's frames, unless up to date.
work() {{
    local f n pngs=()
    for ((f = $1; f <= $2; f++)); do
        n=$(printf %04d "$f")
        pngs+=({png})
    done
    if {stale}; then
        {run}
    else
        echo "foam-farm: $SHEET is up to date"
    fi
}}
"#,
            png = bash(Word::Png).join(" ")
        ),
    }
}

const SLURM_TASK: &str = r#"
# The Slurm task: its frames (array task i makes chunk i), its status file, one requeue.
attempt=$((${SLURM_RESTART_COUNT:-0} + 1))
if [ -n "${SLURM_ARRAY_TASK_ID:-}" ]; then
    ref=${SLURM_ARRAY_JOB_ID}_${SLURM_ARRAY_TASK_ID}
    first=$((FIRST + SLURM_ARRAY_TASK_ID * CHUNK))
    last=$((first + CHUNK - 1))
    [ "$last" -le "$LAST" ] || last=$LAST
else
    ref=${SLURM_JOB_ID:-0}
    first=$FIRST
    last=$LAST
fi
log="$OUT/logs/$STEP-$ref.log"
status="$OUT/logs/status"
# mark STATE [EXIT]: the task's status file, written whole (temporary file, rename).
mark() {
    mkdir -p "$status" &&
        printf '%s attempt=%s exit=%s frames=%s..%s log=%s\n' "$1" "$attempt" "${2:-0}" "$first" "$last" "$log" >"$status/.$STEP-$ref.tmp" &&
        mv -f "$status/.$STEP-$ref.tmp" "$status/$STEP-$ref"
}
echo "foam-farm: $STEP task $ref, frames $first..$last, attempt $attempt, on $(hostname)"
mark running
work "$first" "$last"
rc=$?
if [ "$rc" -eq 0 ]; then
    mark ok
    exit 0
fi
if [ "$attempt" -lt 2 ]; then
    echo "foam-farm: $STEP task $ref failed (exit $rc): requeued for a second attempt"
    mark requeued "$rc"
    # Slurm ends this attempt itself and starts the task again.
    scontrol requeue "$ref" && sleep 600
    echo "foam-farm: scontrol requeue $ref did not requeue the task"
fi
echo "foam-farm: $STEP task $ref failed (exit $rc) on attempt $attempt: not requeued again"
mark failed "$rc"
exit "$rc"
"#;

/// The Slurm job script of a stage.
pub fn slurm(shot: &Shot, stage: &Stage) -> String {
    let what = match stage {
        Stage::Sim => "The simulation".to_string(),
        Stage::Geom => "Geometry (a Slurm array task per chunk of frames)".into(),
        Stage::Render(v) => format!(
            "Frames of the variant {} (a Slurm array task per chunk)",
            v.label()
        ),
        Stage::Sheet(v) => format!("The contact sheet of the variant {}", v.label()),
    };
    let mut s = prelude(shot, stage, &what);
    let _ = writeln!(s, "STEP={}", quote(&stage.step()));
    if let Stage::Render(v) | Stage::Sheet(v) = stage {
        let _ = writeln!(s, "{}", variant_vars(shot, v));
    }
    s.push_str(&work(stage));
    s.push_str(SLURM_TASK);
    s
}

/// The OpenJD task script of a stage (one for all variants: the task's `Variant`
/// parameter picks one). Arguments: none (Sim), FIRST (Geometry), VARIANT FIRST
/// (Render), VARIANT (Sheet).
pub fn openjd(shot: &Shot, stage: &Stage) -> String {
    let what = match stage {
        Stage::Sim => "OpenJD step Sim: the simulation",
        Stage::Geom => "OpenJD step Geometry: a chunk of frames per task",
        Stage::Render(_) => "OpenJD step Render: a variant's chunk of frames per task",
        Stage::Sheet(_) => "OpenJD step Sheet: a variant's contact sheet per task",
    };
    let mut s = prelude(shot, stage, what);
    if matches!(stage, Stage::Render(_) | Stage::Sheet(_)) {
        s.push_str("\n# pick_variant VARIANT: SHADER, FRAMES and SHEET of the variant.\npick_variant() {\n    case $1 in\n");
        for v in &shot.variants {
            let _ = writeln!(s, "    {}) {} ;;", quote(v.label()), variant_vars(shot, v));
        }
        s.push_str("    *)\n        echo \"foam-farm: no variant $1 in this job\" >&2\n        exit 1\n        ;;\n    esac\n}\n");
    }
    s.push_str(&work(stage));
    s.push_str("\n# The OpenJD task.\n");
    s.push_str(match stage {
        Stage::Sim => "work\n",
        Stage::Geom => {
            "first=$1\nlast=$((first + CHUNK - 1))\n[ \"$last\" -le \"$LAST\" ] || last=$LAST\nwork \"$first\" \"$last\"\n"
        }
        Stage::Render(_) => {
            "pick_variant \"$1\"\nfirst=$2\nlast=$((first + CHUNK - 1))\n[ \"$last\" -le \"$LAST\" ] || last=$LAST\nwork \"$first\" \"$last\"\n"
        }
        Stage::Sheet(_) => "pick_variant \"$1\"\nwork \"$FIRST\" \"$LAST\"\n",
    });
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_keeps_one_word() {
        assert_eq!(quote("/a/b-c_d.toml"), "/a/b-c_d.toml");
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), r"'it'\''s'");
        assert_eq!(quote(""), "''");
        assert_eq!(quote("$HOME"), "'$HOME'");
    }
}
