//! The PNG's view transform (view.toml `image.view`, `image.exposure`): from the
//! renderer's scene-linear Rec.709 RGB to display values in `[0, 1]`, sRGB encoded. The
//! EXR never goes through it.
//!
//! - `"standard"`: the sRGB transfer function (IEC 61966-2-1) of the values clamped to
//!   `[0, 1]`; everything brighter than white clips.
//! - `"agx"`: the AgX base transform as Blender 4.x's default view forms it (Troy
//!   Sobotka's AgX, as Eary Chow's generator of Blender's `AgX_Base_sRGB.cube` builds it):
//!   the colour into Rec.2020 and through the inset matrix (primaries pulled towards white,
//!   and turned, so that bright saturated lights go towards white instead of clipping per
//!   channel), a log2 encoding of -10 to +6.5 stops about mid grey 0.18 onto `[0, 1]`,
//!   per channel a sigmoid through the fulcrum (mid grey to `0.18^(1/2.4)`, slope 2.4,
//!   toe and shoulder powers 1.5) read as a 2.4 power encoding, the outset matrix (the
//!   inverse of a smaller inset, restoring chroma) and back to Rec.709, clamped to
//!   `[0, 1]`, then the same sRGB encoding as `"standard"`. Left out of the LUT's recipe:
//!   its 40 % mix of the pre-curve hue and its lower "guard rails" (negative values are
//!   taken as 0 here; the LUT's own domain ends at -10 stops the same way); like the LUT,
//!   inputs above +15 stops are taken as +15.
//!
//! `tests/python/check_view.py` holds this against its own implementation of the
//! published formulas (the generator's general sigmoid, the matrices from the primaries).

use foam_core::nalgebra::{Matrix3, Vector3};
use foam_scene::{Display, ViewTransform};

/// The sRGB transfer function (IEC 61966-2-1) of a linear value, after clamping it to
/// `[0, 1]` (NaN counts as 0).
pub fn srgb_encode(linear: f64) -> f64 {
    let c = if linear.is_nan() {
        0.0
    } else {
        linear.clamp(0.0, 1.0)
    };
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// What the PNG shows of a linear pixel: exposure, then the view.
pub struct DisplayTransform {
    /// `2^exposure`.
    gain: f64,
    /// `None` for the standard view.
    agx: Option<Agx>,
}

impl DisplayTransform {
    pub fn new(display: &Display) -> DisplayTransform {
        DisplayTransform {
            gain: display.exposure_stops.exp2(),
            agx: match display.view {
                ViewTransform::Standard => None,
                ViewTransform::Agx => Some(Agx::new()),
            },
        }
    }

    /// A pixel's linear RGB as display values (sRGB encoded) in `[0, 1]`.
    pub fn apply(&self, rgb: [f32; 3]) -> [f64; 3] {
        let linear = rgb.map(|v| f64::from(v) * self.gain);
        match &self.agx {
            None => linear,
            Some(agx) => agx.apply(linear),
        }
        .map(srgb_encode)
    }
}

/// Rec.709 to Rec.2020, both linear with the D65 white (ITU-R BT.2087, from the primaries).
const REC709_TO_REC2020: [[f64; 3]; 3] = [
    [
        0.627_403_895_934_699,
        0.329_283_038_377_884,
        0.043_313_065_687_417,
    ],
    [
        0.069_097_289_358_232,
        0.919_540_395_075_459,
        0.011_362_315_566_309,
    ],
    [
        0.016_391_438_875_150,
        0.088_013_307_877_226,
        0.895_595_253_247_624,
    ],
];

/// AgX's inset matrix on Rec.2020 (Sobotka's SB2383 generator with rotate = [3, -1, -2],
/// inset = [0.4, 0.22, 0.13], as Blender's LUT generator has it). Rows sum to 1: white
/// and greys stay neutral.
const INSET: [[f64; 3]; 3] = [
    [
        0.856_627_153_315_983,
        0.095_121_240_538_158_8,
        0.048_251_606_145_858_3,
    ],
    [
        0.137_318_972_929_847,
        0.761_241_990_602_591,
        0.101_439_036_467_562,
    ],
    [
        0.111_898_212_999_95,
        0.076_799_418_603_190_3,
        0.811_302_368_396_859,
    ],
];

/// The inset (rotate = 0, inset = [0.4, 0.22, 0.04]) whose inverse is the outset.
const OUTSET_INVERSE: [[f64; 3]; 3] = [
    [
        0.899_796_955_911_611,
        0.087_199_619_202_835_1,
        0.013_003_424_885_555,
    ],
    [
        0.111_420_988_957_48,
        0.875_575_586_156_966,
        0.013_003_424_885_554_8,
    ],
    [
        0.111_420_988_957_48,
        0.087_199_619_202_834_9,
        0.801_379_391_839_686,
    ],
];

/// Mid grey, and the stops about it that the curve spans.
const MID_GREY: f64 = 0.18;
const MIN_EV: f64 = -10.0;
const MAX_EV: f64 = 6.5;
/// The top of the LUT's domain (its log2 encoding spans -10 to +15 stops).
const LUT_MAX_EV: f64 = 15.0;
/// The sigmoid's slope at the fulcrum and the power of its toe and shoulder.
const SLOPE: f64 = 2.4;
const POWER: f64 = 1.5;
/// The curve's output is a 2.4 power encoding.
const CURVE_GAMMA: f64 = 2.4;

fn matrix(rows: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|i, j| rows[i][j])
}

/// The AgX base transform, its two matrices combined once with the Rec.2020 conversions.
struct Agx {
    /// Rec.709 into the inset Rec.2020 the curve works in.
    inset: Matrix3<f64>,
    /// From there through the outset back to Rec.709.
    outset: Matrix3<f64>,
}

impl Agx {
    fn new() -> Agx {
        let to_2020 = matrix(&REC709_TO_REC2020);
        // Constants far from singular (determinants 0.50 and 0.62).
        let invert = |m: Matrix3<f64>| m.try_inverse().expect("an invertible constant");
        Agx {
            inset: matrix(&INSET) * to_2020,
            outset: invert(to_2020) * invert(matrix(&OUTSET_INVERSE)),
        }
    }

    /// Linear Rec.709 in, linear Rec.709 of the formed image out (in `[0, 1]` before the
    /// clamp of the display encoding, but for small excursions of saturated colours).
    fn apply(&self, rgb: [f64; 3]) -> [f64; 3] {
        // Negative values (and NaN) as 0, as the LUT's domain ends at -10 stops.
        let c = Vector3::from(rgb.map(|v| if v > 0.0 { v } else { 0.0 }));
        let formed = (self.inset * c).map(|v| agx_curve(log2_encode(v)).powf(CURVE_GAMMA));
        (self.outset * formed).into()
    }
}

/// A linear value as its stops from mid grey, `MIN_EV..MAX_EV` mapped onto `[0, 1]`,
/// clamped to the LUT's domain (`MIN_EV..LUT_MAX_EV`).
fn log2_encode(v: f64) -> f64 {
    let range = MAX_EV - MIN_EV;
    (((v / MID_GREY).log2() - MIN_EV) / range).clamp(0.0, (LUT_MAX_EV - MIN_EV) / range)
}

/// The AgX curve: Jed Smith's tunable sigmoid with no linear section, through the
/// fulcrum `(-MIN_EV / range, MID_GREY^(1/2.4))` with slope `SLOPE`, its toe ending at
/// `(0, 0)` and its shoulder at `(1, 1)`: `y = y0 + s f(SLOPE (x - x0) / s)` with
/// `f(t) = t / (1 + t^POWER)^(1/POWER)`, the scale `s` negative below the fulcrum and
/// chosen so that the curve meets its end point.
fn agx_curve(x: f64) -> f64 {
    let x0 = -MIN_EV / (MAX_EV - MIN_EV);
    let y0 = MID_GREY.powf(1.0 / CURVE_GAMMA);
    // The run and rise from the fulcrum to the end the curve heads for.
    let (run, rise, sign) = if x >= x0 {
        (1.0 - x0, 1.0 - y0, 1.0)
    } else {
        (x0, y0, -1.0)
    };
    let scale = sign
        * ((SLOPE * run).powf(-POWER) * ((SLOPE * run / rise).powf(POWER) - 1.0))
            .powf(-1.0 / POWER);
    let t = SLOPE * (x - x0) / scale;
    y0 + scale * t / (1.0 + t.powf(POWER)).powf(1.0 / POWER)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn agx(exposure_stops: f64) -> DisplayTransform {
        DisplayTransform::new(&Display {
            view: ViewTransform::Agx,
            exposure_stops,
        })
    }

    #[test]
    fn the_curve_passes_its_fulcrum_and_ends_and_rises() {
        let x0 = 10.0 / 16.5;
        assert!((agx_curve(x0) - 0.18f64.powf(1.0 / 2.4)).abs() < 1e-12);
        assert!(agx_curve(0.0).abs() < 1e-12, "{}", agx_curve(0.0));
        assert!((agx_curve(1.0) - 1.0).abs() < 1e-12, "{}", agx_curve(1.0));
        // The slope at the fulcrum, from both sides.
        let h = 1e-6;
        for d in [
            (agx_curve(x0 + h) - agx_curve(x0)) / h,
            (agx_curve(x0) - agx_curve(x0 - h)) / h,
        ] {
            assert!((d - 2.4).abs() < 1e-4, "{d}");
        }
        let mut last = agx_curve(0.0);
        for k in 1..=1515 {
            let y = agx_curve(k as f64 / 1000.0);
            assert!(y > last, "at {k}");
            last = y;
        }
    }

    #[test]
    fn greys_stay_grey_and_mid_grey_lands_on_the_fulcrum() {
        let t = agx(0.0);
        for g in [1e-4f32, 0.01, 0.18, 1.0, 16.0, 1e4] {
            let [r, gr, b] = t.apply([g; 3]);
            assert!(
                (r - gr).abs() < 1e-9 && (gr - b).abs() < 1e-9,
                "{g}: {r} {gr} {b}"
            );
        }
        // 0.18 comes out as linear 0.18 (the inset and outset keep greys), sRGB encoded.
        let mid = t.apply([0.18; 3])[0];
        assert!(
            (mid - srgb_encode(f64::from(0.18f32))).abs() < 1e-9,
            "{mid}"
        );
        // One stop of exposure is the same as twice the light.
        let (a, b) = (agx(1.0).apply([0.3, 0.2, 0.05]), t.apply([0.6, 0.4, 0.1]));
        assert!(
            a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12),
            "{a:?} {b:?}"
        );
    }

    #[test]
    fn bright_saturated_light_goes_to_white_and_nothing_leaves_the_range() {
        let t = agx(0.0);
        // A red light 1000 times white: every channel high, not red clipped alone.
        let [r, g, b] = t.apply([1000.0, 0.0, 0.0]);
        assert!(r > 0.99 && g > 0.7 && b > 0.7, "{r} {g} {b}");
        for rgb in [
            [f32::INFINITY, 1.0, 0.0],
            [f32::NAN, -1.0, 3.0],
            [-5.0, -5.0, -5.0],
            [f32::MAX, f32::MAX, f32::MAX],
            [0.0, 0.0, 0.0],
        ] {
            for v in t.apply(rgb) {
                assert!((0.0..=1.0).contains(&v), "{rgb:?}: {v}");
            }
        }
        // Negative components count as 0, NaN too.
        assert_eq!(t.apply([-2.0, 0.5, 0.1]), t.apply([0.0, 0.5, 0.1]));
        assert_eq!(t.apply([f32::NAN, 0.5, 0.1]), t.apply([0.0, 0.5, 0.1]));
        // Black is black; beyond +15 stops is +15 stops.
        assert!(t.apply([0.0; 3]).iter().all(|&v| v < 1e-3));
        assert_eq!(t.apply([1e9, 2e9, 1e8]), t.apply([1e12, 1e12, 1e11]));
    }

    /// Inputs no render makes (negative, NaN, infinite, far beyond +15 stops), against
    /// `tests/python/check_view.py`'s reference (its `--table` prints these rows; the
    /// check itself compares rendered PNGs over a grid of HDR colours).
    #[test]
    fn agrees_with_the_python_reference_where_renders_cannot_go() {
        let rows: [([f32; 3], [f64; 3]); 10] = [
            ([-1.0, 0.5, 0.2], [0.304238098, 0.661603762, 0.496580619]),
            ([0.3, -0.2, -5.0], [0.573205937, 0.000000000, 0.000000000]),
            (
                [f32::NAN, 0.1, 0.1],
                [0.000000000, 0.334459375, 0.338483690],
            ),
            (
                [f32::INFINITY, 1.0, 0.0],
                [1.000000000, 1.000000000, 1.000000000],
            ),
            (
                [1000000.0, 200000.0, 30000.0],
                [1.000000000, 1.000000000, 1.000000000],
            ),
            (
                [1e-05, 2e-05, 0.001],
                [0.000000000, 0.000000000, 0.002537435],
            ),
            ([0.8, 0.02, 0.01], [0.808739932, 0.253212053, 0.122393053]),
            ([0.01, 0.02, 40.0], [0.863461718, 0.921408408, 1.000000000]),
            ([3.0, 3.0, 3.0], [0.890261653, 0.890261653, 0.890261653]),
            ([0.0, 0.0, 0.0], [0.000000000, 0.000000000, 0.000000000]),
        ];
        let t = agx(0.0);
        for (rgb, want) in rows {
            let got = t.apply(rgb);
            assert!(
                got.iter().zip(want).all(|(g, w)| (g - w).abs() < 1e-6),
                "{rgb:?}: {got:?}, the reference {want:?}"
            );
        }
    }

    #[test]
    fn the_standard_view_is_the_srgb_curve_of_the_exposed_value() {
        let t = DisplayTransform::new(&Display::default());
        for v in [
            0.0f32,
            0.001,
            0.18,
            0.5,
            1.0,
            7.0,
            -1.0,
            f32::NAN,
            f32::INFINITY,
        ] {
            assert_eq!(t.apply([v; 3]), [srgb_encode(f64::from(v)); 3]);
        }
        let up = DisplayTransform::new(&Display {
            view: ViewTransform::Standard,
            exposure_stops: 2.0,
        });
        assert_eq!(
            up.apply([0.125, 0.25, 0.375]),
            [0.5, 1.0, 1.5].map(srgb_encode)
        );
    }
}
