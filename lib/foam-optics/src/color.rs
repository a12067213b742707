//! Linear RGB as the integrators carry it: radiance, a path's weight, a reflectance, an
//! albedo. Every operation works channel by channel (`a * b` is `[a.r * b.r, …]`), so a
//! sum of products computes each channel exactly as the same expression on plain floats.

use std::ops::{Add, AddAssign, Div, Index, Mul, MulAssign, Sub};

/// Three linear channels, red, green, blue.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Rgb(pub [f64; 3]);

impl Rgb {
    pub const BLACK: Rgb = Rgb([0.0; 3]);
    pub const WHITE: Rgb = Rgb([1.0; 3]);

    /// The same value in every channel.
    pub const fn splat(v: f64) -> Rgb {
        Rgb([v; 3])
    }

    pub fn map(self, f: impl FnMut(f64) -> f64) -> Rgb {
        Rgb(self.0.map(f))
    }

    /// The largest channel, and at least 0.
    pub fn max(self) -> f64 {
        self.0.iter().copied().fold(0.0, f64::max)
    }

    /// The mean of the channels.
    pub fn mean(self) -> f64 {
        (self.0[0] + self.0[1] + self.0[2]) / 3.0
    }

    /// Whether any channel satisfies `f`.
    pub fn any(self, f: impl FnMut(f64) -> bool) -> bool {
        self.0.into_iter().any(f)
    }
}

impl From<[f64; 3]> for Rgb {
    fn from(c: [f64; 3]) -> Rgb {
        Rgb(c)
    }
}

impl Index<usize> for Rgb {
    type Output = f64;
    fn index(&self, k: usize) -> &f64 {
        &self.0[k]
    }
}

impl Add for Rgb {
    type Output = Rgb;
    fn add(self, o: Rgb) -> Rgb {
        Rgb([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}

impl AddAssign for Rgb {
    fn add_assign(&mut self, o: Rgb) {
        *self = *self + o;
    }
}

impl Sub for Rgb {
    type Output = Rgb;
    fn sub(self, o: Rgb) -> Rgb {
        Rgb([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
}

impl Mul for Rgb {
    type Output = Rgb;
    fn mul(self, o: Rgb) -> Rgb {
        Rgb([self.0[0] * o.0[0], self.0[1] * o.0[1], self.0[2] * o.0[2]])
    }
}

impl MulAssign for Rgb {
    fn mul_assign(&mut self, o: Rgb) {
        *self = *self * o;
    }
}

impl Mul<f64> for Rgb {
    type Output = Rgb;
    fn mul(self, s: f64) -> Rgb {
        self.map(|c| c * s)
    }
}

impl MulAssign<f64> for Rgb {
    fn mul_assign(&mut self, s: f64) {
        *self = *self * s;
    }
}

impl Div<f64> for Rgb {
    type Output = Rgb;
    fn div(self, s: f64) -> Rgb {
        self.map(|c| c / s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn operations_work_channel_by_channel() {
        let (a, b) = (Rgb([1.0, 2.0, 3.0]), Rgb([0.5, -1.0, 4.0]));
        assert_eq!(a + b, Rgb([1.5, 1.0, 7.0]));
        assert_eq!(a - b, Rgb([0.5, 3.0, -1.0]));
        assert_eq!(a * b, Rgb([0.5, -2.0, 12.0]));
        assert_eq!(a * 2.0, Rgb([2.0, 4.0, 6.0]));
        assert_eq!(a / 2.0, Rgb([0.5, 1.0, 1.5]));
        let mut c = a;
        c += b;
        c *= b;
        c *= 2.0;
        assert_eq!(c, Rgb([1.5, -2.0, 56.0]));
        assert_eq!(a.mean(), 2.0);
        assert_eq!(b.max(), 4.0);
        assert_eq!(Rgb([-1.0, -2.0, -0.5]).max(), 0.0);
        assert!(b.any(|x| x < 0.0) && !a.any(|x| x < 0.0));
    }
}
