//! The foam's liquid in the simulation (docs/model.md §11, "Drainage"): the drainage column
//! coupled to the bubbles, in SI units, against what the foam drainage equation implies —
//! liquid conserved through bursting films, the capillary profile above a pool, the forced
//! drainage front's speed law, the free-drainage fan — and the films' suction taken from
//! the borders.

use foam_core::{Rng, Vec3};
use foam_dynamics::drainage::{C, KELVIN_EDGE_DENSITY};
use foam_dynamics::liquid::edge_length;
use foam_dynamics::Simulation;

mod common;
use common::{sim, slope};

/// A still foam: no forces move the bubbles, so the column stays where it is.
const STILL: &str = "[foam]\nk_r = 0.0\nk_a = 0.0\nk_v = 0.5\nk_air = 0.2\ngravity = [0, 0, 0]";

/// A jittered column of bubbles, `side × side` across and `layers` high, spacing `a`.
fn column_of_bubbles(side: usize, layers: usize, a: f64, r: f64, seed: u64) -> Vec<(Vec3, f64)> {
    let mut rng = Rng::seed_from_u64(seed);
    let mut out = vec![];
    for i in 0..side {
        for j in 0..layers {
            for k in 0..side {
                let p = Vec3::new(i as f64, j as f64, k as f64) * a;
                let jitter = Vec3::new(rng.uniform(-0.05, 0.05), 0.0, rng.uniform(-0.05, 0.05)) * a;
                out.push((p + jitter, r * rng.uniform(0.95, 1.05)));
            }
        }
    }
    out
}

/// The reduced length and time of channel drainage for the default liquid (γ = 35 mN/m,
/// ρ = 1000 kg/m³, η = 1 mPa·s, g = 9.81 m/s², f = 50), stated here from the model's
/// equations: `x0² = √C γ/(ρg)`, `t0 = fη/(ρ g x0)`.
fn channel_scales() -> (f64, f64) {
    let x0 = (C.sqrt() * 0.035 / (1000.0 * 9.81)).sqrt();
    (x0, 50.0 * 1e-3 / (1000.0 * 9.81 * x0))
}

/// α per unit ε: `ε = K A / L²`, `α = A / x0²`.
fn alpha_per_fraction(edge_m: f64, x0: f64) -> f64 {
    edge_m * edge_m / (KELVIN_EDGE_DENSITY * x0 * x0)
}

fn liquid_balance(s: &Simulation, unit: f64) -> (f64, f64, f64) {
    let l = s.state().liquid.as_ref().expect("a drainage column");
    let dz = (l.top - l.bottom) * unit / l.fraction.len() as f64;
    (
        l.fraction.iter().sum::<f64>() * dz,
        l.drained_m,
        l.entered_m,
    )
}

#[test]
fn liquid_is_kept_while_films_burst_and_the_foam_moves() {
    // A settling foam on a floor whose top films drain and burst: the column moves and
    // shrinks with the foam every frame.
    let bubbles = column_of_bubbles(4, 8, 0.9, 0.5, 1);
    let toml = "[time]\nfps = 20\nframes = 40\n[foam]\nk_r = 1.0\nk_a = 0.3\ngravity = [0, -0.2, 0]\n\
        [films]\nmodel = \"drainage\"\ninitial_thickness_nm = 800\ncritical_thickness_nm = 650\n\
        [liquid]\nlength_unit_m = 0.001\n[drainage]\nmodel = \"channel\"\ninitial_liquid_fraction = 0.2\n\
        [[object]]\nname = \"floor\"\nkind = \"plane\"\npoint = [0, -0.5, 0]\nnormal = [0, 1, 0]\nk_r = 2.0";
    let mut s = sim(toml, &bubbles);
    let first = s.next_frame().unwrap();
    let start = liquid_balance(&s, 0.001).0;
    let extent0 = {
        let l = s.state().liquid.as_ref().unwrap();
        l.top - l.bottom
    };
    assert!(first
        .liquid_fraction
        .as_ref()
        .unwrap()
        .iter()
        .all(|&e| e == 0.2));
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        let (held, drained, entered) = liquid_balance(&s, 0.001);
        let err = (held + drained - entered - start).abs() / start;
        assert!(
            err < 1e-9,
            "frame {}: liquid changed by {err:e} relative",
            f.frame
        );
        assert_eq!(f.liquid_fraction.as_ref().unwrap().len(), f.len());
    }
    let l = s.state().liquid.as_ref().unwrap();
    assert!(s.stats().burst > 0, "top films burst: {:?}", s.stats());
    assert!(
        (l.top - l.bottom) < 0.95 * extent0,
        "the column followed the foam down"
    );
    assert!(l.drained_m > 0.0, "liquid reached the pool");
    // Drier at the top than at the bottom, ε rising all the way down.
    assert!(
        l.fraction.windows(2).all(|w| w[0] < w[1]),
        "{:?}",
        l.fraction
    );
}

#[test]
fn above_a_pool_the_foam_settles_to_the_capillary_profile() {
    // A still foam 5 reduced lengths high on its own liquid: ε(h) = 1/(k (h + h_c)²) in
    // reduced units, h the height above the pool, h_c = 1/√α_p (α_p = k ε_wet).
    let (x0, _) = channel_scales();
    let bubbles = column_of_bubbles(3, 11, 0.9, 0.5, 2);
    let (lo, hi) = (-0.5, 10.0 * 0.9 + 0.5);
    let unit = 5.0 * x0 / (hi - lo);
    let toml = format!(
        "[time]\nfps = 0.1\nframes = 4\n{STILL}\n[liquid]\nlength_unit_m = {unit}\n\
         [drainage]\nmodel = \"channel\"\ninitial_liquid_fraction = 0.15\ncells = 800"
    );
    let mut s = sim(&toml, &bubbles);
    let mut last = s.next_frame().unwrap();
    while !s.is_done() {
        last = s.next_frame().unwrap();
    }
    let radii: Vec<f64> = bubbles.iter().map(|b| b.1).collect();
    let k = alpha_per_fraction(edge_length(&radii) * unit, x0);
    let hc = 1.0 / (0.36 * k).sqrt();
    let l = s.state().liquid.as_ref().unwrap();
    assert!(((l.bottom - lo).abs() < 0.06) && ((l.top - hi).abs() < 0.06));
    let mut worst: f64 = 0.0;
    for (p, &e) in last.pos.iter().zip(last.liquid_fraction.as_ref().unwrap()) {
        let h = (p.y - l.bottom) * unit / x0;
        let want = 1.0 / (k * (h + hc).powi(2));
        worst = worst.max((e as f64 / want - 1.0).abs());
    }
    assert!(worst < 0.02, "largest relative error {worst}");
}

/// The depth (scene units, from the top) where the column's ε first falls below `level`.
fn front(s: &Simulation, level: f64) -> f64 {
    let l = s.state().liquid.as_ref().unwrap();
    let dz = (l.top - l.bottom) / l.fraction.len() as f64;
    let i = l.fraction.iter().position(|&e| e < level).expect("a front");
    let (a, b) = (l.fraction[i - 1], l.fraction[i]);
    (i as f64 - 0.5 + (a - level) / (a - b)) * dz
}

#[test]
fn forced_drainage_fronts_move_as_each_model_predicts() {
    // Liquid poured on a dry, still foam 60 reduced lengths deep: behind the front the
    // flux is gravity's, αⁿ = q, so the front moves at v = q/α: √q for channels (n = 2),
    // q^(1/3) for nodes (n = 3/2), in reduced units.
    let (x0, channel_t0) = channel_scales();
    let bubbles = column_of_bubbles(2, 41, 0.9, 0.5, 3);
    let height = 40.0 * 0.9 + 1.0;
    let unit = 60.0 * x0 / height;
    let radii: Vec<f64> = bubbles.iter().map(|b| b.1).collect();
    let edge_m = edge_length(&radii) * unit;
    let k = alpha_per_fraction(edge_m, x0);
    // The node model's time, `t0 = f_n η/(ρ g L)`, with its default f_n = 230.
    let node_t0 = 230.0 * 1e-3 / (1000.0 * 9.81 * edge_m);
    for (model, n, t0) in [("channel", 2.0, channel_t0), ("node", 1.5, node_t0)] {
        let mut points = vec![];
        for q in [0.3f64, 1.0, 3.0] {
            let (behind, v_want) = (q.powf(1.0 / n), q.powf(1.0 - 1.0 / n));
            // The inflow (m/s) whose reduced flux is q, and a frame each time the front
            // should have moved 5 reduced lengths.
            let inflow = q * x0 / (k * t0);
            let fps = v_want / (5.0 * t0);
            let toml = format!(
                "[time]\nfps = {fps}\nframes = 8\n{STILL}\n[liquid]\nlength_unit_m = {unit}\n\
                 [drainage]\nmodel = \"{model}\"\ninitial_liquid_fraction = 1e-6\nbottom = \"wall\"\n\
                 inflow_m_s = {inflow}\ncells = 2400"
            );
            let mut s = sim(&toml, &bubbles);
            let mut at = vec![];
            while !s.is_done() {
                let f = s.next_frame().unwrap();
                if f.frame >= 3 {
                    at.push((f.time_s / t0, front(&s, 0.5 * behind / k) * unit / x0));
                }
            }
            let v = slope(&at);
            assert!(
                (v / v_want - 1.0).abs() < 0.03,
                "{model}, q = {q}: front speed {v}, expected {v_want}"
            );
            points.push((q.ln(), v.ln()));
        }
        let exponent = slope(&points);
        let want = 1.0 - 1.0 / n;
        assert!(
            (exponent - want).abs() < 0.03 * want,
            "{model}: speed ∝ q^{exponent}, expected q^{want}"
        );
    }
}

#[test]
fn the_films_feel_the_borders_suction_dry_films_high_thin_first() {
    // With drainage, a film's suction is γ√C/√A of the borders at its height: the top
    // dries, so its films thin faster than the wet bottom's.
    let bubbles = column_of_bubbles(3, 10, 0.9, 0.5, 4);
    let toml = "[time]\nfps = 10\nframes = 20\n".to_string()
        + STILL
        + "\n[films]\nmodel = \"drainage\"\ninitial_thickness_nm = 2000\ncritical_thickness_nm = 1\n\
           [liquid]\nlength_unit_m = 0.001\n[drainage]\nmodel = \"node\"\ninitial_liquid_fraction = 0.1";
    let mut s = sim(&toml, &bubbles);
    let mut f = s.next_frame().unwrap();
    while !s.is_done() {
        f = s.next_frame().unwrap();
    }
    let films = f.films.as_ref().unwrap();
    let e = f.liquid_fraction.as_ref().unwrap();
    let (mut top, mut bottom) = (vec![], vec![]);
    for ((p, &h), &e) in f.pos.iter().zip(&films.thickness_nm).zip(e) {
        if p.y > 7.0 {
            top.push((h, e));
        } else if p.y < 1.0 {
            bottom.push((h, e));
        }
    }
    let mean = |v: &[(f32, f32)], k: usize| {
        v.iter()
            .map(|p| if k == 0 { p.0 } else { p.1 } as f64)
            .sum::<f64>()
            / v.len() as f64
    };
    assert!(mean(&top, 1) < 0.5 * mean(&bottom, 1), "the top is drier");
    assert!(mean(&top, 0) < 0.8 * mean(&bottom, 0), "its films thinner");
}

#[test]
fn free_drainage_opens_the_self_similar_fan_at_the_top() {
    // A uniformly wet, still foam 300 reduced lengths deep drains onto its pool: away
    // from capillarity the top falls as the fan of ∂τα + ∂ξα² = 0, α = ξ/(2τ), wherever
    // that is below the initial α (the fan's foot). Large bubbles (7 x0 across) hold α
    // near 1, where capillarity is felt only near the top.
    let (x0, t0) = channel_scales();
    let bubbles = column_of_bubbles(1, 47, 0.9, 0.5, 5);
    let unit = 300.0 * x0 / (46.0 * 0.9 + 1.0);
    let radii: Vec<f64> = bubbles.iter().map(|b| b.1).collect();
    let k = alpha_per_fraction(edge_length(&radii) * unit, x0);
    // The time at which the fan's foot is 240 reduced lengths down.
    let tau = 240.0 / (2.0 * 0.2 * k);
    let toml = format!(
        "[time]\nfps = {}\nframes = 2\n{STILL}\n[liquid]\nlength_unit_m = {unit}\n\
         [drainage]\nmodel = \"channel\"\ninitial_liquid_fraction = 0.2\ncells = 3000",
        1.0 / (tau * t0)
    );
    let mut s = sim(&toml, &bubbles);
    s.next_frame().unwrap();
    s.next_frame().unwrap();
    let l = s.state().liquid.as_ref().unwrap();
    let dxi = (l.top - l.bottom) * unit / x0 / l.fraction.len() as f64;
    let foot = 2.0 * tau * 0.2 * k;
    let (mut worst, mut cells): (f64, usize) = (0.0, 0);
    for (i, &e) in l.fraction.iter().enumerate() {
        let xi = (i as f64 + 0.5) * dxi;
        if (0.3 * foot..0.8 * foot).contains(&xi) {
            worst = worst.max((e * k / (xi / (2.0 * tau)) - 1.0).abs());
            cells += 1;
        }
    }
    assert!(cells > 1000, "{cells} cells in the fan");
    // The fan is the late-time limit; at τ ≈ 100 the capillary smoothing near its ends
    // still shows by a few %, falling as τ grows (lib/foam-dynamics/tests/drainage.rs).
    assert!(
        worst < 0.03,
        "largest relative error over 0.3–0.8 of the fan: {worst}"
    );
}
