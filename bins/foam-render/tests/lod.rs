//! Level of detail against the explicit foam (docs/model.md §12): a foam of 204 800
//! bubbles on a floor, seen from so far away that a bubble is under a pixel, rendered by
//! the physical model once with every bubble explicit and once with all of them in the
//! far field's medium. The two images must agree in mean radiance within 5 %, and tile by
//! tile within 5 % beyond which they differ no more than two explicit renders differ
//! from each other.

use foam_core::{BubbleFrame, Rng, Vec3};
use foam_geometry::build_geometry;
use foam_optics::{render, RenderOutput};
use foam_scene::{Scene, Shader, View};

/// A block of `nx × ny × nz` bubbles of radius 0.03 ± 15 % on a jittered cubic lattice
/// of spacing 1.7 r (neighbours overlap: films) on the floor `y = 0`.
fn block(nx: usize, ny: usize, nz: usize) -> BubbleFrame {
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

/// The view from 240 units away (a bubble is 0.8 pixels), turned by `shift` pixels to the
/// right.
fn view(min_pixels: f64, shift: f64) -> View {
    // One pixel at the look-at point: 2 tan(1.1°) × distance / 96.
    let (eye, at) = (Vec3::new(122.0, 115.0, 162.0), Vec3::new(2.0, 0.8, 2.0));
    let pixel = 2.0 * 1.1f64.to_radians().tan() * (at - eye).norm() / 96.0;
    let right = (at - eye).cross(&Vec3::y()).normalize();
    let at = at + right * (shift * pixel);
    View::parse(
        &format!(
            "format = \"foam.view/1\"\n\
             [camera]\nposition = [122.0, 115.0, 162.0]\nlook_at = [{}, {}, {}]\nfov_y_deg = 2.2\n\
             [image]\nwidth = 96\nheight = 96\nsamples = 64\n\
             [[light]]\nkind = \"directional\"\ndirection = [-0.4, -1.0, -0.5]\nintensity = [1.0, 0.97, 0.92]\n\
             [environment]\ncolor = [0.3, 0.32, 0.35]\n\
             [lod]\nmin_pixels = {min_pixels}\n",
            at.x, at.y, at.z
        ),
        "view.toml",
    )
    .unwrap()
}

#[test]
fn a_far_foam_as_medium_matches_its_explicit_render() {
    let frame = block(80, 32, 80);
    assert!(frame.len() >= 200_000);
    let scene = Scene::parse(
        "format = \"foam.scene/1\"\n[[object]]\nname = \"floor\"\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]\n",
        "scene.toml",
        None,
    )
    .unwrap();
    let shader = Shader::parse(
        "format = \"foam.shader/1\"\nmodel = \"physical\"\n[foam]\nplateau_width = 0.004\n[material.floor]\ncolor = [0.2, 0.25, 0.3]\n",
        "shader.toml",
    )
    .unwrap();
    // Two explicit renders, the second a quarter pixel aside: how different two renders
    // of the same explicit foam are (noise, with the film glints of the sun, and
    // sub-pixel structure), the yardstick for the medium's render.
    let explicit_view = view(0.0, 0.0);
    let aside_view = view(0.0, 0.25);
    let lod_view = view(1.0, 0.0);
    let (explicit, st) = build_geometry(&frame, &scene, &explicit_view);
    assert_eq!((st.kept, st.far_field), (frame.len(), 0));
    let (aside, _) = build_geometry(&frame, &scene, &aside_view);
    let (far, st) = build_geometry(&frame, &scene, &lod_view);
    assert_eq!(
        (st.kept, st.far_field),
        (0, frame.len()),
        "every bubble is under a pixel"
    );
    let a = render(&explicit, &explicit_view, &shader, &|_, _| {});
    let a2 = render(&aside, &aside_view, &shader, &|_, _| {});
    let b = render(&far, &lod_view, &shader, &|_, _| {});
    // Where the foam is: pixels whose explicit camera ray met a sphere event.
    let covered: Vec<bool> = (0..a.rgb.len()).map(|i| a.events[i] > 0.5).collect();
    let foam_px = covered.iter().filter(|&&c| c).count();
    assert!(foam_px > 1500, "the foam covers {foam_px} pixels");
    let mean = |img: &RenderOutput| {
        let s: f64 = (0..img.rgb.len())
            .filter(|&i| covered[i])
            .map(|i| radiance(img, i))
            .sum();
        s / foam_px as f64
    };
    let (ma, mb) = (mean(&a), mean(&b));
    println!(
        "foam pixels {foam_px}: explicit {ma:.4}, medium {mb:.4} ({:+.2} %)",
        100.0 * (mb / ma - 1.0)
    );
    assert!((mb / ma - 1.0).abs() < 0.05, "{mb} against {ma}");
    // Tiles of 8 × 8 pixels that the foam covers at least half of.
    let size = 8;
    let (ta, ta2, tb) = (tiles(&a, size), tiles(&a2, size), tiles(&b, size));
    let foam_tiles = tiles_covered(&covered, a.width, a.height, size);
    let (mut excess, mut noise) = (0.0, 0.0);
    for &k in &foam_tiles {
        let explicit = 0.5 * (ta[k] + ta2[k]);
        excess += ((tb[k] - explicit).abs() - 0.05 * explicit)
            .max(0.0)
            .powi(2);
        noise += (0.5 * (ta[k] - ta2[k])).powi(2);
    }
    let n = foam_tiles.len() as f64;
    let (excess, noise) = ((excess / n).sqrt(), (noise / n).sqrt());
    println!(
        "{} foam tiles: RMS of the medium's difference beyond 5 % {excess:.4}, RMS noise of the explicit renders {noise:.4}",
        foam_tiles.len()
    );
    assert!(foam_tiles.len() >= 20);
    assert!(
        excess <= 2.0 * noise,
        "tiles differ beyond 5 % by {excess:.4} (RMS), the explicit renders' noise is {noise:.4}"
    );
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
