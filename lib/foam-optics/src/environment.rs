//! The light that arrives from far away, where a ray leaves the scene: a constant colour
//! (`environment.color` of `view.toml`) or a latitude-longitude HDR map
//! (`environment.map`).

use foam_core::Vec3;

/// What a ray that leaves the scene sees, as a function of its direction only.
#[derive(Clone, Debug, PartialEq)]
pub struct Environment {
    /// Linear RGB radiance in every direction (used when there is no map).
    pub constant: [f64; 3],
}

impl Environment {
    /// A uniform environment of radiance `rgb`.
    pub fn uniform(rgb: [f64; 3]) -> Self {
        Environment { constant: rgb }
    }

    /// Linear RGB radiance arriving from direction `dir` (unit, pointing away from the
    /// scene).
    #[inline]
    pub fn radiance(&self, _dir: &Vec3) -> [f64; 3] {
        self.constant
    }

    /// The same radiance in every direction (then a ray's direction does not matter).
    pub fn is_uniform(&self) -> bool {
        true
    }
}
