//! Every default of the input files, in one place. `docs/inputs.md` lists the same values
//! with their units; a test there checks that the two agree.

// scene.toml
pub const SEED: u64 = 0;
pub const FPS: f64 = 25.0;
pub const FRAMES: u32 = 50;
pub const MAX_STEP_S: f64 = 0.01;
pub const CFL: f64 = 0.1;
pub const K_R: f64 = 1.0;
pub const K_A: f64 = 0.3;
pub const K_V: f64 = 0.5;
pub const K_AIR: f64 = 0.1;
pub const GRAVITY: [f64; 3] = [0.0, -0.5, 0.0];
pub const RUPTURE_RATE: f64 = 0.0;
/// 1e-5 moves the bubbles some 10⁴ times less than halving the time step does, with
/// either integrator (BENCHMARKS.md, "The solver tolerance, measured against the
/// integrator"): well inside the integration error, at two CG iterations a step fewer
/// than 1e-6.
pub const SOLVER_TOLERANCE: f64 = 1e-5;
pub const SOLVER_MAX_ITERATIONS: u32 = 1000;
pub const OBJECT_K_R: f64 = 2.0;
pub const OBJECT_K_A: f64 = 0.0;
pub const OBJECT_K_OF: f64 = 0.5;
pub const SURFACE_TENSION: f64 = 0.03;
pub const PERMEABILITY: f64 = 0.001;
pub const LEMLICH_RATE: f64 = 0.001;
pub const AMBIENT_PRESSURE: f64 = 1.0;
pub const MIN_RADIUS: f64 = 0.001;
pub const INITIAL_THICKNESS_NM: f64 = 2000.0;
pub const CRITICAL_THICKNESS_NM: f64 = 50.0;
/// Water.
pub const VISCOSITY_PA_S: f64 = 0.001;
/// 2γ/r for a Plateau border of radius r = 0.6 mm in a soap solution (γ = 0.03 N/m).
pub const CAPILLARY_PRESSURE_PA: f64 = 100.0;
pub const LIQUID_DENSITY_KG_M3: f64 = 1000.0;
/// Scene lengths are metres, as in the shots.
pub const LENGTH_UNIT_M: f64 = 1.0;
/// Water with a surfactant that halves its surface tension, N/m.
pub const SURFACE_TENSION_N_M: f64 = 0.035;
/// Standard gravity, down the y axis.
pub const LIQUID_GRAVITY_M_S2: [f64; 3] = [0.0, -9.81, 0.0];
/// A wet foam, as freshly poured.
pub const INITIAL_LIQUID_FRACTION: f64 = 0.1;
/// The flow resistance `f` of a Plateau border with rigid walls (Verbist, Weaire and
/// Kraynik 1996 give about 50).
pub const CHANNEL_RESISTANCE: f64 = 50.0;
/// The node resistance `f_n` of the node-dominated model: the value at which both models
/// drain a foam of liquid fraction 0.05 at the same speed, `f · L/√A` there (docs/model.md
/// §11; measured values depend on the surfactant).
pub const NODE_RESISTANCE: f64 = 230.0;
pub const DRAINAGE_CELLS: u32 = 200;
pub const MAX_DRAINAGE_CELLS: u32 = 100_000;

// view.toml
pub const FOV_Y_DEG: f64 = 35.0;
pub const UP: [f64; 3] = [0.0, 1.0, 0.0];
pub const WIDTH: u32 = 800;
pub const HEIGHT: u32 = 630;
pub const SAMPLES: u32 = 1;
/// Off: every pixel takes `samples`.
pub const NOISE_THRESHOLD: f64 = 0.0;
/// One 4 × 4 grid of strata before a pixel's variance is first trusted.
pub const MIN_SAMPLES: u32 = 16;
/// The physical model's frames are denoised (the paper's model and the debug views never).
pub const DENOISE: bool = true;
/// `image.view`'s default is `ViewTransform::Standard`.
pub const EXPOSURE: f64 = 0.0;
/// The largest `image.exposure` either way, stops (2^64 is about 1.8e19: far past any
/// use, so a larger value is taken for a typo).
pub const MAX_EXPOSURE: f64 = 64.0;
pub const ENVIRONMENT: [f64; 3] = [0.05, 0.06, 0.08];
pub const ENVIRONMENT_INTENSITY: f64 = 1.0;
pub const ENVIRONMENT_ROTATION_DEG: f64 = 0.0;
pub const LOD_MIN_PIXELS: f64 = 1.0;
pub const LOD_BAND: f64 = 2.0;

// shader.toml
pub const IOR: f64 = 1.33;
pub const PLATEAU_WIDTH: f64 = 0.004;
pub const PLATEAU_EXPONENT: f64 = 20.0;
pub const DIFFUSION: f64 = 0.3;
pub const PLATEAU_OPACITY: f64 = 0.3;
pub const PLATEAU_COLOR: [f64; 3] = [1.0, 1.0, 1.0];
pub const FILM_TINT: [f64; 3] = [1.0, 1.0, 1.0];
pub const INTERFERENCE: bool = false;
pub const FILM_THICKNESS_NM: f64 = 500.0;
/// A moderately wet foam (the liquid fraction of the cells' rounding, docs/model.md §13).
pub const LIQUID_FRACTION: f64 = 0.05;
/// The wet limit: bubbles just spherical, as randomly close-packed spheres leave
/// 36 % of space between them; wetter is a bubbly liquid, no foam.
pub const MAX_LIQUID_FRACTION: f64 = 0.36;
pub const MATERIAL_COLOR: [f64; 3] = [0.7, 0.7, 0.7];
pub const ABSORPTION: [f64; 3] = [0.0, 0.0, 0.0];
pub const MAX_DEPTH: u32 = 1000;
/// Physically complete by default: the furnace and the other energy laws hold.
pub const CAUSTICS: bool = true;

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt3(v: [f64; 3]) -> String {
        format!("[{}, {}, {}]", v[0], v[1], v[2])
    }

    /// docs/inputs.md states every default: each row's default column must match.
    #[test]
    fn the_reference_page_lists_these_defaults() {
        let doc = include_str!("../../../docs/inputs.md");
        let rows: &[(&str, String)] = &[
            ("seed", SEED.to_string()),
            ("time.fps", FPS.to_string()),
            ("time.frames", FRAMES.to_string()),
            ("time.max_step_s", MAX_STEP_S.to_string()),
            ("time.cfl", CFL.to_string()),
            ("foam.k_r", K_R.to_string()),
            ("foam.k_a", K_A.to_string()),
            ("foam.k_v", K_V.to_string()),
            ("foam.k_air", K_AIR.to_string()),
            ("foam.gravity", fmt3(GRAVITY)),
            ("solver.tolerance", format!("{SOLVER_TOLERANCE:e}")),
            ("solver.max_iterations", SOLVER_MAX_ITERATIONS.to_string()),
            ("rupture.rate", RUPTURE_RATE.to_string()),
            ("liquid.viscosity_pa_s", VISCOSITY_PA_S.to_string()),
            (
                "liquid.surface_tension_n_m",
                SURFACE_TENSION_N_M.to_string(),
            ),
            ("liquid.density_kg_m3", LIQUID_DENSITY_KG_M3.to_string()),
            ("liquid.length_unit_m", LENGTH_UNIT_M.to_string()),
            ("liquid.gravity_m_s2", fmt3(LIQUID_GRAVITY_M_S2)),
            (
                "drainage.initial_liquid_fraction",
                INITIAL_LIQUID_FRACTION.to_string(),
            ),
            (
                "drainage.resistance",
                format!("{CHANNEL_RESISTANCE} (channel), {NODE_RESISTANCE} (node)"),
            ),
            ("drainage.cells", DRAINAGE_CELLS.to_string()),
            (
                "films.capillary_pressure_pa",
                CAPILLARY_PRESSURE_PA.to_string(),
            ),
            ("object[i].k_r", OBJECT_K_R.to_string()),
            ("object[i].k_a", OBJECT_K_A.to_string()),
            ("object[i].k_of", OBJECT_K_OF.to_string()),
            ("camera.fov_y_deg", FOV_Y_DEG.to_string()),
            ("camera.up", fmt3(UP)),
            ("image.width", WIDTH.to_string()),
            ("image.height", HEIGHT.to_string()),
            ("image.samples", SAMPLES.to_string()),
            ("image.noise_threshold", NOISE_THRESHOLD.to_string()),
            ("image.min_samples", MIN_SAMPLES.to_string()),
            ("image.denoise", DENOISE.to_string()),
            ("image.view", "`\"standard\"`".to_string()),
            ("image.exposure", EXPOSURE.to_string()),
            ("environment.color", fmt3(ENVIRONMENT)),
            ("environment.intensity", ENVIRONMENT_INTENSITY.to_string()),
            (
                "environment.rotation_deg",
                ENVIRONMENT_ROTATION_DEG.to_string(),
            ),
            ("lod.min_pixels", LOD_MIN_PIXELS.to_string()),
            ("lod.band", LOD_BAND.to_string()),
            ("foam.ior", IOR.to_string()),
            ("foam.plateau_width", PLATEAU_WIDTH.to_string()),
            ("foam.plateau_exponent", PLATEAU_EXPONENT.to_string()),
            ("foam.diffusion", DIFFUSION.to_string()),
            ("foam.plateau_opacity", PLATEAU_OPACITY.to_string()),
            ("foam.plateau_color", fmt3(PLATEAU_COLOR)),
            ("foam.film_tint", fmt3(FILM_TINT)),
            ("foam.interference", INTERFERENCE.to_string()),
            ("foam.film_thickness_nm", FILM_THICKNESS_NM.to_string()),
            ("foam.liquid_fraction", LIQUID_FRACTION.to_string()),
            ("material.NAME.color", fmt3(MATERIAL_COLOR)),
            ("physical.absorption", fmt3(ABSORPTION)),
            ("physical.max_depth", MAX_DEPTH.to_string()),
            ("physical.caustics", CAUSTICS.to_string()),
        ];
        for (key, want) in rows {
            let row = doc
                .lines()
                .find(|l| l.starts_with(&format!("| `{key}` |")))
                .unwrap_or_else(|| panic!("docs/inputs.md has no row for `{key}`"));
            let default = row.split('|').nth(3).unwrap().trim();
            assert_eq!(default, want, "default of `{key}`");
        }
    }
}
