//! `foam-sheet`: a contact sheet of rendered frames, for a glance at a whole shot.

use anyhow::{bail, Context, Result};
use clap::Parser;
use image::{imageops, Rgb, RgbImage};
use std::path::PathBuf;

/// Lay out frames (PNG) as a grid of labelled-by-order thumbnails in one PNG.
///
/// Frames are placed left to right, top to bottom, in the order given (shell globs such
/// as frames/*.png sort by frame number). With more frames than --max, every k-th frame is
/// taken, always including the first and the last. Exit codes: 0 ok, 1 failure, 2 usage.
#[derive(Debug, Parser)]
#[command(name = "foam-sheet", version)]
struct Args {
    /// The output PNG (written atomically).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Thumbnails per row.
    #[arg(long, default_value_t = 6)]
    columns: u32,
    /// Width of a thumbnail in pixels (height keeps the aspect ratio).
    #[arg(long, default_value_t = 200)]
    thumb_width: u32,
    /// Most thumbnails on the sheet.
    #[arg(long, default_value_t = 36)]
    max: usize,
    /// The frames, in order.
    #[arg(required = true, value_name = "PNG")]
    frames: Vec<PathBuf>,
}

/// Indices of at most `max` of `n` items, evenly spread, first and last included.
fn pick(n: usize, max: usize) -> Vec<usize> {
    if n <= max || max < 2 {
        return (0..n.min(max.max(1))).collect();
    }
    (0..max).map(|k| k * (n - 1) / (max - 1)).collect()
}

fn run(args: &Args) -> Result<()> {
    if args.columns == 0 || args.thumb_width == 0 {
        bail!("--columns and --thumb-width must be at least 1");
    }
    let chosen = pick(args.frames.len(), args.max);
    let mut thumbs = vec![];
    for &k in &chosen {
        let p = &args.frames[k];
        let img = image::open(p)
            .with_context(|| format!("cannot read the frame {}", p.display()))?
            .to_rgb8();
        let h = ((img.height() as u64 * args.thumb_width as u64) / img.width().max(1) as u64).max(1)
            as u32;
        thumbs.push(imageops::resize(
            &img,
            args.thumb_width,
            h,
            imageops::FilterType::Triangle,
        ));
    }
    let th = thumbs.iter().map(|t| t.height()).max().unwrap_or(1);
    let gap = 4;
    let cols = args.columns.min(thumbs.len() as u32).max(1);
    let rows = (thumbs.len() as u32).div_ceil(cols);
    let mut sheet = RgbImage::from_pixel(
        cols * (args.thumb_width + gap) + gap,
        rows * (th + gap) + gap,
        Rgb([24, 24, 28]),
    );
    for (k, t) in thumbs.iter().enumerate() {
        let (c, r) = (k as u32 % cols, k as u32 / cols);
        imageops::replace(
            &mut sheet,
            t,
            (gap + c * (args.thumb_width + gap)) as i64,
            (gap + r * (th + gap)) as i64,
        );
    }
    let mut bytes = std::io::Cursor::new(Vec::new());
    sheet
        .write_to(&mut bytes, image::ImageFormat::Png)
        .context("cannot encode the sheet")?;
    foam_formats::atomic::write_atomic(&args.out, bytes.get_ref())?;
    eprintln!(
        "foam-sheet: {} of {} frames -> {}",
        thumbs.len(),
        args.frames.len(),
        args.out.display()
    );
    Ok(())
}

fn main() {
    let args = Args::parse();
    foam_cli::main_with("foam-sheet", foam_cli::OnSignal::Exit, || run(&args));
}

#[cfg(test)]
mod tests {
    #[test]
    fn picks_spread_evenly_with_both_ends() {
        assert_eq!(super::pick(5, 10), vec![0, 1, 2, 3, 4]);
        assert_eq!(super::pick(100, 4), vec![0, 33, 66, 99]);
    }
}
