//! `view.toml` (`foam.view/1`): camera, image, lights and environment. Read by both the
//! geometry stage (for culling) and the renderer, through this one parser.

use crate::reader::{check_format, Doc, Table};
use crate::{defaults as d, InputError};
use foam_core::Vec3;
use std::path::{Path, PathBuf};

pub const FORMAT: &str = "foam.view/1";

#[derive(Clone, Debug, PartialEq)]
pub struct View {
    pub camera: Camera,
    pub width: u32,
    pub height: u32,
    /// Samples per pixel; with adaptive sampling on, the most a pixel takes.
    pub samples: u32,
    /// `image.noise_threshold` and `image.min_samples`: adaptive sampling.
    pub adaptive: Adaptive,
    /// `image.denoise`: whether the renderer denoises the physical model's frames; `None`
    /// when the file does not say (the renderer's default, [`d::DENOISE`]). The geometry
    /// stage ignores it.
    pub denoise: Option<bool>,
    pub lights: Vec<Light>,
    /// Linear RGB seen where rays leave the scene (`environment.color`); the default,
    /// and unused, when `environment_map` is set.
    pub environment: [f64; 3],
    /// A latitude-longitude HDR image seen where rays leave the scene instead of
    /// `environment`. Only named here: this crate never opens it (foam-geom reads the same
    /// view and has no use for it); the renderer loads it.
    pub environment_map: Option<EnvironmentMap>,
    /// `image.view` and `image.exposure`: how the PNG shows the linear image.
    pub display: Display,
    /// `[[camera.key]]`: where the camera is at later frames (`camera` itself is frame
    /// 0's); empty for a camera that stands still. [`View::at_frame`] applies them.
    pub camera_keys: Vec<CameraKey>,
    /// `[lod]`: which bubbles the geometry stage hands to the far field.
    pub lod: Lod,
}

/// One `[[camera.key]]`: the camera's `position` and `look_at` at `frame`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraKey {
    pub frame: u32,
    pub position: Vec3,
    pub look_at: Vec3,
}

/// `[lod]`: level of detail. A bubble whose projected diameter is below `min_pixels`
/// pixels is not drawn one by one but becomes part of the far field, a scattering medium
/// (docs/model.md §12); between `min_pixels` and `band * min_pixels` a bubble is drawn
/// or merged into the medium by its own fixed draw, so the switch is spread over a band
/// of distances and nothing pops.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lod {
    /// Projected diameter, pixels (>= 0); `0` turns level of detail off.
    pub min_pixels: f64,
    /// The top of the blend band, as a multiple of `min_pixels` (>= 1).
    pub band: f64,
}

impl Default for Lod {
    fn default() -> Self {
        Lod {
            min_pixels: d::LOD_MIN_PIXELS,
            band: d::LOD_BAND,
        }
    }
}

impl Lod {
    /// Level of detail is on.
    pub fn is_on(&self) -> bool {
        self.min_pixels > 0.0
    }
}

/// Adaptive sampling (`image.noise_threshold`, `image.min_samples`): a pixel takes samples
/// until the relative error of its mean is below `noise_threshold`, at least `min_samples`
/// and at most `samples`. The physical model only; the others take `samples` everywhere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Adaptive {
    /// The relative standard error a pixel stops at, in [0, 1]; `0` turns adaptive
    /// sampling off (every pixel takes `samples`).
    pub noise_threshold: f64,
    /// The samples every pixel takes before its error is first estimated (2 to 4096, at
    /// most `samples` when on).
    pub min_samples: u32,
}

impl Default for Adaptive {
    fn default() -> Self {
        Adaptive {
            noise_threshold: d::NOISE_THRESHOLD,
            min_samples: d::MIN_SAMPLES,
        }
    }
}

/// How the PNG shows the scene-linear image (the EXR is never changed by it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Display {
    /// `image.view`.
    pub view: ViewTransform,
    /// `image.exposure`: the linear image is multiplied by `2^exposure_stops` before the
    /// view transform.
    pub exposure_stops: f64,
}

impl Default for Display {
    fn default() -> Self {
        Display {
            view: ViewTransform::Standard,
            exposure_stops: d::EXPOSURE,
        }
    }
}

impl Adaptive {
    /// Adaptive sampling is on.
    pub fn is_on(&self) -> bool {
        self.noise_threshold > 0.0
    }
}

/// `image.view`: the view transform from the scene-linear image to the PNG's display
/// values (foam-render's `view_transform` module implements them).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ViewTransform {
    /// The sRGB transfer function of the clamped linear values.
    Standard,
    /// Blender's AgX base: a filmic curve that rolls highlights off and desaturates them.
    Agx,
}

impl ViewTransform {
    /// The name as written in view.toml.
    pub fn name(self) -> &'static str {
        match self {
            ViewTransform::Standard => "standard",
            ViewTransform::Agx => "agx",
        }
    }
}

/// `environment.map` with its `intensity` and `rotation_deg`.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentMap {
    /// The EXR file, resolved: a relative `map` is taken from the folder of the view file
    /// that names it.
    pub path: PathBuf,
    /// Multiplies the map's texels (>= 0).
    pub intensity: f64,
    /// Turns the map about +y (the up axis), degrees; positive is counter-clockwise seen
    /// from above (+x towards -z).
    pub rotation_deg: f64,
}

/// A pinhole camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub position: Vec3,
    pub look_at: Vec3,
    pub up: Vec3,
    /// Vertical field of view, degrees.
    pub fov_y_deg: f64,
}

/// The camera's orthonormal frame and the half extents of the image at unit distance:
/// the one camera convention that culling (foam-geom) and rendering (foam-render) share,
/// so what the renderer can see is exactly what culling keeps.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraFrame {
    pub eye: Vec3,
    /// Unit vector to `look_at`.
    pub forward: Vec3,
    /// Unit vectors of the image's x (right) and y (up) axes.
    pub right: Vec3,
    pub up: Vec3,
    /// `tan` of half the horizontal and vertical field of view.
    pub tan_half_x: f64,
    pub tan_half_y: f64,
}

impl Camera {
    /// The frame for an image of `width × height` pixels (square pixels). The camera must
    /// be valid, as [`View::parse`] ensures: a direction, and `up` not parallel to it.
    pub fn frame(&self, width: u32, height: u32) -> CameraFrame {
        let forward = (self.look_at - self.position).normalize();
        let right = forward.cross(&self.up).normalize();
        let up = right.cross(&forward);
        let tan_half_y = (self.fov_y_deg.to_radians() * 0.5).tan();
        let tan_half_x = tan_half_y * width as f64 / height as f64;
        CameraFrame {
            eye: self.position,
            forward,
            right,
            up,
            tan_half_x,
            tan_half_y,
        }
    }
}

/// A light. Its size (`radius`, `angle_deg`) is seen by the physical model only; `None`
/// is the default size, a cone of the paper's highlight width (foam-optics'
/// `light_angular_radius`) from wherever the light is seen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    Point {
        position: Vec3,
        intensity: [f64; 3],
        /// `light.radius`: a sphere of this radius (> 0, scene units) around `position`.
        radius: Option<f64>,
    },
    /// `direction` is the way the light travels (unit).
    Directional {
        direction: Vec3,
        intensity: [f64; 3],
        /// `light.angle`: the angular radius of its disc, degrees, in (0, 90].
        angle_deg: Option<f64>,
    },
}

impl Light {
    pub fn intensity(&self) -> [f64; 3] {
        match self {
            Light::Point { intensity, .. } | Light::Directional { intensity, .. } => *intensity,
        }
    }
}

impl View {
    pub fn from_file(path: &Path) -> Result<View, InputError> {
        let text = crate::read_text(path)?;
        View::parse(&text, &path.display().to_string())
    }

    /// Parses view text. `file` names it in errors, and a relative `environment.map` is
    /// taken from `file`'s folder (none for a bare file name: the map path stays as
    /// written).
    pub fn parse(text: &str, file: &str) -> Result<View, InputError> {
        View::read(&Doc::new(file, text))
    }

    /// Reads a view from `doc`; a [`Doc::with_key_log`] records the keys asked. The
    /// document's file name is the folder a relative `environment.map` is taken from, as in
    /// [`View::parse`].
    pub fn read(doc: &Doc<'_>) -> Result<View, InputError> {
        let root_span = doc.parse()?;
        let root = Table::root(doc, &root_span);
        check_format(&root, FORMAT)?;
        let cam = root
            .table("camera")?
            .ok_or_else(|| root.missing("camera", "table [camera] (position, look_at)"))?;
        let u = d::UP;
        let camera = Camera {
            position: cam.req("position", "the camera position [x, y, z]", |v| v.vec3())?,
            look_at: cam.req("look_at", "the point the camera looks at [x, y, z]", |v| {
                v.vec3()
            })?,
            up: cam
                .opt("up", |v| v.direction())?
                .unwrap_or(Vec3::new(u[0], u[1], u[2])),
            fov_y_deg: cam
                .opt("fov_y_deg", |v| {
                    let f = v.f64()?;
                    if f > 0.0 && f < 180.0 {
                        Ok(f)
                    } else {
                        Err(v.error(format!(
                            "expected a field of view in (0, 180) degrees, found {f}"
                        )))
                    }
                })?
                .unwrap_or(d::FOV_Y_DEG),
        };
        let dir = camera.look_at - camera.position;
        if dir.norm() == 0.0 {
            return Err(cam.error_at(
                "look_at",
                "look_at equals position: the camera has no direction",
            ));
        }
        if dir.normalize().cross(&camera.up).norm() < 1e-9 {
            return Err(cam.error_at("up", "up is parallel to the viewing direction"));
        }
        let camera_keys = read_camera_keys(&cam, &camera)?;
        cam.finish()?;
        let (mut width, mut height, mut samples) = (d::WIDTH, d::HEIGHT, d::SAMPLES);
        let mut adaptive = Adaptive::default();
        let mut denoise = None;
        let mut display = Display::default();
        if let Some(img) = root.table("image")? {
            let dim = |key: &str, dflt: u32| {
                img.opt(key, |v| {
                    let n = v.u32()?;
                    if (1..=65_536).contains(&n) {
                        Ok(n)
                    } else {
                        Err(v.error(format!("expected 1 to 65536 pixels, found {n}")))
                    }
                })
                .map(|o| o.unwrap_or(dflt))
            };
            width = dim("width", width)?;
            height = dim("height", height)?;
            samples = img
                .opt("samples", |v| {
                    let n = v.u32()?;
                    if (1..=4096).contains(&n) {
                        Ok(n)
                    } else {
                        Err(v.error(format!("expected 1 to 4096 samples per pixel, found {n}")))
                    }
                })?
                .unwrap_or(samples);
            adaptive = read_adaptive(&img, samples)?;
            denoise = img.opt("denoise", |v| v.bool())?;
            display.view = img
                .opt("view", |v| {
                    v.choice(&[
                        (ViewTransform::Standard.name(), ViewTransform::Standard),
                        (ViewTransform::Agx.name(), ViewTransform::Agx),
                    ])
                })?
                .unwrap_or(display.view);
            display.exposure_stops = img
                .opt("exposure", |v| {
                    let e = v.f64()?;
                    if e.abs() <= d::MAX_EXPOSURE {
                        Ok(e)
                    } else {
                        Err(v.error(format!(
                            "expected an exposure in [-{m}, {m}] stops, found {e}",
                            m = d::MAX_EXPOSURE
                        )))
                    }
                })?
                .unwrap_or(display.exposure_stops);
            img.finish()?;
        }
        let mut lights = vec![];
        for t in root.tables("light")? {
            #[derive(Clone, Copy)]
            enum K {
                Point,
                Directional,
            }
            let kind = t.req("kind", "\"point\" or \"directional\"", |v| {
                v.choice(&[("point", K::Point), ("directional", K::Directional)])
            })?;
            let intensity = t.req("intensity", "the light's RGB intensity", |v| v.rgb())?;
            // Both sizes are asked of every light, so the wrong one for the kind is named
            // as such rather than as an unknown key.
            let radius = t.opt("radius", |v| {
                let r = v.f64()?;
                if r > 0.0 {
                    Ok(r)
                } else {
                    Err(v.error(format!(
                        "expected a sphere radius > 0 (scene units), found {r}"
                    )))
                }
            })?;
            let angle_deg = t.opt("angle", |v| {
                let a = v.f64()?;
                if a > 0.0 && a <= 90.0 {
                    Ok(a)
                } else {
                    Err(v.error(format!(
                        "expected the disc's angular radius in (0, 90] degrees, found {a}"
                    )))
                }
            })?;
            let misplaced = |key: &str, kind: &str, instead: &str| {
                t.error_at(
                    key,
                    format!("`{key}` is for {kind} lights; this light's size is `{instead}`"),
                )
            };
            lights.push(match kind {
                K::Point => {
                    if angle_deg.is_some() {
                        return Err(misplaced("angle", "directional", "radius"));
                    }
                    Light::Point {
                        position: t
                            .req("position", "the light's position [x, y, z]", |v| v.vec3())?,
                        intensity,
                        radius,
                    }
                }
                K::Directional => {
                    if radius.is_some() {
                        return Err(misplaced("radius", "point", "angle"));
                    }
                    Light::Directional {
                        direction: t.req(
                            "direction",
                            "the direction the light travels [x, y, z]",
                            |v| v.direction(),
                        )?,
                        intensity,
                        angle_deg,
                    }
                }
            });
            t.finish()?;
        }
        let (environment, environment_map) = match root.table("environment")? {
            Some(t) => read_environment(&t, Path::new(&doc.file).parent())?,
            None => (d::ENVIRONMENT, None),
        };
        let lod = match root.table("lod")? {
            Some(t) => {
                let min_pixels = t.opt("min_pixels", |v| {
                    let m = v.non_negative()?;
                    if m.is_finite() {
                        Ok(m)
                    } else {
                        Err(v.error(format!(
                            "expected a finite number of pixels >= 0 (0: level of detail off), found {m}"
                        )))
                    }
                })?;
                let band = t.opt("band", |v| {
                    let b = v.f64()?;
                    if b.is_finite() && b >= 1.0 {
                        Ok(b)
                    } else {
                        Err(v.error(format!(
                            "expected a multiple of min_pixels >= 1 (1: no blend band), found {b}"
                        )))
                    }
                })?;
                t.finish()?;
                Lod {
                    min_pixels: min_pixels.unwrap_or(d::LOD_MIN_PIXELS),
                    band: band.unwrap_or(d::LOD_BAND),
                }
            }
            None => Lod::default(),
        };
        root.finish()?;
        Ok(View {
            camera,
            width,
            height,
            samples,
            adaptive,
            denoise,
            lights,
            environment,
            environment_map,
            display,
            camera_keys,
            lod,
        })
    }

    /// This view with the camera where `[[camera.key]]` puts it at `frame`. Between two
    /// keys (frame 0 being `camera` itself) the point looked at moves in a straight line,
    /// and the camera's offset from it turns from one key's direction to the next
    /// (normalised linear blend) while its length changes geometrically: a camera that
    /// travels from far away to a close-up approaches at a constant relative speed, as a
    /// dolly shot does. At frame 0 the camera is exactly `camera`, at a key's frame
    /// exactly that key, and after the last key it holds still.
    pub fn at_frame(&self, frame: u32) -> View {
        let mut v = self.clone();
        let mut from = CameraKey {
            frame: 0,
            position: self.camera.position,
            look_at: self.camera.look_at,
        };
        for to in &self.camera_keys {
            if frame >= to.frame {
                from = *to;
                continue;
            }
            if frame == from.frame {
                // At a key (or frame 0) the camera is exactly there, not a blend's rounding.
                break;
            }
            let s = (frame - from.frame) as f64 / (to.frame - from.frame) as f64;
            let look_at = from.look_at + (to.look_at - from.look_at) * s;
            let (a, b) = (from.position - from.look_at, to.position - to.look_at);
            let length = a.norm().powf(1.0 - s) * b.norm().powf(s);
            let dir = (a.normalize() * (1.0 - s) + b.normalize() * s).normalize();
            from = CameraKey {
                frame,
                position: look_at + dir * length,
                look_at,
            };
            break;
        }
        v.camera.position = from.position;
        v.camera.look_at = from.look_at;
        v
    }
}

/// `image.noise_threshold` and `image.min_samples` of `[image]`, whose `samples` is the most
/// a pixel takes.
fn read_adaptive(img: &Table<'_, '_>, samples: u32) -> Result<Adaptive, InputError> {
    let noise_threshold = img.opt("noise_threshold", |v| {
        let t = v.f64()?;
        if (0.0..=1.0).contains(&t) {
            Ok(t)
        } else {
            Err(v.error(format!(
                "expected a relative error in [0, 1] (0: adaptive sampling off), found {t}"
            )))
        }
    })?;
    let min_samples = img.opt("min_samples", |v| {
        let n = v.u32()?;
        if (2..=4096).contains(&n) {
            Ok(n)
        } else {
            Err(v.error(format!(
                "expected 2 to 4096 samples per pixel before the first error estimate, found {n}"
            )))
        }
    })?;
    let a = Adaptive {
        noise_threshold: noise_threshold.unwrap_or(d::NOISE_THRESHOLD),
        min_samples: min_samples.unwrap_or(d::MIN_SAMPLES),
    };
    if a.is_on() && min_samples.is_some_and(|m| m > samples) {
        return Err(img.error_at(
            "min_samples",
            format!(
                "min_samples = {} exceeds samples = {samples}, the most a pixel takes with \
                 noise_threshold set",
                a.min_samples
            ),
        ));
    }
    Ok(a)
}

/// The `[[camera.key]]` tables of `[camera]` (`cam`), checked against `camera` (frame 0):
/// frames increasing, a direction at every key, and one all the way between keys.
fn read_camera_keys(cam: &Table<'_, '_>, camera: &Camera) -> Result<Vec<CameraKey>, InputError> {
    let mut camera_keys: Vec<CameraKey> = vec![];
    for k in cam.tables("key")? {
        let frame = k.req("frame", "the frame this key places the camera at", |v| {
            let f = v.u32()?;
            let after = camera_keys.last().map_or(0, |p| p.frame);
            if f > after {
                Ok(f)
            } else {
                Err(v.error(format!(
                    "expected a frame after {after} (frame 0 is `camera` itself, and keys \
                     go in increasing frame order), found {f}"
                )))
            }
        })?;
        let key = CameraKey {
            frame,
            position: k.req(
                "position",
                "the camera position [x, y, z] at `frame`",
                |v| v.vec3(),
            )?,
            look_at: k
                .opt("look_at", |v| v.vec3())?
                .unwrap_or(camera_keys.last().map_or(camera.look_at, |p| p.look_at)),
        };
        let dir = key.look_at - key.position;
        if dir.norm() == 0.0 || dir.normalize().cross(&camera.up).norm() < 1e-9 {
            return Err(k.error(
                "look_at equals position, or the view is parallel to `camera.up`: the \
                 camera has no direction at this key",
            ));
        }
        // On the way from the previous key the view direction, the offsets' normalised
        // blend (`at_frame`), must never lie along `camera.up` (nor vanish, half a turn
        // away): it does exactly when the offsets' parts across `up` point opposite ways.
        let a = camera_keys
            .last()
            .map_or(camera.position - camera.look_at, |p| p.position - p.look_at);
        let b = key.position - key.look_at;
        let up = camera.up.normalize();
        let across = |v: Vec3| {
            let v = v.normalize();
            v - up * v.dot(&up)
        };
        let (p, q) = (across(a), across(b));
        if p.cross(&q).norm() <= 1e-9 * p.norm() * q.norm() && p.dot(&q) <= 0.0 {
            return Err(k.error(
                "on the way from the previous key the camera would look straight along \
                 `camera.up`, or turn by half a turn: add a key between the two",
            ));
        }
        k.finish()?;
        camera_keys.push(key);
    }
    Ok(camera_keys)
}

/// The `[environment]` table: a constant `color`, or a `map` with its `intensity` and
/// `rotation_deg`. `base` is the folder of the view file, for a relative `map`.
fn read_environment(
    t: &Table<'_, '_>,
    base: Option<&Path>,
) -> Result<([f64; 3], Option<EnvironmentMap>), InputError> {
    // Every key is asked before any is judged, so each is known to the key log and
    // `finish` reports a misspelt key first.
    let color = t.opt("color", |v| v.rgb())?;
    let map = t.opt("map", |v| {
        let s = v.str()?;
        if s.is_empty() {
            Err(v.error("expected the path of a latitude-longitude EXR file, found \"\""))
        } else {
            Ok(PathBuf::from(s))
        }
    })?;
    let intensity = t.opt("intensity", |v| v.non_negative())?;
    let rotation_deg = t.opt("rotation_deg", |v| v.f64())?;
    t.finish()?;
    let Some(map) = map else {
        for (key, given) in [
            ("intensity", intensity.is_some()),
            ("rotation_deg", rotation_deg.is_some()),
        ] {
            if given {
                return Err(t.error_at(
                    key,
                    format!("`environment.{key}` needs `environment.map`: it applies to the map's texels"),
                ));
            }
        }
        return Ok((color.unwrap_or(d::ENVIRONMENT), None));
    };
    if color.is_some() {
        return Err(t.error_at(
            "map",
            "`environment.color` and `environment.map` do not go together: the map is seen \
             in every direction (scale it with `environment.intensity`); keep one of the two",
        ));
    }
    let path = match base {
        Some(b) if map.is_relative() => b.join(map),
        _ => map,
    };
    Ok((
        d::ENVIRONMENT,
        Some(EnvironmentMap {
            path,
            intensity: intensity.unwrap_or(d::ENVIRONMENT_INTENSITY),
            rotation_deg: rotation_deg.unwrap_or(d::ENVIRONMENT_ROTATION_DEG),
        }),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_example_reads() {
        let v = View::parse(
            include_str!("../../../pipelines/examples/example-view.toml"),
            "v.toml",
        )
        .unwrap();
        assert_eq!((v.width, v.height, v.samples), (800, 630, 4));
        assert_eq!(v.lights.len(), 2);
    }

    #[test]
    fn bad_views_are_named() {
        let e = View::parse(
            "format = \"foam.view/1\"\n[camera]\nposition = [0,0,1]\nlook_at = [0,0,1]\n",
            "v.toml",
        )
        .unwrap_err();
        assert!(e.message.contains("no direction"), "{e}");
        let e = View::parse("format = \"foam.view/1\"\n", "v.toml").unwrap_err();
        assert!(e.message.contains("[camera]"), "{e}");
        assert_eq!((e.key.as_str(), e.line), ("camera", Some(1)));
        let e = View::parse(
            "format = \"foam.view/1\"\n\n[camera]\nposition = [0, 0, 1]\n",
            "v.toml",
        )
        .unwrap_err();
        // A missing key names its full path and the line of its table.
        assert_eq!(
            e.to_string(),
            "v.toml:3: `camera.look_at`: missing required key `look_at` (the point the camera looks at [x, y, z])"
        );
    }

    const CAMERA: &str =
        "format = \"foam.view/1\"\n[camera]\nposition = [0, 0, 1]\nlook_at = [0, 0, 0]\n";

    fn with_environment(table: &str, file: &str) -> Result<View, InputError> {
        View::parse(&format!("{CAMERA}[environment]\n{table}"), file)
    }

    #[test]
    fn a_map_takes_the_defaults_and_the_constant_colour_stays_without_one() {
        let v = View::parse(CAMERA, "v.toml").unwrap();
        assert_eq!((v.environment, v.environment_map), (d::ENVIRONMENT, None));
        let v = with_environment("color = [1, 2, 3]\n", "v.toml").unwrap();
        assert_eq!((v.environment, v.environment_map), ([1.0, 2.0, 3.0], None));
        let v = with_environment("map = \"sky.exr\"\n", "v.toml").unwrap();
        assert_eq!(
            v.environment_map,
            Some(EnvironmentMap {
                path: PathBuf::from("sky.exr"),
                intensity: 1.0,
                rotation_deg: 0.0
            })
        );
        let v = with_environment(
            "map = \"sky.exr\"\nintensity = 2.5\nrotation_deg = -90\n",
            "v.toml",
        )
        .unwrap();
        let m = v.environment_map.unwrap();
        assert_eq!((m.intensity, m.rotation_deg), (2.5, -90.0));
        // Intensity 0 is allowed: a black map (the lights alone).
        let v = with_environment("map = \"sky.exr\"\nintensity = 0\n", "v.toml").unwrap();
        assert_eq!(v.environment_map.unwrap().intensity, 0.0);
    }

    #[test]
    fn a_relative_map_is_taken_from_the_folder_of_its_view_file() {
        let map = |table: &str, file: &str| {
            with_environment(table, file)
                .unwrap()
                .environment_map
                .unwrap()
                .path
        };
        let rel = "map = \"hdri/studio.exr\"\n";
        assert_eq!(
            map(rel, "/shots/a/view.toml"),
            Path::new("/shots/a/hdri/studio.exr")
        );
        assert_eq!(
            map(rel, "shots/a/view.toml"),
            Path::new("shots/a/hdri/studio.exr")
        );
        // A bare file name has no folder: the path stays as written.
        assert_eq!(map(rel, "view.toml"), Path::new("hdri/studio.exr"));
        let abs = "map = \"/maps/studio.exr\"\n";
        assert_eq!(
            map(abs, "/shots/a/view.toml"),
            Path::new("/maps/studio.exr")
        );
        // from_file resolves against the file's own folder, and does not open the map.
        let dir = std::env::temp_dir().join(format!("foam-view-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("view.toml");
        std::fs::write(&file, format!("{CAMERA}[environment]\n{rel}")).unwrap();
        let v = View::from_file(&file);
        std::fs::remove_dir_all(&dir).unwrap();
        assert_eq!(
            v.unwrap().environment_map.unwrap().path,
            dir.join("hdri/studio.exr")
        );
    }

    #[test]
    fn environment_keys_that_do_not_go_together_are_named() {
        let e = with_environment("color = [1, 1, 1]\nmap = \"sky.exr\"\n", "v.toml").unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("environment.map", Some(7)));
        assert!(
            e.message.contains("`environment.color`") && e.message.contains("`environment.map`"),
            "{e}"
        );
        for key in ["intensity", "rotation_deg"] {
            let e =
                with_environment(&format!("color = [1, 1, 1]\n{key} = 2\n"), "v.toml").unwrap_err();
            assert_eq!(e.key, format!("environment.{key}"), "{e}");
            assert!(e.message.contains("needs `environment.map`"), "{e}");
            assert_eq!(e.line, Some(7), "{e}");
            // Also with no other key in the table.
            let e = with_environment(&format!("{key} = 2\n"), "v.toml").unwrap_err();
            assert!(e.message.contains("needs `environment.map`"), "{e}");
        }
        let e = with_environment("map = \"sky.exr\"\nintensity = -1\n", "v.toml").unwrap_err();
        assert_eq!(e.key, "environment.intensity");
        assert!(e.message.contains(">= 0"), "{e}");
        let e = with_environment("map = \"\"\n", "v.toml").unwrap_err();
        assert_eq!(e.key, "environment.map");
        assert!(e.message.contains("EXR"), "{e}");
        let e = with_environment("map = 3\n", "v.toml").unwrap_err();
        assert!(e.message.contains("expected a string"), "{e}");
        let e = with_environment("map = \"a.exr\"\nrotation_deg = nan\n", "v.toml").unwrap_err();
        assert!(e.message.contains("finite"), "{e}");
        let e = with_environment("map = \"a.exr\"\nrotation = 90\n", "v.toml").unwrap_err();
        assert!(e.message.contains("unknown key `rotation`"), "{e}");
    }

    fn with(tables: &str) -> Result<View, InputError> {
        View::parse(&format!("{CAMERA}{tables}"), "v.toml")
    }

    #[test]
    fn lod_takes_its_defaults_and_zero_turns_it_off() {
        let lod = |t: &str| with(t).unwrap().lod;
        let default = Lod {
            min_pixels: d::LOD_MIN_PIXELS,
            band: d::LOD_BAND,
        };
        assert_eq!((d::LOD_MIN_PIXELS, d::LOD_BAND), (1.0, 2.0));
        assert_eq!(lod(""), default);
        assert_eq!(lod("[lod]\n"), default);
        assert!(default.is_on());
        let l = lod("[lod]\nmin_pixels = 3\n");
        assert_eq!((l.min_pixels, l.band), (3.0, 2.0));
        let l = lod("[lod]\nband = 1\n");
        assert_eq!((l.min_pixels, l.band), (1.0, 1.0));
        let l = lod("[lod]\nmin_pixels = 0\nband = 4.5\n");
        assert_eq!((l.min_pixels, l.band, l.is_on()), (0.0, 4.5, false));
    }

    #[test]
    fn the_display_takes_its_defaults_and_reads_view_and_exposure() {
        let d = |tables: &str| with(tables).unwrap().display;
        assert_eq!(d(""), Display::default());
        assert_eq!(
            (Display::default().view, Display::default().exposure_stops),
            (ViewTransform::Standard, 0.0)
        );
        assert_eq!(d("[image]\nwidth = 4\n"), Display::default());
        assert_eq!(
            d("[image]\nview = \"agx\"\nexposure = -1.5\n"),
            Display {
                view: ViewTransform::Agx,
                exposure_stops: -1.5
            }
        );
        assert_eq!(
            d("[image]\nview = \"standard\"\nexposure = 2\n").exposure_stops,
            2.0
        );
        for (table, key, says) in [
            ("view = \"filmic\"", "image.view", "\"standard\", \"agx\""),
            ("view = 1", "image.view", "\"standard\", \"agx\""),
            ("exposure = 65", "image.exposure", "[-64, 64] stops"),
            ("exposure = -1e3", "image.exposure", "[-64, 64] stops"),
            ("exposure = nan", "image.exposure", "finite"),
            ("exposure = \"+1\"", "image.exposure", "a number"),
        ] {
            let e = with(&format!("[image]\n{table}\n")).unwrap_err();
            assert_eq!((e.key.as_str(), e.line), (key, Some(6)), "{e}");
            assert!(e.message.contains(says), "{e}");
        }
    }

    #[test]
    fn bad_lod_keys_are_named() {
        let e = with("[lod]\nmin_pixels = -0.5\n").unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("lod.min_pixels", Some(6)));
        assert!(
            e.message.contains("expected a number >= 0, found -0.5"),
            "{e}"
        );
        for (band, found) in [("0.99", "found 0.99"), ("0", "found 0"), ("-2", "found -2")] {
            let e = with(&format!("[lod]\nband = {band}\n")).unwrap_err();
            assert_eq!(e.key, "lod.band", "{e}");
            assert!(
                e.message.contains(">= 1") && e.message.contains(found),
                "{e}"
            );
        }
        let e = with("[lod]\nband = inf\n").unwrap_err();
        assert_eq!(e.key, "lod.band", "{e}");
        let e = with("[lod]\nmin_pixels = nan\n").unwrap_err();
        assert_eq!(e.key, "lod.min_pixels", "{e}");
        let e = with("[lod]\nmin_pixels = 1\nmax_pixels = 4\n").unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("lod.max_pixels", Some(7)));
        assert!(e.message.contains("unknown key `max_pixels`"), "{e}");
        let e = with("[lod]\nband = \"wide\"\n").unwrap_err();
        assert!(e.message.contains("expected a number"), "{e}");
    }

    fn light(keys: &str) -> Result<Light, InputError> {
        Ok(with(&format!("[[light]]\nintensity = [1, 1, 1]\n{keys}"))?.lights[0])
    }

    #[test]
    fn lights_take_their_size_or_the_default() {
        let point = "kind = \"point\"\nposition = [0, 2, 0]\n";
        let sun = "kind = \"directional\"\ndirection = [0, -1, 0]\n";
        assert!(matches!(
            light(point).unwrap(),
            Light::Point { radius: None, .. }
        ));
        assert!(matches!(
            light(sun).unwrap(),
            Light::Directional {
                angle_deg: None,
                ..
            }
        ));
        assert!(matches!(
            light(&format!("{point}radius = 0.25\n")).unwrap(),
            Light::Point {
                radius: Some(0.25),
                ..
            }
        ));
        for a in [0.27, 90.0] {
            assert!(matches!(
                light(&format!("{sun}angle = {a}\n")).unwrap(),
                Light::Directional { angle_deg: Some(x), .. } if x == a
            ));
        }
    }

    #[test]
    fn bad_light_sizes_are_named() {
        let point = "kind = \"point\"\nposition = [0, 2, 0]\n";
        let sun = "kind = \"directional\"\ndirection = [0, -1, 0]\n";
        for a in ["0", "-1", "90.5", "nan", "inf"] {
            let e = light(&format!("{sun}angle = {a}\n")).unwrap_err();
            assert_eq!(
                (e.file.as_str(), e.key.as_str()),
                ("v.toml", "light[0].angle"),
                "{e}"
            );
            assert!(e.line.is_some(), "{e}");
            if !["nan", "inf"].contains(&a) {
                assert!(e.message.contains("(0, 90] degrees"), "{e}");
            }
        }
        for r in ["0", "-0.5", "inf"] {
            let e = light(&format!("{point}radius = {r}\n")).unwrap_err();
            assert_eq!(e.key, "light[0].radius", "{e}");
            if r != "inf" {
                assert!(e.message.contains("radius > 0"), "{e}");
            }
        }
        let e = light(&format!("{point}angle = 1\n")).unwrap_err();
        assert_eq!((e.key.as_str(), e.line), ("light[0].angle", Some(9)), "{e}");
        assert!(e.message.contains("for directional lights"), "{e}");
        let e = light(&format!("{sun}radius = 1\n")).unwrap_err();
        assert_eq!(
            (e.key.as_str(), e.line),
            ("light[0].radius", Some(9)),
            "{e}"
        );
        assert!(e.message.contains("for point lights"), "{e}");
    }

    /// `[[camera.key]]` tables after [`CAMERA`].
    fn keys(keys: &[&str]) -> Result<View, InputError> {
        with(
            &keys
                .iter()
                .map(|k| format!("[[camera.key]]\n{k}"))
                .collect::<String>(),
        )
    }

    #[test]
    fn camera_keys_read_in_order_and_look_at_carries_over() {
        assert!(with("").unwrap().camera_keys.is_empty());
        let v = keys(&[
            "frame = 10\nposition = [0, 1, 5]\n",
            "frame = 20\nposition = [1, 1, 5]\nlook_at = [1, 0, 0]\n",
            "frame = 21\nposition = [2, 1, 5]\n",
        ])
        .unwrap();
        let got: Vec<(u32, Vec3, Vec3)> = v
            .camera_keys
            .iter()
            .map(|k| (k.frame, k.position, k.look_at))
            .collect();
        assert_eq!(
            got,
            [
                (10, Vec3::new(0.0, 1.0, 5.0), Vec3::zeros()),
                (20, Vec3::new(1.0, 1.0, 5.0), Vec3::new(1.0, 0.0, 0.0)),
                (21, Vec3::new(2.0, 1.0, 5.0), Vec3::new(1.0, 0.0, 0.0)),
            ]
        );
    }

    #[test]
    fn bad_camera_keys_are_named() {
        let e = keys(&["frame = 0\nposition = [0, 1, 5]\n"]).unwrap_err();
        assert_eq!(e.key, "camera.key[0].frame", "{e}");
        assert!(e.message.contains("expected a frame after 0"), "{e}");
        assert!(e.message.contains("frame 0 is `camera` itself"), "{e}");
        for second in [5, 10] {
            let e = keys(&[
                "frame = 10\nposition = [0, 1, 5]\n",
                &format!("frame = {second}\nposition = [0, 2, 5]\n"),
            ])
            .unwrap_err();
            assert_eq!((e.key.as_str(), e.line), ("camera.key[1].frame", Some(9)));
            assert!(
                e.message.contains("expected a frame after 10 (")
                    && e.message.contains(&format!("found {second}")),
                "{e}"
            );
        }
        let e = keys(&["frame = 3\n"]).unwrap_err();
        assert_eq!(e.key, "camera.key[0].position", "{e}");
        assert!(e.message.contains("missing required key `position`"), "{e}");
        let e = keys(&["position = [0, 1, 5]\n"]).unwrap_err();
        assert_eq!(e.key, "camera.key[0].frame", "{e}");
        let e = keys(&["frame = -1\nposition = [0, 1, 5]\n"]).unwrap_err();
        assert_eq!(e.key, "camera.key[0].frame", "{e}");
        for (key, what) in [
            ("position = [0, 0, 0]\n", "look_at equals position"),
            ("position = [0, 7, 0]\n", "parallel to `camera.up`"),
        ] {
            let e = keys(&[&format!("frame = 4\n{key}")]).unwrap_err();
            assert_eq!(e.key, "camera.key[0]", "{e}");
            assert!(e.message.contains(what), "{e}");
        }
        let e = keys(&["frame = 4\nposition = [0, 1, 5]\nfov_y_deg = 20\n"]).unwrap_err();
        assert_eq!(e.key, "camera.key[0].fov_y_deg", "{e}");
        assert!(e.message.contains("unknown key"), "{e}");
    }

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).norm() <= 1e-12 * (1.0 + b.norm())
    }

    #[test]
    fn at_frame_holds_before_and_after_the_keys_and_is_each_key_at_its_frame() {
        // `camera` at frame 0: position [0, 0, 1], looking at the origin.
        let v = keys(&[
            "frame = 10\nposition = [0, 3, 4]\nlook_at = [0, 1, 0]\n",
            "frame = 30\nposition = [8, 1, 6]\n",
        ])
        .unwrap();
        let at = |f: u32| {
            let c = v.at_frame(f).camera;
            (c.position, c.look_at)
        };
        assert_eq!(at(0), (v.camera.position, v.camera.look_at));
        assert_eq!(at(0), (Vec3::new(0.0, 0.0, 1.0), Vec3::zeros()));
        for (k, key) in v.camera_keys.iter().enumerate() {
            assert_eq!(at(key.frame), (key.position, key.look_at), "key {k}");
        }
        for f in [31, 1000, u32::MAX] {
            assert_eq!(at(f), (Vec3::new(8.0, 1.0, 6.0), Vec3::new(0.0, 1.0, 0.0)));
        }
        // Only the camera moves; the rest of the view is the same.
        let mut moved = v.at_frame(20);
        moved.camera = v.camera;
        assert_eq!(moved, v);
        // No keys: every frame is `camera`.
        let still = with("").unwrap();
        assert_eq!(still.at_frame(7), still);
        // Exactly, also where a blend would round: a camera off the axes, keys at
        // consecutive frames.
        let v = View::parse(
            "format = \"foam.view/1\"\n[camera]\nposition = [0.3, 0.7, 1.1]\nlook_at = [0.1, 0.2, 0]\n\
             [[camera.key]]\nframe = 1\nposition = [0.7, 0.3, 2.9]\n\
             [[camera.key]]\nframe = 2\nposition = [1.3, 0.1, 0.9]\nlook_at = [0.3, 0.1, 0.7]\n",
            "v.toml",
        )
        .unwrap();
        assert_eq!(v.at_frame(0).camera, v.camera);
        for key in &v.camera_keys {
            let c = v.at_frame(key.frame).camera;
            assert_eq!((c.position, c.look_at), (key.position, key.look_at));
        }
    }

    #[test]
    fn half_way_the_look_at_is_the_midpoint_and_the_distance_the_geometric_mean() {
        // Distances from the point looked at: 1 (`camera`), 16 and 4, in three directions.
        let v = keys(&[
            "frame = 10\nposition = [11.6, 1, 12.8]\nlook_at = [2, 1, 0]\n",
            "frame = 30\nposition = [2, 1, 4]\nlook_at = [2, 1, 0]\n",
        ])
        .unwrap();
        let dist = |c: &Camera| (c.position - c.look_at).norm();
        let [a, b] = [v.camera_keys[0], v.camera_keys[1]];
        for (f, from, to) in [
            (5, (v.camera.position, v.camera.look_at), a),
            (20, (a.position, a.look_at), b),
        ] {
            let c = v.at_frame(f).camera;
            let mid = (from.1 + to.look_at) / 2.0;
            assert!(close(c.look_at, mid), "frame {f}: {} {mid}", c.look_at);
            let want = ((from.0 - from.1).norm() * (to.position - to.look_at).norm()).sqrt();
            assert!(
                (dist(&c) - want).abs() < 1e-12 * want,
                "frame {f}: {} {want}",
                dist(&c)
            );
            // The offset points half way between the two keys' directions.
            let dir = (from.0 - from.1).normalize() + (to.position - to.look_at).normalize();
            assert!(
                close((c.position - c.look_at).normalize(), dir.normalize()),
                "frame {f}"
            );
        }
        assert!((dist(&v.at_frame(5).camera) - 4.0).abs() < 1e-12);
        assert!((dist(&v.at_frame(20).camera) - 8.0).abs() < 1e-12);
        // A fifth of the way: the distance is 1^(4/5) 16^(1/5), the look_at a fifth of the
        // way from the origin to [2, 1, 0].
        let c = v.at_frame(2).camera;
        assert!(close(c.look_at, Vec3::new(0.4, 0.2, 0.0)), "{}", c.look_at);
        assert!((dist(&c) - 16f64.powf(0.2)).abs() < 1e-12, "{}", dist(&c));
    }

    #[test]
    fn a_key_path_through_up_or_half_a_turn_is_refused() {
        let base =
            "format = \"foam.view/1\"\n[camera]\nposition = [0, 0, 5]\nlook_at = [0, 0, 0]\n";
        // Half a turn: from +z to -z.
        let e = View::parse(
            &format!("{base}[[camera.key]]\nframe = 10\nposition = [0, 0, -5]\n"),
            "v.toml",
        )
        .unwrap_err();
        assert!(e.message.contains("half a turn"), "{e}");
        // Over the top: from +z to behind, by way of +y.
        let e = View::parse(
            &format!("{base}[[camera.key]]\nframe = 10\nposition = [0, 5, -5]\n"),
            "v.toml",
        )
        .unwrap_err();
        assert!(e.message.contains("camera.up"), "{e}");
        // A quarter turn sideways is fine.
        assert!(View::parse(
            &format!("{base}[[camera.key]]\nframe = 10\nposition = [5, 0, 0]\n"),
            "v.toml"
        )
        .is_ok());
    }

    #[test]
    fn adaptive_sampling_reads_and_is_checked() {
        let image = |keys: &str| View::parse(&format!("{CAMERA}[image]\n{keys}"), "v.toml");
        let off = View::parse(CAMERA, "v.toml").unwrap().adaptive;
        assert!(!off.is_on());
        assert_eq!(off, Adaptive::default());
        let v = image("samples = 256\nnoise_threshold = 0.02\nmin_samples = 32\n").unwrap();
        assert_eq!((v.samples, v.adaptive.noise_threshold), (256, 0.02));
        assert_eq!(v.adaptive.min_samples, 32);
        assert!(v.adaptive.is_on());
        for (keys, key, says) in [
            (
                "noise_threshold = -0.1\n",
                "image.noise_threshold",
                "in [0, 1]",
            ),
            (
                "noise_threshold = 2\n",
                "image.noise_threshold",
                "in [0, 1]",
            ),
            ("noise_threshold = nan\n", "image.noise_threshold", "finite"),
            ("min_samples = 1\n", "image.min_samples", "2 to 4096"),
            (
                "samples = 16\nnoise_threshold = 0.01\nmin_samples = 64\n",
                "image.min_samples",
                "exceeds samples = 16",
            ),
        ] {
            let e = image(keys).unwrap_err();
            assert_eq!(e.key, key, "{keys}: {e}");
            assert!(e.message.contains(says), "{keys}: {e}");
            assert!(e.to_string().starts_with("v.toml:"), "{e}");
        }
        // Off, a minimum above the maximum is never used and not refused.
        assert!(image("samples = 4\nmin_samples = 64\n").is_ok());
    }
}
