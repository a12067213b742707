//! `build_geometry` on a synthetic packed foam: layers of slightly overlapping bubbles on
//! a floor plane (the bottom layer sunk into it), around a sphere obstacle, seen by a
//! camera that frames part of the heap (so all of flattening, emptiness tests and frustum
//! culling run).
//!
//! `cargo bench -p foam-geometry --bench geom`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use foam_core::{BubbleFrame, Motion, Plane, Rng, Shape, Vec3};
use foam_geometry::build_geometry;
use foam_scene::{Camera, ObjectCoefficients, Scene, SceneObject, View};
use std::hint::black_box;

const R: f64 = 0.025;
const LAYERS: usize = 8;

fn foam(n: usize) -> (BubbleFrame, Scene, View) {
    let side = (n as f64 / LAYERS as f64).sqrt().ceil() as usize;
    let s = 1.8 * R;
    let half = side as f64 * s / 2.0;
    let mut rng = Rng::seed_from_u64(5);
    let mut f = BubbleFrame {
        liquid_fraction: None,
        frame: 0,
        time_s: 0.0,
        ..Default::default()
    };
    'fill: for layer in 0..LAYERS {
        for i in 0..side {
            for k in 0..side {
                if f.pos.len() == n {
                    break 'fill;
                }
                let p = Vec3::new(
                    i as f64 * s - half + rng.uniform(-0.1, 0.1) * R,
                    0.7 * R + layer as f64 * s + rng.uniform(-0.1, 0.1) * R,
                    k as f64 * s - half + rng.uniform(-0.1, 0.1) * R,
                );
                f.pos.push(p);
                f.radius.push(R * rng.uniform(0.85, 1.15));
            }
        }
    }
    f.id = (0..f.pos.len() as u64).collect();
    let mut scene =
        Scene::parse("format = \"foam.scene/1\"\n", "bench.toml", None).expect("minimal scene");
    let obj = |name: &str, shape| SceneObject {
        name: name.into(),
        shape,
        motion: Motion::STILL,
        coefficients: ObjectCoefficients {
            k_r: 1.0,
            k_a: 0.0,
            k_of: 0.0,
        },
        visible: true,
    };
    scene.objects = vec![
        obj(
            "floor",
            Shape::Plane(Plane {
                point: Vec3::zeros(),
                normal: Vec3::y(),
            }),
        ),
        obj(
            "rock",
            Shape::Sphere {
                center: Vec3::new(0.0, 0.0, 0.0),
                radius: 0.3 * half.max(0.1),
            },
        ),
    ];
    let view = View {
        camera: Camera {
            position: Vec3::new(0.0, 1.2 * half, 2.0 * half),
            look_at: Vec3::new(0.3 * half, 0.0, 0.0),
            up: Vec3::y(),
            fov_y_deg: 40.0,
        },
        width: 800,
        height: 600,
        samples: 1,
        adaptive: foam_scene::Adaptive::default(),
        denoise: None,
        lights: vec![],
        environment: [0.0; 3],
        environment_map: None,
        display: Default::default(),
        camera_keys: vec![],
        lod: foam_scene::Lod {
            min_pixels: 0.0,
            band: 1.0,
        },
    };
    (f, scene, view)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("build_geometry");
    g.sample_size(10);
    for n in [3_000usize, 30_000, 300_000] {
        let (frame, scene, view) = foam(n);
        let (_, st) = build_geometry(&frame, &scene, &view);
        eprintln!("{n} bubbles: {st:?}");
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| black_box(build_geometry(&frame, &scene, &view)))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
