//! Bubble creation and film rupture (docs/model.md §7): sampling and the Poisson schedule.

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

/// The next time of each kind of event; `INFINITY` = never again (`null` in JSON, which
/// has no infinity).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Schedule {
    /// Per source, when it places its `count` (or its file).
    #[serde(with = "never_each")]
    pub place: Vec<f64>,
    /// Per source, when its rate adds the next bubble.
    #[serde(with = "never_each")]
    pub emit: Vec<f64>,
    /// When the next film ruptures.
    #[serde(with = "never")]
    pub rupture: f64,
}

/// An event time as JSON: a number, or `null` for never.
mod never {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(t: &f64, s: S) -> Result<S::Ok, S::Error> {
        t.is_finite().then_some(*t).serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
    }
}

/// [`never`] for each of a list of event times.
mod never_each {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(ts: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(ts.iter().map(|t| t.is_finite().then_some(*t)))
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let ts = Vec::<Option<f64>>::deserialize(d)?;
        Ok(ts.into_iter().map(|t| t.unwrap_or(f64::INFINITY)).collect())
    }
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
