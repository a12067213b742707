//! Writes a synthetic frame for timing and trying foam-render without a simulation:
//! `DIR/geom.parquet` (foam.geometry/1: [`foam_testkit::synthetic::jammed_foam`], a jammed
//! foam cut flat by a visible floor named "floor"), `DIR/view.toml` (the matching
//! [`foam_testkit::synthetic::foam_view`]) and `DIR/shader.toml` (kueck2002, defaults).
//!
//! `cargo run --release -p foam-render --example synthetic_inputs -- DIR [bubbles] [width]
//! [height] [samples]` (defaults: 3000 bubbles, 800×630, 4 samples), then
//! `foam-render --geom DIR/geom.parquet --view DIR/view.toml --shader DIR/shader.toml
//! --out DIR/frame.png --exr DIR/frame.exr`.

use foam_formats::geometry::{write_geometry, GeometryMeta};
use foam_scene::Light;
use foam_testkit::synthetic::{foam_view, jammed_foam};
use std::fmt::Write;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let dir = PathBuf::from(
        args.next()
            .ok_or_else(|| anyhow::anyhow!("usage: DIR [bubbles] [width] [height] [samples]"))?,
    );
    let nums: Vec<u64> = args
        .map(|a| a.parse().map_err(|_| anyhow::anyhow!("not a number: {a}")))
        .collect::<anyhow::Result<_>>()?;
    let arg = |i: usize, d: u64| nums.get(i).copied().unwrap_or(d);
    let (bubbles, w, h, spp) = (arg(0, 3000), arg(1, 800), arg(2, 630), arg(3, 4));
    std::fs::create_dir_all(&dir)?;
    let v = foam_view(w as u32, h as u32, spp as u32);
    let c = &v.camera;
    let xyz = |p: &foam_core::Vec3| format!("[{:?}, {:?}, {:?}]", p.x, p.y, p.z);
    let rgb = |c: &[f64; 3]| format!("[{:?}, {:?}, {:?}]", c[0], c[1], c[2]);
    let mut view = format!(
        "format = \"foam.view/1\"\n\n[camera]\nposition = {}\nlook_at = {}\nup = {}\n\
         fov_y_deg = {:?}\n\n[image]\nwidth = {w}\nheight = {h}\nsamples = {spp}\n",
        xyz(&c.position),
        xyz(&c.look_at),
        xyz(&c.up),
        c.fov_y_deg
    );
    for l in &v.lights {
        match l {
            Light::Point {
                position,
                intensity,
                ..
            } => write!(
                view,
                "\n[[light]]\nkind = \"point\"\nposition = {}\nintensity = {}\n",
                xyz(position),
                rgb(intensity)
            )?,
            Light::Directional {
                direction,
                intensity,
                ..
            } => write!(
                view,
                "\n[[light]]\nkind = \"directional\"\ndirection = {}\nintensity = {}\n",
                xyz(direction),
                rgb(intensity)
            )?,
        }
    }
    write!(view, "\n[environment]\ncolor = {}\n", rgb(&v.environment))?;
    std::fs::write(dir.join("view.toml"), &view)?;
    std::fs::write(
        dir.join("shader.toml"),
        "format = \"foam.shader/1\"\nmodel = \"kueck2002\"\n\n[material.floor]\ncolor = [0.55, 0.5, 0.45]\n",
    )?;
    let meta = GeometryMeta {
        producer: "foam-render synthetic_inputs example".into(),
        view_hash: foam_formats::meta::content_hash(view.as_bytes()),
        ..Default::default()
    };
    write_geometry(
        &dir.join("geom.parquet"),
        &jammed_foam(bubbles as usize, 7),
        &meta,
    )?;
    println!(
        "wrote {}/{{geom.parquet,view.toml,shader.toml}}",
        dir.display()
    );
    Ok(())
}
