//! `foam-render`: reads one `foam.geometry/1` frame, `view.toml` and `shader.toml`, renders
//! with [`foam_optics::render`] and writes an sRGB PNG and, optionally, a linear EXR with
//! AOVs. The encoders are [`png_out`] (through the view transform, [`view_transform`]) and
//! [`exr_out`]; [`run`] is read → render → denoise ([`denoise`], the physical model's
//! frames) → write.

pub mod denoise;
pub mod env_map;
pub mod exr_out;
pub mod png_out;
pub mod view_transform;

use anyhow::{bail, Context, Result};
use clap::Parser;
use foam_formats::geometry::{read_geometry, GeometryMeta, SCHEMA as GEOMETRY_SCHEMA};
use foam_formats::meta::{content_hash, producer};
use foam_optics::{RenderOutput, TILE};
use foam_scene::{Display, Shader, ShaderModel, View, ViewTransform};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub use png_out::PngDepth;

const TOOL: &str = "foam-render";

/// Render one foam frame (Kück et al. 2002, §5) to an sRGB PNG, and optionally a linear
/// EXR with AOVs.
///
/// Reads GEOM, a foam.geometry/1 file from foam-geom (the bubbles as clipped spheres and
/// the frame's objects), VIEW (view.toml: camera, image size, samples per pixel, lights,
/// environment, optionally a latitude-longitude HDR map in EXR) and SHADER (shader.toml:
/// the shading model, its parameters, and a material per object; every material must
/// name an object of the geometry file). See docs/inputs.md for every key.
///
/// Models: "kueck2002" (the paper's local shader, default), "physical" (a Monte Carlo
/// path tracer: films reflect or transmit by their reflectance, Plateau borders scatter
/// light like a liquid prism, objects are diffuse; dense foam turns white, films with
/// `interference = true` show soap-film colours; noise falls with image.samples), and
/// the debug views "classify" and "normals".
///
/// Denoising: the physical model's frames are denoised by Intel Open Image Denoise 2.x
/// (its RT filter, HDR, fed by the paths' first-hit albedo and normal), unless view.toml
/// says `[image] denoise = false` or --no-denoise is given. The library is loaded at run
/// time, found through FOAM_OIDN_LIB (the library file, its folder, or a Python
/// environment with the pyoidn package), else the nearest .venv in a folder above this
/// executable (`make oidn` installs pyoidn there), else the system's loader. Asked for
/// (--denoise, or denoise = true) and not found, it is an error; by default, a one-line
/// warning and the raw frame. The paper's model and the debug views are never denoised:
/// they ignore the view's key, and refuse --denoise.
///
/// Level of detail: a geometry file with a far field (foam-geom's cells of bubbles too
/// small on screen, view.toml `[lod]`) needs the physical model, which draws the far field
/// as a scattering medium (docs/model.md §12); the other models refuse such a file,
/// saying so.
///
/// The shader is applied only here: to try another shader.toml, or other lights, run
/// foam-render again on the same geometry file; nothing is re-simulated. (The geometry is
/// culled for the camera of the view.toml foam-geom was given: a new camera position
/// needs foam-geom again, not foam-sim.)
///
/// Outputs:
///   IMG.png  RGB, 8 bits (or 16 with --png-depth 16), through the view transform
///            (view.toml image.view: "standard", the sRGB transfer function of the
///            clamped values, or "agx", Blender's filmic AgX base; after image.exposure);
///            pixels that meet nothing show the environment colour. Provenance in tEXt
///            chunks: foam:producer, foam:geometry_hash, foam:view_hash,
///            foam:shader_hash, foam:environment_map_hash (with a map), foam:sim_hash,
///            foam:frame, foam:time_s, foam:model, foam:samples, ..., for the physical
///            model foam:denoiser (e.g. "OIDN 2.5.1 RT hdr", or "none"), and foam:view
///            and foam:exposure unless they are "standard" and 0. A denoised frame's PNG
///            shows the denoised image.
///   IMG.exr  (--exr) scene-linear half floats (no view transform, no exposure) R, G, B
///            (the raw mean, never denoised), A (coverage), N.X, N.Y, N.Z (normal),
///            events (shaded events per sample; for "physical", along the whole path),
///            and Z (32-bit float distance from the camera; +inf where nothing was met);
///            for "physical" also samples (uint: the pixel's samples), variance.R/G/B
///            (32-bit: the estimated variance of R, G, B), albedo.R/G/B and normal.X/Y/Z
///            (the denoiser's inputs) and, denoised, denoised.R/G/B; the same provenance
///            as string attributes (with foam:noise_threshold and foam:min_samples when
///            sampled adaptively).
/// Files appear under their final names only when complete (temporary file, then
/// rename). The same inputs give the same bytes for any --threads. No timestamps.
///
/// Exit codes: 0 ok; 1 failure (an input that cannot be read or is invalid, named as
/// file:line: `key`; an output that cannot be written); 2 usage; 3 unsupported file
/// version (a geometry file or a TOML `format` of another major version); 130
/// interrupted (SIGINT or SIGTERM; temporary files removed).
#[derive(Debug, Parser)]
#[command(name = "foam-render", version)]
pub struct Args {
    /// The frame to draw: a foam.geometry/1 Parquet file (from foam-geom).
    #[arg(long, value_name = "FILE")]
    pub geom: PathBuf,
    /// The view (TOML, format = "foam.view/1"): camera, image size, samples, lights,
    /// environment.
    #[arg(long, value_name = "FILE")]
    pub view: PathBuf,
    /// The shader (TOML, format = "foam.shader/1"): model, parameters, materials by object
    /// name.
    #[arg(long, value_name = "FILE")]
    pub shader: PathBuf,
    /// The PNG to write (its folder is created if missing).
    #[arg(long, value_name = "IMG.png")]
    pub out: PathBuf,
    /// Also write a linear half-float EXR with the AOVs (alpha, depth, normal, events,
    /// samples, variance).
    #[arg(long, value_name = "IMG.exr")]
    pub exr: Option<PathBuf>,
    /// Worker threads (default: all cores, or RAYON_NUM_THREADS). Output bytes do not
    /// depend on it.
    #[arg(long, value_name = "N", value_parser = foam_cli::parse_threads)]
    pub threads: Option<usize>,
    /// Samples per pixel, in place of the view's image.samples (the physical model's noise
    /// falls as 1/sqrt(N); a view.toml edit would also redo the geometry under Make).
    #[arg(long, value_name = "N", value_parser = parse_samples)]
    pub samples: Option<u32>,
    /// Adaptive sampling, in place of the view's image.noise_threshold: each pixel takes
    /// samples (at least image.min_samples, at most the samples above) until the relative
    /// error of its mean is below X; 0 turns it off. The physical model only.
    #[arg(long, value_name = "X", value_parser = parse_noise_threshold)]
    pub noise_threshold: Option<f64>,
    /// The PNG's view transform, in place of the view's image.view: "standard" or "agx"
    /// (the EXR is scene-linear either way; a view.toml edit would also redo the geometry
    /// under Make).
    #[arg(long, value_name = "VIEW", value_parser = parse_view_transform)]
    pub view_transform: Option<ViewTransform>,
    /// The PNG's exposure in stops, in place of the view's image.exposure (-64 to 64; the
    /// linear values are multiplied by 2^STOPS before the view transform).
    #[arg(long, value_name = "STOPS", value_parser = parse_exposure, allow_hyphen_values = true)]
    pub exposure: Option<f64>,
    /// No progress and no summary line (errors are still printed).
    #[arg(long)]
    pub quiet: bool,
    /// Bits per channel of the PNG.
    #[arg(long, value_enum, value_name = "BITS", default_value = "8")]
    pub png_depth: PngDepth,
    /// Denoise the physical model's frame (in place of the view's image.denoise; on by
    /// default); an error if Open Image Denoise cannot be loaded (see Denoising above) or
    /// the model is not "physical".
    #[arg(long, overrides_with = "no_denoise")]
    pub denoise: bool,
    /// Do not denoise: the PNG shows the raw Monte Carlo frame.
    #[arg(long, overrides_with = "denoise")]
    pub no_denoise: bool,
}

/// Reads a TOML input once: its text (for the provenance hash) and the parsed value.
fn read_input<T>(
    path: &Path,
    parse: impl FnOnce(&str, &str) -> Result<T, foam_scene::InputError>,
) -> Result<(T, String)> {
    let text = foam_scene::read_text(path)?;
    let value = parse(&text, &path.display().to_string())?;
    Ok((value, content_hash(text.as_bytes())))
}

/// `--samples`: 1 to 4096, as image.samples.
fn parse_samples(s: &str) -> Result<u32, String> {
    match s.parse::<u32>() {
        Ok(n) if (1..=4096).contains(&n) => Ok(n),
        _ => Err(format!("expected 1 to 4096 samples per pixel, found {s:?}")),
    }
}

/// `--noise-threshold`: a relative error in [0, 1], as image.noise_threshold.
fn parse_noise_threshold(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(t) if (0.0..=1.0).contains(&t) => Ok(t),
        _ => Err(format!(
            "expected a relative error in [0, 1] (0: adaptive sampling off), found {s:?}"
        )),
    }
}

/// `--view-transform`: a name of image.view.
fn parse_view_transform(s: &str) -> Result<ViewTransform, String> {
    [ViewTransform::Standard, ViewTransform::Agx]
        .into_iter()
        .find(|v| v.name() == s)
        .ok_or_else(|| format!("expected \"standard\" or \"agx\", found {s:?}"))
}

/// `--exposure`: stops, as image.exposure.
fn parse_exposure(s: &str) -> Result<f64, String> {
    let max = foam_scene::defaults::MAX_EXPOSURE;
    match s.parse::<f64>() {
        Ok(e) if e.abs() <= max => Ok(e),
        _ => Err(format!(
            "expected an exposure in [-{max}, {max}] stops, found {s:?}"
        )),
    }
}

/// The model's name as written in shader.toml.
fn model_name(m: ShaderModel) -> &'static str {
    match m {
        ShaderModel::Kueck2002 => "kueck2002",
        ShaderModel::Classify => "classify",
        ShaderModel::Normals => "normals",
        ShaderModel::Physical => "physical",
    }
}

/// What the inputs of one image were, for its metadata.
pub struct Provenance<'a> {
    pub geometry_hash: String,
    pub geometry_meta: &'a GeometryMeta,
    pub view_hash: String,
    pub shader_hash: String,
    /// The content hash of the view's environment map file, when it has one.
    pub environment_map_hash: Option<String>,
    pub frame: u32,
    pub time_s: f64,
    pub model: ShaderModel,
    pub samples: u32,
    /// `(noise_threshold, min_samples)` when the image was sampled adaptively.
    pub adaptive: Option<(f64, u32)>,
    /// The denoiser that ran (`OIDN 2.5.1 RT hdr`) or `none`, for the physical model;
    /// `None` for the others, which are never denoised (and whose files keep their bytes).
    pub denoiser: Option<String>,
}

impl Provenance<'_> {
    /// The `(key, value)` pairs written to the PNG text chunks and the EXR attributes, in
    /// this order (`foam:environment_map_hash` only with a map). Numbers in Rust's shortest
    /// round-trip form.
    pub fn entries(&self) -> Vec<(String, String)> {
        let map = self
            .environment_map_hash
            .clone()
            .map(|h| ("foam:environment_map_hash", h));
        [
            ("foam:producer", producer(TOOL)),
            ("foam:geometry_hash", self.geometry_hash.clone()),
            ("foam:geometry_schema", GEOMETRY_SCHEMA.to_string()),
            (
                "foam:geometry_producer",
                self.geometry_meta.producer.clone(),
            ),
            ("foam:sim_hash", self.geometry_meta.input_hash.clone()),
            ("foam:view_hash", self.view_hash.clone()),
            ("foam:shader_hash", self.shader_hash.clone()),
        ]
        .into_iter()
        .chain(map)
        .chain([
            ("foam:frame", self.frame.to_string()),
            ("foam:time_s", self.time_s.to_string()),
            ("foam:model", model_name(self.model).to_string()),
            ("foam:samples", self.samples.to_string()),
        ])
        .chain(self.adaptive.into_iter().flat_map(|(t, m)| {
            [
                ("foam:noise_threshold", t.to_string()),
                ("foam:min_samples", m.to_string()),
            ]
        }))
        .chain(self.denoiser.clone().map(|d| ("foam:denoiser", d)))
        .map(|(k, v)| (k.to_string(), v))
        .collect()
    }
}

/// The PNG's own provenance after the shared entries: its view and exposure, unless they
/// are the defaults (so that a standard image's bytes do not change with this entry).
fn display_entries(display: &Display) -> Vec<(String, String)> {
    if *display == Display::default() {
        return vec![];
    }
    vec![
        ("foam:view".to_string(), display.view.name().to_string()),
        (
            "foam:exposure".to_string(),
            display.exposure_stops.to_string(),
        ),
    ]
}

/// Creates the folder of an output file if it is missing.
fn create_parent(path: &Path) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    }
    Ok(())
}

/// The denoiser for this frame, or `None`. An error when denoising was asked for
/// explicitly (`--denoise`, or `denoise = true` in the view) and the library cannot be
/// had, or when `--denoise` is given to another model than the physical one; where only
/// the default asked for it, a missing library is a warning (printed here) and `None`.
fn denoiser_for(args: &Args, view: &View, shader: &Shader) -> Result<Option<denoise::Oidn>> {
    let flag = match (args.denoise, args.no_denoise) {
        (true, _) => Some(true),
        (_, true) => Some(false),
        _ => None,
    };
    if shader.model != ShaderModel::Physical {
        if flag == Some(true) {
            bail!(
                "--denoise: {} has model = \"{}\", which is not denoised: only the physical \
                 model's Monte Carlo frames are",
                args.shader.display(),
                model_name(shader.model)
            );
        }
        return Ok(None);
    }
    let explicit = flag.or(view.denoise);
    if !explicit.unwrap_or(foam_scene::defaults::DENOISE) {
        return Ok(None);
    }
    match denoise::Oidn::find() {
        Ok(oidn) => Ok(Some(oidn)),
        Err(e) if explicit.is_some() => {
            let asked = match flag {
                Some(_) => "--denoise".to_string(),
                None => format!("{}: `image.denoise = true`", args.view.display()),
            };
            Err(e.context(format!("{asked}: cannot denoise")))
        }
        Err(e) => {
            eprintln!(
                "{TOOL}: warning: the frame is not denoised: {e:#} (--no-denoise or \
                 `[image] denoise = false` turns denoising off)"
            );
            Ok(None)
        }
    }
}

pub fn run(args: &Args) -> Result<()> {
    let started = std::time::Instant::now();
    if args.exr.as_deref() == Some(args.out.as_path()) {
        bail!("--out and --exr name the same file: {}", args.out.display());
    }
    // Before the render: a bad output path should not cost a render.
    for path in std::iter::once(&args.out).chain(&args.exr) {
        if path.is_dir() {
            bail!(
                "output path is a directory, expected a file name: {}",
                path.display()
            );
        }
    }
    foam_cli::init_threads(args.threads)?;
    let (mut view, view_hash) = read_input(&args.view, View::parse)?;
    if let Some(n) = args.samples {
        view.samples = n;
    }
    if let Some(t) = args.noise_threshold {
        view.adaptive.noise_threshold = t;
    }
    if let Some(v) = args.view_transform {
        view.display.view = v;
    }
    if let Some(e) = args.exposure {
        view.display.exposure_stops = e;
    }
    let (shader, shader_hash) = read_input(&args.shader, Shader::parse)?;
    let (geom, geom_meta) = read_geometry(&args.geom)?;
    // A camera that travels ([[camera.key]]) is where it was when foam-geom culled the
    // frame.
    let view = view.at_frame(geom.frame);
    if let (Some(far), false) = (&geom.far_field, shader.model == ShaderModel::Physical) {
        bail!(
            "{}: this frame has a far field (level of detail: {} cells of bubbles smaller \
             on screen than view.toml's [lod] min_pixels), which only model = \"physical\" \
             draws, as a scattering medium; {} ({}) draws bubbles one by one. Render it with \
             the physical model, or set [lod] min_pixels = 0 in {} and run foam-geom again \
             to keep every bubble explicit",
            args.geom.display(),
            far.cells.len(),
            model_name(shader.model),
            args.shader.display(),
            args.view.display()
        );
    }
    let geometry_hash = content_hash(
        &std::fs::read(&args.geom)
            .with_context(|| format!("cannot read {}", args.geom.display()))?,
    );
    shader.check_materials(geom.objects.iter().map(|o| o.name.as_str()))?;
    let (environment, environment_map_hash) = env_map::load_environment(&view)?;
    // Before the render too: a denoiser asked for and missing should not cost one.
    let denoiser = denoiser_for(args, &view, &shader)?;

    let (w, h) = (view.width, view.height);
    let tiles = (w.div_ceil(TILE) * h.div_ceil(TILE)) as u64;
    let progress = Mutex::new((
        foam_cli::Progress::new(TOOL, tiles, "tiles", args.quiet),
        0usize,
    ));
    let img: RenderOutput =
        foam_optics::render_in(&geom, &view, &shader, environment, &|done, total| {
            if let Ok(mut p) = progress.lock() {
                let (bar, shown) = &mut *p;
                // Tiles finish on several threads: report only forward steps.
                if done > *shown {
                    *shown = done;
                    bar.set(done as u64, &format!("{}%", done * 100 / total.max(1)));
                }
            }
        });
    let (progress, _) = progress
        .into_inner()
        .map_err(|_| anyhow::anyhow!("the progress report failed"))?;
    let render_s = progress.started.elapsed().as_secs_f64();
    let denoise_started = std::time::Instant::now();
    let denoised = match &denoiser {
        Some(oidn) => Some(oidn.denoise(&img, args.threads)?),
        None => None,
    };
    let denoise_s = denoise_started.elapsed().as_secs_f64();

    let samples = if shader.model == ShaderModel::Classify {
        1
    } else {
        view.samples.max(1)
    };
    // The other models ignore the threshold (foam_optics::render_in).
    let adaptive = match foam_optics::Sampling::of(&view) {
        foam_optics::Sampling::Adaptive { threshold, min, .. }
            if shader.model == ShaderModel::Physical =>
        {
            Some((threshold, min))
        }
        _ => None,
    };
    let prov = Provenance {
        geometry_hash,
        geometry_meta: &geom_meta,
        view_hash,
        shader_hash,
        environment_map_hash,
        frame: geom.frame,
        time_s: geom.time_s,
        model: shader.model,
        samples,
        adaptive,
        denoiser: (shader.model == ShaderModel::Physical).then(|| match &denoised {
            Some((_, name)) => name.clone(),
            None => "none".to_string(),
        }),
    };
    let entries = prov.entries();
    let beauty = denoised.as_ref().map_or(&img.rgb, |(rgb, _)| rgb);
    let png_text = [entries.clone(), display_entries(&view.display)].concat();
    let display = view_transform::DisplayTransform::new(&view.display);
    let png = png_out::encode_png(
        img.width,
        img.height,
        beauty,
        &display,
        args.png_depth,
        &png_text,
    )
    .with_context(|| format!("cannot encode the PNG {}", args.out.display()))?;
    let passes = exr_out::DenoisePasses {
        aux: shader.model == ShaderModel::Physical,
        denoised: denoised.as_ref().map(|(rgb, _)| rgb.as_slice()),
    };
    let exr = match &args.exr {
        Some(path) => Some(
            exr_out::encode_exr(&img, passes, &producer(TOOL), &entries)
                .map_err(anyhow::Error::msg)
                .with_context(|| format!("cannot encode the EXR {}", path.display()))?,
        ),
        None => None,
    };
    // The EXR first: the PNG is the file a Makefile rule names, so it appears last.
    let mut written = vec![];
    if let (Some(path), Some(bytes)) = (&args.exr, &exr) {
        create_parent(path)?;
        foam_formats::atomic::write_atomic(path, bytes)?;
        written.push(path.display().to_string());
    }
    create_parent(&args.out)?;
    foam_formats::atomic::write_atomic(&args.out, &png)?;
    written.insert(0, args.out.display().to_string());

    let st = &img.stats;
    let secs = render_s.max(1e-9);
    let all_s = started.elapsed().as_secs_f64();
    let paths = if shader.model == ShaderModel::Physical {
        let medium = match &geom.far_field {
            Some(far) => format!(
                ", far field of {} cells ({:.1} of them in the medium)",
                far.cells.len(),
                st.medium_scatterings as f64 / st.primary_rays.max(1) as f64
            ),
            None => String::new(),
        };
        let denoised = match &denoised {
            Some((_, name)) => format!(", denoised ({name}, {denoise_s:.2} s)"),
            None => ", not denoised".to_string(),
        };
        format!(
            ", {:.1} scatterings/path{medium}, {} paths cut by max_depth{denoised}",
            st.scatterings as f64 / st.primary_rays.max(1) as f64,
            st.paths_cut
        )
    } else {
        String::new()
    };
    let per_px = match adaptive {
        Some((t, min)) => format!(
            "{:.1} samples/px (adaptive to {t}, {min} to {samples})",
            st.primary_rays as f64 / (w as f64 * h as f64)
        ),
        None => format!("{samples} samples/px"),
    };
    progress.finish(&format!(
        "{w}x{h}, {per_px}, {} bubbles, {:.2} s render ({:.2} s in all), \
         {:.2} M camera rays/s, {:.1} M sphere events/s{paths} -> {}",
        geom.len(),
        render_s,
        all_s,
        st.primary_rays as f64 / secs / 1e6,
        st.sphere_events as f64 / secs / 1e6,
        written.join(", ")
    ));
    Ok(())
}
