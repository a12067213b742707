//! The linear image with its AOVs as OpenEXR: one scanline part, ZIP (16 lines) compression,
//! increasing line order. Channels (stored in EXR's sorted order):
//!
//! | channel | type | what |
//! |---|---|---|
//! | `R`, `G`, `B` | half | linear RGB, the box-filtered mean of the samples (not clamped) |
//! | `A` | half | coverage: the share of the pixel's samples that met a sphere or an object |
//! | `Z` | float | distance from the camera to the first surface, scene units; **+inf** where no sample met anything |
//! | `N.X`, `N.Y`, `N.Z` | half | the world-space normal of the sample that gave `Z`; 0 where nothing was met |
//! | `events` | half | mean count of shaded events (films, separating films, borders) per sample |
//!
//! The physical model's frames add the sampling's count and variance, what a denoiser
//! reads and, when one ran, its result ([`DenoisePasses`]; `R`, `G`, `B` stay the raw
//! mean):
//!
//! | channel | type | what |
//! |---|---|---|
//! | `samples` | uint | the samples the pixel took (fewer where adaptive sampling stopped it early) |
//! | `variance.R`, `variance.G`, `variance.B` | float | the estimated variance of the pixel's `R`, `G`, `B` (sample variance over sample count; 0 for one sample) |
//! | `albedo.R`, `albedo.G`, `albedo.B` | half | the mean albedo of the paths' first scattering vertex (Plateau border, object, far field) past the films, in [0, 1] (see `SampleResult::albedo`) |
//! | `normal.X`, `normal.Y`, `normal.Z` | half | the mean normal at that vertex, facing the ray (unlike `N`, which is the first film's) |
//! | `denoised.R`, `denoised.G`, `denoised.B` | half | the denoised linear RGB, what the PNG shows |
//!
//! `Z` is 32-bit: half floats step by about 0.002 at a depth of 2.5, the width of a
//! Plateau border; `variance` is 32-bit as it is often below half's normal range. Provenance is written as `string` header attributes (see
//! [`insert_text_attributes`] for why they are added after encoding).

use exr::prelude::*;
use foam_optics::RenderOutput;

/// What a channel list of [`encode_exr`] holds, in file order.
pub const CHANNELS: [&str; 9] = ["A", "B", "G", "N.X", "N.Y", "N.Z", "R", "Z", "events"];

/// The physical model's passes, added with [`DenoisePasses::aux`]: the denoiser's inputs
/// and the sampling's count and variance (the paper's model's files keep their channels).
pub const AUX_CHANNELS: [&str; 10] = [
    "albedo.B",
    "albedo.G",
    "albedo.R",
    "normal.X",
    "normal.Y",
    "normal.Z",
    "samples",
    "variance.B",
    "variance.G",
    "variance.R",
];

/// The denoised beauty, added with [`DenoisePasses::denoised`].
pub const DENOISED_CHANNELS: [&str; 3] = ["denoised.B", "denoised.G", "denoised.R"];

/// The channels a denoised (or denoisable) frame adds to [`CHANNELS`].
#[derive(Clone, Copy, Debug, Default)]
pub struct DenoisePasses<'a> {
    /// The image's albedo, normal, sample count and variance passes ([`AUX_CHANNELS`]):
    /// the physical model's.
    pub aux: bool,
    /// The denoised linear RGB, in the image's layout ([`DENOISED_CHANNELS`]).
    pub denoised: Option<&'a [[f32; 3]]>,
}

/// The longest attribute name an EXR file without the long-names flag may hold.
const MAX_NAME: usize = 31;

/// The image and its AOVs (and `passes`) as EXR bytes, with `software` as the standard
/// `software` attribute and each `(name, value)` as a `string` attribute.
pub fn encode_exr(
    img: &RenderOutput,
    passes: DenoisePasses,
    software: &str,
    attributes: &[(String, String)],
) -> std::result::Result<Vec<u8>, String> {
    let size = (img.width as usize, img.height as usize);
    let half =
        |it: &mut dyn Iterator<Item = f32>| FlatSamples::F16(it.map(f16::from_f32).collect());
    let rgb = |k: usize| half(&mut img.rgb.iter().map(move |p| p[k]));
    let normal = |k: usize| half(&mut img.normal.iter().map(move |n| n[k]));
    let variance = |k: usize| FlatSamples::F32(img.variance.iter().map(|v| v[k]).collect());
    let mut list = vec![
        AnyChannel::new("R", rgb(0)),
        AnyChannel::new("G", rgb(1)),
        AnyChannel::new("B", rgb(2)),
        AnyChannel::new("A", half(&mut img.alpha.iter().copied())),
        AnyChannel::new("Z", FlatSamples::F32(img.depth.clone())),
        AnyChannel::new("N.X", normal(0)),
        AnyChannel::new("N.Y", normal(1)),
        AnyChannel::new("N.Z", normal(2)),
        AnyChannel::new("events", half(&mut img.events.iter().copied())),
    ];
    let xyz = ["X", "Y", "Z"];
    if passes.aux {
        list.push(AnyChannel::new(
            "samples",
            FlatSamples::U32(img.samples.clone()),
        ));
        for (k, c) in ["R", "G", "B"].into_iter().enumerate() {
            list.push(AnyChannel::new(
                format!("variance.{c}").as_str(),
                variance(k),
            ));
            let albedo = half(&mut img.albedo.iter().map(move |p| p[k]));
            list.push(AnyChannel::new(format!("albedo.{c}").as_str(), albedo));
            let n = half(&mut img.albedo_normal.iter().map(move |p| p[k]));
            list.push(AnyChannel::new(format!("normal.{}", xyz[k]).as_str(), n));
        }
    }
    if let Some(d) = passes.denoised {
        for (k, c) in ["R", "G", "B"].into_iter().enumerate() {
            let v = half(&mut d.iter().map(move |p| p[k]));
            list.push(AnyChannel::new(format!("denoised.{c}").as_str(), v));
        }
    }
    let channels = AnyChannels::sort(SmallVec::from_vec(list));
    let software =
        Text::new_or_none(software).ok_or_else(|| format!("not Latin-1: {software:?}"))?;
    let attrs = LayerAttributes {
        software_name: Some(software),
        ..Default::default()
    };
    let layer = Layer::new(size, attrs, Encoding::SMALL_LOSSLESS, channels);
    let image = Image::from_layer(layer);
    let mut out = std::io::Cursor::new(Vec::new());
    image
        .write()
        .to_buffered(&mut out)
        .map_err(|e| format!("EXR encoding failed ({e})"))?;
    insert_text_attributes(&out.into_inner(), attributes)
}

/// Adds `string` attributes to the header of a single-part scanline EXR and moves the
/// chunk offset table accordingly.
///
/// Why not through the `exr` crate: it keeps custom attributes in a `HashMap` with a
/// random hasher and writes them in its iteration order, so two runs would give different
/// bytes. Here they go, in the given order, just before the header's terminating null
/// byte; every chunk offset grows by the bytes inserted (scanline chunks hold no other
/// absolute offsets).
pub fn insert_text_attributes(
    exr: &[u8],
    attributes: &[(String, String)],
) -> std::result::Result<Vec<u8>, String> {
    const MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];
    const TILED: u8 = 0x02; // version bits 9..12, in the second version byte
    const DEEP: u8 = 0x08;
    const MULTIPART: u8 = 0x10;
    let bad = |what: &str| format!("unexpected EXR layout from the encoder: {what}");
    if exr.len() < 8 || exr[..4] != MAGIC {
        return Err(bad("no magic number"));
    }
    if exr[5] & (TILED | DEEP | MULTIPART) != 0 {
        return Err(bad("not a single-part scanline file"));
    }
    let cstr_end = |at: usize| {
        exr.get(at..)
            .and_then(|s| s.iter().position(|&b| b == 0))
            .map(|k| at + k)
    };
    let mut at = 8;
    let header_end = loop {
        let name_end = cstr_end(at).ok_or_else(|| bad("header without an end"))?;
        if name_end == at {
            break at;
        }
        let type_end = cstr_end(name_end + 1).ok_or_else(|| bad("attribute without a type"))?;
        let size = exr
            .get(type_end + 1..type_end + 5)
            .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .filter(|&s| s >= 0)
            .ok_or_else(|| bad("attribute without a size"))?;
        at = type_end + 5 + size as usize;
    };
    let table = header_end + 1;
    let first = exr
        .get(table..table + 8)
        .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
        .ok_or_else(|| bad("no offset table"))?;
    let table_bytes = usize::try_from(first)
        .ok()
        .and_then(|f| f.checked_sub(table))
        .filter(|n| n % 8 == 0 && table + n <= exr.len())
        .ok_or_else(|| bad("offset table out of place"))?;

    let mut added = Vec::new();
    for (name, value) in attributes {
        if name.is_empty() || name.len() > MAX_NAME || !name.is_ascii() || name.contains('\0') {
            return Err(format!(
                "EXR attribute name {name:?} must be 1 to {MAX_NAME} ASCII characters"
            ));
        }
        let value = Text::new_or_none(value)
            .ok_or_else(|| format!("EXR attribute {name}: the value is not Latin-1"))?;
        added.extend_from_slice(name.as_bytes());
        added.push(0);
        added.extend_from_slice(b"string\0");
        added.extend_from_slice(&(value.bytes().len() as i32).to_le_bytes());
        added.extend_from_slice(value.bytes());
    }
    let delta = added.len() as u64;
    let mut out = Vec::with_capacity(exr.len() + added.len());
    out.extend_from_slice(&exr[..header_end]);
    out.extend_from_slice(&added);
    out.push(0);
    for off in exr[table..table + table_bytes].chunks_exact(8) {
        let o = u64::from_le_bytes(off.try_into().expect("8 bytes"));
        out.extend_from_slice(&(o + delta).to_le_bytes());
    }
    out.extend_from_slice(&exr[table + table_bytes..]);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32) -> RenderOutput {
        let n = (w * h) as usize;
        RenderOutput {
            width: w,
            height: h,
            rgb: (0..n).map(|i| [i as f32 * 0.01, 0.5, 2.0]).collect(),
            alpha: (0..n).map(|i| (i % 2) as f32).collect(),
            depth: (0..n)
                .map(|i| {
                    if i % 2 == 1 {
                        1.25 + i as f32
                    } else {
                        f32::INFINITY
                    }
                })
                .collect(),
            normal: vec![[0.0, 0.6, 0.8]; n],
            events: vec![3.0; n],
            samples: (0..n as u32).map(|i| 16 + i).collect(),
            variance: vec![[1e-6, 0.0, 0.25]; n],
            albedo: vec![[0.0; 3]; n],
            albedo_normal: vec![[0.0; 3]; n],
            stats: Default::default(),
        }
    }

    #[test]
    fn channels_and_attributes_read_back_and_bytes_repeat() {
        // 40 lines: three ZIP chunks, so the offset table has more than one entry.
        let img = image(7, 40);
        let attrs = vec![
            ("foam:frame".to_string(), "12".to_string()),
            ("foam:view_hash".to_string(), "sha256:abc".to_string()),
            ("foam:time_s".to_string(), "0.5".to_string()),
        ];
        // The paper model's channels alone.
        let plain = encode_exr(&img, DenoisePasses::default(), "foam-render test", &attrs).unwrap();
        let plain = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(std::io::Cursor::new(&plain))
            .unwrap();
        let names: Vec<String> = plain
            .layer_data
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        assert_eq!(names, CHANNELS);
        // The physical model's, with its passes.
        let passes = DenoisePasses {
            aux: true,
            denoised: None,
        };
        let bytes = encode_exr(&img, passes, "foam-render test", &attrs).unwrap();
        assert_eq!(
            bytes,
            encode_exr(&img, passes, "foam-render test", &attrs).unwrap()
        );
        let read = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .first_valid_layer()
            .all_attributes()
            .from_buffered(std::io::Cursor::new(&bytes))
            .unwrap();
        let layer = &read.layer_data;
        assert_eq!(layer.size, Vec2(7, 40));
        let names: Vec<String> = layer
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        let mut want: Vec<&str> = CHANNELS.iter().chain(&AUX_CHANNELS).copied().collect();
        want.sort_unstable();
        assert_eq!(names, want);
        let ch = |n: &str| {
            let c = layer
                .channel_data
                .list
                .iter()
                .find(|c| c.name.to_string() == n)
                .unwrap();
            c.sample_data.values_as_f32().collect::<Vec<f32>>()
        };
        assert_eq!(ch("R")[100], f16::from_f32(1.0).to_f32());
        assert_eq!(ch("B")[5], 2.0, "linear, not clamped");
        assert_eq!(ch("Z")[0], f32::INFINITY);
        assert_eq!(ch("Z")[3], 4.25);
        assert_eq!(ch("A")[3], 1.0);
        assert_eq!(ch("N.Y")[9], f16::from_f32(0.6).to_f32());
        assert_eq!(ch("events")[279], 3.0);
        assert_eq!(ch("samples")[279], 295.0);
        assert_eq!(ch("variance.R")[4], 1e-6, "32-bit");
        assert_eq!(ch("variance.B")[4], 0.25);
        let all = layer
            .attributes
            .other
            .iter()
            .chain(read.attributes.other.iter());
        let found: Vec<(String, String)> = all
            .filter_map(|(k, v)| match v {
                exr::meta::attribute::AttributeValue::Text(t) => {
                    Some((k.to_string(), t.to_string()))
                }
                _ => None,
            })
            .collect();
        for a in &attrs {
            assert!(found.contains(a), "{a:?} in {found:?}");
        }
        assert_eq!(
            layer.attributes.software_name.as_ref().unwrap().to_string(),
            "foam-render test"
        );
    }

    #[test]
    fn names_that_do_not_fit_are_refused() {
        let img = image(2, 2);
        let long = vec![("x".repeat(32), "v".to_string())];
        assert!(encode_exr(&img, DenoisePasses::default(), "t", &long).is_err());
    }
}
