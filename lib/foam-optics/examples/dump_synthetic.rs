//! Writes the synthetic benchmark frame as JSON on standard output, so that other
//! renderers (benches/mitsuba_foam.py, benches/embree_crossings.py) trace exactly the same
//! spheres through the same camera:
//! `cargo run --release -p foam-optics --example dump_synthetic -- [BUBBLES] > frame.json`
//! (default 3 000 bubbles; `jammed_foam(BUBBLES, 7)` and `foam_view(800, 630, 1)`, the
//! frames of render_table).
//!
//! Keys: `bubbles` (`[x, y, z, r]` each, in the frame's order), `floor` (a point and the
//! normal of the floor plane that cuts the bubbles reaching below it), `camera`
//! (`position`, `look_at`, `up`, `fov_y_deg` across the image height, `width`, `height`),
//! `lights` (foam's convention: intensity `I` gives an irradiance of `π I` at normal
//! incidence, and point lights do not fall off with distance) and `environment` (constant
//! radiance, linear RGB).

use foam_core::{Shape, Vec3};
use foam_scene::Light;
use foam_testkit::synthetic::{foam_view, jammed_foam};
use std::fmt::Write;

/// `[x, y, z]` with every digit f64 needs to round-trip.
fn vec3(v: &Vec3) -> String {
    format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z)
}

fn rgb(c: &[f64; 3]) -> String {
    format!("[{:?}, {:?}, {:?}]", c[0], c[1], c[2])
}

fn main() {
    let bubbles = match std::env::args().nth(1) {
        None => 3_000,
        Some(a) => match a.parse::<usize>() {
            Ok(n) if n > 0 => n,
            _ => {
                eprintln!("dump_synthetic: BUBBLES must be a positive integer, got {a:?}");
                std::process::exit(2);
            }
        },
    };
    let geom = jammed_foam(bubbles, 7);
    let view = foam_view(800, 630, 1);
    let mut out = String::from("{\n");
    let _ = writeln!(out, "  \"seed\": 7,");
    out.push_str("  \"bubbles\": [\n");
    for (k, (c, r)) in geom.center.iter().zip(&geom.radius).enumerate() {
        let sep = if k + 1 < geom.len() { "," } else { "" };
        let _ = writeln!(out, "    [{:?}, {:?}, {:?}, {:?}]{sep}", c.x, c.y, c.z, r);
    }
    out.push_str("  ],\n");
    let floor = geom
        .objects
        .iter()
        .find_map(|o| match &o.shape {
            Shape::Plane(p) => Some(*p),
            _ => None,
        })
        .expect("the synthetic foam has a floor plane");
    let _ = writeln!(
        out,
        "  \"floor\": {{\"point\": {}, \"normal\": {}}},",
        vec3(&floor.point),
        vec3(&floor.normal)
    );
    let c = &view.camera;
    let _ = writeln!(
        out,
        "  \"camera\": {{\"position\": {}, \"look_at\": {}, \"up\": {}, \"fov_y_deg\": {:?}, \"width\": {}, \"height\": {}}},",
        vec3(&c.position),
        vec3(&c.look_at),
        vec3(&c.up),
        c.fov_y_deg,
        view.width,
        view.height
    );
    out.push_str("  \"lights\": [\n");
    for (k, l) in view.lights.iter().enumerate() {
        let sep = if k + 1 < view.lights.len() { "," } else { "" };
        let _ = match l {
            Light::Point {
                position,
                intensity,
                ..
            } => writeln!(
                out,
                "    {{\"type\": \"point\", \"position\": {}, \"intensity\": {}}}{sep}",
                vec3(position),
                rgb(intensity)
            ),
            Light::Directional {
                direction,
                intensity,
                ..
            } => writeln!(
                out,
                "    {{\"type\": \"directional\", \"direction\": {}, \"intensity\": {}}}{sep}",
                vec3(direction),
                rgb(intensity)
            ),
        };
    }
    out.push_str("  ],\n");
    let _ = writeln!(out, "  \"environment\": {}", rgb(&view.environment));
    out.push_str("}\n");
    print!("{out}");
}
