//! The liquid of the rounded cells: Steiner's formula against a cube's closed form and a
//! Monte-Carlo count on a random cell, the exact border term of Kelvin's and the FCC cells
//! as `r → 0`, the border term of random foams from their own dihedral angles, the largest
//! fraction, the inverse `r(ε)`, and the fitted coefficients of Koehler's form
//! `ε = c₂ (r/L)² + c₃ (r/L)³` on foams that derived nothing (printed: `cargo test
//! --release --workspace --test liquid -- --nocapture`).

use foam_core::{Rng, Vec3};
use foam_geometry::cells::polytope::Polytope;
use foam_geometry::cells::{power_cells, Cell, Cells};
use foam_geometry::liquid::{is_interior, opening_volume, Liquid, LiquidError};
use std::f64::consts::PI;

#[allow(dead_code)] // the shared foams this test does not use
#[path = "../examples/cells_common/mod.rs"]
mod common;
use common::{frame, in_box, lattice};

const BCC: [[f64; 3]; 2] = [[0.0; 3], [0.5; 3]];
const FCC: [[f64; 3]; 4] = [[0.0; 3], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]];

/// `n` random centres in `[0, 1]³` with power weights `R = r0 · [0.6, 1.4]`, each ball
/// grown to `sqrt(R² + t)` (the same `t` for all leaves every power plane where it was) so
/// that the cells lie within their balls.
fn polydisperse(seed: u64, n: usize) -> Vec<(Vec3, f64)> {
    let mut rng = Rng::seed_from_u64(seed);
    let spacing = 1.0 / (n as f64).cbrt();
    let r0 = 0.75 * spacing;
    let t = (3.0 * spacing) * (3.0 * spacing);
    (0..n)
        .map(|_| {
            let c = Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64());
            let r = r0 * rng.uniform(0.6, 1.4);
            (c, (r * r + t).sqrt())
        })
        .collect()
}

/// A cell's centroid, from the tetrahedra of its faces' fans and a vertex.
fn centroid(cell: &Cell) -> Vec3 {
    let o = cell.vertices[0];
    let (mut sum, mut vol) = (Vec3::zeros(), 0.0);
    for f in 0..cell.faces() {
        let face = cell.face(f);
        let p0 = cell.vertices[face[0] as usize];
        for k in 1..face.len() - 1 {
            let (p, q) = (
                cell.vertices[face[k] as usize],
                cell.vertices[face[k + 1] as usize],
            );
            let v = (p0 - o).dot(&(p - o).cross(&(q - o))) / 6.0;
            sum += (o + p0 + p + q) * (v / 4.0);
            vol += v;
        }
    }
    sum / vol
}

/// A relaxed monodisperse foam: `n` random centres in the box `[0, 1]³` (six walls, as
/// objects, cutting every bubble), moved `steps` times to their cells' centroids (Lloyd's
/// relaxation towards a centroidal Voronoi foam), equal radii well above the spacing.
fn relaxed(seed: u64, n: usize, steps: usize) -> Vec<(Vec3, f64)> {
    let mut rng = Rng::seed_from_u64(seed);
    let r = 2.0 / (n as f64).cbrt();
    let mut s: Vec<(Vec3, f64)> = (0..n)
        .map(|_| (Vec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()), r))
        .collect();
    for _ in 0..steps {
        let g = in_box(&s, 1.0);
        let cells = power_cells(&g).unwrap();
        for (k, c) in cells.cells.iter().enumerate() {
            s[k].0 = centroid(c);
        }
    }
    s
}

/// A foam's interior cells, their liquid, and `L`, the mean length of their edges.
fn foam(spheres: &[(Vec3, f64)]) -> (Cells, Liquid, f64) {
    let g = frame(spheres);
    let cells = power_cells(&g).unwrap();
    let liquid = Liquid::new(&g, &cells).unwrap();
    let (mut total, mut count) = (0.0, 0usize);
    for c in cells.cells.iter().filter(|c| is_interior(c)) {
        for (l, _) in edges(c) {
            total += l;
            count += 1;
        }
    }
    assert!(count > 0);
    (cells, liquid, total / count as f64)
}

/// A cell's edges: length and interior dihedral angle, from its faces' area vectors.
fn edges(cell: &Cell) -> Vec<(f64, f64)> {
    let normal = |f: usize| {
        let v: Vec<Vec3> = cell
            .face(f)
            .iter()
            .map(|&k| cell.vertices[k as usize])
            .collect();
        let mut a = Vec3::zeros();
        for k in 1..v.len() - 1 {
            a += (v[k] - v[0]).cross(&(v[k + 1] - v[0]));
        }
        a.normalize()
    };
    let mut out = vec![];
    for f in 0..cell.faces() {
        let cycle = cell.face(f);
        for k in 0..cycle.len() {
            let (a, b) = (cycle[k], cycle[(k + 1) % cycle.len()]);
            if a > b {
                continue;
            }
            let g = (0..cell.faces())
                .find(|&g| {
                    let c = cell.face(g);
                    (0..c.len()).any(|j| c[j] == b && c[(j + 1) % c.len()] == a)
                })
                .unwrap();
            let turn = normal(f).dot(&normal(g)).clamp(-1.0, 1.0).acos();
            let l = (cell.vertices[a as usize] - cell.vertices[b as usize]).norm();
            out.push((l, PI - turn));
        }
    }
    out
}

/// The cross-section a rounding of radius 1 removes from a wedge of angle `theta`: the
/// kite between the edge and the tangent points, `cot(θ/2)`, less the arc's sector,
/// `(π − θ)/2`.
fn border(theta: f64) -> f64 {
    1.0 / (theta / 2.0).tan() - (PI - theta) / 2.0
}

/// `c₂` and `c₃` of `ε = c₂ x² + c₃ x³` through two points `x₁ < x₂` (exact where the
/// liquid is that cubic).
fn through_two(liquid: &Liquid, l: f64, x1: f64, x2: f64) -> (f64, f64) {
    let f = |x: f64| liquid.fraction(x * l) / (x * x);
    let (f1, f2) = (f(x1), f(x2));
    let c3 = (f2 - f1) / (x2 - x1);
    (f1 - c3 * x1, c3)
}

/// The cube `[-h, h]³` as six planes.
fn cube(h: f64) -> (Vec<Vec3>, Vec<f64>) {
    let mut normals = vec![];
    for k in 0..3 {
        for s in [1.0, -1.0] {
            let mut n = Vec3::zeros();
            n[k] = s;
            normals.push(n);
        }
    }
    (normals, vec![h; 6])
}

#[test]
fn steiner_gives_the_rounded_cube() {
    let (normals, offsets) = cube(0.5);
    let mut poly = Polytope::default();
    for r in [0.0, 1e-3, 0.1, 0.25, 0.4999] {
        // The inner cube of side a - 2r, its six slabs, twelve quarter cylinders and
        // eight eighths of a ball.
        let b = 1.0 - 2.0 * r;
        let want = b * b * b + 6.0 * b * b * r + 3.0 * PI * b * r * r + 4.0 / 3.0 * PI * r.powi(3);
        let got = opening_volume(&normals, &offsets, 0.5, r, &mut poly).unwrap();
        assert!((got - want).abs() < 1e-14, "r {r}: {got} vs {want}");
    }
    assert_eq!(
        opening_volume(&normals, &offsets, 0.5, 0.5001, &mut poly),
        None
    );
}

/// The closest point to `p` of the triangle `abc` (Ericson, *Real-Time Collision
/// Detection*, 5.1.5).
fn closest_on_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

#[test]
fn the_rounded_volume_of_a_random_cell_matches_a_monte_carlo_count() {
    let (_, liquid, _) = foam(&polydisperse(3, 400));
    let mut poly = Polytope::default();
    // The interior cell with the most faces.
    let k = (0..liquid.cells.len())
        .max_by_key(|&k| liquid.planes(k).0.len())
        .unwrap();
    let c = &liquid.cells[k];
    let (normals, offsets) = liquid.planes(k);
    assert!(normals.len() >= 16, "{} faces", normals.len());
    // At r = 0 the planes give back the cell.
    let v0 = opening_volume(normals, offsets, c.half, 0.0, &mut poly).unwrap();
    assert!((v0 - c.volume).abs() < 1e-12 * c.volume);
    let r = 0.5 * c.inradius;
    let gas = opening_volume(normals, offsets, c.half, r, &mut poly).unwrap();
    let want = 1.0 - gas / c.volume;
    // The erosion's faces as triangles: a point of the cell is gas when it lies within
    // r of the erosion.
    let mut tris = vec![];
    for f in 0..poly.across.len() {
        let face = poly.face(f);
        for j in 1..face.len() - 1 {
            tris.push([face[0], face[j], face[j + 1]].map(|v| poly.verts[v as usize]));
        }
    }
    let inside = |p: &Vec3, shift: f64| {
        normals
            .iter()
            .zip(offsets)
            .all(|(n, off)| n.dot(p) <= off - shift)
    };
    let mut rng = Rng::seed_from_u64(17);
    let (mut in_cell, mut in_liquid) = (0u64, 0u64);
    let samples = 400_000;
    for _ in 0..samples {
        let p = Vec3::new(
            rng.uniform(-c.half, c.half),
            rng.uniform(-c.half, c.half),
            rng.uniform(-c.half, c.half),
        );
        if !inside(&p, 0.0) {
            continue;
        }
        in_cell += 1;
        if inside(&p, r) {
            continue;
        }
        let d2 = tris
            .iter()
            .map(|t| (closest_on_triangle(p, t[0], t[1], t[2]) - p).norm_squared())
            .fold(f64::INFINITY, f64::min);
        if d2 > r * r {
            in_liquid += 1;
        }
    }
    let box_volume = (2.0 * c.half).powi(3);
    let cell_mc = box_volume * in_cell as f64 / samples as f64;
    let p = in_liquid as f64 / in_cell as f64;
    let sigma = (want * (1.0 - want) / in_cell as f64).sqrt();
    eprintln!(
        "cell {k} ({} faces): liquid share {want:.5} exact, {p:.5} ± {sigma:.5} Monte Carlo ({in_cell} points in the cell); cell volume {:.5e} vs {cell_mc:.5e}",
        normals.len(),
        c.volume
    );
    assert!(want > 0.05, "enough liquid to count: {want}");
    assert!((p - want).abs() < 4.0 * sigma, "{p} vs {want} ± {sigma}");
    let sigma_v = box_volume * (in_cell as f64).sqrt() / samples as f64;
    assert!((cell_mc - c.volume).abs() < 4.0 * sigma_v);
}

#[test]
fn kelvin_and_fcc_cells_have_the_exact_border_term() {
    // Kelvin's cell (BCC): 12 edges between two hexagons (cos θ = -1/3) and 24 between a
    // hexagon and a square (cos θ = -1/√3), edge L, volume 8√2 L³. FCC's rhombic
    // dodecahedron: 24 edges, all at 120°, volume 16√3/9 L³.
    let kelvin = (12.0 * border((-1.0f64 / 3.0).acos())
        + 24.0 * border((-1.0 / 3f64.sqrt()).acos()))
        / (8.0 * 2f64.sqrt());
    let fcc = 24.0 * border(2.0 * PI / 3.0) / (16.0 * 3f64.sqrt() / 9.0);
    // Plateau's border (three films at 120°), (√3 - π/2) r², along the Kelvin foam's
    // 12 L of edge per cell: Koehler et al.'s 0.171 is this, not the flat cell's.
    let plateau = 12.0 * (3f64.sqrt() - PI / 2.0) / (8.0 * 2f64.sqrt());
    assert!((plateau - 0.171).abs() < 5e-4);
    for (name, basis, m, want) in [("bcc", &BCC[..], 6, kelvin), ("fcc", &FCC[..], 5, fcc)] {
        let (cells, liquid, l) = foam(&lattice(basis, m, 0.6));
        let volume = liquid.volume / liquid.cells.len() as f64;
        let edge_want = if name == "bcc" {
            (volume / (8.0 * 2f64.sqrt())).cbrt()
        } else {
            (volume / (16.0 * 3f64.sqrt() / 9.0)).cbrt()
        };
        assert!(
            (l - edge_want).abs() < 1e-12,
            "{name}: L {l} vs {edge_want}"
        );
        assert!(liquid.cells.len() >= 8);
        for c in &liquid.cells {
            assert!((c.volume - volume).abs() < 1e-12, "{name}: a lattice cell");
        }
        let (c2, c3) = through_two(&liquid, l, 0.01, 0.02);
        // Exactly a cubic while the erosion keeps the cell's faces and edges.
        let (d2, d3) = through_two(&liquid, l, 0.02, 0.04);
        eprintln!(
            "{name}: {} interior cells of {}, L = {l:.6}: c2 {c2:.7} (exact {want:.7}), c3 {c3:.5}; max fraction {:.6} at r/L {:.4}",
            liquid.cells.len(),
            cells.cells.len(),
            liquid.max_fraction,
            liquid.max_radius / l
        );
        assert!((c2 - want).abs() < 1e-6 * want, "{name}: c2 {c2} vs {want}");
        assert!((d2 - c2).abs() < 1e-6 * want && (d3 - c3).abs() < 1e-4 * c3.abs());
        assert!(liquid.fraction(0.0).abs() < 1e-14);
    }
    // Kelvin's cell rounded as far as it goes is the ball on its hexagons, of radius
    // √(3/2) L: 1 - π√3/8 of it is liquid. FCC's cell touches its ball on all faces.
    let (_, liquid, l) = foam(&lattice(&BCC, 6, 0.6));
    assert!((liquid.max_radius - 1.5f64.sqrt() * l).abs() < 1e-9 * l);
    let kelvin_max = 1.0 - PI * 3f64.sqrt() / 8.0;
    assert!(
        (liquid.max_fraction - kelvin_max).abs() < 1e-8,
        "{}",
        liquid.max_fraction
    );
    let (_, liquid, _) = foam(&lattice(&FCC, 5, 0.6));
    let fcc_max = 1.0 - (4.0 / 3.0 * PI * (0.5f64.sqrt() / 2.0).powi(3)) / 0.25;
    assert!(
        (liquid.max_fraction - fcc_max).abs() < 1e-8,
        "{}",
        liquid.max_fraction
    );
}

#[test]
fn as_r_vanishes_a_random_foams_liquid_is_its_borders() {
    for (name, spheres) in [
        ("polydisperse", polydisperse(5, 1500)),
        ("relaxed", relaxed(6, 1000, 20)),
    ] {
        let (cells, liquid, l) = foam(&spheres);
        // The border term from the cells' own edges and dihedral angles.
        let per_volume: f64 = cells
            .cells
            .iter()
            .filter(|c| is_interior(c))
            .flat_map(edges)
            .map(|(len, theta)| len * border(theta))
            .sum::<f64>()
            / liquid.volume;
        let want = per_volume * l * l;
        let (c2, _) = through_two(&liquid, l, 1e-4, 2e-4);
        eprintln!(
            "{name}: {} interior cells, border term {want:.6}, from the rounding {c2:.6}",
            liquid.cells.len()
        );
        assert!(liquid.fraction(0.0).abs() < 1e-14);
        assert!((c2 - want).abs() < 1e-4 * want, "{name}: {c2} vs {want}");
    }
}

#[test]
fn random_foams_against_koehler() {
    // Least squares of ε/x² = c₂ + c₃ x over x = r/L in (0, 0.6], up to ε ≈ 0.1; L the
    // mean edge length of the interior cells (Koehler et al.'s L, a border's length).
    let foams = [
        ("polydisperse random", polydisperse(7, 2000)),
        ("relaxed (Lloyd)", relaxed(8, 1000, 20)),
        ("fcc", lattice(&FCC, 5, 0.6)),
        ("bcc (Kelvin)", lattice(&BCC, 6, 0.6)),
    ];
    for (name, spheres) in foams {
        let (cells, liquid, l) = foam(&spheres);
        let xs: Vec<f64> = (1..=12).map(|k| 0.05 * k as f64).collect();
        let eps: Vec<f64> = xs.iter().map(|x| liquid.fraction(x * l)).collect();
        let n = xs.len() as f64;
        let ys: Vec<f64> = xs.iter().zip(&eps).map(|(x, e)| e / (x * x)).collect();
        let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
        let c3 = sxy / sxx;
        let c2 = my - c3 * mx;
        let koehler = |x: f64| 0.171 * x * x + 0.2 * x * x * x;
        let worst = xs
            .iter()
            .zip(&eps)
            .map(|(x, e)| e / koehler(*x) - 1.0)
            .fold(0.0f64, |m, d| if d.abs() > m.abs() { d } else { m });
        // The same in the Kelvin-equivalent edge of the mean cell volume, V = 8√2 L³
        // (L ≈ 0.36 d), the length experiments infer from the bubble size.
        let lv = (liquid.volume / liquid.cells.len() as f64 / (8.0 * 2f64.sqrt())).cbrt();
        let (c2v, c3v) = (c2 * (lv / l).powi(2), c3 * (lv / l).powi(3));
        // Plateau's border, (√3 - π/2) r², along every edge (a third of each cell's).
        let length: f64 = cells
            .cells
            .iter()
            .filter(|c| is_interior(c))
            .flat_map(edges)
            .map(|e| e.0)
            .sum();
        let plateau = (3f64.sqrt() - PI / 2.0) * length / 3.0 / liquid.volume * l * l;
        eprintln!(
            "{name}: {} interior cells, L = {l:.4}: c2 {c2:.4}, c3 {c3:.4} (Koehler 0.171, 0.2; Plateau's border {plateau:.4}); in the Kelvin-equivalent L = {lv:.4}: c2 {c2v:.4}, c3 {c3v:.4}; ε at r/L 0.3: {:.4}, 0.6: {:.4}; ε / Koehler's - 1 up to {:+.1} %; max fraction {:.4}",
            liquid.cells.len(),
            eps[5],
            eps[11],
            100.0 * worst,
            liquid.max_fraction
        );
        // The liquid grows with r.
        assert!(eps.windows(2).all(|w| w[1] > w[0]), "{name}: {eps:?}");
        // The three films at a border have angles summing to 2π, so by the convexity of
        // cot the border's section is at least Plateau's; at the region's rim a border
        // may lack a cell, hence the margin.
        assert!(
            c2 > 0.95 * plateau,
            "{name}: c2 {c2} below Plateau's {plateau}"
        );
        // Of the order of Kelvin's, and the nodes a small correction at r/L = 0.6.
        assert!((0.1..0.6).contains(&c2), "{name}: c2 {c2}");
        assert!(c3.abs() * 0.6 < 0.5 * c2, "{name}: c3 {c3}");
    }
}

#[test]
fn cells_that_reach_out_of_their_balls_hold_no_liquid() {
    // Kelvin's cells, but balls of 0.5 (the cells' corners are 0.559 from the centre):
    // every face a film, every cell open; the gas is no polytope.
    let g = frame(&lattice(&BCC, 5, 0.5));
    let cells = power_cells(&g).unwrap();
    let films_only = cells
        .cells
        .iter()
        .filter(|c| c.across.iter().all(|&a| a >= 0))
        .count();
    assert!(films_only > 0 && cells.cells.iter().all(|c| c.open));
    let liquid = Liquid::new(&g, &cells).unwrap();
    assert!(liquid.cells.is_empty());
    assert_eq!(liquid.radius(0.05), Err(LiquidError::NoInteriorCells));
}

#[test]
fn the_radius_inverts_the_fraction_and_refuses_too_much_liquid() {
    let (_, liquid, l) = foam(&polydisperse(9, 800));
    for x in [1e-3, 0.05, 0.3, 0.7] {
        let r = x * l;
        let eps = liquid.fraction(r);
        let back = liquid.radius(eps).unwrap();
        assert!(
            (back - r).abs() < 1e-8 * liquid.max_radius,
            "r {r}: ε {eps} gives {back}"
        );
    }
    assert_eq!(liquid.radius(0.0), Ok(0.0));
    let top = liquid.radius(liquid.max_fraction).unwrap();
    assert!(top <= liquid.max_radius && liquid.fraction(top) >= liquid.max_fraction);
    let e = liquid.radius(liquid.max_fraction + 1e-3).unwrap_err();
    assert_eq!(
        e,
        LiquidError::Unreachable {
            fraction: liquid.max_fraction + 1e-3,
            max: liquid.max_fraction
        }
    );
    assert!(
        e.to_string().contains(&liquid.max_fraction.to_string()),
        "{e}"
    );
    for bad in [-0.01, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            liquid.radius(bad),
            Err(LiquidError::BadFraction { .. })
        ));
    }
    // Two bubbles: no interior cell.
    let g = frame(&[(Vec3::zeros(), 1.0), (Vec3::new(1.5, 0.0, 0.0), 0.8)]);
    let none = Liquid::new(&g, &power_cells(&g).unwrap()).unwrap();
    assert!(none.cells.is_empty());
    assert_eq!(none.fraction(0.1), 0.0);
    assert_eq!(none.radius(0.05), Err(LiquidError::NoInteriorCells));
}

#[test]
fn the_fraction_does_not_depend_on_the_thread_count() {
    // More interior cells than a block.
    let spheres = polydisperse(11, 4000);
    let g = frame(&spheres);
    let cells = power_cells(&g).unwrap();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let liquid = Liquid::new(&g, &cells).unwrap();
                let eps = liquid.fraction(0.01);
                (liquid, eps)
            })
    };
    let (a, b) = (run(1), run(3));
    assert!(
        a.0.cells.len() > foam_geometry::BLOCK,
        "{}",
        a.0.cells.len()
    );
    assert_eq!(a.1.to_bits(), b.1.to_bits());
    assert_eq!(a.0, b.0);
}
