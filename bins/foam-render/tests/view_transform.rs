//! foam-render's view transform and environment-map provenance as a user meets them: the
//! real binary on the 40-bubble heap, its PNG and EXR read back with the `png` and `exr`
//! crates. (The transform's values are held to an independent reference by
//! `tests/python/check_view.py`.)

mod outputs;
use foam_formats::meta::content_hash;
use foam_testkit::fixture::{heap, RenderInputs};
use foam_testkit::{Bin, Run};

fn foam_render() -> Bin {
    Bin::new(env!("CARGO_BIN_EXE_foam-render"))
}

/// A view of the heap from the side; `image` and `environment` are the tables' keys.
fn view(image: &str, environment: &str) -> String {
    format!(
        "format = \"foam.view/1\"\n[camera]\nposition = [0.0, 0.35, 1.0]\n\
         look_at = [0.0, 0.15, 0.0]\nfov_y_deg = 40.0\n[image]\nwidth = 40\nheight = 30\n\
         {image}\n[[light]]\nkind = \"point\"\nposition = [1.0, 2.0, 1.5]\n\
         intensity = [3.0, 3.0, 3.0]\n[environment]\n{environment}\n"
    )
}

const SHADER: &str = "format = \"foam.shader/1\"\n[material.floor]\ncolor = [0.55, 0.5, 0.45]\n";
const SKY: &str = "color = [0.4, 0.5, 0.9]";

fn render(inp: &RenderInputs, name: &str, extra: &[&str]) -> Run {
    let mut args = RenderInputs::args(&inp.geom(), &inp.view(), &inp.shader(), &inp.dir.join(name));
    args.extend(extra.iter().map(|e| e.to_string()));
    foam_render().run(args)
}

/// A PNG's 8-bit samples and its text chunks.
fn read_png(path: &std::path::Path) -> (Vec<u8>, Vec<(String, String)>) {
    let p = outputs::read_png(path);
    (p.data, p.text)
}

fn text<'a>(t: &'a [(String, String)], key: &str) -> Option<&'a str> {
    t.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
}

/// The EXR's attributes as `(name, text)`.
fn exr_text(path: &std::path::Path) -> Vec<(String, String)> {
    outputs::read_exr(path).text
}

#[test]
fn agx_from_the_keys_or_the_flags_changes_the_png_only_and_names_itself() {
    let standard = RenderInputs::new(&heap(40), &view("", SKY), SHADER);
    let std_run = render(
        &standard,
        "std.png",
        &["--exr", &standard.dir.arg("std.exr")],
    );
    std_run.assert_ok();
    let (std_px, std_text) = read_png(&standard.dir.join("std.png"));
    // The default view names neither key: a standard image's bytes are as before.
    assert_eq!(text(&std_text, "foam:view"), None);
    assert_eq!(text(&std_text, "foam:exposure"), None);

    let keys = RenderInputs::new(
        &heap(40),
        &view("view = \"agx\"\nexposure = 1.5", SKY),
        SHADER,
    );
    render(&keys, "agx.png", &[]).assert_ok();
    let (agx_px, agx_text) = read_png(&keys.dir.join("agx.png"));
    assert_eq!(text(&agx_text, "foam:view"), Some("agx"));
    assert_eq!(text(&agx_text, "foam:exposure"), Some("1.5"));
    assert_ne!(agx_px, std_px);

    // The flags on the standard view.toml: the same pixels as the keys.
    let flags = ["--view-transform", "agx", "--exposure", "1.5"];
    let mut with_exr = flags.to_vec();
    let exr = standard.dir.arg("flags.exr");
    with_exr.extend(["--exr", &exr]);
    render(&standard, "flags.png", &with_exr).assert_ok();
    let (flag_px, flag_text) = read_png(&standard.dir.join("flags.png"));
    assert_eq!(flag_px, agx_px);
    assert_eq!(text(&flag_text, "foam:view"), Some("agx"));
    // The EXR stays scene-linear: the same bytes with any view and exposure.
    assert_eq!(
        std::fs::read(standard.dir.join("std.exr")).unwrap(),
        std::fs::read(standard.dir.join("flags.exr")).unwrap()
    );
    // The standard view through the flag at exposure 0 is the default image, byte for byte.
    render(
        &standard,
        "std-flag.png",
        &["--view-transform", "standard", "--exposure", "0"],
    )
    .assert_ok();
    assert_eq!(
        std::fs::read(standard.dir.join("std.png")).unwrap(),
        std::fs::read(standard.dir.join("std-flag.png")).unwrap()
    );
    // And the same bytes for any thread count.
    for threads in ["1", "3"] {
        let name = format!("t{threads}.png");
        render(&keys, &name, &["--threads", threads]).assert_ok();
        assert_eq!(
            std::fs::read(keys.dir.join(&name)).unwrap(),
            std::fs::read(keys.dir.join("agx.png")).unwrap()
        );
    }
}

#[test]
fn bad_view_flags_are_usage_errors() {
    let inp = RenderInputs::new(&heap(4), &view("", SKY), SHADER);
    for (flags, says) in [
        (["--view-transform", "filmic"], "\"standard\" or \"agx\""),
        (["--exposure", "65"], "[-64, 64] stops"),
        (["--exposure", "nan"], "[-64, 64] stops"),
    ] {
        let o = render(&inp, "x.png", &flags);
        assert_eq!(o.code(), Some(2), "{flags:?}: {}", o.stderr);
        assert!(o.stderr.contains(says), "{flags:?}: {}", o.stderr);
    }
    // A negative exposure is a value, not a flag.
    render(&inp, "x.png", &["--exposure", "-2"]).assert_ok();
}

/// A latitude-longitude map of `w × h` texels of one colour.
fn write_map(path: &std::path::Path, w: usize, h: usize, rgb: (f32, f32, f32)) {
    use exr::prelude::{Image, SpecificChannels, Vec2, WritableImage};
    let channels = SpecificChannels::rgb(|_: Vec2<usize>| rgb);
    Image::from_channels((w, h), channels)
        .write()
        .to_file(path)
        .unwrap();
}

#[test]
fn the_environment_maps_hash_is_in_the_png_and_exr() {
    let plain = RenderInputs::new(&heap(4), &view("", SKY), SHADER);
    render(&plain, "plain.png", &[]).assert_ok();
    let (_, plain_text) = read_png(&plain.dir.join("plain.png"));
    assert_eq!(text(&plain_text, "foam:environment_map_hash"), None);

    let inp = RenderInputs::new(&heap(4), &view("", "map = \"sky.exr\""), SHADER);
    let sky = inp.dir.join("sky.exr");
    let mut hashes = vec![];
    for (k, colour) in [(0.2, 0.3, 0.5), (0.2, 0.3, 0.6)].into_iter().enumerate() {
        write_map(&sky, 8, 4, colour);
        let want = content_hash(&std::fs::read(&sky).unwrap());
        let (png, exr) = (format!("out{k}.png"), inp.dir.arg(&format!("out{k}.exr")));
        render(&inp, &png, &["--exr", &exr]).assert_ok();
        let (_, png_text) = read_png(&inp.dir.join(&png));
        assert_eq!(
            text(&png_text, "foam:environment_map_hash"),
            Some(want.as_str())
        );
        let exr_attrs = exr_text(std::path::Path::new(&exr));
        assert_eq!(
            text(&exr_attrs, "foam:environment_map_hash"),
            Some(want.as_str())
        );
        // After the view's and shader's hashes, before the frame.
        let keys: Vec<&str> = png_text.iter().map(|(k, _)| k.as_str()).collect();
        let at = |k: &str| keys.iter().position(|x| *x == k).unwrap();
        assert!(at("foam:shader_hash") < at("foam:environment_map_hash"));
        assert!(at("foam:environment_map_hash") < at("foam:frame"));
        hashes.push(want);
    }
    // Another map, the same view.toml: another hash.
    assert_ne!(hashes[0], hashes[1]);
}
