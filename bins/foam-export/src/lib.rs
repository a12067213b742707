//! `foam-export`: frames of a `foam.bubbles/1` file as binary PLY point clouds ([`ply`]
//! encodes one frame), or the films of a `foam.geometry/1` frame as a polygon mesh in PLY
//! or USD ([`films`]); [`run`] is read → encode → write.

pub mod films;

use anyhow::{Context, Result};
use clap::Parser;
use foam_core::BubbleFrame;
use foam_formats::bubbles::{resolve_sim_path, BubblesReader};
use std::path::{Path, PathBuf};

/// Export frames of a simulation as binary little-endian PLY points, one vertex per
/// bubble, or the films of a geometry frame as a polygon mesh, for DCC tools (Houdini,
/// Blender, ...).
///
/// Bubbles (--sim, with --frame or --frames and --out): vertex properties x y z (float32
/// centre), radius and pscale (float32, both the sphere's RADIUS, not its diameter:
/// Houdini's pscale is a radius), id (uint32; a run with ids past 2^32 is refused), vx vy
/// vz (float32 velocity), neighbours and contacts (uint32). A header comment names the
/// frame, its time and the source file. With --frame, OUT is the file; with --frames A..B
/// (both ends included), OUT is a folder that receives NNNN.ply.
///
/// Films (--geom FILE --films OUT, instead of --sim, --frame(s) and --out): the films of
/// one foam.geometry/1.4 frame (its cells rebuilt from the `neighbours` column; older files
/// lack it and are refused), each pair of bubbles sharing a film once, as the face their
/// cells share, clipped to the disc of the two spheres' circle where the cell reaches past
/// its ball (arcs as 64 segments a full circle). Each face is wound counter-clockwise
/// about the normal from bubble_a (the smaller id) toward bubble_b. OUT's extension picks
/// the format:
///
/// .ply: binary little-endian PLY, vertex x y z (double), face vertex_indices (uchar count,
/// uint indices), bubble_a and bubble_b (uint32).
///
/// .usda: USD text, metersPerUnit 1 and upAxis Y; /foam/films a Mesh (points,
/// faceVertexCounts, faceVertexIndices, primvars bubble_a and bubble_b: uniform int),
/// /foam/bubbles a Points (points the centres, widths the DIAMETERS, ids). Points are
/// float32, as USD's schema has them. A geometry file holds no velocities, so none are
/// written.
///
/// The layout: docs/films.md.
///
/// A file appears under its final name only when complete (temporary file, then rename);
/// OUT's folder is created if missing. The same input gives the same bytes for any
/// --threads.
///
/// Exit codes: 0 ok; 1 failure (an input that cannot be read, a frame it does not hold, a
/// geometry file without the cell network, an output that cannot be written: the message
/// names the file); 2 usage (including --films with an unknown extension); 3 unsupported
/// file version; 130 interrupted.
#[derive(Debug, Parser)]
#[command(
    name = "foam-export",
    version,
    mut_arg("frame", |a| a.required_unless_present_any(["frames", "geom"]))
)]
pub struct Args {
    /// The simulation: a bubbles.parquet or bubbles.mcap file, or the folder holding one.
    #[arg(
        long,
        value_name = "DIR|FILE",
        required_unless_present = "geom",
        conflicts_with = "geom"
    )]
    pub sim: Option<PathBuf>,
    #[command(flatten)]
    pub frames: foam_cli::FrameArgs,
    /// Output file (--frame) or folder (--frames) of the bubbles.
    #[arg(long, value_name = "PATH", required_unless_present = "geom")]
    pub out: Option<PathBuf>,
    /// A geometry frame (foam.geometry/1.4 or newer) whose films to export; needs --films.
    #[arg(
        long,
        value_name = "FILE",
        requires = "films",
        conflicts_with_all = ["frame", "frames", "out"]
    )]
    pub geom: Option<PathBuf>,
    /// The films' output file: .ply or .usda (the extension picks the format); needs --geom.
    #[arg(long, value_name = "OUT", requires = "geom", value_parser = films::parse_out)]
    pub films: Option<PathBuf>,
    /// Worker threads for the films (default: all cores); the output does not depend on it.
    #[arg(long, value_name = "N", value_parser = foam_cli::parse_threads)]
    pub threads: Option<usize>,
}

/// The PLY bytes of one frame.
pub fn ply(frame: &BubbleFrame, source: &str) -> Result<Vec<u8>> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment foam.bubbles/1 frame {} time_s {} from {}\n\
         comment radius and pscale are the sphere radius (not the diameter)\n\
         element vertex {}\nproperty float x\nproperty float y\nproperty float z\nproperty float radius\nproperty float pscale\n\
         property uint id\nproperty float vx\nproperty float vy\nproperty float vz\nproperty uint neighbours\nproperty uint contacts\nend_header\n",
        frame.frame,
        frame.time_s,
        source.replace(['\n', '\r'], " "),
        frame.len()
    )
    .into_bytes();
    out.reserve(frame.len() * 44);
    for i in 0..frame.len() {
        let id = u32::try_from(frame.id[i])
            .with_context(|| format!("bubble id {} does not fit PLY's uint32", frame.id[i]))?;
        let p = frame.pos[i];
        let v = frame.vel[i];
        for x in [p.x, p.y, p.z, frame.radius[i], frame.radius[i]] {
            out.extend_from_slice(&(x as f32).to_le_bytes());
        }
        out.extend_from_slice(&id.to_le_bytes());
        for x in [v.x, v.y, v.z] {
            out.extend_from_slice(&(x as f32).to_le_bytes());
        }
        out.extend_from_slice(&frame.neighbours[i].to_le_bytes());
        out.extend_from_slice(&frame.contacts[i].to_le_bytes());
    }
    Ok(out)
}

/// Writes the films of --geom, or the frames of --sim asked for, one PLY file each.
pub fn run(args: &Args) -> Result<()> {
    foam_cli::init_threads(args.threads)?;
    match (&args.geom, &args.films, &args.sim, &args.out) {
        (Some(geom), Some(films), None, None) => films::run(geom, films),
        (None, None, Some(sim), Some(out)) => bubbles(args, sim, out),
        _ => anyhow::bail!("give --geom FILE --films OUT, or --sim and --out"),
    }
}

/// The bubbles of the frames of `sim` asked for, one PLY file each.
fn bubbles(args: &Args, sim: &Path, out_arg: &Path) -> Result<()> {
    let path = resolve_sim_path(sim)?;
    let reader = BubblesReader::open(&path)?;
    let sel = foam_cli::FrameSelection::resolve(&args.frames, reader.frame_count(), &path)?;
    let (first, last, folder) = (sel.first, sel.last, sel.folder);
    sel.create_output_folder(out_arg)?;
    let mut rows = 0;
    for f in first..=last {
        let frame = reader.read_frame(f)?;
        let out = if folder {
            out_arg.join(foam_cli::frame_file_name(f, "ply"))
        } else {
            out_arg.to_path_buf()
        };
        let bytes = ply(&frame, &path.display().to_string())
            .with_context(|| format!("frame {f} of {}", path.display()))?;
        foam_formats::atomic::write_atomic(&out, &bytes)?;
        rows += frame.len();
    }
    eprintln!(
        "foam-export: {} frames, {rows} points -> {}",
        last - first + 1,
        out_arg.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use foam_core::Vec3;

    #[test]
    fn ply_header_and_records_are_binary_little_endian() {
        let f = foam_core::BubbleFrame {
            liquid_fraction: None,
            films: None,
            frame: 3,
            time_s: 0.12,
            id: vec![7],
            pos: vec![Vec3::new(1.0, 2.0, 3.0)],
            radius: vec![0.5],
            vel: vec![Vec3::new(0.0, -1.0, 0.0)],
            neighbours: vec![2],
            contacts: vec![1],
        };
        let b = super::ply(&f, "x.parquet").unwrap();
        let end = b.windows(11).position(|w| w == b"end_header\n").unwrap() + 11;
        let header = std::str::from_utf8(&b[..end]).unwrap();
        assert!(
            header.contains("element vertex 1\n") && header.contains("property float pscale\n")
        );
        let rec = &b[end..];
        assert_eq!(rec.len(), 11 * 4);
        let f32_at = |k: usize| f32::from_le_bytes(rec[4 * k..4 * k + 4].try_into().unwrap());
        assert_eq!(
            [f32_at(0), f32_at(1), f32_at(2), f32_at(3), f32_at(4)],
            [1.0, 2.0, 3.0, 0.5, 0.5]
        );
        assert_eq!(u32::from_le_bytes(rec[20..24].try_into().unwrap()), 7);
        assert_eq!(f32_at(7), -1.0);
    }
}
