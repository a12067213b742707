//! `foam-export`: frames of a `foam.bubbles/1` file as binary PLY point clouds: [`ply`]
//! encodes one frame, [`run`] is read → encode → write.

use anyhow::{Context, Result};
use clap::Parser;
use foam_core::BubbleFrame;
use foam_formats::bubbles::{resolve_sim_path, BubblesReader};
use std::path::PathBuf;

/// Export frames of a simulation as binary little-endian PLY points, one vertex per
/// bubble, for DCC tools (Houdini, Blender, ...).
///
/// Vertex properties: x y z (float32 centre), radius and pscale (float32, both the
/// sphere's RADIUS, not its diameter: Houdini's pscale is a radius), id (uint32; a run
/// with ids past 2^32 is refused), vx vy vz (float32 velocity), neighbours and contacts
/// (uint32). A header comment names the frame, its time and the source file.
///
/// With --frame, OUT is the file; with --frames A..B (both ends included), OUT is a folder
/// that receives NNNN.ply. A file appears under its final name only when complete
/// (temporary file, then rename); OUT's folder is created if missing.
///
/// Exit codes: 0 ok; 1 failure (a simulation that cannot be read, a frame it does not
/// hold, an output that cannot be written: the message names the file); 2 usage; 3
/// unsupported file version; 130 interrupted.
#[derive(Debug, Parser)]
#[command(name = "foam-export", version)]
pub struct Args {
    /// The simulation: a bubbles.parquet or bubbles.mcap file, or the folder holding one.
    #[arg(long, value_name = "DIR|FILE")]
    pub sim: PathBuf,
    #[command(flatten)]
    pub frames: foam_cli::FrameArgs,
    /// Output file (--frame) or folder (--frames).
    #[arg(long, value_name = "PATH")]
    pub out: PathBuf,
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

/// Reads the frames asked for and writes one PLY file each.
pub fn run(args: &Args) -> Result<()> {
    let path = resolve_sim_path(&args.sim)?;
    let reader = BubblesReader::open(&path)?;
    let sel = foam_cli::FrameSelection::resolve(&args.frames, reader.frame_count(), &path)?;
    let (first, last, folder) = (sel.first, sel.last, sel.folder);
    sel.create_output_folder(&args.out)?;
    let mut rows = 0;
    for f in first..=last {
        let frame = reader.read_frame(f)?;
        let out = if folder {
            args.out.join(foam_cli::frame_file_name(f, "ply"))
        } else {
            args.out.clone()
        };
        let bytes = ply(&frame, &path.display().to_string())
            .with_context(|| format!("frame {f} of {}", path.display()))?;
        foam_formats::atomic::write_atomic(&out, &bytes)?;
        rows += frame.len();
    }
    eprintln!(
        "foam-export: {} frames, {rows} points -> {}",
        last - first + 1,
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use foam_core::Vec3;

    #[test]
    fn ply_header_and_records_are_binary_little_endian() {
        let f = foam_core::BubbleFrame {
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
