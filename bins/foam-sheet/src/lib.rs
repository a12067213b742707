//! `foam-sheet`: a contact sheet of rendered frames, for a glance at a whole shot:
//! [`pick`] chooses the frames, [`layout`] sizes the grid, [`run`] is read → scale →
//! place → write.

use anyhow::{bail, Context, Result};
use clap::Parser;
use image::{imageops, ImageFormat, ImageReader, Rgb, RgbImage};
use std::path::{Path, PathBuf};

/// Lay out frames (PNG) as a grid of thumbnails in one PNG.
///
/// Frames are placed left to right, top to bottom, in the order given (shell globs such
/// as frames/*.png sort by frame number), each scaled to --thumb-width pixels wide (its
/// height keeps the aspect ratio; a frame of that width is copied pixel for pixel) and
/// drawn GAP = 4 pixels from its neighbours and the border, on a dark grey background
/// (24, 24, 28). Every row is as tall as the tallest thumbnail. With more frames than
/// --max, every k-th frame is taken, always including the first and the last. The sheet is
/// written atomically (temporary file, then rename); its folder is created if missing.
/// A sheet over 2^27 pixels is refused before any frame is decoded.
///
/// Exit codes: 0 ok; 1 failure (a frame that is not a readable PNG, named; a sheet too
/// large; an output that cannot be written); 2 usage; 130 interrupted.
#[derive(Debug, Parser)]
#[command(name = "foam-sheet", version)]
pub struct Args {
    /// The output PNG (written atomically).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Thumbnails per row (at least 1).
    #[arg(long, default_value_t = 6, value_parser = clap::value_parser!(u32).range(1..))]
    pub columns: u32,
    /// Width of a thumbnail in pixels (at least 1; height keeps the aspect ratio).
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..))]
    pub thumb_width: u32,
    /// Most thumbnails on the sheet (at least 1).
    #[arg(long, default_value_t = 36, value_parser = clap::value_parser!(u64).range(1..))]
    pub max: u64,
    /// The frames, in order.
    #[arg(required = true, value_name = "PNG")]
    pub frames: Vec<PathBuf>,
}

/// Pixels between thumbnails, and between them and the border.
pub const GAP: u32 = 4;

/// The background colour.
pub const BACKGROUND: Rgb<u8> = Rgb([24, 24, 28]);

/// The largest sheet written, in pixels (2^27: 384 MiB of RGB).
pub const MAX_PIXELS: u64 = 1 << 27;

/// Indices of at most `max` of `n` items, evenly spread, first and last included when
/// `max >= 2`.
pub fn pick(n: usize, max: usize) -> Vec<usize> {
    if n <= max || max < 2 {
        return (0..n.min(max.max(1))).collect();
    }
    (0..max).map(|k| k * (n - 1) / (max - 1)).collect()
}

/// Where the thumbnails go: `columns` of them per row, each `cell` = (width, height)
/// pixels, GAP apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    pub columns: u32,
    pub rows: u32,
    pub cell: (u32, u32),
    /// The sheet's size in pixels.
    pub size: (u32, u32),
}

impl Layout {
    /// The top-left pixel of thumbnail `k`.
    pub fn origin(&self, k: u32) -> (u32, u32) {
        let (c, r) = (k % self.columns, k / self.columns);
        (GAP + c * (self.cell.0 + GAP), GAP + r * (self.cell.1 + GAP))
    }
}

/// The grid for `count` thumbnails of `cell` pixels, at most `columns` per row; an error
/// when the sheet would exceed [`MAX_PIXELS`].
pub fn layout(count: u32, columns: u32, cell: (u32, u32)) -> Result<Layout> {
    let columns = columns.min(count).max(1);
    let rows = count.div_ceil(columns).max(1);
    // Below 2^65 each side: no overflow in u128, and their product saturates.
    let side = |n: u32, c: u32| n as u128 * (c as u128 + GAP as u128) + GAP as u128;
    let (w, h) = (side(columns, cell.0), side(rows, cell.1));
    if w.saturating_mul(h) > MAX_PIXELS as u128 {
        bail!(
            "the sheet would be {w}x{h} pixels, more than {MAX_PIXELS}: give a smaller \
             --thumb-width, --columns or --max"
        );
    }
    Ok(Layout {
        columns,
        rows,
        cell,
        size: (w as u32, h as u32),
    })
}

/// Opens one frame: a PNG by its content, whatever its name.
fn open_frame(p: &Path) -> Result<ImageReader<std::io::BufReader<std::fs::File>>> {
    let reader = ImageReader::open(p)
        .and_then(|r| r.with_guessed_format())
        .with_context(|| format!("cannot read the frame {}", p.display()))?;
    if reader.format() != Some(ImageFormat::Png) {
        bail!("the frame {} is not a PNG file", p.display());
    }
    Ok(reader)
}

/// The height of a `width`×`height` frame scaled to `thumb_width` pixels wide (at least 1).
fn thumb_height(width: u32, height: u32, thumb_width: u32) -> u32 {
    let h = (height as u64 * thumb_width as u64 / width.max(1) as u64).max(1);
    u32::try_from(h).unwrap_or(u32::MAX)
}

pub fn run(args: &Args) -> Result<()> {
    let max = usize::try_from(args.max).unwrap_or(usize::MAX);
    let chosen: Vec<&Path> = pick(args.frames.len(), max)
        .into_iter()
        .map(|k| args.frames[k].as_path())
        .collect();
    let tw = args.thumb_width;
    // The frames' headers first: the sheet's size is known (and checked) before any frame
    // is decoded.
    let mut heights = vec![];
    for p in &chosen {
        let (w, h) = open_frame(p)?
            .into_dimensions()
            .with_context(|| format!("cannot decode the frame {} (PNG)", p.display()))?;
        heights.push(thumb_height(w, h, tw));
    }
    let th = heights.iter().copied().max().unwrap_or(1);
    let grid = layout(chosen.len() as u32, args.columns, (tw, th))?;
    let mut sheet = RgbImage::from_pixel(grid.size.0, grid.size.1, BACKGROUND);
    for (k, (p, &h)) in chosen.iter().zip(&heights).enumerate() {
        let img = open_frame(p)?
            .decode()
            .with_context(|| format!("cannot decode the frame {} (PNG)", p.display()))?
            .to_rgb8();
        if thumb_height(img.width(), img.height(), tw) != h {
            bail!("the frame {} changed while it was read", p.display());
        }
        let thumb = imageops::resize(&img, tw, h, imageops::FilterType::Triangle);
        let (x, y) = grid.origin(k as u32);
        imageops::replace(&mut sheet, &thumb, x as i64, y as i64);
    }
    let mut bytes = std::io::Cursor::new(Vec::new());
    sheet
        .write_to(&mut bytes, ImageFormat::Png)
        .context("cannot encode the sheet")?;
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    }
    foam_formats::atomic::write_atomic(&args.out, bytes.get_ref())?;
    eprintln!(
        "foam-sheet: {} of {} frames -> {}",
        chosen.len(),
        args.frames.len(),
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_spread_evenly_with_both_ends() {
        assert_eq!(pick(5, 10), vec![0, 1, 2, 3, 4]);
        assert_eq!(pick(100, 4), vec![0, 33, 66, 99]);
        assert_eq!(pick(7, 1), vec![0]);
    }

    #[test]
    fn the_layout_is_cells_and_gaps() {
        let g = layout(7, 3, (10, 5)).unwrap();
        assert_eq!((g.columns, g.rows), (3, 3));
        assert_eq!(g.size, (3 * 14 + 4, 3 * 9 + 4));
        assert_eq!(g.origin(0), (4, 4));
        assert_eq!(g.origin(4), (4 + 14, 4 + 9));
        assert_eq!(layout(2, 6, (10, 5)).unwrap().size, (2 * 14 + 4, 13));
        assert!(layout(1, 1, (1 << 14, 1 << 14)).is_err());
        assert!(layout(u32::MAX, u32::MAX, (u32::MAX, 1)).is_err());
    }
}
