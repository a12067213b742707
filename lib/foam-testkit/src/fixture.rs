//! Inputs for the stage programs: the repository's test scenes, a small simulation, bubble
//! and geometry frames made by hand and written as stage files, scratch folders.

use foam_core::{
    BubbleFrame, Clip, FarCell, FarField, FilmColumns, GeomObject, GeometryFrame, Plane, Shape,
    Vec3,
};
use foam_formats::bubbles::{
    frame_columns, written_schema, BubblesMeta, FrameInfo, McapFrameWriter, ParquetFrameWriter,
};
use foam_formats::geometry::{self, write_geometry_with_optional, GeometryMeta};
use foam_formats::table::Int64Lists;
use foam_formats::OptionalColumns;
use std::path::{Path, PathBuf};

/// The repository's root (the workspace folder).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A scene, view or shader of `tests/scenes/`, e.g. `scene("small.toml")`.
pub fn scene(name: &str) -> PathBuf {
    root().join("tests/scenes").join(name)
}

/// A temporary folder, removed when dropped.
pub struct Workdir {
    dir: tempfile::TempDir,
}

impl Workdir {
    #[track_caller]
    pub fn new() -> Workdir {
        Workdir {
            dir: tempfile::tempdir().expect("a temporary folder"),
        }
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }

    pub fn join(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    /// `join(name)` as a command-line argument.
    pub fn arg(&self, name: &str) -> String {
        self.join(name).display().to_string()
    }

    /// Writes `bytes` to `name` (its folders created) and returns the path.
    #[track_caller]
    pub fn write(&self, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
        let p = self.join(name);
        if let Some(d) = p.parent() {
            std::fs::create_dir_all(d).unwrap_or_else(|e| panic!("{}: {e}", d.display()));
        }
        std::fs::write(&p, bytes).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        p
    }
}

impl Default for Workdir {
    fn default() -> Workdir {
        Workdir::new()
    }
}

/// Writes `dir/scene.toml`: `tests/scenes/small.toml` (200 bubbles on a floor beside a
/// moving rock, a source, rupture) with `frames` frames.
#[track_caller]
pub fn small_scene(dir: &Path, frames: u32) -> PathBuf {
    let text = std::fs::read_to_string(scene("small.toml")).expect("tests/scenes/small.toml");
    assert!(
        text.contains("frames = 12\n"),
        "tests/scenes/small.toml no longer says `frames = 12`"
    );
    let p = dir.join("scene.toml");
    std::fs::write(
        &p,
        text.replace("frames = 12\n", &format!("frames = {frames}\n")),
    )
    .unwrap();
    p
}

/// Simulates [`small_scene`] with `frames` frames into `dir/sim` (both encodings) and
/// returns that folder. `foam_sim` runs foam-sim on a command line (`argv[0]` is
/// `foam-sim`) in process, through the test's foam-sim dev-dependency:
///
/// ```ignore
/// use clap::Parser;
/// let sim = foam_testkit::simulate(dir, 6, |argv| foam_sim::run(&foam_sim::Args::try_parse_from(argv)?));
/// ```
#[track_caller]
pub fn simulate<E: std::fmt::Debug>(
    dir: &Path,
    frames: u32,
    foam_sim: impl FnOnce(&[String]) -> Result<(), E>,
) -> PathBuf {
    let scene = small_scene(dir, frames);
    let out = dir.join("sim");
    let argv = [
        "foam-sim".to_string(),
        "--scene".into(),
        scene.display().to_string(),
        "--out".into(),
        out.display().to_string(),
        "--format".into(),
        "both".into(),
        "--quiet".into(),
    ];
    if let Err(e) = foam_sim(&argv) {
        panic!("{argv:?} failed: {e:?}");
    }
    out
}

/// `n` bubbles of radius `radius` in a row from `start`, `step` apart, at rest, with no
/// neighbours or contacts: frame `k` at `k / 25` s.
pub fn bubble_row(k: u32, n: usize, start: Vec3, step: Vec3, radius: f64) -> BubbleFrame {
    BubbleFrame {
        liquid_fraction: None,
        films: None,
        frame: k,
        time_s: k as f64 / 25.0,
        id: (0..n as u64).collect(),
        pos: (0..n).map(|i| start + step * i as f64).collect(),
        radius: vec![radius; n],
        vel: vec![Vec3::zeros(); n],
        neighbours: vec![0; n],
        contacts: vec![0; n],
    }
}

/// Whether `frames` carry films (then the files written of them have the film columns).
/// The optional columns of `frames` (those of the first: a run's frames all hold the same).
fn optional_columns(frames: &[BubbleFrame]) -> Vec<&'static str> {
    frames.first().map(frame_columns).unwrap_or_default()
}

/// A complete run's `foam` entry for `frames`, embedding the scene `scene` read from
/// `scene_file`; its schema is the version the frames need (1.1 with films, else 1.0).
pub fn bubbles_meta(frames: &[BubbleFrame], scene_file: &str, scene: &str) -> BubblesMeta {
    BubblesMeta {
        schema: written_schema(&optional_columns(frames)),
        producer: "foam-testkit".into(),
        input_hash: "sha256:00".into(),
        substeps: 0,
        complete: true,
        error: None,
        scene_file: scene_file.into(),
        scene: scene.into(),
        frames: frames.iter().map(FrameInfo::of).collect(),
        stats: Default::default(),
    }
}

/// Writes `frames` as a `foam.bubbles/1` Parquet file with the entry `meta` (with the film
/// columns when the frames carry films).
#[track_caller]
pub fn write_bubbles_parquet(path: &Path, frames: &[BubbleFrame], meta: &BubblesMeta) {
    let mut w = ParquetFrameWriter::create_with_optional(path, &optional_columns(frames)).unwrap();
    for f in frames {
        w.write_frame(f).unwrap();
    }
    w.finish(meta, path).unwrap();
}

/// Writes `frames` as a `foam.bubbles/1` MCAP file (no scene objects) with the entry
/// `meta` (with the film columns when the frames carry films).
#[track_caller]
pub fn write_bubbles_mcap(path: &Path, frames: &[BubbleFrame], meta: &BubblesMeta) {
    write_mcap(path, frames, &[], meta)
}

/// [`write_bubbles_mcap`] with `objects` on the scene topic of every frame.
#[track_caller]
fn write_mcap(path: &Path, frames: &[BubbleFrame], objects: &[GeomObject], meta: &BubblesMeta) {
    let mut w = McapFrameWriter::create_with_optional(path, &optional_columns(frames)).unwrap();
    for f in frames {
        w.write_frame(f, objects).unwrap();
    }
    w.finish(meta, path).unwrap();
}

/// The minor versions of `foam.bubbles/1` that [`sample_run`] comes in: 1.0 (the required
/// columns), 1.1 (with the film columns) and 1.2 (with those and the liquid fraction). The
/// last is the newest this build writes (`foam_formats::bubbles::SCHEMA`; a test below
/// checks, so a new version is added here).
pub const BUBBLES_MINORS: [u32; 3] = [0, 1, 2];

/// The minor versions of `foam.geometry/1` that [`sample_geometry`] comes in: 1.1 (the
/// oldest this build writes), 1.2 (with film thicknesses), 1.3 (with those and a far
/// field), 1.4 (with those and the cell network, [`sample_geometry_columns`]), 1.5 (with
/// those and the liquid fraction). The last is the newest this build writes (a test below
/// checks).
pub const GEOMETRY_MINORS: [u32; 5] = [1, 2, 3, 4, 5];

/// A schema id as a file names it: `FAMILY/1` for minor version 0, else `FAMILY/1.MINOR`.
pub fn schema_id(family: &str, minor: u32) -> String {
    match minor {
        0 => format!("{family}/1"),
        m => format!("{family}/1.{m}"),
    }
}

/// A visible floor through the origin: object 0 of the samples.
fn floor() -> GeomObject {
    GeomObject {
        name: "floor".into(),
        shape: Shape::Plane(Plane {
            point: Vec3::zeros(),
            normal: Vec3::y(),
        }),
        visible: true,
    }
}

/// Three frames of a small run (6, 0 and 4 bubbles: an empty frame between two), with every
/// column of `foam.bubbles/1.<minor>` ([`BUBBLES_MINORS`]): from 1.1 film thicknesses and
/// lineage, every third bubble the merger of two that are gone, from 1.2 liquid fractions. Fixed values, not a
/// simulation: the valid files the readers' damage and fuzz tests start from.
#[track_caller]
pub fn sample_run(minor: u32) -> Vec<BubbleFrame> {
    assert!(
        BUBBLES_MINORS.contains(&minor),
        "no sample of foam.bubbles/1.{minor}"
    );
    let frame = |n: usize, k: u32| {
        let id: Vec<u64> = (0..n as u64).map(|i| 3 * i + k as u64).collect();
        let parent = |salt: u64| -> Vec<u64> {
            let merged = |i: usize| i % 3 == 1;
            (0..n)
                .map(|i| id[i] + if merged(i) { salt } else { 0 })
                .collect()
        };
        let films = (minor >= 1).then(|| FilmColumns {
            thickness_nm: (0..n).map(|i| 900.0 - 75.0 * i as f32).collect(),
            parent_a: parent(1000),
            parent_b: parent(2000),
        });
        BubbleFrame {
            liquid_fraction: (minor >= 2).then(|| (0..n).map(|i| 0.3 - 0.04 * i as f32).collect()),
            frame: k,
            time_s: k as f64 / 25.0,
            pos: (0..n)
                .map(|i| Vec3::new(i as f64 * 0.1, 0.5 * k as f64, -1.0 + 1e-3 * i as f64))
                .collect(),
            radius: (0..n).map(|i| 0.03 + 1e-4 * i as f64).collect(),
            vel: vec![Vec3::new(0.0, -1.0, 0.25); n],
            neighbours: (0..n as u32).map(|i| i % 5).collect(),
            contacts: vec![1; n],
            films,
            id,
        }
    };
    vec![frame(6, 0), frame(0, 1), frame(4, 2)]
}

/// Writes [`sample_run`]`(minor)` as `dir/bubbles.parquet` and `dir/bubbles.mcap` (with
/// the floor on the scene topic of every frame), both `foam.bubbles/1.<minor>`, and
/// returns their paths.
#[track_caller]
pub fn write_sample_run(dir: &Path, minor: u32) -> (PathBuf, PathBuf) {
    let frames = sample_run(minor);
    let meta = bubbles_meta(&frames, "scene.toml", "format = \"foam.scene/1\"\n");
    let (pq, mc) = (dir.join("bubbles.parquet"), dir.join("bubbles.mcap"));
    write_bubbles_parquet(&pq, &frames, &meta);
    write_mcap(&mc, &frames, &[floor()], &meta);
    (pq, mc)
}

/// Three bubbles, two of them flattened on the floor (object 0), with every column and
/// entry of `foam.geometry/1.<minor>` ([`GEOMETRY_MINORS`]): from 1.2 film thicknesses,
/// from 1.3 a far field of three cells, from 1.5 liquid fractions. Frame 2 at 0.08 s.
#[track_caller]
pub fn sample_geometry(minor: u32) -> GeometryFrame {
    assert!(
        GEOMETRY_MINORS.contains(&minor),
        "no sample of foam.geometry/1.{minor}"
    );
    let up = Plane {
        point: Vec3::zeros(),
        normal: Vec3::y(),
    };
    let far_cell = |index, bubbles, volume_fraction, sauter_diameter| FarCell {
        index,
        bubbles,
        volume_fraction,
        sauter_diameter,
    };
    GeometryFrame {
        frame: 2,
        time_s: 0.08,
        id: vec![1, 4, 9],
        center: vec![
            Vec3::new(0.0, 0.01, 0.0),
            Vec3::new(0.1, 0.2, 0.3),
            Vec3::new(-0.2, 0.02, 0.1),
        ],
        radius: vec![0.03, 0.04, 0.05],
        clip_offsets: vec![0, 1, 1, 2],
        clip: vec![
            Clip {
                plane: up,
                object: 0
            };
            2
        ],
        objects: vec![floor()],
        film_thickness_nm: (minor >= 2).then(|| vec![850.0, 420.5, 1200.0]),
        liquid_fraction: (minor >= 5).then(|| vec![0.02, 0.125, 0.3]),
        far_field: (minor >= 3).then(|| FarField {
            cell_size: 0.25,
            cells: vec![
                far_cell([-2, 0, 1], 3, 0.02, 0.01),
                far_cell([0, 0, 0], 1, 0.004, 0.008),
                far_cell([0, 1, -3], 12, 0.11, 0.015),
            ],
        }),
    }
}

/// The optional columns of [`sample_geometry`]`(minor)` that a [`GeometryFrame`] does not
/// hold: from 1.4 the cell network (`neighbours`). The three bubbles are far apart, so
/// no two share a film: each cell is bounded by its ball (the open surface), and bubbles 1
/// and 9 also by the floor (object 0, code -1).
#[track_caller]
pub fn sample_geometry_columns(minor: u32) -> OptionalColumns {
    assert!(
        GEOMETRY_MINORS.contains(&minor),
        "no sample of foam.geometry/1.{minor}"
    );
    let mut extra = OptionalColumns::new();
    if minor >= 4 {
        let (open, floor) = (geometry::OPEN, -1);
        let rows: [&[i64]; 3] = [&[open, floor], &[open], &[open, floor]];
        extra.insert_lists(geometry::NEIGHBOURS, Int64Lists::from_rows(rows));
    }
    extra
}

/// Writes [`sample_geometry`]`(minor)` and [`sample_geometry_columns`]`(minor)` to `path`
/// as a `foam.geometry/1.<minor>` file.
#[track_caller]
pub fn write_sample_geometry(path: &Path, minor: u32) {
    write_geometry_file_with(
        path,
        &sample_geometry(minor),
        &sample_geometry_columns(minor),
    );
}

/// A fixed small foam: `count` bubbles in a loose heap on a visible floor (object 0,
/// `"floor"`), flattened where they reach below it; frame 3 at 0.125 s. Not a simulation:
/// a hash of the index places each bubble, so the frame never changes (a golden image
/// depends on it).
pub fn heap(count: usize) -> GeometryFrame {
    let floor = Plane {
        point: Vec3::zeros(),
        normal: Vec3::y(),
    };
    let mut g = GeometryFrame {
        frame: 3,
        time_s: 0.125,
        clip_offsets: vec![0],
        objects: vec![GeomObject {
            name: "floor".into(),
            shape: Shape::Plane(floor),
            visible: true,
        }],
        ..Default::default()
    };
    let unit = |i: usize, salt: u64| {
        let mut x = (i as u64 + 1).wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ salt;
        x ^= x >> 31;
        x = x.wrapping_mul(0xbf58_476d_1ce4_e5b9);
        x ^= x >> 29;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let per_layer = 16;
    for i in 0..count {
        let (layer, k) = (i / per_layer, i % per_layer);
        let (gx, gz) = ((k % 4) as f64, (k / 4) as f64);
        let shift = 0.06 * (layer % 2) as f64;
        let c = Vec3::new(
            -0.18 + gx * 0.12 + shift + (unit(i, 1) - 0.5) * 0.03,
            0.06 + layer as f64 * 0.1 + (unit(i, 2) - 0.5) * 0.02,
            -0.18 + gz * 0.12 + shift + (unit(i, 3) - 0.5) * 0.03,
        );
        let r = 0.07 + 0.02 * unit(i, 4);
        g.id.push(10 + 2 * i as u64);
        g.center.push(c);
        g.radius.push(r);
        if c.y - r < 0.0 {
            g.clip.push(Clip {
                plane: floor,
                object: 0,
            });
        }
        g.clip_offsets.push(g.clip.len() as u32);
    }
    g
}

/// Writes `frame` as a `foam.geometry/1` file, as if foam-geom had made it from a
/// simulation whose hash is `sha256:00`.
#[track_caller]
pub fn write_geometry_file(path: &Path, frame: &GeometryFrame) {
    write_geometry_file_with(path, frame, &OptionalColumns::new());
}

/// [`write_geometry_file`] with optional columns besides those the frame holds.
#[track_caller]
pub fn write_geometry_file_with(path: &Path, frame: &GeometryFrame, extra: &OptionalColumns) {
    let meta = GeometryMeta {
        producer: "foam-testkit".into(),
        input_hash: "sha256:00".into(),
        sim_schema: "foam.bubbles/1".into(),
        view_hash: String::new(),
        stats: Default::default(),
    };
    write_geometry_with_optional(path, frame, &meta, extra).unwrap();
}

/// foam-render's inputs in a [`Workdir`]: `geom.parquet`, `view.toml`, `shader.toml`.
pub struct RenderInputs {
    pub dir: Workdir,
}

impl RenderInputs {
    #[track_caller]
    pub fn new(geom: &GeometryFrame, view: &str, shader: &str) -> RenderInputs {
        let dir = Workdir::new();
        write_geometry_file(&dir.join("geom.parquet"), geom);
        dir.write("view.toml", view);
        dir.write("shader.toml", shader);
        RenderInputs { dir }
    }

    pub fn geom(&self) -> PathBuf {
        self.dir.join("geom.parquet")
    }

    pub fn view(&self) -> PathBuf {
        self.dir.join("view.toml")
    }

    pub fn shader(&self) -> PathBuf {
        self.dir.join("shader.toml")
    }

    /// foam-render's arguments for `geom`, `view` and `shader`, writing `out`.
    pub fn args(geom: &Path, view: &Path, shader: &Path, out: &Path) -> Vec<String> {
        let mut v = vec![];
        for (flag, p) in [
            ("--geom", geom),
            ("--view", view),
            ("--shader", shader),
            ("--out", out),
        ] {
            v.push(flag.to_string());
            v.push(p.display().to_string());
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_scene_sets_the_frame_count() {
        let d = Workdir::new();
        let text = std::fs::read_to_string(small_scene(d.path(), 7)).unwrap();
        assert!(text.contains("\nframes = 7\n") && !text.contains("frames = 12"));
    }

    #[test]
    fn the_samples_are_files_of_each_version_with_all_its_columns() {
        use foam_formats::{
            bubbles::BubblesReader, geometry::read_geometry_with_optional, version::parse,
        };
        let newest = |id: &str| parse(id).expect("a schema id").1.minor;
        assert_eq!(
            BUBBLES_MINORS.last(),
            Some(&newest(foam_formats::bubbles::SCHEMA)),
            "sample_run lacks the newest foam.bubbles/1 version"
        );
        assert_eq!(
            GEOMETRY_MINORS.last(),
            Some(&newest(foam_formats::geometry::SCHEMA)),
            "sample_geometry lacks the newest foam.geometry/1 version"
        );
        let d = Workdir::new();
        for minor in BUBBLES_MINORS {
            let frames = sample_run(minor);
            assert_eq!(
                frames.iter().map(BubbleFrame::len).collect::<Vec<_>>(),
                [6, 0, 4]
            );
            let (pq, mc) = write_sample_run(d.path(), minor);
            for p in [pq, mc] {
                let r = BubblesReader::open(&p).unwrap();
                assert_eq!(r.meta().schema, schema_id("foam.bubbles", minor));
                for f in &frames {
                    assert_eq!(&r.read_frame(f.frame).unwrap(), f, "{}", p.display());
                }
            }
        }
        for minor in GEOMETRY_MINORS {
            let p = d.join(&format!("geometry-{minor}.parquet"));
            write_sample_geometry(&p, minor);
            let (frame, _, extra) = read_geometry_with_optional(&p).unwrap();
            assert_eq!(frame, sample_geometry(minor));
            assert_eq!(extra, sample_geometry_columns(minor));
            let bytes = std::fs::read(&p).unwrap();
            let id = schema_id("foam.geometry", minor);
            assert_eq!(crate::files::entry_schema(&bytes), Some(id.as_str()));
        }
    }

    #[test]
    fn bubble_rows_and_heaps_are_what_they_say() {
        let f = bubble_row(
            2,
            3,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.5, 0.0, 0.0),
            0.1,
        );
        assert_eq!((f.frame, f.time_s, f.len()), (2, 0.08, 3));
        assert_eq!(f.pos[2], Vec3::new(2.0, 0.0, 0.0));
        let g = heap(40);
        assert_eq!((g.id.len(), g.clip_offsets.len()), (40, 41));
        for k in 0..40 {
            let touches = g.center[k].y - g.radius[k] < 0.0;
            assert_eq!(g.clips(k).len(), touches as usize, "bubble {k}");
        }
        assert!(g.clip.len() >= 4, "the lowest layer is flattened");
    }
}
