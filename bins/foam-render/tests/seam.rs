//! No seam where level of detail switches (docs/model.md §12), on the shot made for it:
//! `pipelines/foamline`, a foam layer on a liquid with the camera flying in from 300
//! bubble diameters to a close-up. Every frame is simulated, flattened and rendered (at
//! 4 samples a pixel) as the shot's Makefile would, and cut into tiles of 16 × 16 pixels
//! that see the layer. The frame-to-frame change of a tile's radiance where bubbles cross
//! `min_pixels` (the blend band overlaps the range of the tile's projected bubble sizes
//! over the two frames) must be no larger than beside the band or elsewhere in the shot.

use foam_dynamics::Simulation;
use foam_geometry::{build_geometry, Detail};
use foam_optics::camera::PinholeCamera;
use foam_optics::render;
use foam_scene::{Scene, Shader, View};
use std::collections::BTreeMap;
use std::path::PathBuf;

const TILE: u32 = 16;

fn shot() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../pipelines/foamline")
}

/// What one tile of one frame shows: its mean radiance and the projected diameter of a
/// mean bubble at the layer seen through its centre.
#[derive(Clone, Copy)]
struct Tile {
    radiance: f64,
    bubble_px: f64,
}

#[test]
fn the_switch_to_the_far_field_shows_no_jump_in_the_foamline_shot() {
    let dir = shot();
    let scene = Scene::from_file(&dir.join("scene.toml")).unwrap();
    let mut view = View::from_file(&dir.join("view.toml")).unwrap();
    view.samples = 4;
    let shader = Shader::from_file(&dir.join("shader.toml")).unwrap();
    assert!(view.lod.is_on());
    let (lo, hi) = (view.lod.min_pixels, view.lod.min_pixels * view.lod.band);
    let mut sim = Simulation::new(&scene, BTreeMap::new()).unwrap();
    // Per frame, the tiles that see the layer (by tile index).
    let mut frames: Vec<BTreeMap<usize, Tile>> = vec![];
    while !sim.is_done() {
        let bubbles = sim.next_frame().unwrap();
        let v = view.at_frame(bubbles.frame);
        let (geom, _) = build_geometry(&bubbles, &scene, &v);
        let img = render(&geom, &v, &shader, &|_, _| {});
        // The layer: the box of the bubbles' centres, seen at its mean height.
        let (mut lo_xz, mut hi_xz) = ([f64::MAX; 2], [f64::MIN; 2]);
        let mut y = 0.0;
        for p in &bubbles.pos {
            for (k, a) in [0, 2].into_iter().enumerate() {
                lo_xz[k] = lo_xz[k].min(p[a]);
                hi_xz[k] = hi_xz[k].max(p[a]);
            }
            y += p.y / bubbles.len() as f64;
        }
        let mean_r = bubbles.radius.iter().sum::<f64>() / bubbles.len() as f64;
        let camera = PinholeCamera::new(&v);
        let detail = Detail::from_view(&v).unwrap();
        // Where the ray through image position (x, y) meets the layer's mean height, if it
        // does inside the layer (a margin of 0.1 inside its edges).
        let on_layer = |px: f64, py: f64| {
            let ray = camera.ray(px, py);
            let t = (y - ray.origin.y) / ray.dir.y;
            let q = ray.at(t);
            (t > 0.0
                && q.x > lo_xz[0] + 0.1
                && q.x < hi_xz[0] - 0.1
                && q.z > lo_xz[1] + 0.1
                && q.z < hi_xz[1] - 0.1)
                .then_some(q)
        };
        let mut tiles = BTreeMap::new();
        let (tw, th) = (v.width / TILE, v.height / TILE);
        for ty in 0..th {
            for tx in 0..tw {
                let (x0, y0) = ((tx * TILE) as f64, (ty * TILE) as f64);
                let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)];
                let t = TILE as f64;
                if !corners
                    .iter()
                    .all(|(a, b)| on_layer(x0 + a * t, y0 + b * t).is_some())
                {
                    continue;
                }
                let centre = on_layer(x0 + t / 2.0, y0 + t / 2.0).unwrap();
                let mut sum = 0.0;
                for py in ty * TILE..(ty + 1) * TILE {
                    for px in tx * TILE..(tx + 1) * TILE {
                        let c = img.rgb[(py * v.width + px) as usize];
                        sum += (c[0] + c[1] + c[2]) as f64 / 3.0;
                    }
                }
                tiles.insert(
                    (ty * tw + tx) as usize,
                    Tile {
                        radiance: sum / (TILE * TILE) as f64,
                        bubble_px: detail.projected_diameter(&centre, mean_r),
                    },
                );
            }
        }
        frames.push(tiles);
    }
    // Relative change of each tile seen in two consecutive frames, by where its bubbles
    // are: crossing the blend band, or on either side of it, within a factor of two (tiles
    // of the same scales, drawn as medium or as bubbles), or further away.
    let (mut switching, mut medium_side, mut bubble_side, mut further) =
        (vec![], vec![], vec![], vec![]);
    for pair in frames.windows(2) {
        for (k, a) in &pair[0] {
            let Some(b) = pair[1].get(k) else { continue };
            let change = (b.radiance - a.radiance).abs() / (0.5 * (a.radiance + b.radiance));
            let (small, large) = (a.bubble_px.min(b.bubble_px), a.bubble_px.max(b.bubble_px));
            if large >= lo && small <= hi {
                switching.push(change);
            } else if large < lo && small >= lo / 2.0 {
                medium_side.push(change);
            } else if small > hi && large <= 2.0 * hi {
                bubble_side.push(change);
            } else {
                further.push(change);
            }
        }
    }
    let stats = |v: &[f64]| {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, (var / n).sqrt())
    };
    let classes = [
        ("crossing the band", &switching),
        ("medium side", &medium_side),
        ("bubble side", &bubble_side),
        ("further", &further),
    ];
    for (name, v) in classes {
        let (m, e) = stats(v);
        println!(
            "frame-to-frame change of tile radiance, {name}: {:.2} % ± {:.2} over {} tile pairs",
            100.0 * m,
            100.0 * e,
            v.len()
        );
    }
    for (name, v) in classes {
        assert!(v.len() >= 50, "only {} tile pairs {name}", v.len());
    }
    let (ms, es) = stats(&switching);
    let (mm, em) = stats(&medium_side);
    let (mb, eb) = stats(&bubble_side);
    let (mf, ef) = stats(&further);
    // No larger than on the side of it that changes more, nor than elsewhere in the shot.
    let (side, side_e) = if mm > mb { (mm, em) } else { (mb, eb) };
    assert!(
        ms <= side + 3.0 * (es * es + side_e * side_e).sqrt(),
        "tiles change more where bubbles cross min_pixels ({ms}) than beside it ({side})"
    );
    assert!(
        ms <= mf + 3.0 * (es * es + ef * ef).sqrt(),
        "tiles change more where bubbles cross min_pixels ({ms}) than elsewhere ({mf})"
    );
}
