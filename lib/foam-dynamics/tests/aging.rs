//! Foam aging (docs/model.md §11) against the laws it implements: gas conservation, the
//! two-bubble exchange, Lemlich's self-similar state, coarsening of a sphere-resolved
//! foam, and film drainage with rupture.

use foam_core::{BubbleFrame, Rng, Vec3};
use foam_dynamics::aging::{film_area, volume};
use foam_dynamics::Simulation;
use foam_scene::Scene;
use std::f64::consts::PI;

mod common;
use common::{scene_text, seeds, sim, slope};

fn gas(f: &BubbleFrame) -> f64 {
    f.radius.iter().map(|&r| volume(r)).sum()
}

/// A jittered cubic block of `side³` bubbles, spacing `a`, radii uniform in `r`.
fn block(side: usize, a: f64, r: (f64, f64), seed: u64) -> Vec<(Vec3, f64)> {
    let mut rng = Rng::seed_from_u64(seed);
    let mut out = vec![];
    for i in 0..side {
        for j in 0..side {
            for k in 0..side {
                let jitter = Vec3::new(
                    rng.uniform(-0.05, 0.05),
                    rng.uniform(-0.05, 0.05),
                    rng.uniform(-0.05, 0.05),
                ) * a;
                let p = Vec3::new(i as f64, j as f64, k as f64) * a + jitter;
                out.push((p, rng.uniform(r.0, r.1)));
            }
        }
    }
    out
}

const MECHANICS: &str = "[foam]\nk_r = 1.0\nk_a = 0.3\nk_v = 0.5\nk_air = 0.2\ngravity = [0, 0, 0]";

#[test]
fn the_film_is_the_disc_where_two_spheres_meet() {
    // Equal unit spheres a unit apart meet in a circle of radius √3/2.
    assert!((film_area(1.0, 1.0, 1.0) - 0.75 * PI).abs() < 1e-12);
    // A 3-4-5 triangle: radii 3 and 4 at distance 5 meet in a circle of radius 12/5.
    assert!((film_area(3.0, 4.0, 5.0) - PI * 2.4 * 2.4).abs() < 1e-9);
    assert_eq!(film_area(1.0, 1.0, 2.0), 0.0);
    // One inside the other: the smaller one's great disc.
    assert!((film_area(1.0, 0.2, 0.1) - PI * 0.04).abs() < 1e-12);
}

#[test]
fn a_closed_foam_keeps_its_gas() {
    let bubbles = block(6, 0.9, (0.4, 0.6), 1);
    let mut s = sim(
        &format!("[time]\nfps = 10\nframes = 30\n{MECHANICS}\n[aging]\nmodel = \"diffusion\"\npermeability = 0.2\nsurface_tension = 0.5\nmin_radius = 0.05"),
        &bubbles,
    );
    let first = s.next_frame().unwrap();
    let (mut before, mut lost_before) = (gas(&first), 0.0);
    let mut largest_change: f64 = 0.0;
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        let lost = s.stats().gas_dissolved;
        let now = gas(&f);
        let err = (now + (lost - lost_before) - before).abs() / before;
        assert!(
            err < 1e-9,
            "frame {}: gas changed by {err:e} relative",
            f.frame
        );
        (before, lost_before) = (now, lost);
        for (id, r) in f.id.iter().zip(&f.radius) {
            let r0 = first.radius[first.id.iter().position(|i| i == id).unwrap()];
            largest_change = largest_change.max((r / r0 - 1.0).abs());
        }
    }
    // The law did move gas: some bubble's radius changed by a fifth or more.
    assert!(
        largest_change > 0.2,
        "largest radius change {largest_change}"
    );
}

/// `dV_s/dt = −κ A(R_s, R_l, d) (p_s − p_l)`, the larger bubble taking what the smaller
/// loses, integrated by RK4 in fine steps with the distance held at `d`.
fn two_bubble_law(vs: f64, total: f64, d: f64, kappa: f64, gamma: f64, dt: f64) -> f64 {
    let rate = |vs: f64| {
        let (rs, rl) = (
            foam_dynamics::aging::radius_of(vs),
            foam_dynamics::aging::radius_of(total - vs),
        );
        -kappa * film_area(rs, rl, d) * 4.0 * gamma * (1.0 / rs - 1.0 / rl)
    };
    let steps = 1000;
    let h = dt / steps as f64;
    let mut v = vs;
    for _ in 0..steps {
        let k1 = rate(v);
        let k2 = rate(v + 0.5 * h * k1);
        let k3 = rate(v + 0.5 * h * k2);
        let k4 = rate(v + h * k3);
        v += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    v
}

#[test]
fn the_smaller_of_two_bubbles_empties_into_the_larger_at_the_rate_of_their_film() {
    let (kappa, gamma) = (0.05, 0.5);
    let mut s = sim(
        &format!("[time]\nfps = 10\nframes = 60\n{MECHANICS}\n[aging]\nmodel = \"diffusion\"\npermeability = {kappa}\nsurface_tension = {gamma}\nambient_pressure = 0\nmin_radius = 0.01"),
        &[(Vec3::new(0.0, 0.0, 0.0), 0.5), (Vec3::new(0.75, 0.0, 0.0), 0.35)],
    );
    let mut prev = s.next_frame().unwrap();
    let total = gas(&prev);
    let mut checked = 0;
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        if f.len() < 2 {
            break; // the small one dissolved
        }
        // The distance the exchange of this frame saw: the frame's own (aging runs at the
        // positions the mechanics reached).
        let d = (f.pos[1] - f.pos[0]).norm();
        let want = two_bubble_law(volume(prev.radius[1]), total, d, kappa, gamma, 0.1);
        let got = volume(f.radius[1]);
        // Within 2 % of what the frame moved (about 1 % of the bubble).
        let moved = volume(prev.radius[1]) - want;
        assert!(
            (got - want).abs() < 0.02 * moved,
            "frame {}: small bubble's volume {got}, the law gives {want}",
            f.frame
        );
        assert!(f.radius[1] < prev.radius[1] && f.radius[0] > prev.radius[0]);
        checked += 1;
        prev = f;
    }
    assert!(
        checked > 10,
        "only {checked} frames before the small bubble dissolved"
    );
}

/// Lemlich's self-similar radius distribution in `u = R / R21`:
/// `P(u) ∝ u (2 − u)^-5 exp(−3u / (2 − u))` on `[0, 2)`, as a table of the CDF.
fn wagner_cdf() -> (Vec<f64>, Vec<f64>) {
    let n = 200_000;
    let du = 2.0 / n as f64;
    let p = |u: f64| u * (2.0 - u).powi(-5) * (-3.0 * u / (2.0 - u)).exp();
    let mut u = vec![0.0];
    let mut c = vec![0.0];
    for k in 0..n {
        let (a, b) = (k as f64 * du, (k + 1) as f64 * du);
        // Simpson on each cell (the density vanishes smoothly at u = 2).
        let area = du / 6.0 * (p(a) + 4.0 * p(0.5 * (a + b)) + if b < 2.0 { p(b) } else { 0.0 });
        u.push(b);
        c.push(c[k] + area);
    }
    let total = *c.last().unwrap();
    c.iter_mut().for_each(|x| *x /= total);
    (u, c)
}

fn wagner_quantile(table: &(Vec<f64>, Vec<f64>), q: f64) -> f64 {
    let (u, c) = table;
    let k = c.partition_point(|&x| x < q).clamp(1, c.len() - 1);
    let t = (q - c[k - 1]) / (c[k] - c[k - 1]);
    u[k - 1] + t * (u[k] - u[k - 1])
}

/// Kolmogorov–Smirnov distance between the sample and the Wagner CDF.
fn ks_to_wagner(table: &(Vec<f64>, Vec<f64>), mut u: Vec<f64>) -> f64 {
    u.sort_by(f64::total_cmp);
    let (grid, c) = table;
    let cdf = |x: f64| {
        let k = grid.partition_point(|&g| g < x).clamp(1, grid.len() - 1);
        c[k].min(1.0)
    };
    let n = u.len() as f64;
    u.iter()
        .enumerate()
        .map(|(i, &x)| {
            let f = cdf(x);
            (f - i as f64 / n).abs().max((f - (i + 1) as f64 / n).abs())
        })
        .fold(0.0, f64::max)
}

fn r21(f: &BubbleFrame) -> f64 {
    f.radius.iter().map(|r| r * r).sum::<f64>() / f.radius.iter().sum::<f64>()
}

#[test]
fn lemlich_coarsening_from_the_wagner_state_stays_self_similar() {
    // 20 736 bubbles drawn at the quantiles of the Wagner distribution, R21 = 0.02, far
    // apart (no forces), in a random order on a lattice.
    let table = wagner_cdf();
    let side = 48;
    let n = side * side * 9;
    let r21_0 = 0.02;
    let mut radii: Vec<f64> = (0..n)
        .map(|k| r21_0 * wagner_quantile(&table, (k as f64 + 0.5) / n as f64))
        .collect();
    let mut rng = Rng::seed_from_u64(2);
    for i in (1..n).rev() {
        radii.swap(i, rng.below(i as u64 + 1) as usize);
    }
    let bubbles: Vec<(Vec3, f64)> = (0..n)
        .map(|k| {
            let (i, j, l) = (k % side, (k / side) % side, k / (side * side));
            (Vec3::new(i as f64, j as f64, l as f64) * 0.2, radii[k])
        })
        .collect();
    let k_rate = 0.001;
    let (fps, frames) = (25.0, 76);
    let mut s = sim(
        &format!("[time]\nfps = {fps}\nframes = {frames}\nmax_step_s = 0.04\n{MECHANICS}\n[aging]\nmodel = \"lemlich\"\nrate = {k_rate}\nmin_radius = 0.0002"),
        &bubbles,
    );
    let mut series = vec![];
    let mut last = None;
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        series.push((f.time_s, r21(&f).powi(2)));
        last = Some(f);
    }
    let last = last.unwrap();
    // Most bubbles dissolved.
    assert!(last.len() < n / 2, "{} of {n} bubbles left", last.len());
    // R21² grows with slope K/2: least squares over the run.
    let slope = slope(&series);
    let want = k_rate / 2.0;
    assert!(
        (slope / want - 1.0).abs() < 0.03,
        "dR21²/dt = {slope:e}, the Wagner state gives K/2 = {want:e}"
    );
    // ⟨R⟩ / R21 = 8/9, and the shape of the distribution is kept.
    let r21_end = r21(&last);
    let mean = last.radius.iter().sum::<f64>() / last.len() as f64;
    assert!(
        (mean / r21_end / (8.0 / 9.0) - 1.0).abs() < 0.01,
        "<R>/R21 = {}, expected 8/9",
        mean / r21_end
    );
    let ks = ks_to_wagner(&table, last.radius.iter().map(|r| r / r21_end).collect());
    eprintln!(
        "lemlich from Wagner: {} of {n} bubbles left, dR21²/dt = {:.4} K/2, <R>/R21 = {:.4} (8/9 = 0.8889), KS = {ks:.4}",
        last.len(),
        slope / want,
        mean / r21_end
    );
    assert!(ks < 0.05, "KS distance to the Wagner shape {ks}");
    // Σ R³ is the law's invariant: only dissolving bubbles take gas away.
    let lost = s.stats().gas_dissolved;
    let v0: f64 = radii.iter().map(|&r| volume(r)).sum();
    assert!(((gas(&last) + lost) / v0 - 1.0).abs() < 1e-9);
}

const FILMS: &str = "[films]\nmodel = \"drainage\"\ninitial_thickness_nm = 2000\ncritical_thickness_nm = 50\nliquid_density_kg_m3 = 1000\nlength_unit_m = 0.001";

#[test]
fn films_thin_with_time_and_faster_higher_up() {
    // A column of five bubbles of 1 mm on a floor, under gravity.
    let column: Vec<(Vec3, f64)> = (0..5)
        .map(|k| (Vec3::new(0.0, 0.5 + 0.85 * k as f64, 0.0), 0.5))
        .collect();
    let mut s = sim(
        &format!("[time]\nfps = 10\nframes = 60\n[foam]\nk_a = 0.3\ngravity = [0, -0.05, 0]\n{FILMS}\ncapillary_pressure_pa = 1000\n[[object]]\nname = \"floor\"\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]\nk_r = 2.0"),
        &column,
    );
    let mut prev: Option<BubbleFrame> = None;
    let mut bottom = vec![];
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        let films = f.films.as_ref().expect("a film model writes film columns");
        assert_eq!(f.len(), 5, "no film reaches the critical thickness here");
        // Higher bubbles have thinner films.
        let mut by_height: Vec<usize> = (0..5).collect();
        by_height.sort_by(|&a, &b| f.pos[a].y.total_cmp(&f.pos[b].y));
        for w in by_height.windows(2) {
            if f.frame > 0 {
                assert!(
                    films.thickness_nm[w[1]] < films.thickness_nm[w[0]],
                    "frame {}: bubble at y = {} has films of {} nm, the one below {} nm",
                    f.frame,
                    f.pos[w[1]].y,
                    films.thickness_nm[w[1]],
                    films.thickness_nm[w[0]]
                );
            }
        }
        if let Some(p) = &prev {
            let pf = p.films.as_ref().unwrap();
            for i in 0..5 {
                assert!(films.thickness_nm[i] < pf.thickness_nm[i]);
            }
        }
        bottom.push((f.time_s, films.thickness_nm[by_height[0]] as f64));
        prev = Some(f);
    }
    // Reynolds' law: h ∝ t^(-1/2) once thin.
    let late: Vec<(f64, f64)> = bottom[bottom.len() / 2..]
        .iter()
        .map(|(t, h)| (t.ln(), h.ln()))
        .collect();
    let slope = slope(&late);
    assert!((slope + 0.5).abs() < 0.02, "late d ln h / d ln t = {slope}");
}

#[test]
fn films_below_the_critical_thickness_rupture_merging_inner_bubbles() {
    let bubbles = block(6, 0.9, (0.4, 0.6), 3);
    let mut s = sim(
        // No suction at the foam's base: films drain by the weight of the liquid above
        // them, so the foam dries and pops from the top down.
        &format!("[time]\nfps = 2\nframes = 60\nmax_step_s = 0.05\n{MECHANICS}\n{FILMS}\ncapillary_pressure_pa = 0\nviscosity_pa_s = 1e-5"),
        &bubbles,
    );
    let mut prev = s.next_frame().unwrap();
    let mut merges_checked = 0;
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        let films = f.films.as_ref().unwrap();
        for (i, &h) in films.thickness_nm.iter().enumerate() {
            assert!(
                h >= 50.0,
                "frame {}: bubble {} kept a film of {h} nm",
                f.frame,
                f.id[i]
            );
        }
        for i in 0..f.len() {
            let [a, b] = [films.parent_a[i], films.parent_b[i]];
            if a == f.id[i] {
                assert_eq!(b, a, "a bubble a source made is its own parent");
                continue;
            }
            // A merge: the parents are gone, and when both were in the last frame, their
            // gas is the new bubble's (radii are otherwise fixed without [aging]).
            assert!(!f.id.contains(&a) && !f.id.contains(&b));
            let old = |id: u64| prev.id.iter().position(|&x| x == id);
            if let (Some(ia), Some(ib)) = (old(a), old(b)) {
                let v = volume(prev.radius[ia]) + volume(prev.radius[ib]);
                assert!((volume(f.radius[i]) / v - 1.0).abs() < 1e-12);
                merges_checked += 1;
            }
        }
        prev = f;
    }
    let st = s.stats();
    eprintln!(
        "films: {} bubbles left of {}, {} merged, {} burst",
        prev.len(),
        st.created,
        st.merged,
        st.burst
    );
    assert!(
        st.merged > 0 && st.burst > 0,
        "merged {} burst {}",
        st.merged,
        st.burst
    );
    assert!(merges_checked > 0);
    assert_eq!(
        st.created - st.burst - 2 * st.merged + st.merged,
        prev.len() as u64,
        "every bubble is accounted for"
    );
}

/// A closed box of `side³` bubbles (lognormal radii, σ = 0.25, jittered cubic lattice)
/// aging by diffusion for `frames` frames at 10 fps: `(frame, time, count, R32)` a frame,
/// `R32 = ΣR³/ΣR²` the Sauter radius.
fn diffusion_box(side: usize, seed: u64, frames: usize) -> Vec<(u32, f64, usize, f64)> {
    let a = 0.85;
    let mut rng = Rng::seed_from_u64(seed);
    let mut bubbles = vec![];
    for k in 0..side * side * side {
        let (i, j, l) = (k % side, (k / side) % side, k / (side * side));
        let jitter = Vec3::new(
            rng.uniform(-0.05, 0.05),
            rng.uniform(-0.05, 0.05),
            rng.uniform(-0.05, 0.05),
        );
        let p = (Vec3::new(i as f64, j as f64, l as f64) + jitter) * a;
        let r = (0.5f64.ln() - 0.5 * 0.0625 + 0.25 * rng.normal()).exp();
        bubbles.push((p, r));
    }
    let (lo, hi) = (-0.5 * a, (side as f64 - 0.5) * a);
    let mut s = sim(
        &format!("[time]\nfps = 10\nframes = {frames}\ncfl = 0.2\n{MECHANICS}\n[aging]\nmodel = \"diffusion\"\npermeability = 0.2\nsurface_tension = 0.5\nmin_radius = 0.05\n[[object]]\nname = \"box\"\nkind = \"box\"\nmin = [{lo}, {lo}, {lo}]\nmax = [{hi}, {hi}, {hi}]\nk_r = 2.0\n"),
        &bubbles,
    );
    let mut series = vec![];
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        let r2: f64 = f.radius.iter().map(|r| r * r).sum();
        let r3: f64 = f.radius.iter().map(|r| r * r * r).sum();
        series.push((f.frame, f.time_s, f.len(), r3 / r2));
    }
    series
}

/// Coarsening of a sphere-resolved foam by diffusion through its films (docs/model.md §11,
/// "What the laws give"): the exponent β of `R32 ∝ t^β` in a closed box of 10 648 bubbles.
///
/// - Statistic: the Sauter radius `R32 = ΣR³/ΣR²`. In a scaling state every ratio of
///   moments grows as `t^β`, so any of them measures the law; `R32` weights a bubble by its
///   volume over the foam's area, so the stragglers (bubbles squeezed into a gap, with no
///   film to lose gas through, that stop shrinking; about a tenth of the late count) barely
///   move it, while they pull `⟨R⟩` down by an amount that differs from seed to seed (β of
///   `⟨R⟩` over the same window: 0.36–0.48 by seed).
/// - Window: `ln R32` fitted on `ln t` over t = 10–20 s (frames 100–200), after a 10 s
///   transient in which the lognormal start loses nine tenths of its bubbles.
/// - Error: three independent foams (seeds 5, 6, 7: positions and radii) run here; `σ` is
///   the standard error of their mean β (sample deviation / √3). Runs are independent, so
///   the autocorrelation of one run's frames does not enter. `k = 3`.
/// - Measured: β = 0.428 ± 0.019 (seeds 8–10 give 0.429 ± 0.008). That excludes Ostwald
///   ripening's ⅓ (by 5σ), but also ½, the exponent Lambert et al. (2010) measured in a
///   real foam's scaling state (3.9σ above). This box holds no scaling state: some 360
///   bubbles, seven across, are left at 20 s, and in a box of twice the volume (seed 5)
///   the same fit gives 0.435 over 10–20 s and 0.465 over 15–25 s, still rising. So the
///   test asserts what the model gives at this size: ⅓ excluded, and β within `kσ` of the
///   measured 0.43 (a regression guard, not agreement with ½).
#[test]
fn a_sphere_resolved_foam_coarsens_faster_than_ostwald_ripening() {
    const SIDE: usize = 22;
    const K: f64 = 3.0;
    const MEASURED: f64 = 0.43;
    let betas: Vec<f64> = [5, 6, 7]
        .iter()
        .map(|&seed| {
            let series = diffusion_box(SIDE, seed, 201);
            let (n0, n_end) = (series[0].2, series.last().unwrap().2);
            assert!(
                n_end * 20 < n0,
                "seed {seed}: {n_end} of {n0} bubbles left: too little coarsening to fit"
            );
            let fit: Vec<(f64, f64)> = series
                .iter()
                .filter(|s| (100..=200).contains(&s.0))
                .map(|&(_, t, _, r32)| (t.ln(), r32.ln()))
                .collect();
            assert_eq!(fit.len(), 101);
            let beta = slope(&fit);
            eprintln!("diffusion seed {seed}: {n_end} of {n0} bubbles left, beta of R32 over 10-20 s {beta:.4}");
            beta
        })
        .collect();
    let n = betas.len() as f64;
    let beta = betas.iter().sum::<f64>() / n;
    let sigma = (betas.iter().map(|b| (b - beta).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    eprintln!(
        "diffusion: beta = {beta:.4} ± {sigma:.4}; (beta - 1/3) / sigma = {:.2}, (1/2 - beta) / sigma = {:.2}",
        (beta - 1.0 / 3.0) / sigma,
        (0.5 - beta) / sigma
    );
    assert!(
        beta - 1.0 / 3.0 > K * sigma,
        "beta = {beta} ± {sigma} does not exclude Ostwald ripening's 1/3"
    );
    assert!(
        (beta - MEASURED).abs() < K * sigma,
        "beta = {beta} ± {sigma} left the measured {MEASURED}"
    );
}

#[test]
fn an_aging_run_saves_and_restores_at_every_frame_bit_for_bit() {
    // Gas exchange (radii grow within the lists' skin), dissolving, drainage, bursts and
    // merges: every frame's state must survive JSON (checkpoints) and go on bit for bit.
    let bubbles = block(4, 0.9, (0.3, 0.6), 7);
    let toml = format!("[time]\nfps = 2\nframes = 48\nmax_step_s = 0.05\n{MECHANICS}\n[aging]\nmodel = \"diffusion\"\npermeability = 0.05\nsurface_tension = 0.5\nmin_radius = 0.1\n{FILMS}\ncapillary_pressure_pa = 0\nviscosity_pa_s = 1e-5");
    let scene = Scene::parse(&scene_text(&toml, true), "test.toml", None).unwrap();
    let mut a = Simulation::new(&scene, seeds(&bubbles)).unwrap();
    let (mut frames, mut snaps) = (vec![], vec![]);
    while !a.is_done() {
        frames.push(a.next_frame().unwrap());
        snaps.push(serde_json::to_string(a.state()).unwrap());
    }
    let st = a.stats();
    assert!(st.dissolved > 0 && st.merged + st.burst > 0, "{st:?}");
    for (k, json) in snaps.iter().enumerate() {
        let snap: foam_dynamics::State = serde_json::from_str(json).unwrap();
        let mut c = Simulation::restore(&scene, seeds(&bubbles), snap).unwrap();
        for want in &frames[k + 1..] {
            assert!(
                c.next_frame().unwrap() == *want,
                "frame {} after restore at {k}",
                want.frame
            );
        }
        assert_eq!(c.stats(), st);
    }
}

#[test]
fn aging_gives_the_same_bits_for_any_thread_count() {
    let bubbles = block(8, 0.9, (0.3, 0.6), 9);
    let toml = format!("[time]\nfps = 2\nframes = 30\nmax_step_s = 0.05\n{MECHANICS}\n[aging]\nmodel = \"diffusion\"\npermeability = 0.05\nsurface_tension = 0.5\nmin_radius = 0.1\nexposed = true\n{FILMS}\ncapillary_pressure_pa = 0\nviscosity_pa_s = 1e-5");
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut s = sim(&toml, &bubbles);
            let mut frames = vec![];
            while !s.is_done() {
                frames.push(s.next_frame().unwrap());
            }
            (frames, s.stats())
        })
    };
    let (one, st) = run(1);
    assert!(
        st.dissolved > 0 && st.burst > 0 && st.gas_vented > 0.0,
        "{st:?}"
    );
    for threads in [2, 3] {
        let (other, st_other) = run(threads);
        assert!(other == one, "{threads} threads");
        assert_eq!(st_other, st);
    }
}

#[test]
fn an_open_foam_loses_exactly_the_gas_its_stats_say_it_vented() {
    // Exposed films, nothing dissolves: every bit of gas that leaves is counted as vented.
    let bubbles = block(4, 0.9, (0.4, 0.6), 11);
    let mut s = sim(
        &format!("[time]\nfps = 10\nframes = 20\n{MECHANICS}\n[aging]\nmodel = \"diffusion\"\npermeability = 0.01\nsurface_tension = 0.5\nexposed = true\nmin_radius = 0.001"),
        &bubbles,
    );
    let first = gas(&s.next_frame().unwrap());
    let mut last = first;
    while !s.is_done() {
        last = gas(&s.next_frame().unwrap());
    }
    let st = s.stats();
    assert_eq!(st.dissolved, 0);
    assert!(st.gas_vented > 1e-3 * first, "vented {}", st.gas_vented);
    assert!(
        ((first - last) / st.gas_vented - 1.0).abs() < 1e-9,
        "lost {}, vented {}",
        first - last,
        st.gas_vented
    );
}
