//! The light that arrives from far away, where a ray leaves the scene: a constant colour
//! (`environment.color` of `view.toml`) or a latitude-longitude HDR map
//! (`environment.map`, scaled by `environment.intensity` and turned by
//! `environment.rotation_deg`).
//!
//! # The map's convention
//!
//! Mitsuba 3's `envmap` with an identity `to_world` (its `direction_to_uv` and texel
//! lookup), so that a map made for Mitsuba lights a foam scene the same way. In the map's
//! own frame, y is up; a direction `d` has the polar angle `θ = atan2(√(x² + z²), y)` from
//! +y and the longitude `φ = atan2(x, -z)`, measured from -z towards +x. On a map of
//! `W × H` texels (row-major, top row first):
//!
//! - row `j`'s centre is at `θ = π j / (H - 1)`: the top row looks straight up (+y), the
//!   bottom row straight down (-y);
//! - column `i`'s centre is at `φ = 2π (i + ½) / W`: the left and right edges of the
//!   image meet along -z, a quarter of the width looks along +x, the middle along +z,
//!   three quarters along -x.
//!
//! A direction's radiance is the bilinear blend of the four texel centres around it,
//! wrapping across the left/right seam and clamped at the poles (the first and last rows
//! are the poles themselves). pbrt-v3's lat-long maps are z-up and pbrt-v4 reads only
//! equal-area square maps, so neither convention would read the same images.
//!
//! `rotation_deg = a` turns the map by `a` degrees about +y, counter-clockwise seen from
//! above (right-handed: at 90°, what the unturned map shows along +x is seen along -z, and
//! +z moves to +x), which is Mitsuba's `<rotate y="1" angle="a"/>` in `to_world`: the
//! world direction `d` sees the map at `R(-a) d`.

use foam_core::Vec3;
use foam_scene::View;
use std::f64::consts::{PI, TAU};

/// A latitude-longitude image of radiance (linear RGB), in the convention of the module
/// documentation. Always at least 1 × 2 texels (a top and a bottom row), every texel
/// finite and >= 0: [`LatLongMap::new`] checks it, so a lookup never has to.
#[derive(Clone, Debug, PartialEq)]
pub struct LatLongMap {
    width: usize,
    height: usize,
    texels: Vec<[f32; 3]>,
}

impl LatLongMap {
    /// A map of `width × height` texels, row-major from the top row. The error says what
    /// is wrong (the caller adds the file).
    pub fn new(width: usize, height: usize, texels: Vec<[f32; 3]>) -> Result<Self, String> {
        if width == 0 || height < 2 {
            return Err(format!(
                "a latitude-longitude map needs at least 1 × 2 texels (a top and a bottom \
                 row), found {width} × {height}"
            ));
        }
        if width.checked_mul(height) != Some(texels.len()) {
            return Err(format!(
                "{width} × {height} texels expected, found {}",
                texels.len()
            ));
        }
        let bad = |t: &[f32; 3]| t.iter().any(|c| !c.is_finite() || *c < 0.0);
        if let Some((k, t)) = texels.iter().enumerate().find(|(_, t)| bad(t)) {
            let what = if t.iter().all(|c| c.is_finite()) {
                "negative"
            } else {
                "not finite"
            };
            return Err(format!(
                "the texel at column {}, row {} (from the top) is {what}: [{:?}, {:?}, {:?}] \
                 (radiance must be finite and >= 0)",
                k % width,
                k / width,
                t[0],
                t[1],
                t[2]
            ));
        }
        Ok(LatLongMap {
            width,
            height,
            texels,
        })
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    /// Row-major from the top row.
    pub fn texels(&self) -> &[[f32; 3]] {
        &self.texels
    }

    /// The direction (map frame, unit) at `column`, `row` in texel units: a texel's centre
    /// at whole numbers.
    pub fn texel_direction(&self, column: f64, row: f64) -> Vec3 {
        let theta = PI * row / (self.height - 1) as f64;
        let phi = TAU * (column + 0.5) / self.width as f64;
        let (sin_t, cos_t) = theta.sin_cos();
        let (sin_p, cos_p) = phi.sin_cos();
        Vec3::new(sin_p * sin_t, cos_t, -cos_p * sin_t)
    }

    /// The cell of texel centres around `d` (map frame; any length but zero): the column
    /// `x0` and row `y0` of its top-left centre (the cell reaches to column `x0 + 1`,
    /// wrapping, and row `y0 + 1`), and where `d` lies in it, `tx` and `ty` in `[0, 1]`.
    /// A NaN direction gives cell 0 (the casts saturate) and NaN fractions, never an
    /// out-of-range index.
    #[inline]
    fn cell(&self, d: &Vec3) -> (usize, usize, f64, f64) {
        let phi = d.x.atan2(-d.z);
        let theta = (d.x * d.x + d.z * d.z).sqrt().atan2(d.y);
        // Texel coordinates: centres at whole numbers.
        let fx = phi * (self.width as f64 / TAU) - 0.5;
        let fy = theta * ((self.height - 1) as f64 / PI);
        let x_floor = fx.floor();
        let x0 = (x_floor as i64).rem_euclid(self.width as i64) as usize;
        let y0 = (fy.floor() as usize).min(self.height - 2);
        (x0, y0, fx - x_floor, fy - y0 as f64)
    }

    /// The radiance towards `d` (map frame; any length but zero), interpolated bilinearly.
    #[inline]
    pub fn lookup(&self, d: &Vec3) -> [f64; 3] {
        let (x0, y0, tx, ty) = self.cell(d);
        let x1 = if x0 + 1 == self.width { 0 } else { x0 + 1 };
        let row0 = y0 * self.width;
        let row1 = row0 + self.width;
        let (a, b) = (self.texels[row0 + x0], self.texels[row0 + x1]);
        let (c, e) = (self.texels[row1 + x0], self.texels[row1 + x1]);
        std::array::from_fn(|k| {
            let top = a[k] as f64 + tx * (b[k] as f64 - a[k] as f64);
            let bottom = c[k] as f64 + tx * (e[k] as f64 - c[k] as f64);
            top + ty * (bottom - top)
        })
    }
}

/// The nine real spherical harmonics of bands 0, 1 and 2 at the unit direction `d`
/// (orthonormal over the sphere; the order of Ramamoorthi & Hanrahan 2001).
#[inline]
fn sh_basis(d: &Vec3) -> [f64; 9] {
    // 1/(2√π), √(3/4π), √(15/4π), √(5/16π), √(15/16π).
    const Y00: f64 = 0.282_094_791_773_878_14;
    const Y1: f64 = 0.488_602_511_902_919_9;
    const Y2: f64 = 1.092_548_430_592_079_2;
    const Y20: f64 = 0.315_391_565_252_520_05;
    const Y22: f64 = 0.546_274_215_296_039_6;
    let (x, y, z) = (d.x, d.y, d.z);
    [
        Y00,
        Y1 * y,
        Y1 * z,
        Y1 * x,
        Y2 * x * y,
        Y2 * y * z,
        Y20 * (3.0 * z * z - 1.0),
        Y2 * x * z,
        Y22 * (x * x - y * y),
    ]
}

/// What the cosine lobe keeps of each band, over π: a Lambertian surface reflects
/// `Σ_l Â_l/π L_lm Y_lm(n)` (Ramamoorthi & Hanrahan 2001: Â = π, 2π/3, π/4).
const SH_COSINE: [f64; 9] = [
    1.0,
    2.0 / 3.0,
    2.0 / 3.0,
    2.0 / 3.0,
    0.25,
    0.25,
    0.25,
    0.25,
    0.25,
];

/// A [`LatLongMap`] as an environment: scaled, turned about +y, with what lookups need
/// computed once.
#[derive(Clone, Debug, PartialEq)]
pub struct MapEnvironment {
    map: LatLongMap,
    intensity: f64,
    rotation_deg: f64,
    /// `sin` and `cos` of the rotation: turning a direction into the map frame is then
    /// four products (the lookup runs on every escaping path).
    sin: f64,
    cos: f64,
    /// The radiance (times `intensity`, map frame) projected on [`sh_basis`].
    sh: [[f64; 3]; 9],
}

impl MapEnvironment {
    /// `map` times `intensity` (>= 0), turned by `rotation_deg` as the module says.
    pub fn new(map: LatLongMap, intensity: f64, rotation_deg: f64) -> Self {
        let (sin, cos) = rotation_deg.to_radians().sin_cos();
        let sh = project_sh(&map, intensity);
        MapEnvironment {
            map,
            intensity,
            rotation_deg,
            sin,
            cos,
            sh,
        }
    }

    pub fn map(&self) -> &LatLongMap {
        &self.map
    }

    pub fn intensity(&self) -> f64 {
        self.intensity
    }

    pub fn rotation_deg(&self) -> f64 {
        self.rotation_deg
    }

    /// The world direction `d` in the map's frame: `R(-rotation) d`.
    #[inline]
    fn to_map_frame(&self, d: &Vec3) -> Vec3 {
        Vec3::new(
            self.cos * d.x - self.sin * d.z,
            d.y,
            self.sin * d.x + self.cos * d.z,
        )
    }

    /// The map-frame direction `d` in the world: `R(rotation) d`.
    #[inline]
    fn to_world(&self, d: &Vec3) -> Vec3 {
        Vec3::new(
            self.cos * d.x + self.sin * d.z,
            d.y,
            -self.sin * d.x + self.cos * d.z,
        )
    }

    #[inline]
    pub fn radiance(&self, dir: &Vec3) -> [f64; 3] {
        self.map
            .lookup(&self.to_map_frame(dir))
            .map(|c| c * self.intensity)
    }

    /// The mean radiance over the sphere.
    pub fn mean(&self) -> [f64; 3] {
        // ∫L Y00 dω · Y00 = ∫L dω / 4π.
        self.sh[0].map(|c| c * sh_basis(&Vec3::y())[0])
    }

    pub fn diffuse(&self, normal: &Vec3) -> [f64; 3] {
        let b = sh_basis(&self.to_map_frame(normal));
        std::array::from_fn(|k| {
            let e: f64 = (0..9).map(|i| SH_COSINE[i] * self.sh[i][k] * b[i]).sum();
            // Nine harmonics can ring below zero behind a small, bright source.
            e.max(0.0)
        })
    }
}

/// `∫ intensity · L(d) Y_i(d) dω` over the sphere, by the texel grid: each texel stands for
/// its longitude slice of the band of polar angles halfway to the next rows (the poles'
/// rows for half bands), so the weights add up to 4π exactly.
fn project_sh(map: &LatLongMap, intensity: f64) -> [[f64; 3]; 9] {
    let (w, h) = (map.width, map.height);
    let d_theta = PI / (h - 1) as f64;
    let columns: Vec<(f64, f64)> = (0..w)
        .map(|i| (TAU * (i as f64 + 0.5) / w as f64).sin_cos())
        .collect();
    let mut sh = [[0.0; 3]; 9];
    for j in 0..h {
        let theta = d_theta * j as f64;
        let lo = (theta - 0.5 * d_theta).max(0.0);
        let hi = (theta + 0.5 * d_theta).min(PI);
        let weight = intensity * (lo.cos() - hi.cos()) * TAU / w as f64;
        let (sin_t, cos_t) = theta.sin_cos();
        let mut row = [[0.0; 3]; 9];
        for (i, &(sin_p, cos_p)) in columns.iter().enumerate() {
            let b = sh_basis(&Vec3::new(sin_p * sin_t, cos_t, -cos_p * sin_t));
            let t = map.texels[j * w + i];
            for (acc, bi) in row.iter_mut().zip(b) {
                for k in 0..3 {
                    acc[k] += t[k] as f64 * bi;
                }
            }
        }
        for (acc, r) in sh.iter_mut().zip(row) {
            for k in 0..3 {
                acc[k] += weight * r[k];
            }
        }
    }
    sh
}

/// A direction drawn from a [`MapDistribution`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapSample {
    /// Unit, in the world (pointing away from the scene).
    pub dir: Vec3,
    /// The environment's radiance along `dir`.
    pub radiance: [f64; 3],
    /// The density of `dir`, per steradian.
    pub pdf: f64,
}

/// Directions drawn where a [`MapEnvironment`] is bright, for next-event estimation (pbrt-v4's
/// `ImageInfiniteLight`: a piecewise-constant 2-D distribution, rows by their marginal,
/// then a column by its row's conditional).
///
/// The pieces are the cells between four texel centres, over which the map's radiance is
/// the bilinear blend of those four (so a texel lights the four cells around it, and a
/// cell whose corners are all black is black throughout and never drawn). A cell's
/// weight is the mean brightness of its corners (the sum of the channels, the measure by
/// which lights are picked) times its solid angle, `(cos θ₀ - cos θ₁) 2π / W` between
/// rows `θ₀` and `θ₁`: the sin θ of the texels' rows, integrated over the cell. Within a
/// cell, `φ` and `cos θ` are uniform. pbrt-v4 draws `θ` uniformly instead, so its density
/// `p(u, v) / (2π² sin θ)` carries a `1 / sin θ` that is infinite at the poles; drawn in
/// `cos θ` the density is constant on each cell, its probability over its solid angle.
///
/// Built once per render (an `f64` per texel): only the physical model draws from it.
#[derive(Clone, Debug)]
pub struct MapDistribution<'a> {
    env: &'a MapEnvironment,
    /// Running sums of the rows' weights, from the top row of cells (`H - 1` rows).
    rows: Vec<f64>,
    /// Running sums of each row's cells' weights, row after row (`W` a row).
    columns: Vec<f64>,
    /// `cos θ` of each row of texel centres (`H`).
    cos_rows: Vec<f64>,
    /// The map's brightness over the sphere: `∫ (L_r + L_g + L_b) dω` by the cells'
    /// weights, times the intensity.
    power: f64,
}

impl<'a> MapDistribution<'a> {
    /// The distribution of `env`; `None` when it is black everywhere (there is nothing to
    /// draw).
    pub fn new(env: &'a MapEnvironment) -> Option<Self> {
        let map = &env.map;
        let (w, h) = (map.width, map.height);
        let cos_rows: Vec<f64> = (0..h)
            .map(|j| (PI * j as f64 / (h - 1) as f64).cos())
            .collect();
        let brightness =
            |j: usize, i: usize| -> f64 { map.texels[j * w + i].iter().map(|&c| c as f64).sum() };
        let mut columns = Vec::with_capacity((h - 1) * w);
        let mut rows = Vec::with_capacity(h - 1);
        let mut total = 0.0;
        for j in 0..h - 1 {
            let solid_angle = (cos_rows[j] - cos_rows[j + 1]) * TAU / w as f64;
            let mut acc = 0.0;
            for i in 0..w {
                let i1 = if i + 1 == w { 0 } else { i + 1 };
                let corners = brightness(j, i)
                    + brightness(j, i1)
                    + brightness(j + 1, i)
                    + brightness(j + 1, i1);
                acc += 0.25 * corners * solid_angle;
                columns.push(acc);
            }
            total += acc;
            rows.push(total);
        }
        if !(total > 0.0 && env.intensity > 0.0) {
            return None;
        }
        Some(MapDistribution {
            env,
            rows,
            columns,
            cos_rows,
            power: total * env.intensity,
        })
    }

    /// `∫ (L_r + L_g + L_b) dω` over the sphere (by the cells' weights).
    pub fn power(&self) -> f64 {
        self.power
    }

    /// A direction drawn with `u1`, `u2` uniform in `[0, 1)`, its radiance and density.
    pub fn sample(&self, u1: f64, u2: f64) -> MapSample {
        let w = self.env.map.width;
        let (j, v) = pick(&self.rows, u1);
        let (i, u) = pick(&self.columns[j * w..(j + 1) * w], u2);
        let cos_t = self.cos_rows[j] + v * (self.cos_rows[j + 1] - self.cos_rows[j]);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let (sin_p, cos_p) = (TAU * (i as f64 + 0.5 + u) / w as f64).sin_cos();
        let dir = self
            .env
            .to_world(&Vec3::new(sin_p * sin_t, cos_t, -cos_p * sin_t));
        MapSample {
            dir,
            radiance: self.env.radiance(&dir),
            pdf: self.cell_pdf(i, j),
        }
    }

    /// The density of [`sample`](Self::sample) towards `dir` (world; any length but
    /// zero), per steradian.
    pub fn pdf(&self, dir: &Vec3) -> f64 {
        let (i, j, _, _) = self.env.map.cell(&self.env.to_map_frame(dir));
        self.cell_pdf(i, j)
    }

    /// The density on cell `i`, `j`: the probability [`pick`] gives its row and then the
    /// cell, over the cell's solid angle.
    fn cell_pdf(&self, i: usize, j: usize) -> f64 {
        let w = self.env.map.width;
        let step = |cdf: &[f64], k: usize| cdf[k] - if k > 0 { cdf[k - 1] } else { 0.0 };
        let row = &self.columns[j * w..(j + 1) * w];
        let p = step(&self.rows, j) / self.rows[self.rows.len() - 1] * step(row, i) / row[w - 1];
        let solid_angle = (self.cos_rows[j] - self.cos_rows[j + 1]) * TAU / w as f64;
        // A row of no weight is never drawn (and its 0/0 would be NaN).
        if p > 0.0 {
            p / solid_angle
        } else {
            0.0
        }
    }
}

/// The entry of the running sums `cdf` (non-decreasing, the last above 0) that `u` in
/// `[0, 1)` falls in, each in proportion to its own weight, and where in it, in `[0, 1)`.
fn pick(cdf: &[f64], u: f64) -> (usize, f64) {
    let total = cdf[cdf.len() - 1];
    let x = u * total;
    // With rounding, `x` may reach the total: then the last entry of any weight.
    let k = cdf
        .partition_point(|&c| c <= x)
        .min(cdf.partition_point(|&c| c < total));
    let lo = if k > 0 { cdf[k - 1] } else { 0.0 };
    let t = (x - lo) / (cdf[k] - lo);
    (k, t.clamp(0.0, 1.0 - f64::EPSILON / 2.0))
}

/// What a ray that leaves the scene sees, as a function of its direction only.
#[derive(Clone, Debug, PartialEq)]
pub struct Environment {
    /// Linear RGB radiance in every direction when there is no map; with a map, the
    /// map's mean radiance (for a caller that needs one colour).
    pub constant: [f64; 3],
    /// The map, when `view.toml` names one.
    pub map: Option<MapEnvironment>,
}

impl Environment {
    /// A uniform environment of radiance `rgb`.
    pub fn uniform(rgb: [f64; 3]) -> Self {
        Environment {
            constant: rgb,
            map: None,
        }
    }

    /// The environment of `map` times `intensity`, turned by `rotation_deg` about +y.
    pub fn with_map(map: LatLongMap, intensity: f64, rotation_deg: f64) -> Self {
        let map = MapEnvironment::new(map, intensity, rotation_deg);
        Environment {
            constant: map.mean(),
            map: Some(map),
        }
    }

    /// The environment `view` asks for. `map` is the image of `view.environment_map`,
    /// loaded by the caller (this crate reads no files), with the view's intensity and
    /// rotation; a map for a view that names none is taken as it is (intensity 1, no
    /// rotation). Without `map`, `view.environment`, the constant colour.
    pub fn from_view(view: &View, map: Option<LatLongMap>) -> Environment {
        match (map, &view.environment_map) {
            (Some(map), Some(m)) => Environment::with_map(map, m.intensity, m.rotation_deg),
            (Some(map), None) => Environment::with_map(map, 1.0, 0.0),
            (None, _) => Environment::uniform(view.environment),
        }
    }

    /// Linear RGB radiance arriving from direction `dir` (pointing away from the scene;
    /// any length but zero).
    #[inline]
    pub fn radiance(&self, dir: &Vec3) -> [f64; 3] {
        match &self.map {
            None => self.constant,
            Some(m) => m.radiance(dir),
        }
    }

    /// The radiance an unoccluded white Lambertian surface with unit normal `normal`
    /// reflects under this environment: its irradiance over π. Uniform: `constant`. With a
    /// map: from the map's nine spherical harmonics of bands 0-2 (Ramamoorthi & Hanrahan
    /// 2001, "An efficient representation for irradiance environment maps": exact for the
    /// smooth part of the light that a cosine lobe sees, within a few per cent otherwise),
    /// clamped at 0.
    pub fn diffuse(&self, normal: &Vec3) -> [f64; 3] {
        match &self.map {
            None => self.constant,
            Some(m) => m.diffuse(normal),
        }
    }

    /// The same radiance in every direction (then a ray's direction does not matter).
    pub fn is_uniform(&self) -> bool {
        self.map.is_none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direction from the documented convention, written out on its own: polar angle
    /// from +y, longitude from -z towards +x (degrees).
    fn dir_deg(theta: f64, phi: f64) -> Vec3 {
        let (t, p) = (theta.to_radians(), phi.to_radians());
        // cos φ along -z plus sin φ along +x, in the horizontal plane.
        Vec3::new(p.sin() * t.sin(), t.cos(), -p.cos() * t.sin())
    }

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() <= tol)
    }

    /// 6 × 5 texels, each `[column, row, 1 if column 5]`: column centres at φ = 30°, 90°,
    /// ..., 330°; rows at θ = 0°, 45°, 90°, 135°, 180°.
    fn index_map() -> LatLongMap {
        let texels = (0..5)
            .flat_map(|j| (0..6).map(move |i| [i as f32, j as f32, (i == 5) as u8 as f32]))
            .collect();
        LatLongMap::new(6, 5, texels).unwrap()
    }

    #[test]
    fn a_uniform_environment_is_the_same_everywhere() {
        let e = Environment::uniform([0.1, 0.2, 0.3]);
        assert!(e.is_uniform());
        assert_eq!(e.radiance(&Vec3::new(0.3, -0.2, 0.9)), [0.1, 0.2, 0.3]);
        assert_eq!(e.diffuse(&Vec3::y()), [0.1, 0.2, 0.3]);
    }

    #[test]
    fn the_map_is_read_in_mitsuba_3s_convention() {
        let e = Environment::with_map(index_map(), 1.0, 0.0);
        assert!(!e.is_uniform());
        let at = |theta: f64, phi: f64| e.radiance(&dir_deg(theta, phi));
        // Straight up is the top row, straight down the bottom row, from any longitude.
        for phi in [0.0, 77.0, 200.0] {
            assert_eq!(at(0.0, phi)[1], 0.0);
            assert_eq!(e.radiance(&Vec3::y())[1], 0.0);
            assert!((at(180.0, phi)[1] - 4.0).abs() < 1e-12);
        }
        assert!((e.radiance(&-Vec3::y())[1] - 4.0).abs() < 1e-12);
        // On the horizon (row 2): +x a quarter of the way across (column 1), -x three
        // quarters (column 4), +z in the middle (between columns 2 and 3), and -z on the
        // seam (half column 5, half column 0).
        assert!(close(e.radiance(&Vec3::x()), [1.0, 2.0, 0.0], 1e-12));
        assert!(close(e.radiance(&-Vec3::x()), [4.0, 2.0, 0.0], 1e-12));
        assert!(close(e.radiance(&Vec3::z()), [2.5, 2.0, 0.0], 1e-12));
        assert!(close(e.radiance(&-Vec3::z()), [2.5, 2.0, 0.5], 1e-12));
        // Every texel centre, by the documented angles, looks up that texel; the length of
        // the direction does not matter.
        for j in 0..5 {
            for i in 0..6 {
                let d = dir_deg(45.0 * j as f64, 30.0 + 60.0 * i as f64);
                let want = [i as f64, j as f64, (i == 5) as u8 as f64];
                // At the poles every column meets: only the row is defined.
                if j == 0 || j == 4 {
                    assert!((e.radiance(&d)[1] - want[1]).abs() < 1e-12);
                    continue;
                }
                assert!(close(e.radiance(&d), want, 1e-12), "texel {i}, {j}");
                assert!(close(e.radiance(&(d * 3.5)), want, 1e-12));
                let m = index_map();
                assert!((m.texel_direction(i as f64, j as f64) - d).norm() < 1e-12);
            }
        }
    }

    #[test]
    fn rotation_turns_the_map_counter_clockwise_seen_from_above() {
        // A marker on the texel the unturned map shows along +x.
        let mut texels = vec![[0.0f32; 3]; 6 * 3];
        texels[6 + 1] = [1.0, 0.0, 0.0];
        // And one along +z, between columns 2 and 3: both, so +z reads it whole.
        texels[6 + 2] = [0.0, 1.0, 0.0];
        texels[6 + 3] = [0.0, 1.0, 0.0];
        let map = LatLongMap::new(6, 3, texels).unwrap();
        let plain = Environment::with_map(map.clone(), 1.0, 0.0);
        assert!(close(plain.radiance(&Vec3::x()), [1.0, 0.0, 0.0], 1e-12));
        assert!(close(plain.radiance(&Vec3::z()), [0.0, 1.0, 0.0], 1e-12));
        // 90°: +x moves to -z and +z to +x (from above, x to the right and -z up: a
        // quarter turn to the left).
        let turned = Environment::with_map(map.clone(), 1.0, 90.0);
        assert!(close(turned.radiance(&-Vec3::z()), [1.0, 0.0, 0.0], 1e-12));
        assert!(close(turned.radiance(&Vec3::x()), [0.0, 1.0, 0.0], 1e-12));
        assert!(close(turned.radiance(&Vec3::z()), [0.0, 0.0, 0.0], 1e-12));
        let back = Environment::with_map(map.clone(), 1.0, -90.0);
        assert!(close(back.radiance(&Vec3::z()), [1.0, 0.0, 0.0], 1e-12));
        // Any angle: the turned map seen along R(a) d is the plain map along d, R(a) the
        // right-handed turn about +y (x' = x cos a + z sin a, z' = -x sin a + z cos a).
        let e = Environment::with_map(index_map(), 1.0, 0.0);
        for a in [37.0f64, -130.0, 400.0] {
            let t = Environment::with_map(index_map(), 1.0, a);
            let (s, c) = a.to_radians().sin_cos();
            for d in [Vec3::new(0.3, 0.4, -0.8), Vec3::new(-0.9, -0.1, 0.2)] {
                let rd = Vec3::new(d.x * c + d.z * s, d.y, -d.x * s + d.z * c);
                assert!(close(t.radiance(&rd), e.radiance(&d), 1e-9), "{a}");
            }
        }
    }

    #[test]
    fn lookups_between_texels_are_bilinear() {
        // 6 × 3: rows at θ = 0°, 90°, 180°; columns at φ = 30°, 90°, ... Values with no
        // pattern, so no blend of other texels could pass for the right one.
        let v: [[f32; 6]; 3] = [
            [3.0, 1.0, 4.0, 1.0, 5.0, 9.0],
            [2.0, 6.0, 5.0, 3.0, 5.0, 8.0],
            [9.0, 7.0, 9.0, 3.0, 2.0, 3.0],
        ];
        let texels = v
            .iter()
            .flat_map(|r| r.iter().map(|&x| [x, 2.0 * x, 0.5]))
            .collect();
        let e = Environment::with_map(LatLongMap::new(6, 3, texels).unwrap(), 2.0, 0.0);
        let at = |theta: f64, phi: f64| e.radiance(&dir_deg(theta, phi))[0];
        let i = 2.0; // intensity
        let tv = |j: usize, c: usize| v[j][c] as f64;
        assert!((at(90.0, 90.0) - i * tv(1, 1)).abs() < 1e-12);
        // Halfway between columns 1 and 2 on the horizon.
        assert!((at(90.0, 120.0) - i * 0.5 * (tv(1, 1) + tv(1, 2))).abs() < 1e-12);
        // A quarter of the way.
        assert!((at(90.0, 105.0) - i * (0.75 * tv(1, 1) + 0.25 * tv(1, 2))).abs() < 1e-12);
        // Halfway up between rows 0 and 1, on column 1.
        assert!((at(45.0, 90.0) - i * 0.5 * (tv(0, 1) + tv(1, 1))).abs() < 1e-12);
        // Between all four, unevenly: 30° down from row 1 towards row 2 (a third), 45°
        // past column 3 towards column 4 (three quarters).
        let want = (2.0 / 3.0) * (0.25 * tv(1, 3) + 0.75 * tv(1, 4))
            + (1.0 / 3.0) * (0.25 * tv(2, 3) + 0.75 * tv(2, 4));
        assert!((at(120.0, 255.0) - i * want).abs() < 1e-12);
        // Every channel, scaled by the intensity.
        let rgb = e.radiance(&dir_deg(90.0, 120.0));
        assert!(close(rgb, [11.0, 22.0, 1.0], 1e-12), "{rgb:?}");
    }

    #[test]
    fn lookups_wrap_across_the_longitude_seam() {
        let e = Environment::with_map(index_map(), 1.0, 0.0);
        let marker = |phi: f64| e.radiance(&dir_deg(90.0, phi));
        // Column 5 sits at φ = 330°, column 0 at 30°: the seam (φ = 0, -z) halfway.
        // 15° short of the seam: three quarters column 5, one quarter column 0.
        let left = marker(-15.0);
        assert!(close(left, [3.75, 2.0, 0.75], 1e-12), "{left:?}");
        let right = marker(15.0);
        assert!(close(right, [1.25, 2.0, 0.25], 1e-12), "{right:?}");
        // And continuous across it.
        let (a, b) = (marker(-1e-7), marker(1e-7));
        assert!(close(a, b, 1e-5), "{a:?} {b:?}");
        assert!(close(marker(345.0), left, 1e-12));
    }

    #[test]
    fn maps_that_cannot_be_lit_are_refused() {
        let e = LatLongMap::new(0, 2, vec![]).unwrap_err();
        assert!(e.contains("0 × 2"), "{e}");
        let e = LatLongMap::new(4, 1, vec![[0.0; 3]; 4]).unwrap_err();
        assert!(e.contains("1 × 2"), "{e}");
        let e = LatLongMap::new(2, 2, vec![[0.0; 3]; 3]).unwrap_err();
        assert!(e.contains("found 3"), "{e}");
        let mut t = vec![[1.0f32; 3]; 6];
        t[5] = [1.0, -0.5, 0.0];
        let e = LatLongMap::new(3, 2, t.clone()).unwrap_err();
        assert!(
            e.contains("column 2, row 1") && e.contains("negative"),
            "{e}"
        );
        t[5] = [1.0, f32::NAN, 0.0];
        let e = LatLongMap::new(3, 2, t.clone()).unwrap_err();
        assert!(e.contains("not finite"), "{e}");
        t[5] = [f32::INFINITY, 0.0, 0.0];
        assert!(LatLongMap::new(3, 2, t).is_err());
        // The smallest map: one column, a top and a bottom row.
        let m = LatLongMap::new(1, 2, vec![[1.0; 3], [3.0; 3]]).unwrap();
        let e = Environment::with_map(m, 1.0, 0.0);
        assert!(close(e.radiance(&Vec3::x()), [2.0; 3], 1e-12));
    }

    #[test]
    fn from_view_takes_the_views_intensity_and_rotation() {
        let text =
            "format = \"foam.view/1\"\n[camera]\nposition = [0, 0, 1]\nlook_at = [0, 0, 0]\n";
        let plain = View::parse(text, "v.toml").unwrap();
        let e = Environment::from_view(&plain, None);
        assert_eq!(e, Environment::uniform(plain.environment));
        let mapped = View::parse(
            &format!("{text}[environment]\nmap = \"m.exr\"\nintensity = 3\nrotation_deg = 90\n"),
            "v.toml",
        )
        .unwrap();
        let e = Environment::from_view(&mapped, Some(index_map()));
        // The +x texel (column 1 on the horizon), three times, seen along -z.
        assert!(close(e.radiance(&-Vec3::z()), [3.0, 6.0, 0.0], 1e-12));
        let e = Environment::from_view(&plain, Some(index_map()));
        assert!(close(e.radiance(&Vec3::x()), [1.0, 2.0, 0.0], 1e-12));
    }

    #[test]
    fn entries_are_picked_by_their_own_weight_and_never_when_it_is_zero() {
        // Weights 0, 0, 1, 0, 2 (running sums 0, 0, 1, 1, 3).
        let cdf = [0.0, 0.0, 1.0, 1.0, 3.0];
        assert_eq!(pick(&cdf, 0.0), (2, 0.0));
        assert_eq!(pick(&cdf, 1.0 / 6.0), (2, 0.5));
        // At the running sum's step: the next entry of any weight.
        assert_eq!(pick(&cdf, 1.0 / 3.0), (4, 0.0));
        assert_eq!(pick(&cdf, 2.0 / 3.0), (4, 0.5));
        // u just below 1: the last entry, inside it.
        let (k, t) = pick(&cdf, 1.0 - f64::EPSILON / 2.0);
        assert!(k == 4 && t < 1.0, "{k} {t}");
        // A sum that rounding carries to the total.
        let (k, t) = pick(&[0.1, 0.3, 0.3], 1.0 - f64::EPSILON / 2.0);
        assert!(k == 1 && t < 1.0, "{k} {t}");
    }

    /// A fine map of `f(direction)` at the texel centres.
    fn map_of(f: impl Fn(Vec3) -> [f32; 3]) -> LatLongMap {
        let (w, h) = (256, 129);
        let probe = LatLongMap::new(w, h, vec![[0.0; 3]; w * h]).unwrap();
        let texels = (0..h)
            .flat_map(|j| (0..w).map(move |i| (i, j)))
            .map(|(i, j)| f(probe.texel_direction(i as f64, j as f64)))
            .collect();
        LatLongMap::new(w, h, texels).unwrap()
    }

    #[test]
    fn diffuse_light_is_the_cosine_weighted_mean_of_the_map() {
        // Radiance linear in the direction, a + b·d, reflects a + (2/3) b·n (the integral
        // of (a + b·d) max(0, n·d) over the sphere, over π). Turned by 90°, b turns too:
        // +x becomes -z.
        let (a, b) = (1.0, Vec3::new(0.6, 0.3, 0.0));
        let m = map_of(|d| [(a + b.dot(&d)) as f32, 1.0, 0.0]);
        let e = Environment::with_map(m, 2.0, 90.0);
        let bw = Vec3::new(0.0, 0.3, -0.6);
        for n in [
            Vec3::x(),
            -Vec3::z(),
            Vec3::y(),
            Vec3::new(0.6, -0.64, 0.48),
        ] {
            let want = 2.0 * (a + 2.0 / 3.0 * bw.dot(&n));
            let got = e.diffuse(&n);
            assert!((got[0] - want).abs() < 2e-4, "{n:?}: {got:?} vs {want}");
            assert!(
                (got[1] - 2.0).abs() < 2e-4 && got[2].abs() < 1e-12,
                "{got:?}"
            );
        }
        assert!(close(e.constant, [2.0, 2.0, 0.0], 2e-4), "{:?}", e.constant);
        // y², a band-2 light: straight up, (1/π) ∫ cos³θ dω over the upper half is 1/2;
        // sideways, 1/4.
        let e = Environment::with_map(map_of(|d| [(d.y * d.y) as f32; 3]), 1.0, 0.0);
        assert!((e.diffuse(&Vec3::y())[0] - 0.5).abs() < 2e-4);
        assert!((e.diffuse(&Vec3::z())[0] - 0.25).abs() < 2e-4);
        assert!((e.constant[0] - 1.0 / 3.0).abs() < 2e-4);
    }
}
