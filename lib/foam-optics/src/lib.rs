//! The renderer: a ray tracer over foam geometry frames with three shading models, laid out
//! as pbrt-v4 separates its parts.
//!
//! [`render()`] draws one [`foam_core::GeometryFrame`] (bubbles: spheres clipped by
//! half-spaces; scene objects; optionally a far field) through a [`foam_scene::View`] with a
//! [`foam_scene::Shader`] into an in-memory [`RenderOutput`]: linear RGB plus the AOVs
//! alpha, depth, normal, shaded-event count, sample count and variance. No file I/O here; the `foam-render` binary
//! encodes images.
//!
//! - [`render()`] and [`render_in`]: the scene built once, the model chosen once, pixels in
//!   parallel tiles, bit-identical for any thread count.
//! - [`scene`]: what every model shares ([`RenderScene`]: bubbles and their BVH, opaque
//!   objects, lights, environment) and the one trace loop ([`RenderScene::walk_ray`]).
//! - [`integrator`]: one type per model: the paper's shader of Kück, Vogelgsang & Greiner
//!   2002, §5 (docs/model.md §9), the physically based path tracer (§10), the debug views.
//! - [`lights`]: what a light gives a point, its size and cone, how the path tracer picks
//!   one for next-event estimation, the balance heuristic.
//! - [`materials`], [`prism`], [`spectral`]: what the path tracer's light does at films,
//!   Plateau borders (the liquid prism's phase function) and objects; [`medium`]: the far
//!   field as a scattering medium (§12).
//! - [`scatter`] and [`plateau`]: the scattering math (reflection, Fresnel, film
//!   reflectances) and the Plateau-border lobe of the paper's shader.
//! - [`state`] and [`decide`]: the ray state (the spheres a ray is inside, in entry order)
//!   and the film / Plateau-border decision, a pure function of that state and the event;
//!   [`event`]: the sphere events along a ray.
//! - [`bvh`]: the hierarchy that yields every sphere event along a ray; [`objects`]: the
//!   opaque, Lambertian scene objects; [`environment`]: a constant or a latitude-longitude
//!   HDR map, and the map's distribution for next-event estimation; [`camera`]: the
//!   pinhole camera and the per-pixel sample positions.
//! - [`color`]: linear RGB ([`color::Rgb`]); [`stats`]: what a render counts.
//! - [`slab`] and [`periodic`]: measurements of light through laterally periodic foam slabs
//!   with the path tracer (R, T, l*; docs/model.md §10).

pub mod bvh;
pub mod camera;
pub mod color;
pub mod decide;
pub mod environment;
pub mod event;
pub mod integrator;
pub mod lights;
pub mod materials;
pub mod medium;
pub mod objects;
pub mod periodic;
pub mod plateau;
pub mod prism;
mod render;
pub mod scatter;
pub mod scene;
pub mod slab;
pub mod spectral;
pub mod state;
pub mod stats;

pub use integrator::paper::WEIGHT_CUTOFF;
pub use lights::HIGHLIGHT_EXPONENT;
pub use render::{
    render, render_in, render_with, RenderOutput, Sampling, ADAPTIVE_STEP, DARK_FLOOR, TILE,
};
pub use scene::RenderScene;
pub use stats::RenderStats;
