//! Level of detail (docs/model.md §12): bubbles too small on screen to draw one by one go
//! to the far field, a sparse grid of cells that the renderer turns into a scattering
//! medium.
//!
//! A bubble goes to the far field when its projected diameter is below `min_pixels`
//! times `band^u`, where `u` in `[0, 1)` is a fixed draw from the bubble's id
//! ([`draw`]): below `min_pixels` every bubble is in the medium, above
//! `band * min_pixels` none is, and in between a share that grows smoothly as the camera
//! moves away. Each bubble switches once, at its own distance, so a travelling camera sees
//! the foam turn into medium a few bubbles at a time, never a whole region at once.

use foam_core::{mix64, unit_f64, FarCell, FarField, Vec3, GOLDEN_GAMMA};
use foam_scene::{Lod, View};

/// What decides, for one view, which bubbles go to the far field.
#[derive(Clone, Copy, Debug)]
pub struct Detail {
    eye: Vec3,
    forward: Vec3,
    /// Pixels per unit of size at unit distance along the view axis.
    focal_px: f64,
    lod: Lod,
}

impl Detail {
    /// `None` when the view turns level of detail off (`[lod] min_pixels = 0`).
    pub fn from_view(view: &View) -> Option<Detail> {
        view.lod.is_on().then(|| {
            let f = view.camera.frame(view.width, view.height);
            Detail {
                eye: f.eye,
                forward: f.forward,
                focal_px: view.height as f64 / (2.0 * f.tan_half_y),
                lod: view.lod,
            }
        })
    }

    /// The diameter, in pixels, of a sphere of radius `r` at `c` near the image centre;
    /// infinite for one that reaches the camera's plane.
    pub fn projected_diameter(&self, c: &Vec3, r: f64) -> f64 {
        let z = (c - self.eye).dot(&self.forward);
        if z <= r {
            f64::INFINITY
        } else {
            2.0 * r * self.focal_px / z
        }
    }

    /// Bubble `id` at `c` with radius `r` is drawn as part of the medium.
    pub fn is_far(&self, id: u64, c: &Vec3, r: f64) -> bool {
        self.projected_diameter(c, r) < self.lod.min_pixels * self.lod.band.powf(draw(id))
    }
}

/// A number in `[0, 1)` fixed by `id` alone (SplitMix64's finaliser): where in the blend
/// band the bubble switches.
pub fn draw(id: u64) -> f64 {
    unit_f64(mix64(id.wrapping_add(GOLDEN_GAMMA)))
}

/// The far field's cell edge for a frame whose bubbles have these radii: twice the mean
/// diameter, rounded to a power of two so that a foam whose sizes drift slowly (aging)
/// keeps the same grid from frame to frame. `None` without bubbles.
pub fn cell_size(radii: &[f64]) -> Option<f64> {
    if radii.is_empty() {
        return None;
    }
    let mean_diameter = 2.0 * radii.iter().sum::<f64>() / radii.len() as f64;
    Some((2.0 * mean_diameter).log2().round().exp2())
}

/// The index of the cell of edge `h` that holds `c`; `None` beyond the grid's range (more
/// than 2³¹ cells from the origin on some axis), where [`crate::build_geometry`] keeps
/// bubbles explicit.
pub fn cell_of(c: &Vec3, h: f64) -> Option<[i32; 3]> {
    let cell = |x: f64| {
        let k = (x / h).floor();
        (k >= i32::MIN as f64 && k <= i32::MAX as f64).then_some(k as i32)
    };
    Some([cell(c.x)?, cell(c.y)?, cell(c.z)?])
}

/// The far field of `bubbles` (centre and radius each) on cells of edge `h`: each bubble
/// counts in the cell that holds its centre ([`cell_of`]; one beyond the grid's range is
/// left out). The result does not depend on the order of `bubbles` beyond the rounding of
/// sums, which run in that order; cells come sorted.
pub fn far_field(bubbles: &[(Vec3, f64)], h: f64) -> FarField {
    let mut keyed: Vec<([i32; 3], f64)> = bubbles
        .iter()
        .filter_map(|(c, r)| Some((cell_of(c, h)?, 2.0 * r)))
        .collect();
    // Stable: bubbles of one cell keep their order, so the sums do too.
    keyed.sort_by_key(|(k, _)| *k);
    let volume = h * h * h;
    let mut cells: Vec<FarCell> = vec![];
    let mut sums = (0u32, 0.0f64, 0.0f64);
    let mut flush = |index: [i32; 3], (n, d2, d3): (u32, f64, f64)| {
        cells.push(FarCell {
            index,
            bubbles: n,
            volume_fraction: std::f64::consts::PI / 6.0 * d3 / volume,
            sauter_diameter: d3 / d2,
        })
    };
    for (i, (k, d)) in keyed.iter().enumerate() {
        sums = (sums.0 + 1, sums.1 + d * d, sums.2 + d * d * d);
        if keyed.get(i + 1).is_none_or(|(next, _)| next != k) {
            flush(*k, sums);
            sums = (0, 0.0, 0.0);
        }
    }
    FarField {
        cell_size: h,
        cells,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(lod: &str) -> View {
        View::parse(
            &format!(
                "format = \"foam.view/1\"\n[camera]\nposition = [0, 0, 10]\nlook_at = [0, 0, 0]\nfov_y_deg = 40\n[image]\nwidth = 200\nheight = 100\n{lod}"
            ),
            "v.toml",
        )
        .unwrap()
    }

    #[test]
    fn projected_size_follows_the_pinhole() {
        let d = Detail::from_view(&view("")).unwrap();
        // 100 px over 2 tan(20°) at distance 10: a sphere of diameter 1 covers
        // 100 / (2 * 10 * tan 20°) px.
        let want = 100.0 / (20.0 * 20f64.to_radians().tan());
        let got = d.projected_diameter(&Vec3::zeros(), 0.5);
        assert!((got - want).abs() < 1e-12 * want, "{got} {want}");
        // Twice as far, half as big; at the camera, infinite.
        let far = d.projected_diameter(&Vec3::new(0.0, 0.0, -10.0), 0.5);
        assert!((far - want / 2.0).abs() < 1e-12 * want);
        assert!(d
            .projected_diameter(&Vec3::new(0.0, 0.0, 10.2), 0.5)
            .is_infinite());
        assert!(Detail::from_view(&view("[lod]\nmin_pixels = 0\n")).is_none());
    }

    #[test]
    fn the_blend_band_switches_a_growing_share_of_bubbles() {
        let d = Detail::from_view(&view("[lod]\nmin_pixels = 2\nband = 3\n")).unwrap();
        let share = |px: f64| {
            // A bubble whose projected diameter is px pixels at the origin.
            let r = px / d.projected_diameter(&Vec3::zeros(), 1.0);
            (0..20_000u64)
                .filter(|&id| d.is_far(id, &Vec3::zeros(), r))
                .count() as f64
                / 20_000.0
        };
        assert_eq!(share(1.99), 1.0);
        assert_eq!(share(6.01), 0.0);
        // log-uniform in the band: at 2 * 3^(1/2) px, half.
        let mid = share(2.0 * 3f64.sqrt());
        assert!((mid - 0.5).abs() < 0.02, "{mid}");
        let mut last = 1.0;
        for k in 1..10 {
            let s = share(2.0 * 3f64.powf(k as f64 / 10.0));
            assert!(s <= last, "the share falls as bubbles grow");
            last = s;
        }
    }

    #[test]
    fn cells_hold_the_counts_volumes_and_sauter_diameters_of_their_bubbles() {
        let b = [
            (Vec3::new(0.1, 0.1, 0.1), 0.1),
            (Vec3::new(0.9, 0.5, 0.2), 0.2),
            (Vec3::new(-0.1, 0.5, 0.2), 0.1),
            (Vec3::new(1.1, 0.5, 0.2), 0.3),
        ];
        let f = far_field(&b, 1.0);
        let idx: Vec<[i32; 3]> = f.cells.iter().map(|c| c.index).collect();
        assert_eq!(idx, vec![[-1, 0, 0], [0, 0, 0], [1, 0, 0]]);
        let c = &f.cells[1];
        assert_eq!(c.bubbles, 2);
        let (d3, d2) = (0.2f64.powi(3) + 0.4f64.powi(3), 0.04 + 0.16);
        assert!((c.volume_fraction - std::f64::consts::PI / 6.0 * d3).abs() < 1e-15);
        assert!((c.sauter_diameter - d3 / d2).abs() < 1e-15);
        assert!((c.area_density() - d2).abs() < 1e-12);
        assert_eq!(cell_size(&[0.1, 0.1]), Some(0.5));
        assert_eq!(cell_size(&[0.13, 0.11]), Some(0.5));
        assert_eq!(cell_size(&[]), None);
    }
}
