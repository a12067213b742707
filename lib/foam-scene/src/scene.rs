//! `scene.toml` (`foam.scene/1`): the physical world of one shot.

use crate::liquid::{read_drainage, read_liquid, Drainage, Liquid};
use crate::reader::{check_format, Doc, Table, Value};
use crate::{defaults as d, InputError};
use foam_core::{Face, Motion, Plane, Shape, Vec3};
use std::path::{Path, PathBuf};

pub const FORMAT: &str = "foam.scene/1";

/// A validated scene. Field names follow the file's keys.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub seed: u64,
    pub time: TimeParams,
    pub foam: FoamParams,
    pub sources: Vec<Source>,
    /// Expected film ruptures per second over the whole foam (Poisson); 0 = none.
    pub rupture_rate: f64,
    pub objects: Vec<SceneObject>,
    pub solver: SolverSettings,
    /// Gas exchange between bubbles (`[aging]`, docs/model.md §11).
    pub aging: Aging,
    /// Film thinning and thickness-driven rupture (`[films]`, docs/model.md §11).
    pub films: Films,
    /// The liquid's properties (`[liquid]`, with the `[films]` keys that say the same).
    pub liquid: Liquid,
    /// The liquid flowing through the borders (`[drainage]`, docs/model.md §11).
    pub drainage: Drainage,
}

/// How bubbles exchange gas (`[aging] model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AgingModel {
    /// Radii are fixed for life (the paper's model).
    None,
    /// Gas diffuses through each film between overlapping bubbles:
    /// `dV_i/dt = −Σ_j κ A_ij (p_i − p_j)`.
    Diffusion,
    /// Lemlich's mean field: `dR_i/dt = K (1/R21 − 1/R_i)`.
    Lemlich,
}

/// `[aging]`: coarsening by gas diffusion. Lengths, times and pressures in scene units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aging {
    pub model: AgingModel,
    /// γ: a bubble's pressure is `ambient_pressure + 4γ/R` (Laplace–Young, two surfaces).
    pub surface_tension: f64,
    /// κ of `diffusion`: gas volume per unit film area, time and pressure difference.
    pub permeability: f64,
    /// K of `lemlich` (length² per time).
    pub rate: f64,
    /// p0: the pressure of the air around the foam.
    pub ambient_pressure: f64,
    /// `diffusion`: gas also leaves through the films of surface bubbles that face the air.
    pub exposed: bool,
    /// A bubble that shrinks below this radius dissolves; its gas is lost.
    pub min_radius: f64,
}

impl Aging {
    pub fn is_on(&self) -> bool {
        self.model != AgingModel::None
    }
}

/// How films thin (`[films] model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilmModel {
    /// Films keep no thickness (ruptures, if any, come from `[rupture] rate`).
    None,
    /// Reynolds thinning under a capillary suction that grows with height (hydrostatic
    /// drainage profile); films thinner than the critical thickness rupture.
    Drainage,
}

/// `[films]`: film thickness, drainage and thickness-driven rupture. Thicknesses in nm;
/// the liquid's properties (viscosity, density, the length unit) are the scene's
/// [`Liquid`], which `[films]` may also give under its own names.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Films {
    pub model: FilmModel,
    pub initial_thickness_nm: f64,
    /// A film thinner than this ruptures.
    pub critical_thickness_nm: f64,
    /// The suction on a film at the bottom of the foam (the Plateau borders' capillary
    /// pressure), Pa, when no `[drainage]` model gives the borders' own.
    pub capillary_pressure_pa: f64,
}

impl Films {
    pub fn is_on(&self) -> bool {
        self.model != FilmModel::None
    }
}

/// The velocity solve's stopping rule (an extension of the paper: `[solver]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverSettings {
    /// Relative residual at which conjugate gradients stop.
    pub tolerance: f64,
    pub max_iterations: u32,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeParams {
    pub fps: f64,
    /// Frames written: `0..frames`; frame `f` is the state at `t = f / fps`.
    pub frames: u32,
    pub max_step_s: f64,
    /// Largest displacement per step as a fraction of the smallest radius.
    pub cfl: f64,
    pub integrator: Integrator,
}

impl TimeParams {
    pub fn frame_time(&self, frame: u32) -> f64 {
        frame as f64 / self.fps
    }
    /// The simulated time of the last frame.
    pub fn end_time(&self) -> f64 {
        self.frame_time(self.frames.saturating_sub(1))
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    Euler,
    Midpoint,
}

/// Bubble–bubble coefficients (docs/model.md §2, §4).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FoamParams {
    pub k_r: f64,
    pub k_a: f64,
    pub k_v: f64,
    pub k_air: f64,
    pub gravity: Vec3,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Source {
    pub name: String,
    /// When the source starts adding bubbles (a `count` is placed at this time).
    pub start_s: f64,
    /// When a `rate` stops; `None` = the end of the shot.
    pub stop_s: Option<f64>,
    pub kind: SourceKind,
}

#[derive(Clone, Debug, PartialEq)]
pub enum SourceKind {
    /// Bubbles drawn at random: `count` at `start_s`, then `rate` per second (Poisson).
    Random {
        count: u32,
        rate: f64,
        region: Region,
        radius: RadiusDist,
        velocity: Vec3,
    },
    /// Bubbles read from a Parquet table with columns `x, y, z, radius` (and optionally
    /// `frame`, `vx, vy, vz`); `frame` picks one frame of a `frame` column (default: the
    /// last). A relative path is relative to the scene file's folder.
    File { path: PathBuf, frame: Option<u64> },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Region {
    Box { min: Vec3, max: Vec3 },
    Sphere { center: Vec3, radius: f64 },
}

/// The distribution of new bubbles' radii.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RadiusDist {
    Fixed(f64),
    Uniform {
        min: f64,
        max: f64,
    },
    /// `mean` is the arithmetic mean of the radius, `sigma` the standard deviation of
    /// `ln(radius)`.
    Lognormal {
        mean: f64,
        sigma: f64,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectCoefficients {
    pub k_r: f64,
    pub k_a: f64,
    pub k_of: f64,
}

/// A scene object: its shape at `t = 0`, how it moves, and its contact coefficients.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneObject {
    pub name: String,
    pub shape: Shape,
    pub motion: Motion,
    pub coefficients: ObjectCoefficients,
    pub visible: bool,
}

impl SceneObject {
    /// The object's shape at time `t` (the one place object motion is applied).
    pub fn shape_at(&self, t: f64) -> Shape {
        self.motion.shape_at(&self.shape, t)
    }
    pub fn kind_name(&self) -> &'static str {
        match self.shape {
            Shape::Plane(_) => "plane",
            Shape::Sphere { .. } => "sphere",
            Shape::Box { .. } => "box",
            Shape::Convex { .. } => "convex",
        }
    }
}

impl Scene {
    /// Reads and validates a scene file; file sources are resolved against its folder.
    pub fn from_file(path: &Path) -> Result<Scene, InputError> {
        let text = crate::read_text(path)?;
        let base = path.parent().unwrap_or(Path::new(""));
        Scene::parse(&text, &path.display().to_string(), Some(base))
    }

    /// Parses scene text. `file` names it in errors; `base_dir` resolves relative source
    /// files (`None` keeps them as written).
    pub fn parse(text: &str, file: &str, base_dir: Option<&Path>) -> Result<Scene, InputError> {
        Scene::read(&Doc::new(file, text), base_dir)
    }

    /// Reads a scene from `doc` (see [`Scene::parse`]); a [`Doc::with_key_log`] records
    /// the keys asked.
    pub fn read(doc: &Doc<'_>, base_dir: Option<&Path>) -> Result<Scene, InputError> {
        let root_span = doc.parse()?;
        let root = Table::root(doc, &root_span);
        check_format(&root, FORMAT)?;
        let seed = root.opt("seed", |v| v.u64())?.unwrap_or(d::SEED);
        let time = read_time(&root)?;
        let foam = read_foam(&root)?;
        let mut sources = vec![];
        for (i, t) in root.tables("source")?.into_iter().enumerate() {
            sources.push(read_source(&t, i, base_dir)?);
        }
        check_unique(&root, "source", sources.iter().map(|s| s.name.as_str()))?;
        let rupture_rate = match root.table("rupture")? {
            Some(t) => {
                let r = t
                    .opt("rate", |v| v.non_negative())?
                    .unwrap_or(d::RUPTURE_RATE);
                t.finish()?;
                r
            }
            None => d::RUPTURE_RATE,
        };
        let mut objects = vec![];
        for t in root.tables("object")? {
            objects.push(read_object(&t)?);
        }
        check_unique(&root, "object", objects.iter().map(|o| o.name.as_str()))?;
        let mut solver = SolverSettings {
            tolerance: d::SOLVER_TOLERANCE,
            max_iterations: d::SOLVER_MAX_ITERATIONS,
        };
        if let Some(t) = root.table("solver")? {
            solver.tolerance = t
                .opt("tolerance", |v| {
                    let x = v.f64()?;
                    if x > 0.0 && x < 1.0 {
                        Ok(x)
                    } else {
                        Err(v.error(format!(
                            "expected a relative tolerance in (0, 1), found {x}"
                        )))
                    }
                })?
                .unwrap_or(solver.tolerance);
            solver.max_iterations = t
                .opt("max_iterations", |v| {
                    let n = v.u32()?;
                    if n == 0 {
                        Err(v.error("expected at least 1 iteration"))
                    } else {
                        Ok(n)
                    }
                })?
                .unwrap_or(solver.max_iterations);
            t.finish()?;
        }
        let aging = read_aging(&root)?;
        let films_table = root.table("films")?;
        let films = read_films(films_table.as_ref())?;
        let liquid = read_liquid(&root, films_table.as_ref())?;
        if let Some(t) = &films_table {
            t.finish()?;
        }
        let drainage = read_drainage(&root, &liquid)?;
        if drainage.is_on() && films.is_on() {
            if let Some(t) = films_table
                .as_ref()
                .filter(|t| t.has("capillary_pressure_pa"))
            {
                return Err(t.error_at(
                    "capillary_pressure_pa",
                    "with a [drainage] model the films' suction is the borders' own capillary pressure, from the liquid fraction: leave this key out",
                ));
            }
        }
        root.finish()?;
        Ok(Scene {
            seed,
            time,
            foam,
            sources,
            rupture_rate,
            objects,
            solver,
            aging,
            films,
            liquid,
            drainage,
        })
    }

    /// The object with this name.
    pub fn object(&self, name: &str) -> Option<&SceneObject> {
        self.objects.iter().find(|o| o.name == name)
    }
}

fn check_unique<'a>(
    root: &Table<'_, '_>,
    key: &str,
    names: impl Iterator<Item = &'a str>,
) -> Result<(), InputError> {
    let names: Vec<_> = names.collect();
    for (i, n) in names.iter().enumerate() {
        if let Some(j) = names[..i].iter().position(|m| m == n) {
            let tables = root.tables(key)?;
            let e = tables[i].error_at(
                "name",
                format!("the name \"{n}\" is already used by {key}[{j}]: names must be unique"),
            );
            return Err(e);
        }
    }
    Ok(())
}

fn read_time(root: &Table<'_, '_>) -> Result<TimeParams, InputError> {
    let mut p = TimeParams {
        fps: d::FPS,
        frames: d::FRAMES,
        max_step_s: d::MAX_STEP_S,
        cfl: d::CFL,
        integrator: Integrator::Euler,
    };
    if let Some(t) = root.table("time")? {
        p.fps = t.opt("fps", |v| v.positive())?.unwrap_or(p.fps);
        if let Some(f) = t.opt("frames", |v| {
            let f = v.u32()?;
            if f == 0 {
                Err(v.error("expected at least 1 frame, found 0"))
            } else {
                Ok(f)
            }
        })? {
            p.frames = f;
        }
        p.max_step_s = t
            .opt("max_step_s", |v| v.positive())?
            .unwrap_or(p.max_step_s);
        p.cfl = t
            .opt("cfl", |v| {
                let c = v.positive()?;
                if c > 1.0 {
                    Err(v.error(format!("expected a number in (0, 1] (a fraction of the smallest radius), found {c}")))
                } else {
                    Ok(c)
                }
            })?
            .unwrap_or(p.cfl);
        p.integrator = t
            .opt("integrator", |v| {
                v.choice(&[
                    ("euler", Integrator::Euler),
                    ("midpoint", Integrator::Midpoint),
                ])
            })?
            .unwrap_or(p.integrator);
        t.finish()?;
    }
    Ok(p)
}

fn read_foam(root: &Table<'_, '_>) -> Result<FoamParams, InputError> {
    let g = d::GRAVITY;
    let mut p = FoamParams {
        k_r: d::K_R,
        k_a: d::K_A,
        k_v: d::K_V,
        k_air: d::K_AIR,
        gravity: Vec3::new(g[0], g[1], g[2]),
    };
    if let Some(t) = root.table("foam")? {
        p.k_r = t.opt("k_r", |v| v.non_negative())?.unwrap_or(p.k_r);
        p.k_a = t.opt("k_a", |v| v.non_negative())?.unwrap_or(p.k_a);
        p.k_v = t.opt("k_v", |v| v.non_negative())?.unwrap_or(p.k_v);
        p.k_air = t
            .opt("k_air", |v| {
                let k = v.f64()?;
                if k > 0.0 {
                    Ok(k)
                } else {
                    Err(v.error(format!(
                        "expected k_air > 0, found {k}: without air resistance a free cluster under gravity has no finite velocity (docs/model.md §5)"
                    )))
                }
            })?
            .unwrap_or(p.k_air);
        p.gravity = t.opt("gravity", |v| v.vec3())?.unwrap_or(p.gravity);
        t.finish()?;
    }
    Ok(p)
}

fn read_aging(root: &Table<'_, '_>) -> Result<Aging, InputError> {
    let mut a = Aging {
        model: AgingModel::None,
        surface_tension: d::SURFACE_TENSION,
        permeability: d::PERMEABILITY,
        rate: d::LEMLICH_RATE,
        ambient_pressure: d::AMBIENT_PRESSURE,
        exposed: false,
        min_radius: d::MIN_RADIUS,
    };
    let Some(t) = root.table("aging")? else {
        return Ok(a);
    };
    a.model = t
        .opt("model", |v| {
            v.choice(&[
                ("none", AgingModel::None),
                ("diffusion", AgingModel::Diffusion),
                ("lemlich", AgingModel::Lemlich),
            ])
        })?
        .unwrap_or(a.model);
    a.surface_tension = t
        .opt("surface_tension", |v| v.positive())?
        .unwrap_or(a.surface_tension);
    a.permeability = t
        .opt("permeability", |v| v.non_negative())?
        .unwrap_or(a.permeability);
    a.rate = t.opt("rate", |v| v.non_negative())?.unwrap_or(a.rate);
    a.ambient_pressure = t
        .opt("ambient_pressure", |v| v.non_negative())?
        .unwrap_or(a.ambient_pressure);
    a.exposed = t.opt("exposed", |v| v.bool())?.unwrap_or(a.exposed);
    a.min_radius = t
        .opt("min_radius", |v| v.positive())?
        .unwrap_or(a.min_radius);
    if a.exposed && a.model != AgingModel::Diffusion {
        return Err(t.error_at(
            "exposed",
            "`exposed` goes only with model = \"diffusion\" (the mean field has no surface)",
        ));
    }
    t.finish()?;
    Ok(a)
}

fn read_films(t: Option<&Table<'_, '_>>) -> Result<Films, InputError> {
    let mut f = Films {
        model: FilmModel::None,
        initial_thickness_nm: d::INITIAL_THICKNESS_NM,
        critical_thickness_nm: d::CRITICAL_THICKNESS_NM,
        capillary_pressure_pa: d::CAPILLARY_PRESSURE_PA,
    };
    let Some(t) = t else {
        return Ok(f);
    };
    f.model = t
        .opt("model", |v| {
            v.choice(&[("none", FilmModel::None), ("drainage", FilmModel::Drainage)])
        })?
        .unwrap_or(f.model);
    f.initial_thickness_nm = t
        .opt("initial_thickness_nm", |v| v.positive())?
        .unwrap_or(f.initial_thickness_nm);
    f.critical_thickness_nm = t
        .opt("critical_thickness_nm", |v| v.non_negative())?
        .unwrap_or(f.critical_thickness_nm);
    if f.critical_thickness_nm >= f.initial_thickness_nm {
        return Err(t.error_at(
            "critical_thickness_nm",
            format!(
                "expected a critical thickness below initial_thickness_nm ({} nm), found {} nm: every film would rupture at once",
                f.initial_thickness_nm, f.critical_thickness_nm
            ),
        ));
    }
    f.capillary_pressure_pa = t
        .opt("capillary_pressure_pa", |v| v.non_negative())?
        .unwrap_or(f.capillary_pressure_pa);
    Ok(f)
}

fn read_region(v: &Value<'_, '_>) -> Result<Region, InputError> {
    let t = v.table()?;
    #[derive(Clone, Copy)]
    enum K {
        Box,
        Sphere,
    }
    let kind = t.req("kind", "\"box\" or \"sphere\"", |v| {
        v.choice(&[("box", K::Box), ("sphere", K::Sphere)])
    })?;
    let r = match kind {
        K::Box => {
            let min = t.req("min", "the box's lower corner [x, y, z]", |v| v.vec3())?;
            let max = t.req("max", "the box's upper corner [x, y, z]", |v| v.vec3())?;
            if !(min.x < max.x && min.y < max.y && min.z < max.z) {
                return Err(t.error_at(
                    "max",
                    format!("empty region: max must exceed min on every axis, found min = [{}, {}, {}], max = [{}, {}, {}]", min.x, min.y, min.z, max.x, max.y, max.z),
                ));
            }
            Region::Box { min, max }
        }
        K::Sphere => {
            let center = t.req("center", "the sphere's centre [x, y, z]", |v| v.vec3())?;
            let radius = t.req("radius", "the sphere's radius", |v| {
                v.positive().map_err(|_| {
                    v.error(format!(
                        "empty region: expected a radius > 0, found {}",
                        v.f64().unwrap_or(f64::NAN)
                    ))
                })
            })?;
            Region::Sphere { center, radius }
        }
    };
    t.finish()?;
    Ok(r)
}

fn read_radius(v: &Value<'_, '_>) -> Result<RadiusDist, InputError> {
    let t = v.table()?;
    #[derive(Clone, Copy)]
    enum K {
        Fixed,
        Uniform,
        Lognormal,
    }
    let kind = t.req("kind", "\"fixed\", \"uniform\" or \"lognormal\"", |v| {
        v.choice(&[
            ("fixed", K::Fixed),
            ("uniform", K::Uniform),
            ("lognormal", K::Lognormal),
        ])
    })?;
    let r = match kind {
        K::Fixed => RadiusDist::Fixed(t.req("value", "the radius", |v| v.positive())?),
        K::Uniform => {
            let min = t.req("min", "the smallest radius", |v| v.positive())?;
            let max = t.req("max", "the largest radius", |v| v.positive())?;
            if max < min {
                return Err(t.error_at("max", format!("expected max >= min ({min}), found {max}")));
            }
            RadiusDist::Uniform { min, max }
        }
        K::Lognormal => RadiusDist::Lognormal {
            mean: t.req("mean", "the mean radius", |v| v.positive())?,
            sigma: t.req("sigma", "the standard deviation of ln(radius)", |v| {
                v.non_negative()
            })?,
        },
    };
    t.finish()?;
    Ok(r)
}

fn read_source(t: &Table<'_, '_>, index: usize, base: Option<&Path>) -> Result<Source, InputError> {
    let name = t
        .opt("name", |v| v.str().map(str::to_string))?
        .unwrap_or_else(|| format!("source{index}"));
    let start_s = t.opt("start_s", |v| v.non_negative())?.unwrap_or(0.0);
    let stop_s = t.opt("stop_s", |v| v.non_negative())?;
    if let Some(stop) = stop_s {
        if stop <= start_s {
            return Err(t.error_at(
                "stop_s",
                format!("expected stop_s > start_s ({start_s}), found {stop}"),
            ));
        }
    }
    let kind = if let Some(file) = t.opt("file", |v| v.str().map(str::to_string))? {
        for k in ["count", "rate", "region", "radius", "velocity"] {
            if t.has(k) {
                return Err(t.error_at(k, format!("`{k}` does not go with `file`: a file source takes its bubbles from the table")));
            }
        }
        let frame = t.opt("frame", |v| v.u64())?;
        let p = PathBuf::from(&file);
        let path = match base {
            Some(b) if p.is_relative() => b.join(p),
            _ => p,
        };
        SourceKind::File { path, frame }
    } else {
        if t.has("frame") {
            return Err(t.error_at("frame", "`frame` goes only with `file`"));
        }
        let count = t.opt("count", |v| v.u32())?.unwrap_or(0);
        let rate = t.opt("rate", |v| v.non_negative())?.unwrap_or(0.0);
        if count == 0 && rate == 0.0 {
            return Err(t.error("this source adds no bubbles: set `count` (placed at start_s), `rate` (per second) or `file`"));
        }
        let region = t.req(
            "region",
            "where bubbles appear: { kind = \"box\", ... } or { kind = \"sphere\", ... }",
            read_region,
        )?;
        let radius = t.req(
            "radius",
            "the radius distribution: { kind = \"fixed\" | \"uniform\" | \"lognormal\", ... }",
            read_radius,
        )?;
        let velocity = t.opt("velocity", |v| v.vec3())?.unwrap_or_else(Vec3::zeros);
        SourceKind::Random {
            count,
            rate,
            region,
            radius,
            velocity,
        }
    };
    t.finish()?;
    Ok(Source {
        name,
        start_s,
        stop_s,
        kind,
    })
}

fn read_plane(v: &Value<'_, '_>) -> Result<Plane, InputError> {
    let t = v.table()?;
    let point = t.req("point", "a point on the plane [x, y, z]", |v| v.vec3())?;
    let normal = t.req("normal", "the inward normal [x, y, z]", |v| v.direction())?;
    t.finish()?;
    Ok(Plane { point, normal })
}

fn read_object(t: &Table<'_, '_>) -> Result<SceneObject, InputError> {
    let name = t.req("name", "a unique name (materials refer to it)", |v| {
        let s = v.str()?;
        if s.is_empty() {
            Err(v.error("expected a non-empty name"))
        } else {
            Ok(s.to_string())
        }
    })?;
    #[derive(Clone, Copy)]
    enum K {
        Plane,
        Sphere,
        Box,
        Convex,
    }
    let kind = t.req(
        "kind",
        "\"plane\", \"sphere\", \"box\" or \"convex\"",
        |v| {
            v.choice(&[
                ("plane", K::Plane),
                ("sphere", K::Sphere),
                ("box", K::Box),
                ("convex", K::Convex),
            ])
        },
    )?;
    let shape = match kind {
        K::Plane => Shape::Plane(Plane {
            point: t.req("point", "a point on the plane [x, y, z]", |v| v.vec3())?,
            normal: t.req(
                "normal",
                "the normal [x, y, z], pointing to the foam's side",
                |v| v.direction(),
            )?,
        }),
        K::Sphere => Shape::Sphere {
            center: t.req("center", "the sphere's centre [x, y, z]", |v| v.vec3())?,
            radius: t.req("radius", "the sphere's radius", |v| v.positive())?,
        },
        K::Box => {
            let min = t.req("min", "the box's lower corner [x, y, z]", |v| v.vec3())?;
            let max = t.req("max", "the box's upper corner [x, y, z]", |v| v.vec3())?;
            if !(min.x < max.x && min.y < max.y && min.z < max.z) {
                return Err(t.error_at("max", "empty box: max must exceed min on every axis"));
            }
            let mut open = vec![];
            if let Some(v) = t.get("open") {
                for f in v.array()? {
                    let s = f.str()?;
                    let face = Face::parse(s)
                        .ok_or_else(|| f.error(format!("expected a face \"+x\", \"-x\", \"+y\", \"-y\", \"+z\" or \"-z\", found \"{s}\"")))?;
                    if open.contains(&face) {
                        return Err(f.error(format!("face \"{s}\" is listed twice")));
                    }
                    open.push(face);
                }
            }
            Shape::Box { min, max, open }
        }
        K::Convex => {
            let v = t.req(
                "planes",
                "the container's face planes, normals pointing inward",
                |v| v.array(),
            )?;
            if v.is_empty() {
                return Err(t.error_at("planes", "expected at least one plane"));
            }
            Shape::Convex {
                planes: v.iter().map(read_plane).collect::<Result<_, _>>()?,
            }
        }
    };
    let coefficients = ObjectCoefficients {
        k_r: t.opt("k_r", |v| v.non_negative())?.unwrap_or(d::OBJECT_K_R),
        k_a: t.opt("k_a", |v| v.non_negative())?.unwrap_or(d::OBJECT_K_A),
        k_of: t
            .opt("k_of", |v| v.non_negative())?
            .unwrap_or(d::OBJECT_K_OF),
    };
    let velocity = t.opt("velocity", |v| v.vec3())?.unwrap_or_else(Vec3::zeros);
    let visible = t.opt("visible", |v| v.bool())?.unwrap_or(true);
    t.finish()?;
    Ok(SceneObject {
        name,
        shape,
        motion: Motion::Constant { velocity },
        coefficients,
        visible,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const EXAMPLE: &str = include_str!("../../../pipelines/examples/example-scene.toml");

    fn err(text: &str) -> InputError {
        Scene::parse(text, "s.toml", None).unwrap_err()
    }

    #[test]
    fn the_spec_example_reads() {
        let s = Scene::parse(EXAMPLE, "example-scene.toml", Some(Path::new("/x"))).unwrap();
        assert_eq!(s.seed, 7);
        assert_eq!(s.sources.len(), 3);
        assert_eq!(s.objects.len(), 4);
        assert_eq!(s.time.integrator, Integrator::Euler);
        assert!(
            matches!(&s.sources[2].kind, SourceKind::File { path, frame: Some(99) } if path == Path::new("/x/start.parquet"))
        );
        let n = match &s.objects[0].shape {
            Shape::Plane(p) => p.normal,
            _ => panic!(),
        };
        assert!((n.norm() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn errors_name_key_line_and_expectation() {
        let e = err("format = \"foam.scene/1\"\n[time]\nfps = -2\n");
        assert_eq!((e.line, e.key.as_str()), (Some(3), "time.fps"));
        assert!(e.message.contains("> 0"), "{e}");
        let e = err("format = \"foam.scene/1\"\n[foam]\nk_air = 0\n");
        assert!(e.to_string().starts_with("s.toml:3: `foam.k_air`"), "{e}");
        let e = err("format = \"foam.scene/1\"\n[time]\nfsp = 2\n");
        assert_eq!(e.key, "time.fsp");
        assert!(e.message.contains("unknown key"));
        let e = err("format = \"foam.scene/1\"\n[foam]\nk_r = nan\n");
        assert!(e.message.contains("finite"), "{e}");
        let e = err("format = \"foam.scene/1\"\n[foam]\nk_r = \"one\"\n");
        assert!(
            e.message.contains("expected a number, found the string"),
            "{e}"
        );
        let e = err("format = \"foam.scene/2\"\n");
        assert_eq!(e.kind, crate::InputErrorKind::UnsupportedVersion);
        let e = err("format = \"foam.scene/1\"\n[[source]]\ncount = 3\nregion = { kind = \"box\", min = [0, 0, 0], max = [1, 0, 1] }\nradius = { kind = \"fixed\", value = 0.1 }\n");
        assert!(e.message.contains("empty region"), "{e}");
        assert_eq!(e.line, Some(4));
        let e = err("format = \"foam.scene/1\"\n[[source]]\ncount = 3\nregion = { kind = \"sphere\", center = [0, 0, 0], radius = 1 }\nradius = { kind = \"fixed\", value = -0.1 }\n");
        assert_eq!(e.key, "source[0].radius.value");
        let e = err("format = \"foam.scene/1\"\n[[object]]\nname = \"a\"\nkind = \"plane\"\npoint = [0,0,0]\nnormal = [0,1,0]\n[[object]]\nname = \"a\"\nkind = \"sphere\"\ncenter = [0,0,0]\nradius = 1\n");
        assert!(e.message.contains("already used"), "{e}");
        assert_eq!(e.line, Some(8));
        let e = err("format = \"foam.scene/1\"\n[[object]]\nname = \"a\"\nkind = \"cone\"\n");
        assert!(e.message.contains("\"plane\""), "{e}");
        let e = err("format = \"foam.scene/1\"\n[time\n");
        assert!(e.message.contains("syntax"), "{e}");
        // The offending line is quoted.
        assert!(e.message.ends_with("in `[time`"), "{e}");
        assert_eq!(e.line, Some(2));
        let e = err("seed = 1\n");
        assert_eq!((e.line, e.key.as_str()), (Some(1), "format"));
    }
}
