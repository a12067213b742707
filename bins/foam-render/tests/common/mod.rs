//! What the level-of-detail agreement test and the `lod_table` example share: a far
//! foam block, its views, and the comparison of a render with level of detail against two
//! explicit renders.
#![allow(dead_code)] // each user takes a part

use foam_core::{BubbleFrame, Rng, Vec3};
use foam_geometry::build_geometry;
use foam_optics::{render, RenderOutput};
use foam_scene::{Scene, Shader, View};

/// A block of `nx × ny × nz` bubbles of radius 0.03 ± 15 % on a jittered cubic lattice
/// of spacing 1.7 r (neighbours overlap: films) on the floor `y = 0`.
pub fn block(nx: usize, ny: usize, nz: usize) -> BubbleFrame {
    let (r, h) = (0.03, 1.7 * 0.03);
    let mut rng = Rng::seed_from_u64(1);
    let mut f = BubbleFrame::default();
    for l in 0..ny {
        for j in 0..nz {
            for i in 0..nx {
                let jitter = |rng: &mut Rng| rng.uniform(-0.003, 0.003);
                f.pos.push(Vec3::new(
                    i as f64 * h + jitter(&mut rng),
                    r + l as f64 * h + jitter(&mut rng),
                    j as f64 * h + jitter(&mut rng),
                ));
                f.radius.push(r * rng.uniform(0.85, 1.15));
            }
        }
    }
    let n = f.pos.len();
    f.id = (1..=n as u64).collect();
    f.vel = vec![Vec3::zeros(); n];
    f.neighbours = vec![0; n];
    f.contacts = vec![0; n];
    f
}

/// The camera of the far views: `scale` times as far from the block's middle as the
/// base view (240 units, where a bubble is 0.65 pixels across), turned by `shift` pixels
/// to the right; 96 × 96 pixels, a directional light and a grey sky.
pub fn far_view(scale: f64, min_pixels: f64, shift: f64, samples: u32) -> View {
    let at = Vec3::new(2.0, 0.8, 2.0);
    let eye = at + (Vec3::new(122.0, 115.0, 162.0) - at) * scale;
    // One pixel at the look-at point: 2 tan(1.1°) × distance / 96.
    let pixel = 2.0 * 1.1f64.to_radians().tan() * (at - eye).norm() / 96.0;
    let right = (at - eye).cross(&Vec3::y()).normalize();
    let at = at + right * (shift * pixel);
    View::parse(
        &format!(
            "format = \"foam.view/1\"\n\
             [camera]\nposition = [{}, {}, {}]\nlook_at = [{}, {}, {}]\nfov_y_deg = 2.2\n\
             [image]\nwidth = 96\nheight = 96\nsamples = {samples}\n\
             [[light]]\nkind = \"directional\"\ndirection = [-0.4, -1.0, -0.5]\nintensity = [1.0, 0.97, 0.92]\n\
             [environment]\ncolor = [0.3, 0.32, 0.35]\n\
             [lod]\nmin_pixels = {min_pixels}\n",
            eye.x, eye.y, eye.z, at.x, at.y, at.z
        ),
        "view.toml",
    )
    .unwrap()
}

/// The block's floor, a plane at `y = 0`.
pub fn floor_scene() -> Scene {
    Scene::parse(
        "format = \"foam.scene/1\"\n[[object]]\nname = \"floor\"\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]\n",
        "scene.toml",
        None,
    )
    .unwrap()
}

/// The physical model with a border width of 0.004 and a dark blue-grey floor.
pub fn physical_shader() -> Shader {
    Shader::parse(
        "format = \"foam.shader/1\"\nmodel = \"physical\"\n[foam]\nplateau_width = 0.004\n[material.floor]\ncolor = [0.2, 0.25, 0.3]\n",
        "shader.toml",
    )
    .unwrap()
}

/// How a render with level of detail compares with the explicit foam.
#[derive(Clone, Copy, Debug)]
pub struct Agreement {
    /// Pixels where the explicit camera ray met the foam.
    pub foam_pixels: usize,
    /// Mean radiance over them: explicit, and with level of detail.
    pub explicit: f64,
    pub lod: f64,
    /// Bubbles in the far field, and drawn one by one, with level of detail.
    pub far: usize,
    pub kept: usize,
    /// Tiles of 8 × 8 pixels the foam covers at least half of.
    pub tiles: usize,
    /// RMS over those tiles of how much the render with level of detail differs from the
    /// mean of the two explicit ones beyond 5 %.
    pub excess: f64,
    /// RMS over them of half the difference between the two explicit renders (the second
    /// a quarter pixel aside): the noise of their mean.
    pub noise: f64,
    /// Render times, s: one explicit render, and the one with level of detail.
    pub explicit_s: f64,
    pub lod_s: f64,
}

/// Renders `frame` from `far_view(scale, ..)` explicitly (twice, a quarter pixel apart)
/// and with level of detail at `min_pixels`, and compares.
pub fn compare(frame: &BubbleFrame, scale: f64, min_pixels: f64, samples: u32) -> Agreement {
    let (scene, shader) = (floor_scene(), physical_shader());
    let views = [
        far_view(scale, 0.0, 0.0, samples),
        far_view(scale, 0.0, 0.25, samples),
        far_view(scale, min_pixels, 0.0, samples),
    ];
    let mut out = vec![];
    let mut times = vec![];
    let (mut far, mut kept) = (0, 0);
    for v in &views {
        let (g, st) = build_geometry(frame, &scene, v);
        (far, kept) = (st.far_field, st.kept);
        let t = std::time::Instant::now();
        out.push(render(&g, v, &shader, &|_, _| {}));
        times.push(t.elapsed().as_secs_f64());
    }
    let (a, a2, b) = (&out[0], &out[1], &out[2]);
    let covered: Vec<bool> = (0..a.rgb.len()).map(|i| a.events[i] > 0.5).collect();
    let foam_pixels = covered.iter().filter(|&&c| c).count();
    let mean = |img: &RenderOutput| {
        (0..img.rgb.len())
            .filter(|&i| covered[i])
            .map(|i| radiance(img, i))
            .sum::<f64>()
            / foam_pixels.max(1) as f64
    };
    let size = 8;
    let (ta, ta2, tb) = (tiles(a, size), tiles(a2, size), tiles(b, size));
    let foam_tiles = tiles_covered(&covered, a.width, a.height, size);
    let (mut excess, mut noise) = (0.0, 0.0);
    for &k in &foam_tiles {
        let explicit = 0.5 * (ta[k] + ta2[k]);
        excess += ((tb[k] - explicit).abs() - 0.05 * explicit)
            .max(0.0)
            .powi(2);
        noise += (0.5 * (ta[k] - ta2[k])).powi(2);
    }
    let n = foam_tiles.len().max(1) as f64;
    Agreement {
        foam_pixels,
        explicit: mean(a),
        lod: mean(b),
        far,
        kept,
        tiles: foam_tiles.len(),
        excess: (excess / n).sqrt(),
        noise: (noise / n).sqrt(),
        explicit_s: times[0],
        lod_s: times[2],
    }
}

fn radiance(img: &RenderOutput, i: usize) -> f64 {
    img.rgb[i].iter().map(|&c| c as f64).sum::<f64>() / 3.0
}

/// Mean radiance (channel mean) of each `size × size` tile, row by row.
fn tiles(img: &RenderOutput, size: u32) -> Vec<f64> {
    let mut out = vec![];
    for ty in 0..img.height / size {
        for tx in 0..img.width / size {
            let mut s = 0.0;
            for y in ty * size..(ty + 1) * size {
                for x in tx * size..(tx + 1) * size {
                    s += radiance(img, (y * img.width + x) as usize);
                }
            }
            out.push(s / (size * size) as f64);
        }
    }
    out
}

/// The tiles (indices as in [`tiles`]) at least half covered.
fn tiles_covered(covered: &[bool], width: u32, height: u32, size: u32) -> Vec<usize> {
    let mut out = vec![];
    for ty in 0..height / size {
        for tx in 0..width / size {
            let n = (ty * size..(ty + 1) * size)
                .flat_map(|y| (tx * size..(tx + 1) * size).map(move |x| (y * width + x) as usize))
                .filter(|&i| covered[i])
                .count();
            if 2 * n as u32 >= size * size {
                out.push((ty * (width / size) + tx) as usize);
            }
        }
    }
    out
}
