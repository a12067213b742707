//! The lights, as both shading models see them (docs/model.md §9, §10): what a light gives
//! a point ([`LightAt`]), the size a light has (the paper's film highlight lobe, and the
//! physical model's cone of the same width or of the light's own `radius` or `angle`,
//! [`ConeLight`]), how the physical model picks one for next-event estimation
//! ([`Lights::pick_at`]; an environment map is one more light there,
//! [`Lights::with_environment`]), and the balance heuristic ([`mis`]) by which next-event
//! estimation and the path's own sampling share a light.

use crate::color::Rgb;
use crate::prism::around;
use foam_core::Vec3;
use foam_scene::Light;

/// Exponent of the film highlight lobe `max(0, r·ω)^HIGHLIGHT_EXPONENT`, with `r` the mirror
/// direction and `ω` the direction to the light. A film is a perfect mirror, so a point or
/// directional light would be a single point in it; the lobe gives that point a small
/// size (half the peak at about 3°) and a peak of `R_film * I`, like a light source of
/// small angular size. A power of two, so that [`highlight_lobe`] computes it by squaring.
pub const HIGHLIGHT_EXPONENT: u32 = 512;

const _: () = assert!(
    HIGHLIGHT_EXPONENT.is_power_of_two(),
    "highlight_lobe squares: the exponent must be a power of two"
);

/// The lobe `max(0, x)^HIGHLIGHT_EXPONENT`, by squaring `log2(HIGHLIGHT_EXPONENT)` times.
#[inline]
pub fn highlight_lobe(x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let mut y = x.min(1.0);
    for _ in 0..HIGHLIGHT_EXPONENT.trailing_zeros() {
        y *= y;
    }
    y
}

/// The angular radius of a light in the physical model, radians, unless it has a
/// `radius` or `angle` of its own: the half width at half maximum of the paper's film
/// highlight lobe ([`HIGHLIGHT_EXPONENT`]), so a lamp has the same size in both models. A light of no size could not be seen in a film: light
/// that reaches a border or a surface after a film's mirror reflection would be lost (no
/// shadow ray can follow a mirror), and a deep foam would be darker than it is.
pub fn light_angular_radius() -> f64 {
    (0.5f64.ln() / HIGHLIGHT_EXPONENT as f64).exp().acos()
}

/// A light as the shader sees it at a point.
#[derive(Clone, Copy, Debug)]
pub struct LightAt {
    /// Unit direction from the point towards the light.
    pub to_light: Vec3,
    /// Distance to the light (infinite for a directional light).
    pub distance: f64,
    pub intensity: Rgb,
}

pub fn light_at(light: &Light, p: &Vec3) -> LightAt {
    match light {
        // Point lights do not fall off with distance (choice): `intensity` is what arrives
        // at the scene, which is small next to its distance from the lights, as for the
        // directional lights. Shading then does not depend on the scene's unit.
        Light::Point {
            position,
            intensity,
            ..
        } => {
            let v = position - p;
            let distance = v.norm();
            let to_light = if distance > 0.0 {
                v / distance
            } else {
                Vec3::y()
            };
            LightAt {
                to_light,
                distance,
                intensity: Rgb(*intensity),
            }
        }
        Light::Directional {
            direction,
            intensity,
            ..
        } => LightAt {
            to_light: -direction.normalize(),
            distance: f64::INFINITY,
            intensity: Rgb(*intensity),
        },
    }
}

/// A light's size in the physical model.
#[derive(Clone, Copy, Debug)]
enum Size {
    /// The same cone from every point: the default size ([`light_angular_radius`]), or a
    /// directional light's `angle`. `sin2` = `sin²α`, `flat` = `1 - cos α`, each computed
    /// without cancellation where the angle is given (a sun's 0.27° keeps its digits).
    Cone { cos_max: f64, sin2: f64, flat: f64 },
    /// A point light's sphere of this radius: seen at `asin(radius / distance)`.
    Sphere(f64),
}

impl Size {
    fn of(light: &Light) -> Size {
        let cone = |a: f64| {
            let half = (0.5 * a).sin();
            Size::Cone {
                cos_max: a.cos(),
                sin2: a.sin().powi(2),
                flat: 2.0 * half * half,
            }
        };
        match *light {
            Light::Point {
                radius: Some(r), ..
            } => Size::Sphere(r),
            Light::Directional {
                angle_deg: Some(a), ..
            } => cone(a.to_radians()),
            // The default keeps its own arithmetic, so its images keep their bytes.
            _ => {
                let cos_max = light_angular_radius().cos();
                Size::Cone {
                    cos_max,
                    sin2: 1.0 - cos_max * cos_max,
                    flat: 1.0 - cos_max,
                }
            }
        }
    }
}

/// A light as a point of the scene sees it in the physical model: a disc of uniform
/// radiance filling the cone of half angle `α` around the direction to it, `α` its size
/// ([`light_angular_radius`] by default, a directional light's `angle`, or
/// `asin(radius / distance)` for a point light's sphere). Its radiance is set so that the
/// irradiance it gives a surface facing it is `pi * intensity` whatever its size (the
/// convention under which a white diffuse plane facing a light of intensity `I` shows `I`,
/// as in the paper's model).
///
/// **Choice**: a point inside a light's sphere sees it as the hemisphere towards its
/// centre (`α` = 90°, radiance `I`).
#[derive(Clone, Copy, Debug)]
pub struct ConeLight {
    axis: Vec3,
    cos_max: f64,
    /// `1 - cos_max`, without cancellation.
    flat: f64,
    pub radiance: Rgb,
    /// Distance to the light's centre (infinite for a directional one).
    distance: f64,
    /// The sphere's radius, for a point light that has one.
    sphere: Option<f64>,
}

impl ConeLight {
    fn at(light: &Light, p: &Vec3, size: Size) -> Self {
        let la = light_at(light, p);
        let ((cos_max, sin2, flat), sphere) = match size {
            Size::Cone {
                cos_max,
                sin2,
                flat,
            } => ((cos_max, sin2, flat), None),
            Size::Sphere(r) if r < la.distance => {
                let sin2 = (r / la.distance).powi(2);
                let cos_max = (1.0 - sin2).sqrt();
                ((cos_max, sin2, sin2 / (1.0 + cos_max)), Some(r))
            }
            Size::Sphere(r) => ((0.0, 1.0, 1.0), Some(r)),
        };
        // Irradiance at normal incidence of a uniform cone: pi L sin²(alpha).
        ConeLight {
            axis: la.to_light,
            cos_max,
            flat,
            radiance: la.intensity / sin2,
            distance: la.distance,
            sphere,
        }
    }

    /// How far a shadow ray along `dir` (unit, in the cone) goes to reach the light: to
    /// the centre of a point light without a sphere, to its sphere's surface with one.
    pub fn distance_along(&self, dir: &Vec3) -> f64 {
        let Some(r) = self.sphere else {
            return self.distance;
        };
        let (d, c) = (self.distance, dir.dot(&self.axis));
        // |p + t dir - centre| = r, nearest t >= 0 (the far one from inside).
        let root = (r * r - d * d * (1.0 - c * c)).max(0.0).sqrt();
        let near = d * c - root;
        if near > 0.0 {
            near
        } else {
            (d * c + root).max(0.0)
        }
    }

    fn solid_angle(&self) -> f64 {
        std::f64::consts::TAU * self.flat
    }

    /// Density (per steradian) of [`sample`](Self::sample).
    pub fn pdf(&self) -> f64 {
        1.0 / self.solid_angle()
    }

    /// A direction uniform in the cone.
    pub fn sample(&self, u1: f64, u2: f64) -> Vec3 {
        let cos = 1.0 - u1 * self.flat;
        around(&self.axis, cos, u2 * std::f64::consts::TAU)
    }

    pub fn contains(&self, dir: &Vec3) -> bool {
        dir.dot(&self.axis) >= self.cos_max
    }
}

/// The view's lights, built once per frame.
#[derive(Clone, Debug)]
pub struct Lights {
    /// Directional ones with unit directions.
    lights: Vec<Light>,
    /// The probability with which next-event estimation picks each light: in proportion to
    /// its intensity's channel sum (all alike when every light is black).
    choice: Vec<f64>,
    /// The probability with which it picks the environment instead (0 unless
    /// [`with_environment`](Self::with_environment)).
    environment: f64,
    /// Each light's size.
    sizes: Vec<Size>,
}

/// What next-event estimation samples at a vertex.
#[derive(Clone, Copy, Debug)]
pub enum Emitter {
    /// One of the view's lights, as the point sees it.
    Cone(ConeLight),
    /// The environment map.
    Environment,
}

impl Lights {
    pub fn new(lights: &[Light]) -> Self {
        Self::picking(lights, 0.0)
    }

    /// The same lights, with the environment map as one more light for next-event
    /// estimation, of brightness `power` = `∫ (L_r + L_g + L_b) dω` over the sphere
    /// ([`crate::environment::MapDistribution::power`]). **Choice**: it is picked in
    /// proportion to `power / π` beside each light's intensity channel sum, the same
    /// measure: a light's cone holds `∫ L dω = π I` (its irradiance at normal incidence).
    pub fn with_environment(&self, power: f64) -> Self {
        Self::picking(&self.lights, power / std::f64::consts::PI)
    }

    /// `environment`: the environment's weight beside the lights' intensity channel sums
    /// (0: it is not sampled).
    fn picking(lights: &[Light], environment: f64) -> Self {
        let power: Vec<f64> = lights.iter().map(|l| l.intensity().iter().sum()).collect();
        let total: f64 = power.iter().sum::<f64>() + environment;
        let choice = if total > 0.0 {
            power.iter().map(|p| p / total).collect()
        } else {
            vec![1.0 / lights.len().max(1) as f64; lights.len()]
        };
        Lights {
            environment: if total > 0.0 {
                environment / total
            } else {
                0.0
            },
            lights: lights
                .iter()
                .map(|l| match *l {
                    Light::Directional {
                        direction,
                        intensity,
                        angle_deg,
                    } => Light::Directional {
                        direction: direction.normalize(),
                        intensity,
                        angle_deg,
                    },
                    other => other,
                })
                .collect(),
            choice,
            sizes: lights.iter().map(Size::of).collect(),
        }
    }

    /// What each light gives the point `p`, in the view's order.
    pub fn at<'a>(&'a self, p: &'a Vec3) -> impl Iterator<Item = LightAt> + 'a {
        self.lights.iter().map(move |l| light_at(l, p))
    }

    /// Each light's cone as `p` sees it, with the probability [`pick_at`](Self::pick_at)
    /// gives it.
    pub fn cones_at<'a>(&'a self, p: &'a Vec3) -> impl Iterator<Item = (ConeLight, f64)> + 'a {
        self.lights
            .iter()
            .zip(&self.sizes)
            .zip(&self.choice)
            .map(move |((l, &size), &chosen)| (ConeLight::at(l, p, size), chosen))
    }

    /// The probability with which [`pick_at`](Self::pick_at) gives the environment.
    pub fn environment_chosen(&self) -> f64 {
        self.environment
    }

    /// One light for next-event estimation at `p`, drawn with `u` uniform in `[0, 1)` in
    /// proportion to its intensity (the environment last, in proportion to its weight),
    /// and the probability it had. `None` without lights or environment.
    pub fn pick_at(&self, u: f64, p: &Vec3) -> Option<(Emitter, f64)> {
        let mut acc = 0.0;
        let mut picked = None;
        for (k, &chosen) in self.choice.iter().enumerate() {
            acc += chosen;
            if u < acc {
                picked = Some((k, chosen));
                break;
            }
        }
        if picked.is_none() && self.environment > 0.0 {
            return Some((Emitter::Environment, self.environment));
        }
        // u just below 1 with rounding in the sum: the last light.
        let (k, chosen) = picked.or(self.choice.last().map(|&c| (self.choice.len() - 1, c)))?;
        Some((
            Emitter::Cone(ConeLight::at(&self.lights[k], p, self.sizes[k])),
            chosen,
        ))
    }
}

/// The balance heuristic (Veach 1997): the weight of a strategy with density `a` beside
/// one with `b`.
pub fn mis(a: f64, b: f64) -> f64 {
    if a + b > 0.0 {
        a / (a + b)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn highlight_lobe_is_x_to_the_highlight_exponent() {
        for x in [0.0, 0.5, 0.99, 0.999, 1.0] {
            let want = f64::powi(x, HIGHLIGHT_EXPONENT as i32);
            assert!((highlight_lobe(x) - want).abs() < 1e-12);
        }
        assert_eq!(highlight_lobe(-0.3), 0.0);
        // Half the peak near 3 degrees, as the constant's doc says.
        let half = light_angular_radius().to_degrees();
        assert!((2.5..4.0).contains(&half), "{half}");
        assert!((highlight_lobe(light_angular_radius().cos()) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn a_sized_light_is_its_own_cone_and_a_point_inside_its_sphere_sees_a_hemisphere() {
        let lamp = Light::Point {
            position: Vec3::y(),
            intensity: [2.0; 3],
            radius: Some(0.5),
        };
        let at = |p: Vec3| ConeLight::at(&lamp, &p, Size::of(&lamp));
        // From one unit below: 30°, radiance 2 / sin²30°, shadow rays to the surface.
        let below = at(Vec3::zeros());
        let cos30 = 0.75f64.sqrt();
        assert!((below.cos_max - cos30).abs() < 1e-15);
        assert!((below.pdf() * std::f64::consts::TAU * (1.0 - cos30) - 1.0).abs() < 1e-12);
        assert!((below.radiance.0[0] - 8.0).abs() < 1e-12);
        assert!((below.distance_along(&Vec3::y()) - 0.5).abs() < 1e-15);
        let rim = below.sample(1.0, 0.0);
        assert!((below.distance_along(&rim) - cos30).abs() < 1e-9);
        // Inside: the hemisphere towards the centre, radiance I, rays to the far surface.
        let inside = at(Vec3::new(0.0, 0.8, 0.0));
        assert_eq!(
            (inside.cos_max, inside.pdf()),
            (0.0, 1.0 / std::f64::consts::TAU)
        );
        assert_eq!(inside.radiance.0, [2.0; 3]);
        assert!((inside.distance_along(&Vec3::y()) - 0.7).abs() < 1e-12);
        // A sun's 0.27°: 1 - cos α without cancellation.
        let sun = Light::Directional {
            direction: -Vec3::y(),
            intensity: [1.0; 3],
            angle_deg: Some(0.27),
        };
        let Size::Cone { flat, sin2, .. } = Size::of(&sun) else {
            panic!("a cone")
        };
        let a = 0.27f64.to_radians();
        assert!((flat / (a * a / 2.0) - 1.0).abs() < 1e-5, "{flat}");
        assert!((sin2 / (a * a) - 1.0).abs() < 1e-5, "{sin2}");
        let cone = ConeLight::at(&sun, &Vec3::zeros(), Size::of(&sun));
        assert_eq!(cone.distance_along(&Vec3::y()), f64::INFINITY);
    }

    #[test]
    fn lights_are_picked_in_proportion_to_their_intensity() {
        let point = |i: f64| Light::Point {
            position: Vec3::new(0.0, 10.0, 0.0),
            intensity: [i; 3],
            radius: None,
        };
        let lights = Lights::new(&[point(1.0), point(3.0)]);
        let p = Vec3::zeros();
        let chosen = |l: &Lights, u: f64| l.pick_at(u, &p).unwrap().1;
        assert_eq!(chosen(&lights, 0.2), 0.25);
        assert_eq!(chosen(&lights, 0.3), 0.75);
        assert_eq!(chosen(&lights, 1.0 - 1e-17), 0.75);
        assert_eq!(lights.environment_chosen(), 0.0);
        assert!(Lights::new(&[]).pick_at(0.5, &p).is_none());
        let black = Lights::new(&[point(0.0), point(0.0)]);
        assert_eq!(chosen(&black, 0.7), 0.5);
        // A cone's samples lie in it.
        let Some((Emitter::Cone(cone), _)) = lights.pick_at(0.5, &p) else {
            panic!("a light")
        };
        assert!(cone.contains(&cone.sample(0.999, 0.3)));
        assert!(!cone.contains(&Vec3::x()));
        // An environment of power 4π: weight 4 beside the lights' 3 and 9, picked last.
        let env = lights.with_environment(4.0 * std::f64::consts::PI);
        assert!((env.environment_chosen() - 0.25).abs() < 1e-15);
        assert!((chosen(&env, 0.1) - 0.1875).abs() < 1e-15);
        assert!((chosen(&env, 0.7) - 0.5625).abs() < 1e-15);
        assert!(matches!(
            env.pick_at(0.8, &p),
            Some((Emitter::Environment, _))
        ));
        assert!(matches!(
            env.pick_at(1.0 - 1e-17, &p),
            Some((Emitter::Environment, _))
        ));
        let cones: f64 = env.cones_at(&p).map(|(_, c)| c).sum();
        assert!((cones + env.environment_chosen() - 1.0).abs() < 1e-15);
        // The environment alone, and beside black lights.
        let alone = Lights::new(&[]).with_environment(1.0);
        assert!(matches!(
            alone.pick_at(0.0, &p),
            Some((Emitter::Environment, 1.0))
        ));
        assert_eq!(black.with_environment(1.0).environment_chosen(), 1.0);
    }
}
