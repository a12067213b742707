//! The integrators: they walk rays through the foam and the opaque objects and turn the
//! decisions of [`crate::decide`] into colour, one module per shading model. Every model
//! walks a ray the same way, through [`Scene::walk_ray`]; what light does at a film, a
//! border or an object lives apart from them ([`crate::materials`] for the physically
//! based model, [`crate::plateau`] and [`crate::scatter`] for the paper's).

mod debug;
mod paper;
mod physical;

pub use paper::{highlight_lobe, HIGHLIGHT_EXPONENT, WEIGHT_CUTOFF};
pub use physical::light_angular_radius;

use crate::bvh::{Bvh, TraversalStats};
use crate::decide::{walk, Shade};
use crate::environment::Environment;
use crate::event::{sort_events, Event};
use crate::materials::Materials;
use crate::objects::{nearest, opaque_objects, ObjectHit, Opaque};
use crate::state::RayState;
use crate::RenderStats;
use foam_core::{GeometryFrame, Ray, Vec3};
use foam_scene::{Light, PhysicalParams, Shader, ShaderModel, ShadingParams, View};

/// What one camera sample gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampleResult {
    /// Linear RGB.
    pub rgb: [f64; 3],
    /// The ray met a sphere event (at `t >= 0`) or an object.
    pub hit: bool,
    /// Distance to the first sphere event or object; infinite when none.
    pub depth: f64,
    /// Normal of the first shaded event (its film's or border's sphere normal, a separating
    /// film's averaged normal), else of the object hit; zero when none.
    pub normal: Vec3,
    /// Shaded events along the ray (up to where the walk stopped); for the physical model,
    /// along the whole path.
    pub shaded: u32,
}

/// Per-tile scratch: buffers reused for every ray, so a ray allocates nothing.
pub struct Scratch {
    pub events: Vec<Event>,
    pub state: RayState,
    pub stats: RenderStats,
}

impl Default for Scratch {
    fn default() -> Self {
        Scratch {
            events: Vec::with_capacity(256),
            state: RayState::new(),
            stats: RenderStats::default(),
        }
    }
}

/// A light as the shader sees it at a point.
#[derive(Clone, Copy, Debug)]
pub(crate) struct LightAt {
    /// Unit direction from the point towards the light.
    pub to_light: Vec3,
    /// Distance to the light (infinite for a directional light).
    pub distance: f64,
    pub intensity: [f64; 3],
}

pub(crate) fn light_at(light: &Light, p: &Vec3) -> LightAt {
    match light {
        // Point lights do not fall off with distance (choice): `intensity` is what arrives
        // at the scene, which is small next to its distance from the lights, as for the
        // directional lights. Shading then does not depend on the scene's unit.
        Light::Point {
            position,
            intensity,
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
                intensity: *intensity,
            }
        }
        Light::Directional {
            direction,
            intensity,
        } => LightAt {
            to_light: -direction.normalize(),
            distance: f64::INFINITY,
            intensity: *intensity,
        },
    }
}

pub(crate) fn add_scaled(acc: &mut [f64; 3], w: &[f64; 3], c: &[f64; 3]) {
    for k in 0..3 {
        acc[k] += w[k] * c[k];
    }
}

/// What [`Scene::walk_ray`] saw of one ray.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Walked {
    /// The first opaque object along the ray (the walk's end).
    pub obj: Option<ObjectHit>,
    /// Every event was walked (the visitor never stopped it).
    pub complete: bool,
    /// Distance to the first sphere event at `t >= 0`, else to the object; infinite when
    /// neither.
    pub depth: f64,
    /// Events visited whose decision was not [`Shade::Nothing`].
    pub shaded: u32,
}

/// Everything a frame's rendering reads, built once: the BVH, the opaque objects with their
/// materials, the lights and the shader parameters.
pub struct Scene<'a> {
    pub geom: &'a GeometryFrame,
    pub bvh: Bvh,
    pub objects: Vec<Opaque>,
    /// The view's lights, directional ones with unit directions.
    pub lights: Vec<Light>,
    pub environment: Environment,
    pub model: ShaderModel,
    pub params: &'a ShadingParams,
    pub physical: &'a PhysicalParams,
    /// What the physical model's light does at films, borders and objects (built only for
    /// that model).
    materials: Option<Materials>,
    /// Sum of all light intensities (the diffusion term's base).
    light_sum: [f64; 3],
    /// Offset for secondary-ray origins, relative to the scene's size.
    eps: f64,
    /// Laterally periodic scenes (the slab measurements of [`crate::slab`]).
    periodic: Option<Periodic>,
}

/// A scene that repeats along `x` and `z` with period `max - min`: a ray that reaches a
/// side of the cell goes on from the opposite side. The geometry must carry the images of
/// the bubbles that cross the sides, so that the walk sees the same spheres on both.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Periodic {
    pub min: [f64; 2],
    pub max: [f64; 2],
    /// The lowest and highest `y` of the geometry: a ray beyond them that goes away from
    /// it leaves the scene.
    pub y: [f64; 2],
}

impl Periodic {
    const AXES: [usize; 2] = [0, 2];

    /// `p` moved into the cell by whole periods, for a ray going along `dir`: a point on
    /// a side belongs to the cell when the ray goes in through it, so a ray that reached
    /// a side goes on from the opposite one.
    pub fn wrap(&self, mut p: Vec3, dir: &Vec3) -> Vec3 {
        for (k, &a) in Self::AXES.iter().enumerate() {
            let w = self.max[k] - self.min[k];
            let mut x = self.min[k] + (p[a] - self.min[k]).rem_euclid(w);
            // rem_euclid can round up to w itself.
            if x >= self.max[k] {
                x = self.min[k];
            }
            if dir[a] < 0.0 && x <= self.min[k] {
                x = self.max[k];
            }
            p[a] = x;
        }
        p
    }

    /// Distance along `ray` (its origin in the cell) to the side it leaves the cell by;
    /// infinite for a ray along `y`.
    pub fn exit(&self, ray: &Ray) -> f64 {
        let mut t = f64::INFINITY;
        for (k, &a) in Self::AXES.iter().enumerate() {
            let d = ray.dir[a];
            if d > 0.0 {
                t = t.min((self.max[k] - ray.origin[a]) / d);
            } else if d < 0.0 {
                t = t.min((self.min[k] - ray.origin[a]) / d);
            }
        }
        t.max(0.0)
    }
}

impl<'a> Scene<'a> {
    pub fn new(
        geom: &'a GeometryFrame,
        view: &'a View,
        shader: &'a Shader,
        environment: Environment,
    ) -> Self {
        let bvh = Bvh::build(geom);
        let mut light_sum = [0.0; 3];
        for l in &view.lights {
            let i = l.intensity();
            for k in 0..3 {
                light_sum[k] += i[k];
            }
        }
        let b = bvh.bounds();
        let mut scale = view.camera.position.abs().max();
        if !b.is_empty() {
            scale = scale.max(b.min.abs().max()).max(b.max.abs().max());
        }
        let materials = (shader.model == ShaderModel::Physical)
            .then(|| Materials::new(&shader.foam, &shader.physical));
        Scene {
            geom,
            bvh,
            objects: opaque_objects(&geom.objects, shader),
            lights: view
                .lights
                .iter()
                .map(|l| match *l {
                    Light::Directional {
                        direction,
                        intensity,
                    } => Light::Directional {
                        direction: direction.normalize(),
                        intensity,
                    },
                    other => other,
                })
                .collect(),
            environment,
            model: shader.model,
            params: &shader.foam,
            physical: &shader.physical,
            materials,
            light_sum,
            eps: 1e-9 * (1.0 + scale),
            periodic: None,
        }
    }

    /// The same scene repeated along `x` and `z` (see [`Periodic`]); only the physical
    /// model follows it.
    pub fn with_periodic_sides(mut self, cell: Periodic) -> Self {
        self.periodic = Some(cell);
        self
    }

    /// Where a segment of the physical model may run to before the periodic cell's side
    /// (`f64::INFINITY` without one, or when the ray is leaving the geometry's height
    /// range), with the ray's origin moved into the cell.
    pub(crate) fn to_cell_side(&self, ray: &mut Ray) -> f64 {
        match &self.periodic {
            Some(c) => {
                let (y, dy) = (ray.origin.y, ray.dir.y);
                if (y >= c.y[1] && dy >= 0.0) || (y <= c.y[0] && dy <= 0.0) {
                    return f64::INFINITY;
                }
                ray.origin = c.wrap(ray.origin, &ray.dir);
                c.exit(ray)
            }
            None => f64::INFINITY,
        }
    }

    /// The one trace loop every model uses: collects the ray's sphere events up to the
    /// first opaque object (or `t_max`), sorts them, and walks them through the decision
    /// ([`crate::decide::walk`]), calling `visit(event, decision, state before it)` for
    /// each event at `t >= 0` until it returns `false`. Counts what it walked.
    pub(crate) fn walk_ray(
        &self,
        ray: &Ray,
        t_max: f64,
        s: &mut Scratch,
        mut visit: impl FnMut(&Event, Shade, &RayState) -> bool,
    ) -> Walked {
        let obj = nearest(&self.objects, ray, 0.0, t_max);
        let t_end = obj.map_or(t_max, |h| h.t);
        s.events.clear();
        let mut tr = TraversalStats::default();
        self.bvh.events(ray, t_end, &mut s.events, &mut tr);
        sort_events(&mut s.events);
        let Scratch {
            events,
            state,
            stats,
        } = s;
        stats.rays_walked += 1;
        stats.bvh_nodes_visited += tr.nodes_visited;
        stats.spheres_tested += tr.spheres_tested;
        stats.sphere_events += events.len() as u64;
        let mut shaded = 0;
        let complete = walk(
            events,
            ray,
            self.params.plateau_width,
            state,
            |_, ev, sh, st| {
                match sh {
                    Shade::Film => stats.films += 1,
                    Shade::SeparatingFilm { .. } => stats.separating_films += 1,
                    Shade::PlateauBorder(_) => stats.plateau_borders += 1,
                    Shade::Nothing => return visit(ev, sh, st),
                }
                shaded += 1;
                visit(ev, sh, st)
            },
        );
        stats.shaded_events += shaded as u64;
        let depth = events
            .iter()
            .find(|e| e.t >= 0.0)
            .map(|e| e.t)
            .or(obj.map(|h| h.t))
            .unwrap_or(f64::INFINITY);
        Walked {
            obj,
            complete,
            depth,
            shaded,
        }
    }

    /// One camera sample under the scene's shading model; `stream` seeds the physical
    /// model's random numbers (the pixel's and sample's own stream).
    pub fn trace(&self, ray: &Ray, stream: u64, s: &mut Scratch) -> SampleResult {
        s.stats.primary_rays += 1;
        match self.model {
            ShaderModel::Kueck2002 => self.trace_kueck(ray, s),
            ShaderModel::Classify => self.trace_classify(ray, s),
            ShaderModel::Normals => self.trace_normals(ray, s),
            ShaderModel::Physical => self.trace_physical(ray, stream, s),
        }
    }

    /// The normal a shaded event reports (its sphere's, a separating film's averaged one).
    fn shade_normal(ev: &Event, shade: &Shade) -> Vec3 {
        match shade {
            Shade::SeparatingFilm { normal, .. } => *normal,
            _ => ev.normal,
        }
    }
}
