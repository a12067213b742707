//! `--geom FILE --films OUT`: the films of one geometry frame as a polygon mesh
//! (`docs/films.md`): the cells rebuilt from the file's `neighbours`
//! ([`foam_geometry::cells::rebuild_cells`]), each film once
//! ([`foam_geometry::cells::films()`]), encoded as binary PLY ([`ply`]) or USD text
//! ([`usda`]) by OUT's extension.

use anyhow::{bail, Context, Result};
use foam_core::{GeometryFrame, Vec3};
use foam_formats::geometry::{read_geometry_with_optional, NEIGHBOURS};
use foam_geometry::cells::{films, rebuild_cells, Films};
use std::fmt::Write;
use std::path::Path;

/// The output formats, by extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Ply,
    Usda,
}

impl Format {
    /// The format OUT's extension names (`.ply` or `.usda`, any case).
    pub fn of(out: &Path) -> Result<Format> {
        Format::from_extension(out).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))
    }

    fn from_extension(out: &Path) -> Result<Format, String> {
        let ext = out.extension().map(|e| e.to_string_lossy().to_lowercase());
        match ext.as_deref() {
            Some("ply") => Ok(Format::Ply),
            Some("usda") => Ok(Format::Usda),
            Some(e) => Err(format!(
                "unknown extension .{e}: --films writes .ply (binary PLY) or .usda (USD text)"
            )),
            None => {
                Err("no extension: --films writes .ply (binary PLY) or .usda (USD text)".into())
            }
        }
    }
}

/// The `--films` value parser: a path whose extension names a format, so that another is a
/// usage error (exit 2).
pub fn parse_out(s: &str) -> Result<std::path::PathBuf, String> {
    let p = std::path::PathBuf::from(s);
    Format::from_extension(&p).map(|_| p)
}

/// The frame of a geometry file and its films.
pub fn read_films(path: &Path) -> Result<(GeometryFrame, Films)> {
    let (g, _, optional) = read_geometry_with_optional(path)?;
    let Some(lists) = optional.get_lists(NEIGHBOURS) else {
        bail!(
            "{}: no `{NEIGHBOURS}` column: the cell network is in foam.geometry/1.4 and newer \
             (this file is older); make the geometry again with this build's foam-geom",
            path.display()
        );
    };
    let rows: Vec<&[i64]> = (0..lists.len())
        .map(|i| &lists.values[lists.offsets[i] as usize..lists.offsets[i + 1] as usize])
        .collect();
    let cells = rebuild_cells(&g, &rows)
        .with_context(|| format!("{}: the cells of its `{NEIGHBOURS}`", path.display()))?;
    let films = films(&g, &cells);
    Ok((g, films))
}

/// A film's bubble id as `T`, or an error naming the format's limit.
fn id_as<T: TryFrom<u64>>(id: u64, limit: &str) -> Result<T> {
    T::try_from(id).map_err(|_| anyhow::anyhow!("bubble id {id} does not fit {limit}"))
}

/// The first header line's words: what the file holds and where it came from.
fn provenance(g: &GeometryFrame, source: &str) -> String {
    format!(
        "foam.geometry/1 frame {} time_s {} from {}",
        g.frame,
        g.time_s,
        source.replace(['\n', '\r'], " ")
    )
}

/// The films as binary little-endian PLY: `vertex` (x y z, double) and `face`
/// (vertex_indices, a list of uchar count and uint indices; bubble_a and bubble_b, uint).
pub fn ply(g: &GeometryFrame, f: &Films, source: &str) -> Result<Vec<u8>> {
    let mut out = format!(
        "ply\nformat binary_little_endian 1.0\ncomment {}\n\
         comment films: one face per pair of bubbles sharing a film, bubble_a < bubble_b; \
         counter-clockwise about the normal from bubble_a toward bubble_b; scene units\n\
         element vertex {}\nproperty double x\nproperty double y\nproperty double z\n\
         element face {}\nproperty list uchar uint vertex_indices\n\
         property uint bubble_a\nproperty uint bubble_b\nend_header\n",
        provenance(g, source),
        f.points.len(),
        f.len()
    )
    .into_bytes();
    for p in &f.points {
        for x in [p.x, p.y, p.z] {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
    for k in 0..f.len() {
        let (a, b) = (f.bubble_a[k], f.bubble_b[k]);
        let (start, end) = (f.start[k], f.start[k + 1]);
        let count = u8::try_from(end - start).map_err(|_| {
            anyhow::anyhow!(
                "the film of bubbles {a} and {b} has {} points, more than PLY's uchar count",
                end - start
            )
        })?;
        out.push(count);
        for v in start..end {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for id in [a, b] {
            out.extend_from_slice(&id_as::<u32>(id, "PLY's uint32")?.to_le_bytes());
        }
    }
    Ok(out)
}

/// `(x, y, z)` of a point as float32, each number in its shortest round-trip form.
fn push_f32x3(s: &mut String, p: &Vec3) {
    let _ = write!(s, "({}, {}, {})", p.x as f32, p.y as f32, p.z as f32);
}

/// `[a, b, ...]` of the items, each written by `item`.
fn push_array<T>(s: &mut String, items: &[T], mut item: impl FnMut(&mut String, &T)) {
    s.push('[');
    for (k, x) in items.iter().enumerate() {
        if k > 0 {
            s.push_str(", ");
        }
        item(s, x);
    }
    s.push(']');
}

/// A USD string literal.
fn usd_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => out.push_str("\\r"),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// `float3[] extent`: the box of `points` grown by `pad[k]` around point `k`.
fn push_extent(s: &mut String, points: &[Vec3], pad: impl Fn(usize) -> f64) {
    let (mut lo, mut hi) = (Vec3::repeat(f64::INFINITY), Vec3::repeat(f64::NEG_INFINITY));
    for (k, p) in points.iter().enumerate() {
        lo = lo.inf(&p.add_scalar(-pad(k)));
        hi = hi.sup(&p.add_scalar(pad(k)));
    }
    if points.is_empty() {
        (lo, hi) = (Vec3::zeros(), Vec3::zeros());
    }
    s.push_str("        float3[] extent = [");
    push_f32x3(s, &lo);
    s.push_str(", ");
    push_f32x3(s, &hi);
    s.push_str("]\n");
}

/// The films and bubbles as USD text: a `Mesh` `/foam/films` (points, faceVertexCounts,
/// faceVertexIndices, the uniform int primvars `bubble_a` and `bubble_b`) and a `Points`
/// `/foam/bubbles` (points the centres, widths the diameters, ids), metres and +y up.
pub fn usda(g: &GeometryFrame, f: &Films, source: &str) -> Result<Vec<u8>> {
    let int = "USD's int (32-bit)";
    let mut s = String::new();
    let _ = write!(
        s,
        "#usda 1.0\n(\n    defaultPrim = \"foam\"\n    doc = {}\n    metersPerUnit = 1\n    \
         upAxis = \"Y\"\n)\n\ndef Xform \"foam\"\n{{\n    def Mesh \"films\"\n    {{\n",
        usd_string(&format!(
            "foam-export: the films and bubbles of {}",
            provenance(g, source)
        ))
    );
    s.push_str("        uniform bool doubleSided = 1\n");
    push_extent(&mut s, &f.points, |_| 0.0);
    let counts: Vec<u32> = f.start.windows(2).map(|w| w[1] - w[0]).collect();
    s.push_str("        int[] faceVertexCounts = ");
    push_array(&mut s, &counts, |s, c| {
        let _ = write!(s, "{c}");
    });
    let indices: Vec<u32> = (0..f.points.len() as u32).collect();
    i32::try_from(f.points.len()).context("more film points than USD's int indexes")?;
    s.push_str("\n        int[] faceVertexIndices = ");
    push_array(&mut s, &indices, |s, i| {
        let _ = write!(s, "{i}");
    });
    s.push_str(
        "\n        uniform token orientation = \"rightHanded\"\n        point3f[] points = ",
    );
    push_array(&mut s, &f.points, push_f32x3);
    for (name, ids) in [("bubble_a", &f.bubble_a), ("bubble_b", &f.bubble_b)] {
        let ids: Vec<i32> = ids
            .iter()
            .map(|&id| id_as(id, int))
            .collect::<Result<_>>()?;
        let _ = write!(s, "\n        int[] primvars:{name} = ");
        push_array(&mut s, &ids, |s, i| {
            let _ = write!(s, "{i}");
        });
        s.push_str(" (\n            interpolation = \"uniform\"\n        )");
    }
    s.push_str("\n        uniform token subdivisionScheme = \"none\"\n    }\n\n");
    s.push_str("    def Points \"bubbles\"\n    {\n");
    push_extent(&mut s, &g.center, |k| g.radius[k]);
    s.push_str("        int64[] ids = ");
    push_array(&mut s, &g.id, |s, id| {
        let _ = write!(s, "{id}");
    });
    s.push_str("\n        point3f[] points = ");
    push_array(&mut s, &g.center, push_f32x3);
    s.push_str("\n        float[] widths = ");
    push_array(&mut s, &g.radius, |s, r| {
        let _ = write!(s, "{}", (2.0 * r) as f32);
    });
    s.push_str(" (\n            interpolation = \"vertex\"\n        )\n    }\n}\n");
    Ok(s.into_bytes())
}

/// Reads the geometry file, writes its films to `out` in the format of its extension.
pub fn run(geom: &Path, out: &Path) -> Result<()> {
    let format = Format::of(out)?;
    let (g, f) = read_films(geom)?;
    let source = geom.display().to_string();
    let bytes = match format {
        Format::Ply => ply(&g, &f, &source),
        Format::Usda => usda(&g, &f, &source),
    }
    .with_context(|| format!("the films of {}", geom.display()))?;
    let one = foam_cli::FrameSelection {
        first: g.frame,
        last: g.frame,
        folder: false,
    };
    one.create_output_folder(out)?;
    foam_formats::atomic::write_atomic(out, &bytes)?;
    eprintln!(
        "foam-export: {} films ({} degenerate left out), {} points, {} bubbles -> {}",
        f.len(),
        f.degenerate,
        f.points.len(),
        g.len(),
        out.display()
    );
    Ok(())
}
