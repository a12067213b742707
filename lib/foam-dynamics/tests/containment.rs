//! Closed containers hold their foam (docs/model.md §1, §3), whichever way gravity presses
//! it: into each face, edge and corner of a box, into each vertex of a convex container,
//! and into a corner of a box that moves.
//!
//! A wall is a penalty spring (§3: repulsion `k_r (r - s) / r`), so a centre the foam's
//! weight presses hard enough sits a little past a wall's plane, pushed back the harder the
//! further it goes. Held means: no bubble is ever entirely past any face plane of its
//! container (every signed distance above `-r`), none vanishes, and `Shape::allows` is
//! false exactly where a centre is past some face plane. With walls stiff enough for the
//! foam's weight, no centre even reaches a plane.

use foam_core::{Plane, Shape, Vec3};
use foam_dynamics::Simulation;
use foam_scene::Scene;
use std::collections::BTreeMap;

/// Every face plane of a closed container, normals inward, read from the shape's own data
/// (not through `Shape::for_each_contact`, which is what these tests check).
fn face_planes(shape: &Shape) -> Vec<Plane> {
    match shape {
        Shape::Box { min, max, open } => {
            assert!(open.is_empty(), "these tests are about closed boxes");
            (0..3)
                .flat_map(|a| {
                    let mut n = Vec3::zeros();
                    n[a] = 1.0;
                    [
                        Plane {
                            point: *min,
                            normal: n,
                        },
                        Plane {
                            point: *max,
                            normal: -n,
                        },
                    ]
                })
                .collect()
        }
        Shape::Convex { planes } => planes.clone(),
        other => panic!("not a container: {other:?}"),
    }
}

/// How far past a face plane a centre may go, in radii of its bubble.
#[derive(Clone, Copy, Debug)]
enum Walls {
    /// The default coefficients: past a plane, but never a whole bubble (1 radius).
    Default,
    /// No centre reaches a plane: `allows` holds at every frame.
    Stiff,
}

/// Runs `scene` to its end and checks, at every frame, that the container (object 0, at
/// the frame's time) holds every bubble as `walls` says. Returns the last frame's mean
/// bubble velocity.
fn run(case: &str, scene: &str, walls: Walls) -> Vec3 {
    let text = format!("format = \"foam.scene/1\"\n{scene}\n");
    let scene = Scene::parse(&text, "containment.toml", None).unwrap_or_else(|e| panic!("{e}"));
    let container = scene.objects[0].clone();
    let mut s = Simulation::new(&scene, BTreeMap::new()).unwrap();
    let overshoot = match walls {
        Walls::Default => 1.0,
        Walls::Stiff => 0.0,
    };
    let (mut count, mut mean_velocity) = (None, Vec3::zeros());
    while !s.is_done() {
        let f = s.next_frame().unwrap();
        let t = f.time_s;
        assert_eq!(
            *count.get_or_insert(f.len()),
            f.len(),
            "{case}: bubbles vanished by t = {t}"
        );
        let shape = container.shape_at(t);
        let planes = face_planes(&shape);
        for (p, &r) in f.pos.iter().zip(&f.radius) {
            let nearest = planes
                .iter()
                .map(|pl| pl.signed_distance(p))
                .fold(f64::INFINITY, f64::min);
            assert_eq!(
                shape.allows(p),
                nearest > 0.0,
                "{case}: allows() at {p:?}, {nearest} from the nearest face plane, t = {t}"
            );
            assert!(
                nearest > -overshoot * r,
                "{case}: a bubble of radius {r} is {} past a face plane at t = {t} \
                 (centre {p:?}): it left the container",
                -nearest
            );
        }
        mean_velocity = f.vel.iter().sum::<Vec3>() / f.len() as f64;
    }
    assert!(count.unwrap_or(0) >= 200, "{case}: too few bubbles to test");
    mean_velocity
}

/// 300 bubbles falling, then pressed, for 3 s; `k_air = 1` keeps them slow enough to need
/// few steps, gravity has the default's magnitude.
fn foam(gravity_direction: Vec3, region: &str) -> String {
    let g = gravity_direction.normalize() * 0.5;
    format!(
        "seed = 7\n[time]\nfps = 4\nframes = 13\n[foam]\nk_air = 1.0\ngravity = [{}, {}, {}]\n\
         [[source]]\ncount = 300\nregion = {region}\nradius = {{ kind = \"uniform\", min = 0.04, max = 0.06 }}\n",
        g.x, g.y, g.z
    )
}

/// A closed unit box at the origin holding [`foam`], with the default contact
/// coefficients unless `k_r` is given, moving at `velocity`.
fn box_scene(gravity_direction: Vec3, k_r: Option<f64>, velocity: Vec3) -> String {
    let k_r = k_r.map(|k| format!("k_r = {k}\n")).unwrap_or_default();
    format!(
        "{}[[object]]\nname = \"tank\"\nkind = \"box\"\nmin = [0, 0, 0]\nmax = [1, 1, 1]\n{k_r}\
         velocity = [{}, {}, {}]\n",
        foam(
            gravity_direction,
            "{ kind = \"box\", min = [0.15, 0.15, 0.15], max = [0.85, 0.85, 0.85] }"
        ),
        velocity.x,
        velocity.y,
        velocity.z
    )
}

/// The directions from the box's centre with `nonzero` components of ±1: to its faces
/// (1), edges (2) or corners (3).
fn directions(nonzero: usize) -> Vec<Vec3> {
    (0..27)
        .map(|code| {
            Vec3::new(
                (code % 3) as f64 - 1.0,
                (code / 3 % 3) as f64 - 1.0,
                (code / 9) as f64 - 1.0,
            )
        })
        .filter(|d| d.iter().filter(|c| **c != 0.0).count() == nonzero)
        .collect()
}

fn press_box_into(nonzero: usize, how_many: usize, k_r: Option<f64>, walls: Walls) {
    let dirs = directions(nonzero);
    assert_eq!(dirs.len(), how_many);
    for d in dirs {
        run(
            &format!("box, gravity along {d:?}, {walls:?} walls"),
            &box_scene(d, k_r, Vec3::zeros()),
            walls,
        );
    }
}

#[test]
fn a_closed_box_holds_foam_pressed_into_each_face() {
    press_box_into(1, 6, None, Walls::Default);
}

#[test]
fn a_closed_box_holds_foam_pressed_into_each_edge() {
    press_box_into(2, 12, None, Walls::Default);
}

#[test]
fn a_closed_box_holds_foam_pressed_into_each_corner() {
    press_box_into(3, 8, None, Walls::Default);
}

#[test]
fn stiff_walls_keep_every_centre_inside_a_corner() {
    press_box_into(3, 8, Some(10.0), Walls::Stiff);
}

#[test]
fn a_tetrahedron_holds_foam_pressed_into_each_vertex() {
    // A regular tetrahedron: vertices c + h v for the four v of even parity, faces opposite
    // them at a third of the way from the centre to a vertex, normals towards it.
    let (c, h) = (Vec3::new(0.5, 0.5, 0.5), 0.8);
    let vertices = [
        Vec3::new(1.0, 1.0, 1.0),
        Vec3::new(1.0, -1.0, -1.0),
        Vec3::new(-1.0, 1.0, -1.0),
        Vec3::new(-1.0, -1.0, 1.0),
    ];
    let planes: Vec<String> = vertices
        .iter()
        .map(|v| {
            let n = v.normalize();
            let p = c - n * (h * v.norm() / 3.0);
            format!(
                "{{ point = [{}, {}, {}], normal = [{}, {}, {}] }}",
                p.x, p.y, p.z, n.x, n.y, n.z
            )
        })
        .collect();
    // The inscribed sphere has radius h / sqrt(3) = 0.46: the foam starts inside it.
    let region = "{ kind = \"sphere\", center = [0.5, 0.5, 0.5], radius = 0.35 }";
    for v in vertices {
        let scene = format!(
            "{}[[object]]\nname = \"tetra\"\nkind = \"convex\"\nplanes = [{}]\n",
            foam(v, region),
            planes.join(", ")
        );
        run(
            &format!("tetrahedron, gravity along {v:?}"),
            &scene,
            Walls::Default,
        );
    }
}

#[test]
fn a_moving_box_holds_foam_pressed_into_a_corner_and_carries_it() {
    // Moving with gravity, against it, and across it.
    let g = Vec3::new(-1.0, -1.0, 1.0);
    for velocity in [
        Vec3::new(-0.1, -0.1, 0.1),
        Vec3::new(0.15, 0.1, -0.1),
        Vec3::new(0.2, -0.05, 0.1),
    ] {
        let case = format!("box moving at {velocity:?}, gravity along {g:?}");
        let mean = run(&case, &box_scene(g, None, velocity), Walls::Default);
        // Held in the corner, the foam is carried at the box's velocity; after 3 s it is
        // still settling into the corner, slowly next to its free-fall speed |g| / k_air.
        assert!(
            (mean - velocity).norm() < 0.1 * 0.5,
            "{case}: the foam moves at {mean:?}"
        );
    }
}
