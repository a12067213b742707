//! Analytic images: scenes whose every pixel is known without the renderer.

use foam_core::{GeomObject, GeometryFrame, Plane, Shape, Vec3};
use foam_optics::scatter::film_reflectance_at;
use foam_optics::{render, RenderOutput, TILE};
use foam_scene::{Camera, Light, Shader, View};
use foam_testkit::synthetic::{foam_view, jammed_foam};
use std::sync::atomic::{AtomicUsize, Ordering};

fn shader(text: &str) -> Shader {
    Shader::parse(
        &format!("format = \"foam.shader/1\"\n{text}"),
        "test-shader.toml",
    )
    .unwrap()
}

fn spheres(list: &[(Vec3, f64)]) -> GeometryFrame {
    let mut g = GeometryFrame {
        clip_offsets: vec![0],
        ..Default::default()
    };
    for (i, (c, r)) in list.iter().enumerate() {
        g.id.push(i as u64);
        g.center.push(*c);
        g.radius.push(*r);
        g.clip_offsets.push(0);
    }
    g
}

/// Camera on +z at distance 10 looking at the origin; odd sizes put the centre pixel's
/// centre exactly on the axis.
fn axis_view(size: u32, samples: u32, environment: [f64; 3], lights: Vec<Light>) -> View {
    View {
        camera: Camera {
            position: Vec3::new(0.0, 0.0, 10.0),
            look_at: Vec3::zeros(),
            up: Vec3::y(),
            fov_y_deg: 20.0,
        },
        width: size,
        height: size,
        samples,
        adaptive: foam_scene::Adaptive::default(),
        denoise: None,
        lights,
        environment,
        environment_map: None,
        display: Default::default(),
        camera_keys: vec![],
        lod: foam_scene::Lod::default(),
    }
}

fn px(out: &RenderOutput, x: u32, y: u32) -> [f32; 3] {
    out.rgb[(y * out.width + x) as usize]
}

fn assert_px(out: &RenderOutput, x: u32, y: u32, want: [f64; 3]) {
    let got = px(out, x, y);
    assert!(
        got.iter()
            .zip(want)
            .all(|(g, w)| (*g as f64 - w).abs() < 1e-6),
        "pixel ({x}, {y}): {got:?} vs {want:?}"
    );
}

fn assert_all_close(out: &RenderOutput, want: [f64; 3], tol: f64) {
    for (i, p) in out.rgb.iter().enumerate() {
        for k in 0..3 {
            assert!(
                (p[k] as f64 - want[k]).abs() <= tol,
                "pixel {i} channel {k}: {} vs {}",
                p[k],
                want[k]
            );
        }
    }
}

const ENV: [f64; 3] = [0.3, 0.5, 0.7];

#[test]
fn furnace_a_lone_bubble_of_films_disappears_in_a_uniform_environment() {
    let g = spheres(&[(Vec3::zeros(), 1.2)]);
    for extra in ["", "interference = true\nfilm_thickness_nm = 420.0\n"] {
        let out = render(
            &g,
            &axis_view(41, 4, ENV, vec![]),
            &shader(&format!("[foam]\nior = 1.33\n{extra}")),
            &|_, _| {},
        );
        assert_all_close(&out, ENV, 1e-6);
        // The bubble was really there: the centre pixel met two films.
        let c = (20 * 41 + 20) as usize;
        assert_eq!(out.events[c], 2.0);
        assert_eq!(out.alpha[c], 1.0);
        // Depth: the nearest of the pixel's jittered samples, within a pixel of the axis.
        assert!((out.depth[c] - 8.8).abs() < 1e-3, "{}", out.depth[c]);
        assert!(out.normal[c][2] > 0.999, "{:?}", out.normal[c]);
        assert_eq!(out.alpha[0], 0.0);
        assert_eq!(out.depth[0], f32::INFINITY);
    }
}

#[test]
fn a_whole_foam_vanishes_with_index_one_no_lights_and_clear_borders() {
    let mut g = jammed_foam(700, 3);
    // Invisible objects are ignored by the renderer.
    g.objects[0].visible = false;
    let view = View {
        lights: vec![],
        environment: ENV,
        ..foam_view(48, 36, 2)
    };
    let out = render(
        &g,
        &view,
        &shader("[foam]\nior = 1.0\nplateau_opacity = 0.0\n"),
        &|_, _| {},
    );
    assert_all_close(&out, ENV, 1e-6);
    assert!(
        out.stats.plateau_borders > 0 && out.stats.separating_films > 0,
        "{:?}",
        out.stats
    );
    // With water's index it is still a furnace: films only split the uniform light. Up to
    // the weight cut-off: a ray through many grazing films stops with less than
    // WEIGHT_CUTOFF left, dropping at most that share of the environment behind.
    let out = render(
        &g,
        &view,
        &shader("[foam]\nior = 1.33\nplateau_opacity = 0.0\n"),
        &|_, _| {},
    );
    assert_all_close(&out, ENV, foam_optics::WEIGHT_CUTOFF * 0.7 + 1e-6);
    assert!(
        out.rgb
            .iter()
            .filter(|p| (p[0] as f64 - ENV[0]).abs() > 1e-6)
            .count()
            < out.rgb.len() / 20
    );
    // Opaque borders without lights absorb: the foam turns darker than the environment.
    let out = render(
        &g,
        &view,
        &shader("[foam]\nplateau_opacity = 0.3\n"),
        &|_, _| {},
    );
    let c = px(&out, 24, 18);
    assert!((c[2] as f64) < ENV[2] * 0.9, "{c:?}");
}

#[test]
fn border_opacity_takes_its_share_of_what_passes() {
    // Two spheres on the axis with a 0.005 gap: film, (film replaced by) border, film.
    let g = spheres(&[
        (Vec3::new(0.0, 0.0, 1.0025), 1.0),
        (Vec3::new(0.0, 0.0, -1.0025), 1.0),
    ]);
    let r = film_reflectance_at(1.0, 1.33);
    for op in [0.0, 0.5, 1.0] {
        let out = render(
            &g,
            &axis_view(21, 1, ENV, vec![]),
            &shader(&format!(
                "[foam]\nplateau_width = 0.01\nplateau_opacity = {op}\n"
            )),
            &|_, _| {},
        );
        let c = px(&out, 10, 10);
        for k in 0..3 {
            let want = ENV[k] * r + (1.0 - r) * (1.0 - op) * ENV[k];
            assert!(
                (c[k] as f64 - want).abs() < 1e-6,
                "opacity {op}: {} vs {want}",
                c[k]
            );
        }
    }
}

fn classify_centre(list: &[(Vec3, f64)]) -> ([f32; 3], [f32; 3]) {
    let out = render(
        &spheres(list),
        &axis_view(21, 16, [0.2; 3], vec![]),
        &shader("model = \"classify\"\n[foam]\nplateau_width = 0.01\n"),
        &|_, _| {},
    );
    // classify: one ray per pixel whatever the view's samples.
    assert_eq!(out.stats.primary_rays, 21 * 21);
    (px(&out, 10, 10), px(&out, 0, 0))
}

#[test]
fn classify_marks_borders_films_and_separating_films() {
    let z = |z: f64| Vec3::new(0.0, 0.0, z);
    // One sphere: films only.
    assert_eq!(
        classify_centre(&[(z(0.0), 1.0)]),
        ([0.0, 1.0, 0.0], [0.0; 3])
    );
    // Two overlapping: films and a separating film.
    assert_eq!(
        classify_centre(&[(z(0.5), 1.0), (z(-0.5), 1.0)]).0,
        [0.0, 1.0, 1.0]
    );
    // Three overlapping: a triple border, then a separating film, then a film.
    assert_eq!(
        classify_centre(&[(z(0.6), 1.0), (z(0.0), 1.0), (z(-0.6), 1.0)]).0,
        [1.0, 1.0, 1.0]
    );
    // Nearly touching: a gap border between two films.
    assert_eq!(
        classify_centre(&[(z(1.0025), 1.0), (z(-1.0025), 1.0)]).0,
        [1.0, 1.0, 0.0]
    );
    // Far apart: four films.
    assert_eq!(
        classify_centre(&[(z(1.5), 1.0), (z(-1.5), 1.0)]).0,
        [0.0, 1.0, 0.0]
    );
}

#[test]
fn normals_show_the_first_event() {
    let out = render(
        &spheres(&[(Vec3::zeros(), 1.0)]),
        &axis_view(21, 1, [0.2; 3], vec![]),
        &shader("model = \"normals\"\n"),
        &|_, _| {},
    );
    assert_eq!(px(&out, 10, 10), [0.5, 0.5, 1.0]);
    assert_eq!(px(&out, 0, 0), [0.2; 3]);
}

#[test]
fn lambertian_floor_with_a_shadow() {
    // Looking straight down on a floor at y = 0 lit from straight above; a sphere obstacle
    // hovers off to the side of the view axis and shadows the floor below it.
    let mut g = spheres(&[]);
    g.objects.push(GeomObject {
        name: "floor".into(),
        shape: Shape::Plane(Plane {
            point: Vec3::zeros(),
            normal: Vec3::y(),
        }),
        visible: true,
    });
    g.objects.push(GeomObject {
        name: "ball".into(),
        shape: Shape::Sphere {
            center: Vec3::new(0.0, 0.5, 0.0),
            radius: 0.3,
        },
        visible: false,
    });
    let view = View {
        camera: Camera {
            position: Vec3::new(0.0, 10.0, 0.0),
            look_at: Vec3::zeros(),
            up: Vec3::z(),
            fov_y_deg: 20.0,
        },
        width: 21,
        height: 21,
        samples: 1,
        adaptive: foam_scene::Adaptive::default(),
        denoise: None,
        lights: vec![Light::Directional {
            direction: -Vec3::y(),
            intensity: [1.0, 0.5, 0.25],
            angle_deg: None,
        }],
        environment: ENV,
        environment_map: None,
        display: Default::default(),
        camera_keys: vec![],
        lod: foam_scene::Lod::default(),
    };
    let sh = shader("[material.floor]\ncolor = [0.5, 0.5, 0.5]\n");
    let out = render(&g, &view, &sh, &|_, _| {});
    let sun = [1.0, 0.5, 0.25];
    assert_px(&out, 10, 10, [0, 1, 2].map(|k| 0.5 * (ENV[k] + sun[k])));
    // Make the ball visible: its shadow falls on the floor straight below it. Seen from
    // above, the ball hides that spot, so look at the shadow from an angle.
    g.objects[1].visible = true;
    let view = View {
        camera: Camera {
            position: Vec3::new(0.0, 10.0, 10.0),
            look_at: Vec3::new(0.0, 0.0, 0.0),
            up: Vec3::y(),
            fov_y_deg: 5.0,
        },
        ..view
    };
    let out = render(&g, &view, &sh, &|_, _| {});
    // The centre pixel looks at the origin, under the ball's centre: in shadow.
    assert_px(&out, 10, 10, ENV.map(|e| 0.5 * e));
    assert!(out.stats.shadow_rays > 0);
}

#[test]
fn a_lit_bubble_shows_a_highlight_and_stays_within_energy() {
    let g = spheres(&[(Vec3::zeros(), 1.0)]);
    // The light comes from behind the camera: its mirror image is at the bubble's centre.
    let view = axis_view(
        41,
        1,
        [0.0; 3],
        vec![Light::Directional {
            direction: -Vec3::z(),
            intensity: [1.0; 3],
            angle_deg: None,
        }],
    );
    let out = render(&g, &view, &shader(""), &|_, _| {});
    let c = px(&out, 20, 20)[0] as f64;
    // Two films at normal incidence each reflect R_film of the light (the back film's
    // highlight through the front film's transmittance).
    let r = film_reflectance_at(1.0, 1.33);
    assert!((c - (r + (1.0 - r) * r)).abs() < 1e-6, "{c}");
    // Nothing exceeds what the two mirrors give on the axis. A film adds its reflectance
    // times the highlight lobe, cos^512 of the angle between the mirror direction and the
    // light: off the axis the lobe falls (to about e^-7 one pixel off, where the normal
    // has turned by about 4°) far faster than the Fresnel reflectance rises (by under 1 %
    // there), so both films peak where they face the light and `c` is the image's
    // maximum. Tolerance: the f32 rounding of the output.
    let brightest = out
        .rgb
        .iter()
        .flatten()
        .fold(0.0f64, |m, &x| m.max(x as f64));
    assert!(brightest <= c + 1e-6, "{brightest} > {c}");
    // Away from the highlight the bubble is dark: half its radius off the axis (the
    // bubble spans about 11.6 pixels either side of the centre).
    assert_eq!(out.alpha[(26 * 41 + 20) as usize], 1.0);
    assert!((px(&out, 20, 26)[0] as f64) < 0.5 * c);
}

/// For both light models: the paper's, and the physical one with coloured films (whose
/// random numbers come from per-sample streams).
#[test]
fn output_is_bit_identical_for_any_thread_count() {
    let g = jammed_foam(400, 11);
    let view = foam_view(70, 45, 2);
    for sh in [
        shader("[foam]\nplateau_opacity = 0.3\n"),
        shader("model = \"physical\"\n[foam]\ninterference = true\n"),
    ] {
        assert_bit_identical_for_any_thread_count(&g, &view, &sh);
    }
}

fn assert_bit_identical_for_any_thread_count(g: &GeometryFrame, view: &View, sh: &Shader) {
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| render(g, view, sh, &|_, _| {}))
    };
    let (a, b) = (run(1), run(2));
    let bits = |o: &RenderOutput| {
        let mut v: Vec<u32> = o.rgb.iter().flatten().map(|x| x.to_bits()).collect();
        v.extend(
            o.alpha
                .iter()
                .chain(&o.depth)
                .chain(&o.events)
                .map(|x| x.to_bits()),
        );
        v.extend(o.normal.iter().flatten().map(|x| x.to_bits()));
        v
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.stats, b.stats);
    assert!(a.stats.shaded_events > 0);
}

#[test]
fn progress_counts_every_tile_once() {
    let (w, h) = (50, 20);
    let calls = AtomicUsize::new(0);
    let last = AtomicUsize::new(0);
    let total_seen = AtomicUsize::new(0);
    render(
        &jammed_foam(50, 1),
        &foam_view(w, h, 1),
        &shader(""),
        &|done, total| {
            calls.fetch_add(1, Ordering::Relaxed);
            last.fetch_max(done, Ordering::Relaxed);
            total_seen.store(total, Ordering::Relaxed);
        },
    );
    let tiles = (w.div_ceil(TILE) * h.div_ceil(TILE)) as usize;
    assert_eq!(calls.load(Ordering::Relaxed), tiles);
    assert_eq!(last.load(Ordering::Relaxed), tiles);
    assert_eq!(total_seen.load(Ordering::Relaxed), tiles);
}
