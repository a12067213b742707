//! Culling is conservative: random camera rays through random pixels hit the same clipped
//! spheres, first hit and every hit, whether the culled bubbles are there or not.
//!
//! The reference is [`foam_geometry::flatten_all`] (every bubble, with its cuts, nothing
//! dropped); the camera rays are generated here from the camera model written down in
//! `foam_geometry::frustum`, independently of its code.

use foam_core::{
    ray_clipped_sphere, BubbleFrame, Face, GeometryFrame, Motion, Plane, Ray, Rng, Shape, Vec3,
};
use foam_geometry::{build_geometry, flatten_all, GeomStats};
use foam_scene::{Camera, ObjectCoefficients, Scene, SceneObject, View};

fn object(name: &str, shape: Shape, velocity: Vec3) -> SceneObject {
    SceneObject {
        name: name.into(),
        shape,
        motion: Motion::Constant { velocity },
        coefficients: ObjectCoefficients {
            k_r: 1.0,
            k_a: 0.0,
            k_of: 0.0,
        },
        visible: true,
    }
}

fn scene(objects: Vec<SceneObject>) -> Scene {
    let mut s = Scene::parse("format = \"foam.scene/1\"\n", "t.toml", None).unwrap();
    s.objects = objects;
    s
}

/// Three shots: foam on a floor around a moving rock, partly in an open tank; foam in a
/// moving closed crate with a rock; foam in a convex glass. (A closed container holds all
/// the foam of its scene: the simulation pulls every bubble into it.)
fn scenes() -> Vec<Scene> {
    let rock = |v| {
        object(
            "rock",
            Shape::Sphere {
                center: Vec3::new(0.3, 0.3, -0.5),
                radius: 0.5,
            },
            v,
        )
    };
    let s2 = std::f64::consts::FRAC_1_SQRT_2;
    vec![
        scene(vec![
            object(
                "floor",
                Shape::Plane(Plane {
                    point: Vec3::zeros(),
                    normal: Vec3::y(),
                }),
                Vec3::zeros(),
            ),
            rock(Vec3::new(0.2, 0.0, 0.1)),
            object(
                "tank",
                Shape::Box {
                    min: Vec3::new(-1.5, 0.0, -1.5),
                    max: Vec3::new(1.5, 1.2, 1.5),
                    open: vec![Face::PosY, Face::PosZ],
                },
                Vec3::new(0.0, 0.05, 0.0),
            ),
        ]),
        scene(vec![
            object(
                "crate",
                Shape::Box {
                    min: Vec3::new(-2.0, 0.0, -2.0),
                    max: Vec3::new(2.0, 1.6, 1.5),
                    open: vec![],
                },
                Vec3::new(-0.1, 0.0, 0.05),
            ),
            rock(Vec3::new(0.0, 0.1, 0.0)),
        ]),
        scene(vec![
            object(
                "glass",
                Shape::Convex {
                    planes: vec![
                        Plane {
                            point: Vec3::new(0.0, 0.1, 0.0),
                            normal: Vec3::y(),
                        },
                        Plane {
                            point: Vec3::new(-2.0, 0.0, 0.0),
                            normal: Vec3::new(s2, 0.0, s2),
                        },
                        Plane {
                            point: Vec3::new(2.0, 0.0, 0.0),
                            normal: Vec3::new(-s2, 0.0, s2),
                        },
                        Plane {
                            point: Vec3::new(0.0, 0.0, 2.0),
                            normal: -Vec3::z(),
                        },
                        Plane {
                            point: Vec3::new(0.0, 2.0, 0.0),
                            normal: Vec3::new(0.0, -0.8, 0.6),
                        },
                    ],
                },
                Vec3::zeros(),
            ),
            rock(Vec3::zeros()),
        ]),
    ]
}

/// The camera ray model of `foam_geometry::frustum`'s docs, written out again.
struct Cam {
    eye: Vec3,
    fwd: Vec3,
    right: Vec3,
    up: Vec3,
    tx: f64,
    ty: f64,
}

impl Cam {
    fn new(view: &View) -> Cam {
        let c = &view.camera;
        let fwd = (c.look_at - c.position).normalize();
        let right = fwd.cross(&c.up).normalize();
        let up = right.cross(&fwd);
        let ty = (c.fov_y_deg.to_radians() / 2.0).tan();
        let tx = ty * view.width as f64 / view.height as f64;
        Cam {
            eye: c.position,
            fwd,
            right,
            up,
            tx,
            ty,
        }
    }
    fn ray(&self, sx: f64, sy: f64) -> Ray {
        Ray::new(
            self.eye,
            self.fwd + self.right * (sx * self.tx) + self.up * (sy * self.ty),
        )
    }
}

/// Every hit of the ray in front of the camera: (id, entry t, exit t), in entry order.
fn hits(ray: &Ray, g: &GeometryFrame) -> Vec<(u64, f64, f64)> {
    let mut v = vec![];
    for i in 0..g.len() {
        let planes: Vec<Plane> = g.clips(i).iter().map(|c| c.plane).collect();
        if let Some((a, b)) = ray_clipped_sphere(ray, &g.center[i], g.radius[i], &planes) {
            if b.t > 0.0 {
                v.push((g.id[i], a.t, b.t));
            }
        }
    }
    v.sort_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
    v
}

fn random_view(rng: &mut Rng) -> View {
    let w = 40 + rng.below(1200) as u32;
    let h = 40 + rng.below(1200) as u32;
    let dist = rng.uniform(1.0, 6.0);
    let az = rng.uniform(0.0, std::f64::consts::TAU);
    let position = Vec3::new(dist * az.cos(), rng.uniform(0.2, 3.0), dist * az.sin());
    let look_at = Vec3::new(
        rng.uniform(-1.0, 1.0),
        rng.uniform(0.0, 1.0),
        rng.uniform(-1.0, 1.0),
    );
    let fov = rng.uniform(15.0, 100.0);
    // Culling alone: level of detail, which hands small bubbles to the far field on
    // purpose, is off.
    let text = format!(
        "format = \"foam.view/1\"\n[camera]\nposition = [{}, {}, {}]\nlook_at = [{}, {}, {}]\nup = [{}, 1.0, {}]\nfov_y_deg = {fov}\n[image]\nwidth = {w}\nheight = {h}\n[lod]\nmin_pixels = 0\n",
        position.x,
        position.y,
        position.z,
        look_at.x,
        look_at.y,
        look_at.z,
        rng.uniform(-0.2, 0.2),
        rng.uniform(-0.2, 0.2),
    );
    View::parse(&text, "v.toml").unwrap()
}

/// Bubbles everywhere around the objects, plus some just inside and just outside the
/// camera's side planes (where a wrong frustum would show first).
fn bubbles(rng: &mut Rng, cam: &Cam, n: usize, near_edges: usize) -> BubbleFrame {
    let mut f = BubbleFrame {
        liquid_fraction: None,
        frame: 7,
        time_s: 1.3,
        ..Default::default()
    };
    for _ in 0..n {
        f.pos.push(Vec3::new(
            rng.uniform(-2.5, 2.5),
            rng.uniform(-0.4, 2.0),
            rng.uniform(-2.5, 2.5),
        ));
        f.radius.push((rng.normal() * 0.6 - 2.5).exp().min(0.6));
    }
    for k in 0..near_edges {
        // A point on the image border, a depth, and a sphere centred just outside or just
        // inside that side plane.
        let s = rng.uniform(-1.0, 1.0);
        let (sx, sy, out) = match k % 4 {
            0 => (1.0, s, cam.right * cam.tx.recip() - cam.fwd),
            1 => (-1.0, s, -cam.right * cam.tx.recip() - cam.fwd),
            2 => (s, 1.0, cam.up * cam.ty.recip() - cam.fwd),
            _ => (s, -1.0, -cam.up * cam.ty.recip() - cam.fwd),
        };
        let ray = cam.ray(sx, sy);
        // The outward normal of that side plane.
        let n = (out - ray.dir * out.dot(&ray.dir)).normalize();
        let r = rng.uniform(0.02, 0.3);
        let off = r * rng.uniform(0.9, 1.1);
        f.pos.push(ray.at(rng.uniform(0.3, 7.0)) + n * off);
        f.radius.push(r);
    }
    f.id = (0..f.pos.len() as u64).map(|i| 3 * i + 1).collect();
    f
}

#[test]
fn culled_and_unculled_geometry_look_the_same_to_every_camera_ray() {
    let scenes = scenes();
    let mut rng = Rng::seed_from_u64(20020527);
    let mut total = GeomStats::default();
    let (mut rays_hitting, mut edge_hits) = (0usize, 0usize);
    for trial in 0..9 {
        let sc = &scenes[trial % 3];
        let view = random_view(&mut rng);
        let cam = Cam::new(&view);
        let frame = bubbles(&mut rng, &cam, 2500, 400);
        let edge_ids: std::collections::HashSet<u64> = frame.id[2500..].iter().copied().collect();
        let reference = flatten_all(&frame, sc);
        assert_eq!(reference.len(), frame.len());
        let (culled, st) = build_geometry(&frame, sc, &view);
        assert_eq!(st.input, frame.len());
        assert_eq!(
            st.kept + st.far_field + st.culled(),
            st.input,
            "stats add up"
        );
        assert_eq!(culled.len(), st.kept);
        assert_eq!(st.clips, culled.clip.len());
        assert!(
            culled.id.windows(2).all(|w| w[0] < w[1]),
            "rows keep id order"
        );
        assert_eq!(culled.objects, reference.objects);
        total.input += st.input;
        total.kept += st.kept;
        total.culled_frustum += st.culled_frustum;
        total.culled_swallowed += st.culled_swallowed;
        total.culled_outside_container += st.culled_outside_container;
        total.culled_empty += st.culled_empty;
        for k in 0..4000 {
            let (sx, sy) = if k < 3000 {
                // A random sample inside a random pixel.
                let px = rng.below(view.width as u64) as f64 + rng.next_f64();
                let py = rng.below(view.height as u64) as f64 + rng.next_f64();
                (
                    2.0 * px / view.width as f64 - 1.0,
                    1.0 - 2.0 * py / view.height as f64,
                )
            } else {
                // On the image border.
                let s = rng.uniform(-1.0, 1.0);
                [(1.0, s), (-1.0, s), (s, 1.0), (s, -1.0)][k % 4]
            };
            let ray = cam.ray(sx, sy);
            let want = hits(&ray, &reference);
            let got = hits(&ray, &culled);
            assert_eq!(
                want.first(),
                got.first(),
                "first hit, trial {trial}, ray ({sx}, {sy})"
            );
            assert_eq!(want, got, "every hit, trial {trial}, ray ({sx}, {sy})");
            rays_hitting += !want.is_empty() as usize;
            edge_hits += want.iter().filter(|h| edge_ids.contains(&h.0)).count();
        }
    }
    // The test has teeth: every kind of culling happened, and rays met bubbles, also the
    // ones placed against the frustum's sides.
    eprintln!("{total:?}, rays hitting {rays_hitting}, edge hits {edge_hits}");
    assert!(
        total.culled_frustum > 1000
            && total.culled_swallowed > 50
            && total.culled_outside_container > 50
    );
    assert!(total.culled_empty > 0, "{total:?}");
    assert!(total.kept > 3000 && rays_hitting > 10_000 && edge_hits > 1000);
}

/// A camera inside a bubble sees it (the eye is inside its bounding sphere).
#[test]
fn a_bubble_around_the_camera_is_kept() {
    let sc = scenes().swap_remove(0);
    let view = View {
        camera: Camera {
            position: Vec3::new(0.0, 1.0, 0.0),
            look_at: Vec3::new(0.0, 1.0, -1.0),
            up: Vec3::y(),
            fov_y_deg: 30.0,
        },
        width: 100,
        height: 100,
        samples: 1,
        adaptive: foam_scene::Adaptive::default(),
        denoise: None,
        lights: vec![],
        environment: [0.0; 3],
        environment_map: None,
        display: Default::default(),
        camera_keys: vec![],
        lod: foam_scene::Lod::default(),
    };
    let frame = BubbleFrame {
        liquid_fraction: None,
        frame: 0,
        time_s: 0.0,
        id: vec![1, 2],
        pos: vec![Vec3::new(0.0, 1.0, 0.3), Vec3::new(0.0, 1.0, 1.0)],
        radius: vec![0.5, 0.5],
        ..Default::default()
    };
    let (g, st) = build_geometry(&frame, &sc, &view);
    assert_eq!(g.id, vec![1]);
    assert_eq!(st.culled_frustum, 1);
}
