//! `foam-geom`: one or more frames of a `foam.bubbles/1` file → `foam.geometry/1` files.

use anyhow::{Context, Result};
use clap::Parser;
use foam_formats::bubbles::{resolve_sim_path, BubblesReader};
use foam_formats::geometry::{write_geometry_with_optional, GeometryMeta, NEIGHBOURS};
use foam_formats::meta::{content_hash, producer};
use foam_formats::table::Int64Lists;
use foam_formats::OptionalColumns;
use foam_geometry::{build_geometry, cell_network, CellStats, GeomStats};
use foam_scene::{Scene, View};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Build render geometry for frames of a simulation: bubbles flattened where they meet
/// objects (a clipping plane per contact), culled where no camera ray can reach them,
/// and the scene's objects placed at the frame's time (docs/model.md §8). With level of
/// detail (view.toml `[lod] min_pixels`, on by default), bubbles smaller on screen than that
/// go into the far field, a sparse grid of cells that foam-render's physical model draws as
/// a scattering medium (§12). A camera with `[[camera.key]]` entries is placed at each
/// frame's time. Each kept bubble's power cell (the cell network, docs/model.md §13) is
/// written as its `neighbours`: what the faces of its gas meet (other bubbles' ids, -1 - k
/// for object k, the minimum int64 for the open surface).
///
/// Reads either encoding of foam.bubbles/1 (Parquet or MCAP), only the frames asked for,
/// and takes the scene from the simulation file itself. With --frame, OUT is the file to
/// write; with --frames, OUT is a folder that receives NNNN.parquet per frame
/// (foam.geometry/1, see schemas/foam.geometry.md).
///
/// Exit codes: 0 ok, 1 failure, 2 usage, 3 unsupported file version, 130 interrupted.
#[derive(Debug, Parser)]
#[command(name = "foam-geom", version)]
pub struct Args {
    /// The simulation: a bubbles.parquet or bubbles.mcap file, or the folder holding one.
    #[arg(long, value_name = "DIR|FILE")]
    pub sim: PathBuf,
    /// The view (TOML, format = "foam.view/1"): its camera decides what is culled.
    #[arg(long, value_name = "FILE")]
    pub view: PathBuf,
    #[command(flatten)]
    pub frames: foam_cli::FrameArgs,
    /// Output file (--frame) or folder (--frames).
    #[arg(long, value_name = "PATH")]
    pub out: PathBuf,
    /// Worker threads (default: all cores). Output bytes do not depend on it.
    #[arg(long, value_name = "N", value_parser = foam_cli::parse_threads)]
    pub threads: Option<usize>,
    /// No progress and no summary line.
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: &Args) -> Result<()> {
    foam_cli::init_threads(args.threads)?;
    let sim_path = resolve_sim_path(&args.sim)?;
    let reader = BubblesReader::open(&sim_path)?;
    let meta = reader.meta();
    let scene = Scene::parse(
        &meta.scene,
        &format!(
            "{} (the scene embedded in {})",
            meta.scene_file,
            sim_path.display()
        ),
        None,
    )?;
    let view_text = foam_scene::read_text(&args.view)?;
    let view = View::from_file(&args.view)?;
    let sel = foam_cli::FrameSelection::resolve(&args.frames, reader.frame_count(), &sim_path)?;
    let (first, last, folder) = (sel.first, sel.last, sel.folder);
    sel.create_output_folder(&args.out)?;
    let view_hash = content_hash(view_text.as_bytes());
    let mut progress =
        foam_cli::Progress::new("foam-geom", (last - first + 1) as u64, "frames", args.quiet);
    let mut total = GeomStats::default();
    let mut total_cells = CellStats::default();
    for (done, f) in (first..=last).enumerate() {
        let frame = reader.read_frame(f)?;
        let (geom, stats) = build_geometry(&frame, &scene, &view.at_frame(f));
        let out: PathBuf = if folder {
            args.out.join(foam_cli::frame_file_name(f, "parquet"))
        } else {
            args.out.clone()
        };
        let (cells, cell_stats) = cell_network(&geom).with_context(|| {
            format!(
                "{}, frame {f}: cannot build the cell network of its {} kept bubbles",
                sim_path.display(),
                geom.len()
            )
        })?;
        let mut extra = OptionalColumns::new();
        extra.insert_lists(
            NEIGHBOURS,
            Int64Lists::from_rows(cells.cells.iter().map(|c| &c.neighbours[..])),
        );
        let gm = GeometryMeta {
            producer: producer("foam-geom"),
            input_hash: meta.input_hash.clone(),
            sim_schema: meta.schema.clone(),
            view_hash: view_hash.clone(),
            stats: stats_map(&stats, &cell_stats),
        };
        write_geometry_with_optional(&out, &geom, &gm, &extra)?;
        total.add(&stats);
        total_cells.add(&cell_stats);
        progress.set(
            done as u64 + 1,
            &format!(
                "frame {f}: kept {} of {}, {} in the far field",
                stats.kept, stats.input, stats.far_field
            ),
        );
    }
    let culled = total.culled();
    let secs = progress.started.elapsed().as_secs_f64();
    progress.finish(&format!(
        "{} frames: kept {} of {} bubbles, {} in the far field ({} cells), culled {culled} (outside the view {}, swallowed by obstacles {}, outside containers {}, cut away {}), {} clipping planes; cells: {:.2} faces per bubble, {} films, {} borders, {} nodes, {} empty; {:.2} s -> {}",
        last - first + 1,
        total.kept,
        total.input,
        total.far_field,
        total.far_cells,
        total.culled_frustum,
        total.culled_swallowed,
        total.culled_outside_container,
        total.culled_empty,
        total.clips,
        total_cells.mean_faces(),
        total_cells.films,
        total_cells.borders,
        total_cells.nodes,
        total_cells.empty,
        secs,
        display(&args.out)
    ));
    Ok(())
}

fn display(p: &Path) -> String {
    p.display().to_string()
}

fn stats_map(s: &GeomStats, c: &CellStats) -> BTreeMap<String, u64> {
    s.named()
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .chain(c.named())
        .map(|(k, v)| (k, v as u64))
        .collect()
}

// The file's code for the open surface is the cells module's.
const _: () = assert!(foam_geometry::cells::OPEN == foam_formats::geometry::OPEN);
