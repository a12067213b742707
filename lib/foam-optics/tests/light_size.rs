//! Lights with a size of their own in the physical model (docs/model.md §10): a light's
//! intensity keeps its meaning at every size (a white plane facing it shows `I`), and a
//! larger light casts a wider penumbra, as wide as the geometry of its cone says.

use foam_core::{GeomObject, GeometryFrame, Plane, Shape, Vec3};
use foam_optics::{render, RenderOutput};
use foam_scene::{Camera, Light, Shader, View};
use foam_testkit::synthetic::{floor_view, foam_view};

fn shader(materials: &str) -> Shader {
    Shader::parse(
        &format!("format = \"foam.shader/1\"\nmodel = \"physical\"\n{materials}"),
        "test-shader.toml",
    )
    .unwrap()
}

fn object(name: &str, shape: Shape) -> GeomObject {
    GeomObject {
        name: name.into(),
        shape,
        visible: true,
    }
}

/// Objects only, no bubbles.
fn objects(objects: Vec<GeomObject>) -> GeometryFrame {
    GeometryFrame {
        clip_offsets: vec![0],
        objects,
        ..Default::default()
    }
}

fn floor() -> GeomObject {
    object(
        "floor",
        Shape::Plane(Plane {
            point: Vec3::zeros(),
            normal: Vec3::y(),
        }),
    )
}

fn mean_red(out: &RenderOutput) -> f64 {
    out.rgb.iter().map(|p| p[0] as f64).sum::<f64>() / out.rgb.len() as f64
}

/// The energy check: a white diffuse floor under a light shows `I cos θ`, θ the light's
/// angle from the floor's normal, at every size while the light's disc is wholly above
/// the horizon (the irradiance of a uniform disc on a plane is `π L sin²α cos θ`, and
/// `L = I / sin²α`). A directional light straight down: `I` exactly, from the smallest
/// disc to the hemisphere. A point light one unit above the floor, with spheres up to
/// `asin(0.9) = 64°` seen from below: the same image mean as the default size's.
#[test]
fn a_white_plane_facing_a_light_shows_its_intensity_at_every_size() {
    let g = objects(vec![floor()]);
    let sh = shader("[material.floor]\ncolor = [1.0, 1.0, 1.0]\n");
    let view = |light: Light| floor_view(vec![light], 16, 64);
    // 16 384 samples, each below about 2: a standard error well under 0.5 %.
    let tol = 0.015;
    for angle_deg in [
        None,
        Some(1e-4),
        Some(0.27),
        Some(10.0),
        Some(45.0),
        Some(90.0),
    ] {
        let sun = Light::Directional {
            direction: -Vec3::y(),
            intensity: [1.0; 3],
            angle_deg,
        };
        let m = mean_red(&render(&g, &view(sun), &sh, &|_, _| {}));
        assert!((m - 1.0).abs() < tol, "angle {angle_deg:?}: {m}");
    }
    let lamp = |radius| Light::Point {
        position: Vec3::y(),
        intensity: [1.0; 3],
        radius,
    };
    let default = mean_red(&render(&g, &view(lamp(None)), &sh, &|_, _| {}));
    // The pixels see the floor within 0.54 of the lamp's foot: cos θ from 1 to 0.8.
    assert!((0.85..0.95).contains(&default), "{default}");
    for radius in [0.01, 0.3, 0.9] {
        let m = mean_red(&render(&g, &view(lamp(Some(radius))), &sh, &|_, _| {}));
        assert!(
            (m - default).abs() < tol * default,
            "radius {radius}: {m} vs {default}"
        );
    }
}

/// The share of a light's cone around `to_light` (unit), of angular radius `alpha`, that
/// `from` sees past a sphere: a 128 × 128 stratified quadrature, uniform in solid angle,
/// of the rays that miss it. The exact geometry the penumbra should follow.
fn lit_share(from: &Vec3, to_light: &Vec3, alpha: f64, center: &Vec3, radius: f64) -> f64 {
    let n = 128;
    let a = if to_light.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = to_light.cross(&a).normalize();
    let v = to_light.cross(&u);
    let oc = center - from;
    let mut lit = 0;
    for i in 0..n {
        for j in 0..n {
            let cos = 1.0 - (i as f64 + 0.5) / n as f64 * (1.0 - alpha.cos());
            let sin = (1.0 - cos * cos).sqrt();
            let phi = std::f64::consts::TAU * (j as f64 + 0.5) / n as f64;
            let w = to_light * cos + (u * phi.cos() + v * phi.sin()) * sin;
            let t = oc.dot(&w);
            let missed = t <= 0.0 || (oc - w * t).norm() > radius;
            lit += missed as u32;
        }
    }
    lit as f64 / (n * n) as f64
}

/// Where `profile` (rising along `x`) first reaches `level`, linearly between samples.
fn crossing(x: &[f64], profile: &[f64], level: f64) -> f64 {
    let k = profile
        .iter()
        .position(|&p| p >= level)
        .expect("the profile reaches the level");
    assert!(k > 0, "the profile starts above {level}");
    let s = (level - profile[k - 1]) / (profile[k] - profile[k - 1]);
    x[k - 1] + s * (x[k] - x[k - 1])
}

/// The penumbra: a black ball of radius 1 three units above a white floor, under a sun
/// 45° from the vertical, its shadow's far edge seen from straight above. Across the edge
/// the floor goes from dark to `I cos 45°` over a band whose 10–90 % width must be what
/// the geometry of the light's cone gives (quadrature, [`lit_share`]) within 8 %: the
/// noise (4096 samples a column, a standard error under 1 % of the step) moves each
/// crossing by about 1 % of the width, and a pixel is a twelfth of the narrowest band.
/// It must also be the rule of thumb: a disc of angular radius α behind a straight edge
/// at distance `D` leaves a penumbra `2 D tan α` wide across the light (on this floor,
/// divided by cos 45°), of which the middle 10–90 % is 0.687 (the chord that cuts a
/// tenth off a disc lies 0.687 radii from its centre); within 15 %, as the ball's edge is
/// curved and `D` changes across the band.
#[test]
fn a_larger_light_casts_a_wider_penumbra_as_the_geometry_predicts() {
    let (center, radius) = (Vec3::new(0.0, 3.0, 0.0), 1.0);
    let g = objects(vec![
        floor(),
        object("ball", Shape::Sphere { center, radius }),
    ]);
    let sh = shader(
        "[material.floor]\ncolor = [1.0, 1.0, 1.0]\n[material.ball]\ncolor = [0.0, 0.0, 0.0]\n",
    );
    let tilt = 45f64.to_radians();
    let direction = Vec3::new(tilt.sin(), -tilt.cos(), 0.0);
    let to_light = -direction;
    // The shadow's far edge on the floor along +x (a ray from it grazes the ball), and the
    // distance from it to where it grazes.
    let edge = center.x + center.y * tilt.tan() + radius / tilt.cos();
    let graze = (center - Vec3::new(edge, 0.0, 0.0)).dot(&to_light);
    // A strip of the floor 3 units long across the edge, seen from 40 units above.
    let (width, height, span, above) = (200u32, 4u32, 3.0, 40.0);
    let half_x: f64 = 0.5 * span / above;
    let fov_y_deg = 2.0 * (half_x * height as f64 / width as f64).atan().to_degrees();
    let xs: Vec<f64> = (0..width)
        .map(|i| edge + above * half_x * (2.0 * (i as f64 + 0.5) / width as f64 - 1.0))
        .collect();
    let mut widths = vec![];
    for angle in [1.0f64, 3.0, 6.0] {
        let view = View {
            lights: vec![Light::Directional {
                direction,
                intensity: [1.0; 3],
                angle_deg: Some(angle),
            }],
            environment: [0.0; 3],
            camera: Camera {
                position: Vec3::new(edge, above, 0.0),
                look_at: Vec3::new(edge, 0.0, 0.0),
                // The image's x along +x.
                up: -Vec3::z(),
                fov_y_deg,
            },
            ..foam_view(width, height, 1024)
        };
        let out = render(&g, &view, &sh, &|_, _| {});
        let lit = tilt.cos();
        let measured: Vec<f64> = (0..width as usize)
            .map(|i| {
                (0..height as usize)
                    .map(|j| out.rgb[j * width as usize + i][0] as f64)
                    .sum::<f64>()
                    / (height as f64 * lit)
            })
            .collect();
        let alpha = angle.to_radians();
        let predicted: Vec<f64> = xs
            .iter()
            .map(|&x| lit_share(&Vec3::new(x, 0.0, 0.0), &to_light, alpha, &center, radius))
            .collect();
        let band = |p: &[f64]| crossing(&xs, p, 0.9) - crossing(&xs, p, 0.1);
        let (got, want) = (band(&measured), band(&predicted));
        let thumb = 0.687 * 2.0 * graze * alpha.tan() / tilt.cos();
        eprintln!(
            "angle {angle}°: penumbra {got:.4}, geometry {want:.4}, rule of thumb {thumb:.4}"
        );
        assert!(
            (got - want).abs() < 0.08 * want,
            "angle {angle}°: {got} vs {want}"
        );
        assert!(
            (got - thumb).abs() < 0.15 * thumb,
            "angle {angle}°: {got} vs {thumb}"
        );
        widths.push(got);
    }
    assert!(widths.windows(2).all(|w| w[1] > 1.5 * w[0]), "{widths:?}");
}

/// Lights without a size keep the default cone and its arithmetic: the physical model's
/// image of the synthetic foam under its point and directional light has the bytes it had
/// before lights had sizes (the hash was taken then).
#[test]
fn lights_without_a_size_keep_the_images_bytes() {
    let g = foam_testkit::synthetic::jammed_foam(300, 3);
    let out = render(&g, &foam_view(24, 24, 4), &shader(""), &|_, _| {});
    let hash = out
        .rgb
        .iter()
        .flatten()
        .fold(0u64, |h, x| foam_core::mix64(h ^ x.to_bits() as u64));
    assert!(out.stats.shadow_rays > 1000 && out.stats.plateau_borders > 100);
    assert_eq!(hash, 0x22e9_49ae_777d_2e06, "{hash:#018x}");
}

/// The paper's shader treats lights as points whatever their size: a foam under sized
/// lights is the same image, to the byte, as under the same lights without.
#[test]
fn the_papers_shader_ignores_a_lights_size() {
    let g = foam_testkit::synthetic::jammed_foam(300, 3);
    let paper = Shader::parse("format = \"foam.shader/1\"\n", "test-shader.toml").unwrap();
    let plain = foam_view(24, 24, 2);
    let sized = View {
        lights: plain
            .lights
            .iter()
            .map(|l| match *l {
                Light::Point {
                    position,
                    intensity,
                    ..
                } => Light::Point {
                    position,
                    intensity,
                    radius: Some(0.5),
                },
                Light::Directional {
                    direction,
                    intensity,
                    ..
                } => Light::Directional {
                    direction,
                    intensity,
                    angle_deg: Some(20.0),
                },
            })
            .collect(),
        ..plain.clone()
    };
    assert_ne!(sized.lights, plain.lights);
    let a = render(&g, &plain, &paper, &|_, _| {});
    let b = render(&g, &sized, &paper, &|_, _| {});
    assert!(a.rgb.iter().flatten().any(|&x| x > 0.0));
    assert_eq!(a.rgb, b.rgb);
    // Where the size does count, the physical model's image changes.
    let c = render(&g, &plain, &shader(""), &|_, _| {});
    let d = render(&g, &sized, &shader(""), &|_, _| {});
    assert_ne!(c.rgb, d.rgb);
}
