//! foam-geom as a user runs it, on simulations made by foam-sim.

use clap::Parser;
use foam_formats::bubbles::{BubblesReader, FrameInfo};
use foam_formats::geometry::{read_geometry, read_geometry_with_optional, NEIGHBOURS, OPEN};
use foam_testkit::{arg, fixture, Bin, Workdir};
use std::path::{Path, PathBuf};

fn foam_geom() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-geom"))
}

/// Simulates `tests/scenes/small.toml` (with `frames` frames) into `dir/sim`.
fn simulate(dir: &Path, frames: u32) -> PathBuf {
    foam_testkit::simulate(dir, frames, |argv| {
        foam_sim::run(&foam_sim::Args::try_parse_from(argv)?)
    })
}

fn view() -> String {
    fixture::scene("small-view.toml").display().to_string()
}

#[test]
fn parquet_and_mcap_give_the_same_geometry_and_clips_match_contacts() {
    let dir = Workdir::new();
    let sim = simulate(dir.path(), 12);
    let (a, b) = (dir.join("a.parquet"), dir.join("b.parquet"));
    let o = foam_geom().run([
        "--sim",
        arg(&sim.join("bubbles.parquet")),
        "--view",
        &view(),
        "--frame",
        "11",
        "--out",
        arg(&a),
    ]);
    o.assert_ok();
    assert!(o.last_line().contains("kept"), "{}", o.stderr);
    foam_geom()
        .run([
            "--sim",
            arg(&sim.join("bubbles.mcap")),
            "--view",
            &view(),
            "--frame",
            "11",
            "--out",
            arg(&b),
            "--quiet",
            "--threads",
            "1",
        ])
        .assert_ok();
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
    let dir = Workdir::new();
    let sim = simulate(dir.path(), 6);
    let out = dir.join("geom");
    foam_geom()
        .run([
            "--sim",
            arg(&sim),
            "--view",
            &view(),
            "--frames",
            "2..4",
            "--out",
            arg(&out),
            "--quiet",
        ])
        .assert_ok();
    let names = foam_testkit::names(&out);
    assert_eq!(names, ["0002.parquet", "0003.parquet", "0004.parquet"]);
    for (k, n) in names.iter().enumerate() {
        assert_eq!(read_geometry(&out.join(n)).unwrap().0.frame, k as u32 + 2);
    }
    foam_geom()
        .run([
            "--sim",
            arg(&sim),
            "--view",
            &view(),
            "--frames",
            "4..9",
            "--out",
            arg(&out),
        ])
        .assert_refused(1, &["holds frames 0..=5"]);
    // The refused range added nothing to the folder.
    assert_eq!(foam_testkit::names(&out), names);
}

#[test]
fn reading_one_frame_of_a_long_run_reads_a_small_part_of_the_file() {
    let dir = Workdir::new();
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
    let dir = Workdir::new();
    let sim = simulate(dir.path(), 2);
    let r = BubblesReader::open(&sim.join("bubbles.parquet")).unwrap();
    let frame = r.read_frame(0).unwrap();
    let mut meta = r.meta().clone();
    meta.schema = "foam.bubbles/7".into();
    meta.frames = vec![FrameInfo::of(&frame)];
    let future = dir.join("future.parquet");
    fixture::write_bubbles_parquet(&future, &[frame], &meta);
    let out = dir.join("g.parquet");
    foam_geom()
        .run([
            "--sim",
            arg(&future),
            "--view",
            &view(),
            "--frame",
            "0",
            "--out",
            arg(&out),
        ])
        .assert_refused(3, &["foam.bubbles/7", "foam.bubbles/1"]);
    assert!(!out.exists());
}

#[test]
fn bad_inputs_are_named_and_nothing_is_written() {
    let dir = Workdir::new();
    let sim = simulate(dir.path(), 2);
    let bad_view = dir.write("view.toml", "format = \"foam.view/1\"\n[camera]\nposition = [0, 0, 1]\nlook_at = [0, 0, 0]\nfov_y_deg = 200\n");
    let out = dir.join("g.parquet");
    foam_geom()
        .run([
            "--sim",
            arg(&sim),
            "--view",
            arg(&bad_view),
            "--frame",
            "0",
            "--out",
            arg(&out),
        ])
        .assert_refused(
            1,
            &[&format!("{}:5: `camera.fov_y_deg`", bad_view.display())],
        );
    let png = dir.write("picture.png", b"\x89PNG\r\n\x1a\nnot a simulation");
    foam_geom()
        .run([
            "--sim",
            arg(&png),
            "--view",
            &view(),
            "--frame",
            "0",
            "--out",
            arg(&out),
        ])
        .assert_refused(1, &["picture.png"]);
    foam_geom()
        .run(["--sim", arg(&sim), "--view", &view(), "--out", arg(&out)])
        .assert_exit(2);
    // Values that parse as text but mean nothing are usage errors too, found before work.
    for (flag, value, says) in [
        ("--frames", "5..2", "the range is empty"),
        ("--frames", "2-5", "expected A..B"),
        ("--threads", "0", ">= 1"),
    ] {
        let v = view();
        let mut argv = vec!["--sim", arg(&sim), "--view", &v, "--out", arg(&out)];
        argv.extend([flag, value]);
        if flag == "--threads" {
            argv.extend(["--frame", "0"]);
        }
        foam_geom().run(argv).assert_refused(2, &[flag, says]);
    }
    assert!(!out.exists());
}

/// Frame 2 of a row of 20 bubbles along the view axis, from behind the camera to far in
/// front of it, with films (the thickness `100 + 7 id` nm; bubble 5 from a merge) or without.
fn row(films: bool) -> Vec<foam_core::BubbleFrame> {
    (0..3)
        .map(|k| {
            let mut f = fixture::bubble_row(
                k,
                20,
                foam_core::Vec3::new(0.0, 0.1, -2.0),
                foam_core::Vec3::new(0.0, 0.0, 0.2),
                0.02,
            );
            if films {
                let mut parents = f.id.clone();
                parents[5] = 1000;
                f.films = Some(foam_core::FilmColumns {
                    thickness_nm: f.id.iter().map(|&i| 100.0 + 7.0 * i as f32).collect(),
                    parent_a: parents.clone(),
                    parent_b: f.id.clone(),
                });
            }
            f
        })
        .collect()
}

#[test]
fn film_thicknesses_travel_from_the_bubbles_to_the_kept_rows_of_the_geometry() {
    let dir = Workdir::new();
    let scene = std::fs::read_to_string(fixture::scene("small.toml")).unwrap();
    let geom_of = |name: &str, frames: &[foam_core::BubbleFrame]| {
        let meta = fixture::bubbles_meta(frames, "small.toml", &scene);
        let (pq, mc) = (
            dir.join(&format!("{name}.parquet")),
            dir.join(&format!("{name}.mcap")),
        );
        fixture::write_bubbles_parquet(&pq, frames, &meta);
        fixture::write_bubbles_mcap(&mc, frames, &meta);
        let outs: Vec<PathBuf> = [&pq, &mc]
            .iter()
            .map(|sim| {
                let out = dir.join(&format!(
                    "{name}-{}.geom.parquet",
                    sim.extension().unwrap().to_str().unwrap()
                ));
                foam_geom()
                    .run([
                        "--sim",
                        arg(sim),
                        "--view",
                        &view(),
                        "--frame",
                        "2",
                        "--out",
                        arg(&out),
                        "--quiet",
                    ])
                    .assert_ok();
                out
            })
            .collect();
        let bytes = std::fs::read(&outs[0]).unwrap();
        assert!(
            bytes == std::fs::read(&outs[1]).unwrap(),
            "{name}: the same geometry from Parquet and MCAP"
        );
        outs[0].clone()
    };
    let with = geom_of("films", &row(true));
    let without = geom_of("plain", &row(false));
    let (g, m) = read_geometry(&with).unwrap();
    assert_eq!(m.sim_schema, "foam.bubbles/1.1");
    assert!(
        !g.id.is_empty() && g.id.len() < 20,
        "some bubbles culled: kept {:?}",
        g.id
    );
    let want: Vec<f32> = g.id.iter().map(|&i| 100.0 + 7.0 * i as f32).collect();
    assert_eq!(g.film_thickness_nm.as_deref(), Some(&want[..]));
    // Without films: no column, and the file a geometry without it gives (1.4, for its
    // cells).
    let (plain, pm, cells) = read_geometry_with_optional(&without).unwrap();
    assert_eq!(pm.sim_schema, "foam.bubbles/1");
    assert_eq!(plain.film_thickness_nm, None);
    let mut stripped = g.clone();
    stripped.film_thickness_nm = None;
    assert_eq!(plain, stripped, "the same rows, clips and objects");
    let again = dir.join("again.parquet");
    foam_formats::geometry::write_geometry_with_optional(&again, &plain, &pm, &cells).unwrap();
    assert!(std::fs::read(&again).unwrap() == std::fs::read(&without).unwrap());
    let text = String::from_utf8_lossy(&std::fs::read(&without).unwrap()).into_owned();
    assert!(text.contains("\"schema\":\"foam.geometry/1.4\""));
    // The bubbles of the row are 10 radii apart: each alone, its gas its own ball.
    let lists = cells.get_lists(NEIGHBOURS).unwrap();
    assert!(
        (0..lists.len()).all(|i| lists.row(i) == [OPEN]),
        "{lists:?}"
    );
}

#[test]
fn the_cells_give_the_same_bytes_for_any_thread_count_and_are_the_frames_own() {
    let dir = Workdir::new();
    let sim = simulate(dir.path(), 4);
    let geom = |threads: &str| {
        let out = dir.join(&format!("geom-{threads}"));
        foam_geom()
            .run([
                "--sim",
                arg(&sim),
                "--view",
                &view(),
                "--frames",
                "0..3",
                "--out",
                arg(&out),
                "--quiet",
                "--threads",
                threads,
            ])
            .assert_ok();
        out
    };
    let (one, three) = (geom("1"), geom("3"));
    for f in 0..4 {
        let name = foam_cli::frame_file_name(f, "parquet");
        let (a, b) = (one.join(&name), three.join(&name));
        assert!(
            std::fs::read(&a).unwrap() == std::fs::read(&b).unwrap(),
            "frame {f}: 1 and 3 threads, the same bytes"
        );
        // The lists are the cells of the file's own rows, and the stats count them.
        let (g, m, extra) = read_geometry_with_optional(&a).unwrap();
        let (cells, stats) = foam_geometry::cell_network(&g).unwrap();
        let lists = extra.get_lists(NEIGHBOURS).unwrap();
        assert_eq!(lists.len(), g.len());
        for (i, c) in cells.cells.iter().enumerate() {
            assert_eq!(
                lists.row(i),
                &c.neighbours[..],
                "frame {f}, bubble {}",
                g.id[i]
            );
        }
        for (k, v) in stats.named() {
            assert_eq!(m.stats.get(&k), Some(&(v as u64)), "frame {f}: `{k}`");
        }
        assert!(stats.films > g.len() && stats.borders > 0, "{stats:?}");
    }
}

#[test]
fn coincident_centres_are_refused_naming_the_frame_and_the_bubbles() {
    let dir = Workdir::new();
    let scene = std::fs::read_to_string(fixture::scene("small.toml")).unwrap();
    let mut frames = row(false);
    let sim = dir.join("plain.parquet");
    let write = |frames: &[foam_core::BubbleFrame]| {
        let meta = fixture::bubbles_meta(frames, "small.toml", &scene);
        fixture::write_bubbles_parquet(&sim, frames, &meta);
    };
    write(&frames);
    let out = dir.join("g.parquet");
    let run = || {
        foam_geom().run([
            "--sim",
            arg(&sim),
            "--view",
            &view(),
            "--frame",
            "2",
            "--out",
            arg(&out),
            "--quiet",
        ])
    };
    run().assert_ok();
    // Two kept bubbles moved onto one centre.
    let kept = read_geometry(&out).unwrap().0.id;
    std::fs::remove_file(&out).unwrap();
    let (a, b) = (kept[0], kept[1]);
    let f = &mut frames[2];
    let at = |id: u64| f.id.iter().position(|&i| i == id).unwrap();
    let (ia, ib) = (at(a), at(b));
    f.pos[ib] = f.pos[ia];
    write(&frames);
    run().assert_refused(
        1,
        &[
            &format!("{}, frame 2: cannot build the cell network", sim.display()),
            &format!("bubbles {a} and {b} have the same centre"),
        ],
    );
    assert!(!out.exists());
}
