//! Bubble creation and film rupture (MODEL.md §7): sampling and the Poisson schedule.

use foam_core::{Rng, Vec3};
use foam_scene::{RadiusDist, Region};

/// A uniformly random point of the region.
pub fn sample_region(rng: &mut Rng, region: &Region) -> Vec3 {
    match *region {
        Region::Box { min, max } => Vec3::new(
            rng.uniform(min.x, max.x),
            rng.uniform(min.y, max.y),
            rng.uniform(min.z, max.z),
        ),
        Region::Sphere { center, radius } => loop {
            let v = Vec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            if v.norm_squared() <= 1.0 {
                return center + v * radius;
            }
        },
    }
}

pub fn sample_radius(rng: &mut Rng, dist: &RadiusDist) -> f64 {
    match *dist {
        RadiusDist::Fixed(r) => r,
        RadiusDist::Uniform { min, max } => rng.uniform(min, max),
        RadiusDist::Lognormal { mean, sigma } => {
            let mu = mean.ln() - 0.5 * sigma * sigma;
            (mu + sigma * rng.normal()).exp()
        }
    }
}

/// What happens at one scheduled instant.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum EventKind {
    /// A source places its `count` (or its file) at its start time.
    Place(usize),
    /// A source's rate adds one bubble.
    Emit(usize),
    /// One film ruptures: a uniformly chosen bubble disappears.
    Rupture,
}

/// The next time of each kind of event; `INFINITY` = never again.
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    pub place: Vec<f64>,
    pub emit: Vec<f64>,
    pub rupture: f64,
}

impl Schedule {
    /// The earliest pending event at or before `t`, ties broken by kind then source index.
    pub fn next_until(&self, t: f64) -> Option<(f64, EventKind)> {
        let mut best: Option<(f64, EventKind)> = None;
        let mut consider = |time: f64, kind: EventKind| {
            if time <= t && best.is_none_or(|(bt, bk)| (time, kind) < (bt, bk)) {
                best = Some((time, kind));
            }
        };
        for (k, &time) in self.place.iter().enumerate() {
            consider(time, EventKind::Place(k));
        }
        for (k, &time) in self.emit.iter().enumerate() {
            consider(time, EventKind::Emit(k));
        }
        consider(self.rupture, EventKind::Rupture);
        best
    }
}
