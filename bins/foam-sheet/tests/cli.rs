//! foam-sheet as a user runs it: frames written here as PNG with the `png` crate, the
//! sheet read back with it (not with the `image` crate foam-sheet uses), its size, every
//! tile, the gaps, and bad frames refused naming the file.

use foam_testkit::{arg, files, Bin, Run, Workdir};
use std::path::{Path, PathBuf};

fn foam_sheet() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-sheet"))
}

const GAP: usize = 4;
const BACKGROUND: [u8; 3] = [24, 24, 28];

/// An 8-bit RGB image.
#[derive(Clone, Debug, PartialEq)]
struct Rgb8 {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

impl Rgb8 {
    fn from_fn(width: usize, height: usize, f: impl Fn(usize, usize) -> [u8; 3]) -> Rgb8 {
        let mut data = Vec::with_capacity(width * height * 3);
        for y in 0..height {
            for x in 0..width {
                data.extend_from_slice(&f(x, y));
            }
        }
        Rgb8 {
            width,
            height,
            data,
        }
    }
    fn at(&self, x: usize, y: usize) -> [u8; 3] {
        let i = 3 * (y * self.width + x);
        self.data[i..i + 3].try_into().unwrap()
    }
    fn write(&self, path: &Path) {
        let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
        let mut e = png::Encoder::new(f, self.width as u32, self.height as u32);
        e.set_color(png::ColorType::Rgb);
        e.set_depth(png::BitDepth::Eight);
        e.write_header()
            .unwrap()
            .write_image_data(&self.data)
            .unwrap();
    }
    fn read(path: &Path) -> Rgb8 {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut r = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut data = vec![0; r.output_buffer_size().unwrap()];
        let info = r.next_frame(&mut data).unwrap();
        assert_eq!(
            (info.color_type, info.bit_depth),
            (png::ColorType::Rgb, png::BitDepth::Eight)
        );
        data.truncate(info.buffer_size());
        Rgb8 {
            width: info.width as usize,
            height: info.height as usize,
            data,
        }
    }
    /// The `w`×`h` block at (`x0`, `y0`).
    fn crop(&self, x0: usize, y0: usize, w: usize, h: usize) -> Rgb8 {
        Rgb8::from_fn(w, h, |x, y| self.at(x0 + x, y0 + y))
    }
}

/// Frame `k`: every pixel different, and different from every other frame's.
fn pattern(k: usize, width: usize, height: usize) -> Rgb8 {
    Rgb8::from_fn(width, height, |x, y| {
        [
            (40 * k + x) as u8,
            (10 * y + k) as u8,
            ((x * y + 7 * k) % 256) as u8,
        ]
    })
}

/// Writes `frames` as `NNNN.png` in `dir` and returns their paths.
fn write_frames(dir: &Workdir, frames: &[Rgb8]) -> Vec<PathBuf> {
    frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let p = dir.join(&format!("frames/{k:04}.png"));
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            f.write(&p);
            p
        })
        .collect()
}

fn sheet(frames: &[PathBuf], out: &Path, extra: &[&str]) -> Run {
    let mut args: Vec<String> = vec!["--out".into(), arg(out).into()];
    args.extend(extra.iter().map(|s| s.to_string()));
    args.extend(frames.iter().map(|p| arg(p).to_string()));
    foam_sheet().run(args)
}

/// Checks that `sheet` is a grid of `cells` (w, h) with `columns` per row, holding `tiles`
/// in order (each in its cell's top-left corner), and the background everywhere else.
fn assert_grid(sheet: &Rgb8, columns: usize, cell: (usize, usize), tiles: &[Rgb8]) {
    let rows = tiles.len().div_ceil(columns);
    assert_eq!(
        (sheet.width, sheet.height),
        (columns * (cell.0 + GAP) + GAP, rows * (cell.1 + GAP) + GAP),
        "sheet size"
    );
    let mut covered = vec![false; sheet.width * sheet.height];
    for (k, t) in tiles.iter().enumerate() {
        let (x0, y0) = (
            GAP + (k % columns) * (cell.0 + GAP),
            GAP + (k / columns) * (cell.1 + GAP),
        );
        assert_eq!(&sheet.crop(x0, y0, t.width, t.height), t, "tile {k}");
        for y in y0..y0 + t.height {
            for x in x0..x0 + t.width {
                covered[y * sheet.width + x] = true;
            }
        }
    }
    for y in 0..sheet.height {
        for x in 0..sheet.width {
            if !covered[y * sheet.width + x] {
                assert_eq!(sheet.at(x, y), BACKGROUND, "background at ({x}, {y})");
            }
        }
    }
}

#[test]
fn frames_of_the_thumbnail_width_are_copied_pixel_for_pixel() {
    let dir = Workdir::new();
    let frames: Vec<Rgb8> = (0..5).map(|k| pattern(k, 16, 10)).collect();
    let paths = write_frames(&dir, &frames);
    let out = dir.join("sheets/sheet.png");
    let o = sheet(&paths, &out, &["--columns", "3", "--thumb-width", "16"]);
    o.assert_ok();
    assert!(
        o.last_line().starts_with("foam-sheet: 5 of 5 frames -> ")
            && o.last_line().contains("sheet.png"),
        "{}",
        o.stderr
    );
    assert_grid(&Rgb8::read(&out), 3, (16, 10), &frames);
    assert_eq!(foam_testkit::names(&dir.join("sheets")), ["sheet.png"]);
}

#[test]
fn larger_frames_are_downscaled_and_rows_are_as_tall_as_the_tallest() {
    // Frames of four flat quadrants: scaled 4:1, a thumbnail's pixels away from the
    // quadrants' borders are the quadrant's colour exactly.
    let quadrants = |k: usize, w: usize, h: usize| {
        let c = |q: usize| [(60 * q + 5 * k) as u8, (200 - 30 * q) as u8, (17 * k) as u8];
        Rgb8::from_fn(w, h, move |x, y| {
            c((x >= w / 2) as usize + 2 * (y >= h / 2) as usize)
        })
    };
    let frames = [
        quadrants(0, 64, 40),
        quadrants(1, 64, 64),
        quadrants(2, 64, 40),
    ];
    let dir = Workdir::new();
    let paths = write_frames(&dir, &frames);
    let out = dir.join("sheet.png");
    sheet(&paths, &out, &["--thumb-width", "16"]).assert_ok();
    let s = Rgb8::read(&out);
    // Three columns (fewer frames than --columns), cells 16 × 16 (the square frame).
    let heights: [usize; 3] = [10, 16, 10];
    assert_eq!((s.width, s.height), (3 * (16 + GAP) + GAP, 16 + 2 * GAP));
    for (k, f) in frames.iter().enumerate() {
        let (x0, y0, h) = (GAP + k * (16 + GAP), GAP, heights[k]);
        let mut interior = 0;
        for y in 0..h {
            for x in 0..16usize {
                let (sx, sy) = (x * 4 + 2, y * f.height / h + f.height / (2 * h));
                let far = (2 * x + 1).abs_diff(16) >= 4 && (2 * y + 1).abs_diff(h) >= 4;
                if far {
                    assert_eq!(
                        s.at(x0 + x, y0 + y),
                        f.at(sx, sy),
                        "frame {k} at ({x}, {y})"
                    );
                    interior += 1;
                }
            }
        }
        assert!(interior >= 40, "{interior}");
        // Below a short thumbnail, its cell is background.
        for y in y0 + h..y0 + 16 {
            for x in x0..x0 + 16 {
                assert_eq!(s.at(x, y), BACKGROUND, "under frame {k} at ({x}, {y})");
            }
        }
    }
}

#[test]
fn more_frames_than_max_keep_the_first_and_the_last() {
    let dir = Workdir::new();
    let frames: Vec<Rgb8> = (0..10).map(|k| pattern(k, 8, 6)).collect();
    let paths = write_frames(&dir, &frames);
    let out = dir.join("sheet.png");
    let o = sheet(&paths, &out, &["--thumb-width", "8", "--max", "4"]);
    o.assert_ok();
    assert!(
        o.last_line().starts_with("foam-sheet: 4 of 10 frames"),
        "{}",
        o.stderr
    );
    let picked: Vec<Rgb8> = [0, 3, 6, 9].iter().map(|&k| frames[k].clone()).collect();
    assert_grid(&Rgb8::read(&out), 4, (8, 6), &picked);
}

#[test]
fn bad_frames_are_refused_naming_the_file_and_no_sheet_is_written() {
    let dir = Workdir::new();
    let good = write_frames(&dir, &[pattern(0, 8, 6)]).remove(0);
    let bytes = std::fs::read(&good).unwrap();
    let outs = dir.join("out");
    let out = outs.join("sheet.png");
    let mut failures = vec![];
    // `may_read`: the damage leaves every pixel readable, so a sheet may be made.
    let mut refused = |what: &str, bad: &Path, may_read: bool| {
        // The bad frame between two good ones.
        let o = sheet(&[good.clone(), bad.to_path_buf(), good.clone()], &out, &[]);
        let mut wrong = if may_read && o.success() {
            vec![]
        } else {
            o.refusal_faults(&[1], &[arg(bad)])
        };
        let wrote = files::take_output(&out);
        if wrote != o.success() {
            wrong.push(format!("exit {:?}, yet a sheet written: {wrote}", o.code()));
        }
        let left = foam_testkit::names(&outs);
        if !left.is_empty() {
            wrong.push(format!("left {left:?}"));
        }
        if !wrong.is_empty() {
            failures.push(format!(
                "{what}: {}\n  stderr: {}",
                wrong.join("; "),
                o.stderr
            ));
        }
    };
    refused("a missing file", &dir.join("missing.png"), false);
    refused("a folder", &dir.join("frames"), false);
    let p = dir.join("bad.png");
    // Cut anywhere before the closing IEND chunk (its 12 bytes hold no pixels).
    assert_eq!(&bytes[bytes.len() - 8..bytes.len() - 4], b"IEND");
    for cut in files::spread(bytes.len(), 12) {
        std::fs::write(&p, &bytes[..cut]).unwrap();
        refused(&format!("cut at {cut}"), &p, cut > bytes.len() - 12);
    }
    std::fs::write(&p, files::PNG_START).unwrap();
    refused("a PNG header alone", &p, false);
    std::fs::write(&p, "format = \"foam.view/1\"\n").unwrap();
    refused("a TOML file", &p, false);
    // A PNG whose header claims 2^31 × 2^31 pixels (the CRC made to match): refused
    // before any allocation.
    let mut huge = bytes.clone();
    huge[16..24].copy_from_slice(&[0x7f, 0xff, 0xff, 0xff, 0x7f, 0xff, 0xff, 0xff]);
    let crc = crc32(&huge[12..29]);
    huge[29..33].copy_from_slice(&crc.to_be_bytes());
    std::fs::write(&p, &huge).unwrap();
    refused("a header claiming 2^31 x 2^31 pixels", &p, false);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // The good frame alone is fine.
    sheet(&[good], &out, &[]).assert_ok();
}

/// The CRC-32 of PNG chunks (ISO 3309).
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xedb8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

#[test]
fn sizes_and_usage_errors() {
    let dir = Workdir::new();
    let frames = write_frames(&dir, &[pattern(0, 8, 6), pattern(1, 1, 1000)]);
    let out = dir.join("sheet.png");
    for bad in [
        &["--columns", "0"][..],
        &["--thumb-width", "0"],
        &["--max", "0"],
        &["--columns", "x"],
    ] {
        sheet(&frames, &out, bad).assert_exit(2);
    }
    foam_sheet().run(["--out", arg(&out)]).assert_exit(2);
    // 1 × 1000 scaled to 20 000 wide: 2·10^7 tall. Refused before anything is scaled.
    sheet(&frames, &out, &["--thumb-width", "20000"])
        .assert_refused(1, &["more than 134217728", "--thumb-width"]);
    assert!(!out.exists());
    let o = foam_sheet().run(["--help"]);
    o.assert_ok();
    for needle in [
        "--out",
        "--columns",
        "--thumb-width",
        "--max",
        "first and the last",
        "aspect ratio",
        "atomically",
        "Exit codes",
        "1 failure",
        "2 usage",
        "130 interrupted",
    ] {
        assert!(
            o.stdout.contains(needle),
            "{needle:?} not in --help:\n{}",
            o.stdout
        );
    }
}
