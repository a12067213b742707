//! foam-geom as a user runs it, on simulations made by foam-sim.

use foam_formats::bubbles::{BubblesReader, FrameInfo, ParquetFrameWriter};
use foam_formats::geometry::read_geometry;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn foam_geom(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foam-geom"))
        .args(args)
        .output()
        .expect("foam-geom runs")
}

/// Simulates `tests/scenes/small.toml` (with `frames` frames) into `dir`.
fn simulate(dir: &Path, frames: u32) -> PathBuf {
    let text = std::fs::read_to_string(root().join("tests/scenes/small.toml")).unwrap();
    let scene = dir.join("scene.toml");
    std::fs::write(
        &scene,
        text.replace("frames = 12", &format!("frames = {frames}")),
    )
    .unwrap();
    let out = dir.join("sim");
    let args = foam_sim::Args {
        scene,
        out: out.clone(),
        format: foam_sim::Format::Both,
        threads: None,
        quiet: true,
        resume: false,
        checkpoint_s: 10.0,
    };
    foam_sim::run(&args).unwrap();
    out
}

fn view() -> String {
    root()
        .join("tests/scenes/small-view.toml")
        .display()
        .to_string()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn parquet_and_mcap_give_the_same_geometry_and_clips_match_contacts() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), 12);
    let (a, b) = (dir.path().join("a.parquet"), dir.path().join("b.parquet"));
    let o = foam_geom(&[
        "--sim",
        s(&sim.join("bubbles.parquet")),
        "--view",
        &view(),
        "--frame",
        "11",
        "--out",
        s(&a),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.lines().last().unwrap().contains("kept"), "{err}");
    let o = foam_geom(&[
        "--sim",
        s(&sim.join("bubbles.mcap")),
        "--view",
        &view(),
        "--frame",
        "11",
        "--out",
        s(&b),
        "--quiet",
        "--threads",
        "1",
    ]);
    assert!(o.status.success());
    assert!(
        std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
        "Parquet and MCAP inputs, 2 and 1 threads: same bytes"
    );

    let (geom, meta) = read_geometry(&a).unwrap();
    let frame = BubblesReader::open(&sim.join("bubbles.parquet"))
        .unwrap()
        .read_frame(11)
        .unwrap();
    assert_eq!(geom.frame, 11);
    assert_eq!(geom.time_s, frame.time_s);
    assert_eq!(meta.sim_schema, "foam.bubbles/1");
    assert!(meta.view_hash.starts_with("sha256:"));
    assert_eq!(
        geom.objects
            .iter()
            .map(|o| o.name.as_str())
            .collect::<Vec<_>>(),
        ["floor", "rock"]
    );
    // The rock moves at 0.05 units/s along z: it is where the frame's time puts it.
    match &geom.objects[1].shape {
        foam_core::Shape::Sphere { center, .. } => {
            assert!((center.z - 0.05 * frame.time_s).abs() < 1e-12)
        }
        s => panic!("{s:?}"),
    }
    let mut clipped = 0;
    for (k, id) in geom.id.iter().enumerate() {
        let row = frame
            .id
            .binary_search(id)
            .expect("kept bubbles come from the frame");
        assert_eq!(geom.center[k], frame.pos[row]);
        assert_eq!(
            geom.clips(k).len() as u32,
            frame.contacts[row],
            "one clipping plane per object contact"
        );
        clipped += (frame.contacts[row] > 0) as usize;
    }
    assert!(clipped > 10, "the floor flattens the foam resting on it");
}

#[test]
fn a_frame_range_writes_one_numbered_file_per_frame() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), 6);
    let out = dir.path().join("geom");
    let o = foam_geom(&[
        "--sim",
        s(&sim),
        "--view",
        &view(),
        "--frames",
        "2..4",
        "--out",
        s(&out),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["0002.parquet", "0003.parquet", "0004.parquet"]);
    for (k, n) in names.iter().enumerate() {
        assert_eq!(read_geometry(&out.join(n)).unwrap().0.frame, k as u32 + 2);
    }
    let o = foam_geom(&[
        "--sim",
        s(&sim),
        "--view",
        &view(),
        "--frames",
        "4..9",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("holds frames 0..=5"));
}

#[test]
fn reading_one_frame_of_a_long_run_reads_a_small_part_of_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), 80);
    // Parquet: the footer (metadata of every row group) plus one row group.
    let path = sim.join("bubbles.parquet");
    let bytes = std::fs::read(&path).unwrap();
    let footer =
        u32::from_le_bytes(bytes[bytes.len() - 8..bytes.len() - 4].try_into().unwrap()) as u64 + 8;
    let data = bytes.len() as u64 - footer;
    let r = BubblesReader::open(&path).unwrap();
    assert!(!r.read_frame(40).unwrap().is_empty());
    let read = r.bytes_read();
    assert!(
        read - footer < 2 * data / 80,
        "Parquet: read {read} bytes ({footer} footer) of {}",
        bytes.len()
    );
    // MCAP: the summary section plus the one chunk that holds the frame.
    let path = sim.join("bubbles.mcap");
    let size = std::fs::metadata(&path).unwrap().len();
    let r = BubblesReader::open(&path).unwrap();
    let after_open = r.bytes_read();
    assert!(!r.read_frame(40).unwrap().is_empty());
    let chunk = r.bytes_read() - after_open;
    assert!(
        chunk <= 256 << 10 && chunk * 4 < size,
        "MCAP: read a {chunk}-byte chunk of a {size}-byte file"
    );
}

#[test]
fn an_unknown_simulation_version_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), 2);
    let r = BubblesReader::open(&sim.join("bubbles.parquet")).unwrap();
    let mut meta = r.meta().clone();
    meta.schema = "foam.bubbles/7".into();
    meta.frames = vec![FrameInfo {
        frame: 0,
        time_s: 0.0,
        rows: r.read_frame(0).unwrap().len() as u64,
    }];
    let future = dir.path().join("future.parquet");
    let mut w = ParquetFrameWriter::create(&future).unwrap();
    w.write_frame(&r.read_frame(0).unwrap()).unwrap();
    w.finish(&meta, &future).unwrap();
    let o = foam_geom(&[
        "--sim",
        s(&future),
        "--view",
        &view(),
        "--frame",
        "0",
        "--out",
        s(&dir.path().join("g.parquet")),
    ]);
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("foam.bubbles/7") && err.contains("foam.bubbles/1"),
        "{err}"
    );
}

#[test]
fn bad_inputs_are_named_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let sim = simulate(dir.path(), 2);
    let bad_view = dir.path().join("view.toml");
    std::fs::write(&bad_view, "format = \"foam.view/1\"\n[camera]\nposition = [0, 0, 1]\nlook_at = [0, 0, 0]\nfov_y_deg = 200\n").unwrap();
    let out = dir.path().join("g.parquet");
    let o = foam_geom(&[
        "--sim",
        s(&sim),
        "--view",
        s(&bad_view),
        "--frame",
        "0",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("{}:5: `camera.fov_y_deg`", bad_view.display())),
        "{err}"
    );
    let png = dir.path().join("picture.png");
    std::fs::write(&png, b"\x89PNG\r\n\x1a\nnot a simulation").unwrap();
    let o = foam_geom(&[
        "--sim",
        s(&png),
        "--view",
        &view(),
        "--frame",
        "0",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("picture.png"));
    let o = foam_geom(&["--sim", s(&sim), "--view", &view(), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2), "--frame or --frames is required");
    assert!(!out.exists());
}
