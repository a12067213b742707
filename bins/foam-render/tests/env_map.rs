//! The environment map reader: EXR files written here with the exr crate, read back
//! through `foam_render::env_map`, and broken ones refused with their name.

use exr::prelude::*;
use foam_core::Vec3;
use foam_render::env_map::{load_environment, read_lat_long_map};
use foam_scene::View;
use foam_testkit::Workdir;
use std::path::Path;

/// A texel value that says where it is and differs per channel.
fn texel(x: usize, y: usize) -> (f32, f32, f32) {
    (x as f32 + 0.25, 10.0 * y as f32 + 0.5, (x * y) as f32)
}

fn write_rgb_f32(
    path: &Path,
    w: usize,
    h: usize,
    f: impl Fn(usize, usize) -> (f32, f32, f32) + Sync,
) {
    let channels = SpecificChannels::rgb(|p: Vec2<usize>| f(p.x(), p.y()));
    Image::from_channels((w, h), channels)
        .write()
        .to_file(path)
        .unwrap();
}

fn message(e: anyhow::Error) -> String {
    format!("{e:#}")
}

#[test]
fn an_rgb_exr_reads_back_texel_for_texel_top_row_first() {
    let dir = Workdir::new();
    let path = dir.join("sky.exr");
    write_rgb_f32(&path, 6, 3, texel);
    let map = read_lat_long_map(&path).unwrap();
    assert_eq!((map.width(), map.height()), (6, 3));
    for y in 0..3 {
        for x in 0..6 {
            let (r, g, b) = texel(x, y);
            assert_eq!(map.texels()[y * 6 + x], [r, g, b], "texel {x}, {y}");
        }
    }
}

#[test]
fn half_floats_and_alpha_read_as_linear_rgb() {
    let dir = Workdir::new();
    let path = dir.join("half.exr");
    // Values a half float holds exactly; alpha is not part of the map.
    let channels = SpecificChannels::rgba(|p: Vec2<usize>| {
        let (r, g, b) = texel(p.x(), p.y());
        (
            f16::from_f32(r),
            f16::from_f32(g),
            f16::from_f32(b),
            f16::from_f32(0.0),
        )
    });
    Image::from_channels((4, 2), channels)
        .write()
        .to_file(&path)
        .unwrap();
    let map = read_lat_long_map(&path).unwrap();
    let (r, g, b) = texel(3, 1);
    assert_eq!(map.texels()[4 + 3], [r, g, b]);
}

#[test]
fn the_view_names_the_map_from_its_own_folder_and_lights_with_it() {
    let dir = Workdir::new();
    std::fs::create_dir(dir.join("hdri")).unwrap();
    // Top row 1, bottom row 3: straight up is 1, straight down 3, times the intensity.
    write_rgb_f32(&dir.join("hdri/sky.exr"), 8, 2, |_, y| {
        let v = 1.0 + 2.0 * y as f32;
        (v, v, v)
    });
    let view = dir.write(
        "view.toml",
        "format = \"foam.view/1\"\n[camera]\nposition = [0, 0, 1]\nlook_at = [0, 0, 0]\n\
         [environment]\nmap = \"hdri/sky.exr\"\nintensity = 2\n",
    );
    let view = View::from_file(&view).unwrap();
    let (env, hash) = load_environment(&view).unwrap();
    // The provenance's hash is the file's.
    let bytes = std::fs::read(dir.join("hdri/sky.exr")).unwrap();
    assert_eq!(hash, Some(foam_formats::meta::content_hash(&bytes)));
    assert!(!env.is_uniform());
    let close = |a: [f64; 3], v: f64| a.iter().all(|c| (c - v).abs() < 1e-12);
    assert!(
        close(env.radiance(&Vec3::y()), 2.0),
        "{:?}",
        env.radiance(&Vec3::y())
    );
    assert!(close(env.radiance(&-Vec3::y()), 6.0));
    assert!(close(env.radiance(&Vec3::x()), 4.0));
    // Without a map: the constant colour, and no file is looked for.
    let plain = View::parse(
        "format = \"foam.view/1\"\n[camera]\nposition = [0, 0, 1]\nlook_at = [0, 0, 0]\n\
         [environment]\ncolor = [0.1, 0.2, 0.3]\n",
        "view.toml",
    )
    .unwrap();
    let (env, hash) = load_environment(&plain).unwrap();
    assert_eq!(hash, None);
    assert!(env.is_uniform());
    assert_eq!(env.radiance(&Vec3::x()), [0.1, 0.2, 0.3]);
}

#[test]
fn a_missing_map_is_named_with_its_key() {
    let dir = Workdir::new();
    let view = dir.write(
        "view.toml",
        "format = \"foam.view/1\"\n[camera]\nposition = [0, 0, 1]\nlook_at = [0, 0, 0]\n\
         [environment]\nmap = \"nowhere.exr\"\n",
    );
    let e = message(load_environment(&View::from_file(&view).unwrap()).unwrap_err());
    let missing = dir.join("nowhere.exr").display().to_string();
    assert!(e.contains(&missing), "{e}");
    assert!(
        e.contains("environment.map") && e.contains("cannot read"),
        "{e}"
    );
    let e = message(read_lat_long_map(dir.path()).unwrap_err());
    assert!(e.contains("is a directory"), "{e}");
}

#[test]
fn broken_files_are_refused_with_their_name_and_what_is_wrong() {
    let dir = Workdir::new();
    let named = |file: &str, needle: &str| {
        let path = dir.join(file);
        let e = message(read_lat_long_map(&path).unwrap_err());
        assert!(e.contains(&path.display().to_string()), "{e}");
        assert!(e.contains(needle), "{file}: {e}");
    };
    dir.write("text.exr", "format = \"not an image\"\n");
    named("text.exr", "not an OpenEXR file");
    dir.write("empty.exr", "");
    named("empty.exr", "not an OpenEXR file");
    // A real EXR cut short: the header reads, the texels do not.
    write_rgb_f32(&dir.join("whole.exr"), 64, 32, texel);
    let bytes = std::fs::read(dir.join("whole.exr")).unwrap();
    dir.write("cut.exr", &bytes[..bytes.len() / 2]);
    named("cut.exr", "cannot read the RGB texels");
    dir.write("magic_only.exr", &bytes[..8]);
    named("magic_only.exr", "not a readable OpenEXR file");
    // A luminance-only image has no RGB.
    let y = AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
        "Y",
        FlatSamples::F32(vec![1.0; 8]),
    )]));
    Image::from_layer(Layer::new(
        (4, 2),
        LayerAttributes::default(),
        Encoding::UNCOMPRESSED,
        y,
    ))
    .write()
    .to_file(dir.join("grey.exr"))
    .unwrap();
    named("grey.exr", "no layer has R, G and B channels");
    named("grey.exr", "channels found: Y");
    // Texels that are no radiance.
    write_rgb_f32(&dir.join("negative.exr"), 4, 2, |x, y| {
        if (x, y) == (3, 1) {
            (0.0, -1.0, 0.0)
        } else {
            (1.0, 1.0, 1.0)
        }
    });
    named("negative.exr", "column 3, row 1 (from the top) is negative");
    write_rgb_f32(&dir.join("nan.exr"), 4, 2, |x, _| {
        if x == 2 {
            (f32::NAN, 0.0, 0.0)
        } else {
            (1.0, 1.0, 1.0)
        }
    });
    named("nan.exr", "is not finite");
    // A single row has no top and bottom.
    write_rgb_f32(&dir.join("row.exr"), 4, 1, texel);
    named("row.exr", "at least 1 × 2 texels");
}
