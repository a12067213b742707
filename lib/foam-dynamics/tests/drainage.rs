//! The foam drainage column (docs/model.md §11, "Drainage") against what its equation
//! implies: the forced-drainage solitary wave and its speed against the inflow, the
//! capillary profile above a pool, free drainage's fan with the liquid kept, and the
//! scheme's order under refinement; in both the channel- and the node-dominated limit.

use foam_dynamics::drainage::{
    border_area, liquid_fraction, Bottom, Column, Dissipation, DrainageError, Liquid, Scales, Top,
    C, CHANNEL_RESISTANCE,
};

mod common;
use common::slope;

const MODELS: [Dissipation; 2] = [Dissipation::Channel, Dissipation::Node];

fn column(
    model: Dissipation,
    height: f64,
    cells: usize,
    alpha: impl Fn(f64) -> f64,
    top: Top,
    bottom: Bottom,
) -> Column {
    let dxi = height / cells as f64;
    let a = (0..cells).map(|i| alpha((i as f64 + 0.5) * dxi)).collect();
    Column::new(model, height, a, top, bottom).unwrap()
}

/// The depth where α first falls below `level`, going down from the top, interpolated
/// between the two cells around it.
fn crossing(c: &Column, level: f64) -> f64 {
    let a = c.alpha();
    let i = a
        .iter()
        .position(|&x| x < level)
        .expect("the front has not left the column");
    assert!(i > 0, "the top cell is below {level}");
    let t = (a[i - 1] - level) / (a[i - 1] - a[i]);
    c.centre(i - 1) + t * c.cell_width()
}

/// The forced-drainage travelling wave fed by the flux `q`, front at `front`: channel
/// `α = v tanh²(√v (ξ − front))` above the front and 0 below it, node
/// `α = v²/(1 + e^{v (ξ − front)})²` (from `αⁿ − ½ α^(n−3/2) α' = v α`).
fn wave(model: Dissipation, q: f64, front: f64, xi: f64) -> f64 {
    let v = model.front_speed(q);
    let s = xi - front;
    match model {
        Dissipation::Channel if s < 0.0 => v * (v.sqrt() * s).tanh().powi(2),
        Dissipation::Channel => 0.0,
        Dissipation::Node => v * v / (1.0 + (v * s).exp()).powi(2),
    }
}

/// A dry column fed by `q` at the top: the front's depth at half the plateau's α at
/// `tau1` and at `tau2`, and the column at `tau2`.
fn forced(
    model: Dissipation,
    q: f64,
    tau1: f64,
    tau2: f64,
    height: f64,
    cells: usize,
) -> (f64, f64, Column) {
    let mut c = column(model, height, cells, |_| 0.0, Top::Inflow(q), Bottom::Wall);
    let half = 0.5 * model.wet_alpha(q);
    let dtau = 0.25 * c.cell_width() / model.front_speed(q);
    c.advance(tau1, dtau).unwrap();
    let x1 = crossing(&c, half);
    c.advance(tau2 - tau1, dtau).unwrap();
    let x2 = crossing(&c, half);
    (x1, x2, c)
}

#[test]
fn forced_drainage_moves_as_the_solitary_wave() {
    for model in MODELS {
        let q = 1.0;
        let v = model.front_speed(q);
        let (x1, x2, c) = forced(model, q, 8.0, 28.0, 40.0, 1600);
        let speed = (x2 - x1) / 20.0;
        // Align the analytic wave's half-height point with the measured one.
        let front = match model {
            Dissipation::Channel => x2 + (0.5f64).sqrt().atanh() / v.sqrt(),
            Dissipation::Node => x2 - (2f64.sqrt() - 1.0).ln() / v,
        };
        let worst = (0..c.alpha().len())
            .map(|i| (c.alpha()[i] - wave(model, q, front, c.centre(i))).abs())
            .fold(0.0, f64::max)
            / model.wet_alpha(q);
        eprintln!("{model:?}: front speed {speed:.5} (v = {v:.5}), profile off by {worst:.4} of the plateau");
        assert!(
            (speed / v - 1.0).abs() < 0.005,
            "{model:?}: speed {speed} against {v}"
        );
        assert!(
            worst < 0.02,
            "{model:?}: the profile is {worst} of the plateau off the solitary wave"
        );
        // Behind the front the borders carry the inflow: α = q^(1/n).
        let behind = c.alpha()[(x2 / 2.0 / c.cell_width()) as usize];
        assert!((behind / model.wet_alpha(q) - 1.0).abs() < 1e-3);
    }
}

#[test]
fn the_front_speed_grows_as_the_inflow_to_the_models_power() {
    for (model, power) in [(Dissipation::Channel, 0.5), (Dissipation::Node, 1.0 / 3.0)] {
        let mut points = vec![];
        for k in 0..5 {
            // q from 0.1 to 10, two decades.
            let q = 10f64.powf(-1.0 + 0.5 * k as f64);
            let v = model.front_speed(q);
            let (x1, x2, _) = forced(model, q, 6.0 / v, 21.0 / v, 30.0, 1200);
            let speed = (x2 - x1) / (15.0 / v);
            assert!(
                (speed / v - 1.0).abs() < 0.03,
                "{model:?} q = {q}: speed {speed}, expected {v}"
            );
            points.push((q.ln(), speed.ln()));
        }
        let fitted = slope(&points);
        eprintln!("{model:?}: front speed ∝ Q^{fitted:.5} (expected {power:.5})");
        assert!(
            (fitted / power - 1.0).abs() < 0.03,
            "{model:?}: exponent {fitted}, expected {power}"
        );
    }
}

#[test]
fn above_a_pool_the_borders_settle_to_the_capillary_profile() {
    // Static: αⁿ = ½ α^(n−3/2) α', so α' = 2 α^(3/2) whatever n, and α = 1/(ξc − ξ)²
    // with ξc one pool radius 1/√α_pool below the bottom.
    let (height, pool) = (5.0, 1.0f64);
    let xc = height + 1.0 / pool.sqrt();
    for model in MODELS {
        let mut c = column(model, height, 800, |_| 0.2, Top::Open, Bottom::Pool(pool));
        c.advance(4000.0, 2.0).unwrap();
        let before = c.drained();
        c.advance(10.0, 2.0).unwrap();
        assert!(
            (c.drained() - before).abs() < 1e-9,
            "{model:?}: still draining"
        );
        let worst = (0..c.alpha().len())
            .map(|i| (c.alpha()[i] * (xc - c.centre(i)).powi(2) - 1.0).abs())
            .fold(0.0, f64::max);
        eprintln!("{model:?}: equilibrium within {worst:.5} of 1/(ξc − ξ)²");
        assert!(worst < 0.02, "{model:?}: {worst} off the capillary profile");
    }
}

#[test]
fn the_reduced_length_makes_the_dimensional_profile_hydrostatic() {
    // In SI the static border balances gravity and capillary suction:
    // ρg A² = (√C γ/2) √A dA/dx. Check it on α = 1/(ξc − ξ)² carried into metres.
    let l = Liquid::SOAP_SOLUTION;
    let s = Scales::channel(&l, CHANNEL_RESISTANCE);
    let area = |x: f64| s.area(1.0 / (3.0 - x / s.length).powi(2));
    let (x, dx) = (1.5 * s.length, 1e-4 * s.length);
    let slope = (area(x + dx) - area(x - dx)) / (2.0 * dx);
    let gravity = l.density * l.gravity * area(x).powi(2);
    let capillary = 0.5 * C.sqrt() * l.surface_tension * area(x).sqrt() * slope;
    assert!(
        (gravity / capillary - 1.0).abs() < 1e-6,
        "{gravity} against {capillary}"
    );
    // Time: the channel flux ρg A²/(fη) is x0³/t0 times α².
    let q = l.density * l.gravity * s.area(1.0).powi(2) / (CHANNEL_RESISTANCE * l.viscosity);
    assert!((s.flux(q) - 1.0).abs() < 1e-12);
    assert!((s.flux_si(s.flux(q)) / q - 1.0).abs() < 1e-12);
    assert!((s.alpha(s.area(0.3)) - 0.3).abs() < 1e-15);
    // The node time scale: the flux √A L ρg A/(f_n η) is x0³/t0 times α^(3/2).
    let (f_n, edge) = (100.0, 1e-3);
    let n = Scales::node(&l, f_n, edge);
    let q = s.area(1.0).powf(1.5) * edge * l.density * l.gravity / (f_n * l.viscosity);
    assert!((n.flux(q) - 1.0).abs() < 1e-12);
    eprintln!(
        "soap solution: x0 = {:.4} mm, t0 = {:.3} ms (channel, f = 50); node t0 = {:.3} ms (f_n = 100, L = 1 mm)",
        s.length * 1e3,
        s.time * 1e3,
        n.time * 1e3
    );
}

#[test]
fn kelvin_foam_liquid_fraction_is_its_border_length_times_the_section() {
    // A Kelvin cell of edge L: volume 8√2 L³, 36 edges each shared by three cells.
    let edge = 2e-3f64;
    let per_volume = 12.0 * edge / (8.0 * 2f64.sqrt() * edge.powi(3));
    let (r, a) = (1e-4, C * 1e-8);
    assert!((liquid_fraction(a, edge) / (per_volume * a) - 1.0).abs() < 1e-12);
    // Koehler, Hilgenfeldt and Stone's δ_ε ≈ 0.171 in ε = δ_ε (r/L)².
    let delta = liquid_fraction(a, edge) / (r / edge).powi(2);
    assert!((delta - 0.171).abs() < 5e-4, "{delta}");
    assert!((border_area(liquid_fraction(a, edge), edge) / a - 1.0).abs() < 1e-12);
}

#[test]
fn free_drainage_keeps_the_liquid_and_opens_the_fan() {
    // A uniformly wet column, open top, on a pool: away from capillarity the top falls
    // as the rarefaction of ∂α/∂τ + ∂αⁿ/∂ξ = 0, where nα^(n−1) = ξ/τ: channel
    // α = ξ/(2τ), node α = (2ξ/(3τ))².
    // Capillarity and the scheme's own diffusion fade as the fan widens; the node fan,
    // with its constant capillary diffusivity, needs the longer run and finer steps.
    for (model, height, cells, tau, window) in [
        (Dissipation::Channel, 1000.0, 4000, 400.0, 0.3..0.8),
        (Dissipation::Node, 3500.0, 7000, 2000.0, 0.5..0.8),
    ] {
        let mut c = column(model, height, cells, |_| 1.0, Top::Open, Bottom::Pool(1.0));
        let start = c.liquid();
        let mut worst_loss: f64 = 0.0;
        for _ in 0..10 {
            c.advance(tau / 10.0, c.cell_width()).unwrap();
            let loss = (c.liquid() + c.drained() - start).abs() / start;
            worst_loss = worst_loss.max(loss);
        }
        let fan = |xi: f64| match model {
            Dissipation::Channel => xi / (2.0 * tau),
            Dissipation::Node => (2.0 * xi / (3.0 * tau)).powi(2),
        };
        // The fan ends where its α reaches the column's 1: at ξ = n τ.
        let end = model.exponent() * tau;
        let worst = (0..cells)
            .filter(|&i| window.contains(&(c.centre(i) / end)))
            .map(|i| (c.alpha()[i] / fan(c.centre(i)) - 1.0).abs())
            .fold(0.0, f64::max);
        eprintln!("{model:?}: liquid kept to {worst_loss:.2e}, fan within {worst:.5}");
        assert!(worst_loss < 1e-9, "{model:?}: liquid off by {worst_loss}");
        assert!(worst < 0.02, "{model:?}: {worst} off the fan");
    }
}

#[test]
fn the_error_falls_at_first_order_as_the_cells_shrink() {
    // The travelling wave from its exact profile, steps in proportion to the cells.
    for model in MODELS {
        let q = 1.0;
        let v = model.front_speed(q);
        let (height, front, tau) = (20.0, 6.0, 5.0);
        let mut points = vec![];
        for k in 0..4 {
            let cells = 200 << k;
            let mut c = column(
                model,
                height,
                cells,
                |xi| wave(model, q, front, xi),
                Top::Inflow(q),
                Bottom::Wall,
            );
            c.advance(tau, 0.5 * c.cell_width()).unwrap();
            let l1 = (0..cells)
                .map(|i| (c.alpha()[i] - wave(model, q, front + v * tau, c.centre(i))).abs())
                .sum::<f64>()
                * c.cell_width();
            points.push((c.cell_width().ln(), l1.ln()));
            eprintln!("{model:?}: Δξ = {:.5}, L1 error {l1:.3e}", c.cell_width());
        }
        let order = slope(&points);
        eprintln!("{model:?}: order {order:.4}");
        assert!((order - 1.0).abs() < 0.1, "{model:?}: order {order}");
    }
}

#[test]
fn a_step_too_long_for_newton_is_halved_and_keeps_the_liquid() {
    // One step of 4 over a dry channel front crossing 80 cells: Newton needs shorter steps.
    let mut c = column(
        Dissipation::Channel,
        10.0,
        200,
        |_| 0.0,
        Top::Inflow(1.0),
        Bottom::Wall,
    );
    let stats = c.advance(4.0, 4.0).unwrap();
    assert!(stats.halvings > 0 && stats.steps > 1, "{stats:?}");
    assert!((c.time() - 4.0).abs() < 1e-12);
    assert!((c.entered() - 4.0).abs() < 1e-12 && c.drained() == 0.0);
    assert!((c.liquid() / c.entered() - 1.0).abs() < 1e-12);
    // The front reached about vτ = 4 (backward Euler over so long a step lags a little).
    let front = crossing(&c, 0.5);
    assert!((front - 4.0).abs() < 0.5, "front at {front}");
}

#[test]
fn bad_input_is_refused_with_the_field_named() {
    let m = Dissipation::Channel;
    let err = |r: Result<Column, DrainageError>| r.unwrap_err();
    assert_eq!(
        err(Column::new(m, 1.0, vec![], Top::Open, Bottom::Wall)),
        DrainageError::Shape {
            cells: 0,
            height: 1.0
        }
    );
    assert!(matches!(
        err(Column::new(m, f64::NAN, vec![1.0], Top::Open, Bottom::Wall)),
        DrainageError::Shape { .. }
    ));
    assert_eq!(
        err(Column::new(
            m,
            1.0,
            vec![0.1, -1.0],
            Top::Open,
            Bottom::Wall
        )),
        DrainageError::Alpha {
            cell: 1,
            value: -1.0
        }
    );
    assert_eq!(
        err(Column::new(
            m,
            1.0,
            vec![0.1],
            Top::Inflow(-2.0),
            Bottom::Wall
        )),
        DrainageError::Inflow(-2.0)
    );
    assert!(matches!(
        err(Column::new(
            m,
            1.0,
            vec![0.1],
            Top::Open,
            Bottom::Pool(f64::INFINITY)
        )),
        DrainageError::Pool(_)
    ));
    let mut c = Column::new(m, 1.0, vec![0.1], Top::Open, Bottom::Wall).unwrap();
    assert!(matches!(
        c.advance(1.0, 0.0),
        Err(DrainageError::Step { .. })
    ));
    assert!(matches!(
        c.advance(-1.0, 0.1),
        Err(DrainageError::Step { .. })
    ));
    assert!(matches!(
        c.set_top(Top::Inflow(f64::NAN)),
        Err(DrainageError::Inflow(_))
    ));
    assert!(DrainageError::Inflow(-2.0)
        .to_string()
        .contains("top inflow -2"));
}
