//! The environment map of `view.toml` (`environment.map`): an OpenEXR latitude-longitude
//! image read into a [`LatLongMap`] (its convention: `foam_optics::environment`).
//!
//! What is read: the first layer (part) with `R`, `G` and `B` channels, at its largest
//! resolution level, as linear RGB (EXR stores linear values; half, float and uint samples
//! are all converted to `f32`); other channels, alpha included, are ignored. Its data
//! window is the map, top row first.

use anyhow::{anyhow, bail, Context, Result};
use exr::prelude::*;
use foam_formats::meta::content_hash;
use foam_optics::environment::{Environment, LatLongMap};
use foam_scene::View;
use std::path::Path;

/// The most texels a map may have (16384 × 8192, 1.5 GiB as `f32` RGB): the size is read
/// from the header and checked before anything is allocated for it.
pub const MAX_TEXELS: usize = 16384 * 8192;

/// The four bytes every OpenEXR file starts with.
const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// The environment `view` asks for: its constant colour, or its map read from disk with
/// the view's intensity and rotation; with the map, the content hash of its file (the
/// provenance's `foam:environment_map_hash`), from the bytes that were read.
pub fn load_environment(view: &View) -> Result<(Environment, Option<String>)> {
    let (map, hash) = match &view.environment_map {
        None => (None, None),
        Some(m) => {
            // The file's own errors name it; this says where it was asked for.
            let context = "environment.map of the view";
            let bytes = read_map_file(&m.path).context(context)?;
            let map = decode_lat_long_map(&m.path, &bytes).context(context)?;
            (Some(map), Some(content_hash(&bytes)))
        }
    };
    Ok((Environment::from_view(view, map), hash))
}

/// Reads a latitude-longitude map from the EXR file at `path`; every error names the file.
pub fn read_lat_long_map(path: &Path) -> Result<LatLongMap> {
    decode_lat_long_map(path, &read_map_file(path)?)
}

/// The bytes of the map file at `path`.
fn read_map_file(path: &Path) -> Result<Vec<u8>> {
    let name = path.display();
    if path.is_dir() {
        bail!("{name}: is a directory, expected an OpenEXR file");
    }
    std::fs::read(path).with_context(|| format!("{name}: cannot read"))
}

/// The map in `bytes`, the contents of the EXR file at `path` (which errors name).
fn decode_lat_long_map(path: &Path, bytes: &[u8]) -> Result<LatLongMap> {
    let name = path.display();
    if bytes.len() < EXR_MAGIC.len() || bytes[..4] != EXR_MAGIC {
        bail!("{name}: not an OpenEXR file (it does not start with the EXR magic number)");
    }
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false)
        .map_err(|e| anyhow!("{name}: not a readable OpenEXR file: {e}"))?;
    let has = |h: &exr::meta::header::Header, c: &str| {
        h.channels.list.iter().any(|d| d.name.to_string() == c)
    };
    let Some(header) = meta
        .headers
        .iter()
        .find(|h| !h.deep && ["R", "G", "B"].iter().all(|c| has(h, c)))
    else {
        let found: Vec<String> = meta
            .headers
            .iter()
            .flat_map(|h| h.channels.list.iter().map(|d| d.name.to_string()))
            .collect();
        bail!(
            "{name}: no layer has R, G and B channels (an environment map is an RGB image); \
             channels found: {}",
            if found.is_empty() {
                "none".to_string()
            } else {
                found.join(", ")
            }
        );
    };
    let (w, h) = (header.layer_size.width(), header.layer_size.height());
    if w == 0 || h == 0 {
        bail!("{name}: the image has zero size ({w} × {h} texels)");
    }
    if w.checked_mul(h).is_none_or(|n| n > MAX_TEXELS) {
        bail!("{name}: {w} × {h} texels is more than an environment map may have ({MAX_TEXELS})");
    }
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .rgb_channels(
            |size: Vec2<usize>, _: &RgbChannels| (size.width(), vec![[0.0f32; 3]; size.area()]),
            |(width, texels): &mut (usize, Vec<[f32; 3]>),
             at: Vec2<usize>,
             (r, g, b): (f32, f32, f32)| {
                texels[at.y() * *width + at.x()] = [r, g, b];
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| anyhow!("{name}: cannot read the RGB texels: {e}"))?;
    let layer = image.layer_data;
    let size = layer.size;
    let (_, texels) = layer.channel_data.pixels;
    LatLongMap::new(size.width(), size.height(), texels).map_err(|e| anyhow!("{name}: {e}"))
}
