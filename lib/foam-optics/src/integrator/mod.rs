//! The integrators: one type per shading model, each holding what only it needs beside
//! the shared [`RenderScene`], chosen once per frame ([`crate::render_in`]). Every model
//! walks rays the same way, through [`RenderScene::walk_ray`]; what light does at a film,
//! a border or an object lives apart from them ([`crate::materials`] for the physically
//! based model, [`crate::plateau`] and [`crate::scatter`] for the paper's).
//!
//! - [`paper::PaperShader`]: the paper's local shader (`kueck2002`);
//! - [`physical::PathTracer`]: the physically based path tracer (`physical`);
//! - [`debug::Classify`] and [`debug::Normals`]: the debug views.
//!
//! [`RenderScene`]: crate::scene::RenderScene
//! [`RenderScene::walk_ray`]: crate::scene::RenderScene::walk_ray

pub mod debug;
pub mod paper;
pub mod physical;

use crate::scene::{SampleResult, Scratch};
use foam_core::Ray;

/// A shading model: the colour of one camera sample. The renderer is generic over it, so
/// each model's trace loop is compiled on its own (no dispatch per ray).
pub trait Integrator: Sync {
    /// One camera sample; `stream` seeds the sample's random numbers (the pixel's and
    /// sample's own stream), for the models that draw any.
    fn trace(&self, ray: &Ray, stream: u64, s: &mut Scratch) -> SampleResult;
}
