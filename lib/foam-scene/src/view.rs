//! `view.toml` (`foam.view/1`): camera, image, lights and environment. Read by both the
//! geometry stage (for culling) and the renderer, through this one parser.

use crate::reader::{check_format, Doc, Table};
use crate::{defaults as d, InputError};
use foam_core::Vec3;
use std::path::Path;

pub const FORMAT: &str = "foam.view/1";

#[derive(Clone, Debug, PartialEq)]
pub struct View {
    pub camera: Camera,
    pub width: u32,
    pub height: u32,
    /// Samples per pixel.
    pub samples: u32,
    pub lights: Vec<Light>,
    /// Linear RGB seen where rays leave the scene.
    pub environment: [f64; 3],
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

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Light {
    Point {
        position: Vec3,
        intensity: [f64; 3],
    },
    /// `direction` is the way the light travels (unit).
    Directional {
        direction: Vec3,
        intensity: [f64; 3],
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

    pub fn parse(text: &str, file: &str) -> Result<View, InputError> {
        View::read(&Doc::new(file, text))
    }

    /// Reads a view from `doc`; a [`Doc::with_key_log`] records the keys asked.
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
        cam.finish()?;
        let (mut width, mut height, mut samples) = (d::WIDTH, d::HEIGHT, d::SAMPLES);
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
            lights.push(match kind {
                K::Point => Light::Point {
                    position: t.req("position", "the light's position [x, y, z]", |v| v.vec3())?,
                    intensity,
                },
                K::Directional => Light::Directional {
                    direction: t.req(
                        "direction",
                        "the direction the light travels [x, y, z]",
                        |v| v.direction(),
                    )?,
                    intensity,
                },
            });
            t.finish()?;
        }
        let environment = match root.table("environment")? {
            Some(t) => {
                let c = t.opt("color", |v| v.rgb())?.unwrap_or(d::ENVIRONMENT);
                t.finish()?;
                c
            }
            None => d::ENVIRONMENT,
        };
        root.finish()?;
        Ok(View {
            camera,
            width,
            height,
            samples,
            lights,
            environment,
        })
    }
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
}
