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
pub const SOLVER_TOLERANCE: f64 = 1e-6;
pub const SOLVER_MAX_ITERATIONS: u32 = 1000;
pub const OBJECT_K_R: f64 = 2.0;
pub const OBJECT_K_A: f64 = 0.0;
pub const OBJECT_K_OF: f64 = 0.5;

// view.toml
pub const FOV_Y_DEG: f64 = 35.0;
pub const UP: [f64; 3] = [0.0, 1.0, 0.0];
pub const WIDTH: u32 = 800;
pub const HEIGHT: u32 = 630;
pub const SAMPLES: u32 = 1;
pub const ENVIRONMENT: [f64; 3] = [0.05, 0.06, 0.08];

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
pub const MATERIAL_COLOR: [f64; 3] = [0.7, 0.7, 0.7];
