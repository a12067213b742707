//! Each test checks a number that the model's equations imply (docs/model.md §2–7).

use foam_core::{BubbleFrame, Vec3};
use foam_dynamics::{Seeded, SimError, Simulation};
use foam_scene::Scene;
use std::collections::BTreeMap;

mod common;
use common::sim;

fn last_frame(s: &mut Simulation) -> BubbleFrame {
    let mut f = None;
    while !s.is_done() {
        f = Some(s.next_frame().unwrap());
    }
    f.unwrap()
}

#[test]
fn two_equal_bubbles_settle_at_the_predicted_distance() {
    for (k_r, k_a) in [(1.0, 0.3), (2.0, 1.0), (1.0, 0.0)] {
        let r = 0.5;
        let mut s = sim(
            &format!("[time]\nfps = 1\nframes = 41\n[foam]\nk_r = {k_r}\nk_a = {k_a}\nk_v = 0.5\nk_air = 0.2\ngravity = [0, 0, 0]"),
            &[(Vec3::new(0.0, 0.0, 0.0), r), (Vec3::new(0.93, 0.0, 0.0), r)],
        );
        let f = last_frame(&mut s);
        let d = (f.pos[1] - f.pos[0]).norm();
        let want = r * (k_r + k_a) / (k_a + k_r / 2.0);
        assert!(
            (d - want).abs() < 1e-6 * want,
            "k_r {k_r} k_a {k_a}: d = {d}, expected {want}"
        );
        assert_eq!(f.neighbours, vec![1, 1]);
    }
}

#[test]
fn unequal_bubbles_settle_at_the_root_of_the_force_balance() {
    let (k_r, k_a, r1, r2) = (1.0, 0.4, 0.5, 0.3);
    let mut s = sim(
        &format!("[time]\nfps = 1\nframes = 41\n[foam]\nk_r = {k_r}\nk_a = {k_a}\nk_v = 0.3\nk_air = 0.2\ngravity = [0, 0, 0]"),
        &[(Vec3::new(0.0, 0.0, 0.0), r1), (Vec3::new(0.0, 0.7, 0.0), r2)],
    );
    let f = last_frame(&mut s);
    let d = (f.pos[1] - f.pos[0]).norm();
    // k_a (d - r1)/r2 = k_r (1 - d/(r1 + r2)), linear in d.
    let want = (k_r + k_a * r1 / r2) / (k_a / r2 + k_r / (r1 + r2));
    assert!((d - want).abs() < 1e-6, "d = {d}, expected {want}");
}

#[test]
fn a_lone_bubble_moves_at_gravity_over_air_resistance() {
    for integrator in ["euler", "midpoint"] {
        let mut s = sim(
            &format!("[time]\nframes = 3\nintegrator = \"{integrator}\"\n[foam]\nk_air = 0.25\nk_v = 0.7\ngravity = [0.1, -0.5, 0.2]"),
            &[(Vec3::new(0.0, 0.0, 0.0), 0.1)],
        );
        let f = last_frame(&mut s);
        let want = Vec3::new(0.1, -0.5, 0.2) / 0.25;
        assert!(
            (f.vel[0] - want).norm() < 1e-9,
            "{integrator}: {:?}",
            f.vel[0]
        );
        let t = f.time_s;
        assert!(
            (f.pos[0] - want * t).norm() < 1e-9,
            "{integrator}: drifted to {:?}",
            f.pos[0]
        );
    }
}

#[test]
fn a_cluster_in_equilibrium_translates_rigidly() {
    // Two bubbles at d*, under gravity, touching nothing: both move at F^g / k_air.
    let r = 0.5;
    let d = r * 1.3 / 0.8;
    let mut s = sim(
        "[time]\nframes = 2\n[foam]\nk_r = 1.0\nk_a = 0.3\nk_v = 0.5\nk_air = 0.1\ngravity = [0, -0.3, 0]",
        &[(Vec3::new(0.0, 0.0, 0.0), r), (Vec3::new(d, 0.0, 0.0), r)],
    );
    let f = s.next_frame().unwrap();
    for v in &f.vel {
        assert!((v - Vec3::new(0.0, -3.0, 0.0)).norm() < 1e-6, "{v:?}");
    }
}

#[test]
fn a_bubble_rests_on_a_plane_where_contact_forces_balance_gravity() {
    let (k_r, k_a, g, r) = (2.0, 0.3, 0.4, 0.2);
    let mut s = sim(
        &format!(
            "[time]\nfps = 2\nframes = 40\n[foam]\nk_air = 0.3\ngravity = [0, -{g}, 0]\n\
             [[object]]\nname = \"floor\"\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]\nk_r = {k_r}\nk_a = {k_a}\nk_of = 0.5"
        ),
        &[(Vec3::new(0.0, 0.25, 0.0), r)],
    );
    let f = last_frame(&mut s);
    // k_r (r - s)/r - k_a (2s - r)/r = g  (one contact, no neighbours: c^o_nb = 1)
    let want = r * (k_r + k_a - g) / (k_r + 2.0 * k_a);
    assert!(
        (f.pos[0].y - want).abs() < 1e-6,
        "rests at {}, expected {want}",
        f.pos[0].y
    );
    assert_eq!(f.contacts, vec![1]);
}

#[test]
fn friction_sets_the_sliding_speed_on_a_slope() {
    // A bubble held on a tilted plane slides at g_t / (k_air + k_of).
    let n = Vec3::new(0.0, 0.94, 0.34).normalize();
    let g = Vec3::new(0.0, -0.4, 0.0);
    let (k_air, k_of) = (0.2, 0.8);
    let mut s = sim(
        &format!(
            "[time]\nfps = 2\nframes = 30\n[foam]\nk_air = {k_air}\ngravity = [0, -0.4, 0]\n\
             [[object]]\nname = \"slope\"\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 0.94, 0.34]\nk_r = 3.0\nk_a = 0.0\nk_of = {k_of}"
        ),
        &[(n * 0.15, 0.2)],
    );
    let f = last_frame(&mut s);
    let g_t = g - n * g.dot(&n);
    let want = g_t / (k_air + k_of);
    assert!(
        (f.vel[0] - want).norm() < 1e-6,
        "{:?} vs {want:?}",
        f.vel[0]
    );
}

#[test]
fn a_moving_object_drags_a_touching_bubble_by_friction() {
    // A floor moving at u under a resting bubble: the bubble's tangential speed is
    // k_of u / (k_of + k_air) (eq. 1 with one object).
    let (k_air, k_of) = (0.1, 0.9);
    let mut s = sim(
        &format!(
            "[time]\nfps = 2\nframes = 20\n[foam]\nk_air = {k_air}\ngravity = [0, -0.2, 0]\n\
             [[object]]\nname = \"belt\"\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]\nk_r = 2.0\nk_of = {k_of}\nvelocity = [0.5, 0, 0]"
        ),
        &[(Vec3::new(0.0, 0.18, 0.0), 0.2)],
    );
    let f = last_frame(&mut s);
    assert!(
        (f.vel[0].x - k_of * 0.5 / (k_of + k_air)).abs() < 1e-6,
        "{:?}",
        f.vel[0]
    );
}

/// An independent evaluation of the velocity balance (docs/model.md §5) for a frame, brute
/// force over all pairs: returns |residual| / |rhs| over all bubbles.
fn balance_residual(f: &BubbleFrame, k_r: f64, k_a: f64, k_v: f64, k_air: f64, g: Vec3) -> f64 {
    let n = f.len();
    let nb: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            (0..n)
                .filter(|&j| j != i && (f.pos[i] - f.pos[j]).norm() < f.radius[i] + f.radius[j])
                .collect()
        })
        .collect();
    let (mut res2, mut rhs2) = (0.0, 0.0);
    for i in 0..n {
        let mut fra = Vec3::zeros();
        for &j in &nb[i] {
            let d = (f.pos[j] - f.pos[i]).norm();
            let u = (f.pos[j] - f.pos[i]) / d;
            let (ri, rj) = (f.radius[i], f.radius[j]);
            let rep = (f.pos[i] - f.pos[j]) * k_r * (1.0 / d - 1.0 / (ri + rj));
            let c_nb = 0.5 * (1.0 / nb[i].len() as f64 + 1.0 / nb[j].len() as f64);
            let c_dist = (d - ri.max(rj)) / ri.min(rj);
            fra += rep + u * (k_a * c_nb * c_dist);
        }
        let rhs = fra + g;
        let lhs = if nb[i].is_empty() {
            f.vel[i] * k_air
        } else {
            let mean = nb[i].iter().map(|&j| f.vel[j]).sum::<Vec3>() / nb[i].len() as f64;
            f.vel[i] * (k_v + k_air) - mean * k_v
        };
        assert_eq!(
            f.neighbours[i] as usize,
            nb[i].len(),
            "neighbour count of row {i}"
        );
        res2 += (lhs - rhs).norm_squared() * (nb[i].len().max(1) as f64).powi(2);
        rhs2 += rhs.norm_squared() * (nb[i].len().max(1) as f64).powi(2);
    }
    (res2 / rhs2).sqrt()
}

#[test]
fn solved_velocities_satisfy_the_force_balance_to_the_solver_tolerance() {
    let mut s = sim(
        "seed = 3\n[time]\nframes = 4\n[solver]\ntolerance = 1e-9\n[foam]\nk_r = 1.0\nk_a = 0.4\nk_v = 0.8\nk_air = 0.05\ngravity = [0, -0.2, 0]\n\
         [[source]]\ncount = 400\nregion = { kind = \"box\", min = [0, 0, 0], max = [0.5, 0.5, 0.5] }\nradius = { kind = \"uniform\", min = 0.03, max = 0.07 }",
        &[],
    );
    let mut worst: f64 = 0.0;
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        worst = worst.max(balance_residual(
            &f,
            1.0,
            0.4,
            0.8,
            0.05,
            Vec3::new(0.0, -0.2, 0.0),
        ));
        assert!(s.last_solve().converged);
        assert!(s.last_solve().relative_residual <= 1e-9);
    }
    assert!(worst < 1e-7, "independent residual {worst}");
}

#[test]
fn rupture_and_creation_counts_match_their_rates() {
    // Poisson counts: over T seconds, mean = rate * T and sd = sqrt(rate * T).
    let mut s = sim(
        "seed = 11\n[time]\nfps = 5\nframes = 51\nmax_step_s = 0.05\n[rupture]\nrate = 30\n[foam]\nk_air = 1.0\ngravity = [0, 0, 0]\n\
         [[source]]\nname = \"initial\"\ncount = 600\nregion = { kind = \"box\", min = [0, 0, 0], max = [3, 3, 3] }\nradius = { kind = \"fixed\", value = 0.05 }\n\
         [[source]]\nname = \"tap\"\nrate = 20\nstart_s = 2\nstop_s = 8\nregion = { kind = \"sphere\", center = [1.5, 1.5, 1.5], radius = 1.5 }\nradius = { kind = \"fixed\", value = 0.05 }",
        &[],
    );
    let mut seen = std::collections::BTreeSet::new();
    let mut max_id_so_far = 0;
    let mut gone = std::collections::BTreeSet::new();
    let mut prev: Vec<u64> = vec![];
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        assert!(
            f.id.windows(2).all(|w| w[0] < w[1]),
            "rows sorted by unique id"
        );
        for id in &prev {
            if f.id.binary_search(id).is_err() {
                gone.insert(*id);
            }
        }
        for id in &f.id {
            assert!(!gone.contains(id), "id {id} reused after rupture");
            if seen.insert(*id) {
                assert!(*id >= max_id_so_far, "new ids only grow");
                max_id_so_far = *id;
            }
        }
        prev = f.id.clone();
    }
    let st = s.stats();
    let z = |count: u64, mean: f64| (count as f64 - mean) / mean.sqrt();
    assert!(
        z(st.ruptured, 30.0 * 10.0).abs() < 4.0,
        "ruptured {}",
        st.ruptured
    );
    assert!(
        z(st.created - 600, 20.0 * 6.0).abs() < 4.0,
        "created {}",
        st.created - 600
    );
}

#[test]
fn no_bubble_leaves_a_closed_container() {
    for kind in ["box", "convex"] {
        let container = if kind == "box" {
            "kind = \"box\"\nmin = [-0.5, 0, -0.5]\nmax = [0.5, 1, 0.5]".to_string()
        } else {
            "kind = \"convex\"\nplanes = [\n { point = [0, 0, 0], normal = [0, 1, 0] },\n { point = [0, 1, 0], normal = [0, -1, 0] },\n { point = [0.5, 0, 0], normal = [-1, 0, 0] },\n { point = [-0.5, 0, 0], normal = [1, 0, 0] },\n { point = [0, 0, 0.5], normal = [0, 0, -1] },\n { point = [0, 0, -0.5], normal = [0.3, 0, 0.954] },\n]".to_string()
        };
        let mut s = sim(
            &format!(
                "seed = 5\n[time]\nfps = 10\nframes = 30\n[foam]\nk_air = 0.1\ngravity = [0.02, -0.1, 0.01]\n\
                 [[source]]\ncount = 300\nregion = {{ kind = \"box\", min = [-0.4, 0.1, -0.3], max = [0.4, 0.9, 0.4] }}\nradius = {{ kind = \"uniform\", min = 0.03, max = 0.06 }}\n\
                 [[object]]\nname = \"tank\"\n{container}\nk_r = 3.0\nk_of = 0.2"
            ),
            &[],
        );
        let shape = s.scene().objects[0].shape.clone();
        while !s.is_done() {
            let f = s.next_frame().unwrap();
            for p in &f.pos {
                assert!(
                    shape.allows(p),
                    "{kind}: a bubble centre left the container at {p:?} (t = {})",
                    f.time_s
                );
            }
        }
    }
}

/// 1500 bubbles on a floor with a tap and rupture, midpoint steps: every parallel pass.
const PARALLEL_SCENE: &str = "seed = 21\n[time]\nframes = 12\nintegrator = \"midpoint\"\n[rupture]\nrate = 5\n[foam]\ngravity = [0, -0.3, 0]\n\
         [[source]]\ncount = 1500\nregion = { kind = \"box\", min = [0, 0, 0], max = [1, 1, 1] }\nradius = { kind = \"lognormal\", mean = 0.04, sigma = 0.3 }\n\
         [[source]]\nrate = 50\nregion = { kind = \"sphere\", center = [0.5, 0.2, 0.5], radius = 0.2 }\nradius = { kind = \"uniform\", min = 0.02, max = 0.05 }\n\
         [[object]]\nname = \"floor\"\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]";

/// The ids, positions and velocities of every frame of [`PARALLEL_SCENE`] on `threads`
/// threads, as bits.
fn parallel_scene_bits(threads: usize) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut s = sim(PARALLEL_SCENE, &[]);
        let mut bits = vec![];
        while !s.is_done() {
            let f = s.next_frame().unwrap();
            bits.extend(f.id.iter().copied());
            for v in f.pos.iter().chain(&f.vel) {
                bits.extend(v.iter().map(|x| x.to_bits()));
            }
        }
        assert!(bits.len() > 1000);
        bits
    })
}

#[test]
fn the_same_scene_gives_the_same_bits_on_1_and_2_threads() {
    assert!(
        parallel_scene_bits(1) == parallel_scene_bits(2),
        "thread count changed the result"
    );
}

/// The inner loops' AVX2 versions (`foam_dynamics::isa`) against the baseline x86-64 ones:
/// the same bits. On an x86-64 CPU without AVX2 both runs would take the baseline code, so
/// the test fails there rather than pass without comparing anything.
#[test]
#[cfg(target_arch = "x86_64")]
fn the_avx2_inner_loops_give_the_baseline_bits() {
    use foam_dynamics::isa::{force_baseline, uses_avx2};
    assert!(
        uses_avx2(),
        "this CPU lacks AVX2 (or one of the features that go with it): the test cannot \
         compare the AVX2 inner loops with the baseline ones"
    );
    let avx2 = parallel_scene_bits(2);
    force_baseline(true);
    let baseline = parallel_scene_bits(2);
    force_baseline(false);
    assert!(avx2 == baseline, "the instruction set changed the result");
}

/// 800 bubbles on a floor, with rupture and a tap that starts late: rebuilds, reordering,
/// patched lists and every kind of event.
const RESTORE_SCENE: &str = "seed = 8\n[time]\nframes = 16\n[rupture]\nrate = 20\n[foam]\ngravity = [0, -0.3, 0]\n\
         [[source]]\ncount = 800\nregion = { kind = \"box\", min = [0, 0, 0], max = [1, 0.6, 1] }\nradius = { kind = \"lognormal\", mean = 0.04, sigma = 0.3 }\n\
         [[source]]\nrate = 40\nstart_s = 0.2\nregion = { kind = \"sphere\", center = [0.5, 0.2, 0.5], radius = 0.2 }\nradius = { kind = \"uniform\", min = 0.02, max = 0.05 }\n\
         [[object]]\nname = \"floor\"\nkind = \"plane\"\npoint = [0, 0, 0]\nnormal = [0, 1, 0]";

fn parsed(scene: &str) -> Scene {
    Scene::parse(
        &format!("format = \"foam.scene/1\"\n{scene}\n"),
        "test.toml",
        None,
    )
    .unwrap()
}

#[test]
fn a_run_restored_from_a_snapshot_goes_on_bit_for_bit() {
    let scene = RESTORE_SCENE;
    let mut a = sim(scene, &[]);
    let mut all = vec![];
    while !a.is_done() {
        all.push(a.next_frame().unwrap());
    }
    let mut b = sim(scene, &[]);
    for _ in 0..7 {
        b.next_frame().unwrap();
    }
    let json = serde_json::to_string(b.state()).unwrap();
    drop(b);
    let snap: foam_dynamics::State = serde_json::from_str(&json).unwrap();
    let mut c = Simulation::restore(&parsed(scene), BTreeMap::new(), snap).unwrap();
    for want in &all[7..] {
        let got = c.next_frame().unwrap();
        assert!(got == *want, "frame {} differs after restore", want.frame);
    }
    assert_eq!(c.stats(), a.stats());
}

#[test]
fn a_foam_that_empties_and_refills_saves_and_restores_at_every_frame() {
    // Rupture outpaces the tap, so the foam empties and refills; every frame's snapshot
    // must survive JSON (checkpoints) and resume bit for bit.
    let scene = "seed = 5\n[time]\nframes = 12\n[rupture]\nrate = 200\n\
         [[source]]\ncount = 6\nregion = { kind = \"box\", min = [0, 0, 0], max = [0.2, 0.2, 0.2] }\nradius = { kind = \"fixed\", value = 0.05 }\n\
         [[source]]\nrate = 60\nregion = { kind = \"box\", min = [0, 0, 0], max = [0.2, 0.2, 0.2] }\nradius = { kind = \"fixed\", value = 0.05 }";
    let parsed = parsed(scene);
    let mut a = sim(scene, &[]);
    let mut frames = vec![];
    let mut snaps = vec![];
    let mut emptied = false;
    while !a.is_done() {
        let f = a.next_frame().unwrap();
        emptied |= f.id.is_empty();
        frames.push(f);
        snaps.push(serde_json::to_string(a.state()).unwrap());
    }
    assert!(emptied, "the scene should empty the foam at some frame");
    for (k, json) in snaps.iter().enumerate() {
        let snap: foam_dynamics::State = serde_json::from_str(json)
            .unwrap_or_else(|e| panic!("snapshot after frame {k} does not load: {e}"));
        let mut c = Simulation::restore(&parsed, BTreeMap::new(), snap).unwrap();
        for want in &frames[k + 1..] {
            assert!(
                c.next_frame().unwrap() == *want,
                "frame {} after restore at {k}",
                want.frame
            );
        }
    }
}

#[test]
fn dropping_the_workspace_between_frames_changes_nothing() {
    // Everything that decides the future is in the state: a simulation whose scratch is
    // thrown away after every frame gives the same frames and counters, bit for bit.
    let mut a = sim(RESTORE_SCENE, &[]);
    let mut b = sim(RESTORE_SCENE, &[]);
    b.reset_workspace(); // before frame 0 too, with the lists not yet built
    while !a.is_done() {
        let want = a.next_frame().unwrap();
        let got = b.next_frame().unwrap();
        assert!(got == want, "frame {} differs", want.frame);
        assert!(b.state() == a.state(), "state after frame {}", want.frame);
        b.reset_workspace();
    }
    assert!(a.stats().neighbour_builds > 2 && a.stats().ruptured > 0 && a.stats().created > 800);
}

#[test]
fn a_state_that_does_not_fit_the_scene_is_refused_saying_what_was_expected() {
    let mut a = sim(RESTORE_SCENE, &[]);
    for _ in 0..3 {
        a.next_frame().unwrap();
    }
    let scene = parsed(RESTORE_SCENE);
    let refused = |state: foam_dynamics::State, scene: &Scene| match Simulation::restore(
        scene,
        BTreeMap::new(),
        state,
    ) {
        Err(e @ SimError::StateMismatch { .. }) => e.to_string(),
        Err(e) => panic!("another error: {e}"),
        Ok(_) => panic!("a state that does not fit was accepted"),
    };
    // A scene with one source fewer.
    let (tap, floor) = (
        RESTORE_SCENE.find("[[source]]\nrate = 40").unwrap(),
        RESTORE_SCENE.find("[[object]]").unwrap(),
    );
    let one_source = parsed(&format!(
        "{}{}",
        &RESTORE_SCENE[..tap],
        &RESTORE_SCENE[floor..]
    ));
    assert_eq!(one_source.sources.len(), 1);
    let msg = refused(a.state().clone(), &one_source);
    assert!(
        msg.contains("expected the schedules of the scene's 1 sources, found 2 placement and 2 emission times"),
        "{msg}"
    );
    let mut s = a.state().clone();
    s.bubbles.radius.pop();
    let n = s.bubbles.len();
    let msg = refused(s, &scene);
    assert!(
        msg.contains(&format!(
            "expected {n} positions, radii, velocities, film thicknesses and parents"
        )) && msg.contains(&format!("{} radii", n - 1)),
        "{msg}"
    );
    let mut s = a.state().clone();
    s.lists
        .as_mut()
        .expect("lists built by frame 2")
        .ref_pos
        .push(Vec3::zeros());
    assert!(refused(s, &scene).contains("reference positions of the candidate lists"));
    let mut s = a.state().clone();
    s.next_id = 10;
    assert!(refused(s, &scene).contains("expected bubble ids below the next id 10"));
    let mut s = a.state().clone();
    s.next_frame = 17;
    assert!(
        refused(s, &scene).contains("expected a next frame of at most time.frames = 16, found 17")
    );
    // What fits is taken.
    assert!(Simulation::restore(&scene, BTreeMap::new(), a.state().clone()).is_ok());
}

#[test]
fn a_file_source_bubble_without_a_size_is_refused_naming_source_and_row() {
    let text =
        "format = \"foam.scene/1\"\n[[source]]\nname = \"given\"\nfile = \"unused.parquet\"\n";
    let scene = Scene::parse(text, "test.toml", None).unwrap();
    let bubble = |radius: f64| Seeded {
        pos: Vec3::new(0.0, 1.0, 2.0),
        radius,
        vel: Vec3::zeros(),
    };
    let seeds = BTreeMap::from([(0, vec![bubble(0.1), bubble(0.0)])]);
    let e = Simulation::new(&scene, seeds).err().expect("refused");
    assert!(
        matches!(e, SimError::InvalidSourceBubble { row: 1, .. }),
        "{e:?}"
    );
    assert_eq!(
        e.to_string(),
        "file source \"given\" row 1: expected a finite position and a finite radius > 0, found (0, 1, 2) radius 0"
    );
}
