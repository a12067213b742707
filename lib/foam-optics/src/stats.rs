//! What a render counts: per tile, summed over the image.

/// Counters over a whole image (sums of per-tile counts: exact and order-independent).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RenderStats {
    /// Camera rays traced (pixels × samples).
    pub primary_rays: u64,
    /// Rays walked through the foam: camera rays, the physical model's further path
    /// segments and its shadow rays.
    pub rays_walked: u64,
    /// Sphere-surface events collected along the walked rays (entries and exits).
    pub sphere_events: u64,
    /// Events that were shaded (films, separating films, borders).
    pub shaded_events: u64,
    pub films: u64,
    pub separating_films: u64,
    pub plateau_borders: u64,
    /// Camera rays that ended on an opaque object (before any cut-off).
    pub object_hits: u64,
    /// Shadow rays towards lights from opaque objects.
    pub shadow_rays: u64,
    /// Rays stopped because their weight fell below [`crate::integrator::paper::WEIGHT_CUTOFF`].
    pub early_exits: u64,
    /// Physical model: scatterings (film reflections, border scatterings, diffuse
    /// bounces) over all paths.
    pub scatterings: u64,
    /// Physical model: paths stopped by `[physical] max_depth` (their light is lost).
    pub paths_cut: u64,
    /// Physical model: scatterings in the far field's medium (counted in `scatterings`
    /// too).
    pub medium_scatterings: u64,
    pub bvh_nodes_visited: u64,
    pub spheres_tested: u64,
}

impl RenderStats {
    pub fn add(&mut self, o: &RenderStats) {
        self.primary_rays += o.primary_rays;
        self.rays_walked += o.rays_walked;
        self.scatterings += o.scatterings;
        self.paths_cut += o.paths_cut;
        self.medium_scatterings += o.medium_scatterings;
        self.sphere_events += o.sphere_events;
        self.shaded_events += o.shaded_events;
        self.films += o.films;
        self.separating_films += o.separating_films;
        self.plateau_borders += o.plateau_borders;
        self.object_hits += o.object_hits;
        self.shadow_rays += o.shadow_rays;
        self.early_exits += o.early_exits;
        self.bvh_nodes_visited += o.bvh_nodes_visited;
        self.spheres_tested += o.spheres_tested;
    }
}
