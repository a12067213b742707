//! The power cells against voro++ (through `voro_rs`) on random foams in a box, their
//! topology, known lattices, degenerate inputs and thread-count independence.

use foam_core::{Clip, GeomObject, GeometryFrame, Plane, Rng, Shape, Vec3};
use foam_geometry::cells::polytope::Polytope;
use foam_geometry::cells::{
    films, object_code, power_cells, power_cells_with, rebuild_cells, Cell, CellError, Cells,
    ARC_SEGMENTS, OPEN, REACH,
};
use voro_rs::prelude::*;

#[allow(dead_code)] // the shared foams this test does not use
#[path = "../examples/cells_common/mod.rs"]
mod common;
use common::{frame, in_box, lattice};

/// `n` random spheres in `[0, l]³`, radii `r0` times a factor in `[0.6, 1.4]`.
fn random(seed: u64, n: usize, l: f64, r0: f64) -> Vec<(Vec3, f64)> {
    let mut rng = Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let c = Vec3::new(
                rng.uniform(0.0, l),
                rng.uniform(0.0, l),
                rng.uniform(0.0, l),
            );
            (c, r0 * rng.uniform(0.6, 1.4))
        })
        .collect()
}

/// voro++'s radical cells in the box `[0, l]³`: per sphere, `None` for an empty cell, else
/// the volume and the sorted distinct neighbours (walls -1 to -6).
fn voro(spheres: &[(Vec3, f64)], l: f64) -> Vec<Option<(f64, Vec<i64>)>> {
    let mut con = common::voro_container(spheres, [0.0; 3], [l; 3]);
    let mut out = vec![None; spheres.len()];
    let mut lp = LoopAll::of_container_rad(&mut con);
    if lp.start() {
        loop {
            let cell: Option<VoroCellNbr> = con.compute_cell(&mut lp);
            if let Some(mut cell) = cell {
                let mut nb: Vec<i64> = cell.neighbors().into_iter().map(i64::from).collect();
                nb.sort_unstable();
                nb.dedup();
                out[lp.particle_id() as usize] = Some((cell.volume(), nb));
            }
            if !lp.inc() {
                break;
            }
        }
    }
    out
}

/// Row of each id in a frame built by [`common::frame`].
fn row_of(id: i64) -> usize {
    ((id - 10) / 3) as usize
}

#[test]
fn random_foams_in_a_box_match_voro_plus_plus() {
    let l = 1.0;
    for (seed, n, dense) in [
        (1, 200, true),
        (2, 200, false),
        (3, 700, true),
        (4, 1000, false),
        (5, 2000, true),
    ] {
        let spacing = l / (n as f64).cbrt();
        // Dense: neighbours overlap (radius well above half the spacing); sparse: they
        // do not touch.
        let r0 = if dense { 0.75 * spacing } else { 0.2 * spacing };
        let spheres = random(seed, n, l, r0);
        let g = in_box(&spheres, l);
        let reach = 4.0 * l / (0.6 * r0);
        let cells = power_cells_with(&g, reach).unwrap();
        let want = voro(&spheres, l);
        let mut total = 0.0;
        let mut empty = 0;
        // Cells whose volume differs from voro++'s by more than 1e-9 (relative).
        let mut off = vec![];
        for (k, (cell, want)) in cells.cells.iter().zip(&want).enumerate() {
            let ctx = format!("seed {seed}, n {n}, bubble {k}");
            // The box bounds every cell: no start-cube face is left.
            assert!(!cell.across.contains(&OPEN), "{ctx}");
            match want {
                None => {
                    assert!(cell.is_empty(), "{ctx}: voro++ has no cell");
                    empty += 1;
                }
                Some((volume, nb)) => {
                    assert!(!cell.is_empty(), "{ctx}: voro++ has a cell");
                    if (cell.volume - volume).abs() > 1e-9 * volume {
                        off.push(k);
                    }
                    let mut ours: Vec<i64> = cell
                        .across
                        .iter()
                        .map(|&c| if c >= 0 { row_of(c) as i64 } else { c })
                        .collect();
                    ours.sort_unstable();
                    ours.dedup();
                    assert_eq!(&ours, nb, "{ctx}");
                    total += cell.volume;
                }
            }
        }
        assert_eq!(cells.empty, empty);
        assert!((total - l * l * l).abs() < 1e-13, "seed {seed}: {total}");
        // voro++ is off by up to 5e-8 on a few cells of one foam (seed 4: five
        // neighbouring cells), where its cells overlap: their volumes sum past the box's.
        // There ours must be the cube cut by every plane, and voro++ the one off.
        let voro_total: f64 = want.iter().flatten().map(|w| w.0).sum();
        eprintln!(
            "seed {seed}: {} of {n} cells off voro++ by more than 1e-9; box volume off by {:e} (ours), {:e} (voro++)",
            off.len(),
            total - l * l * l,
            voro_total - l * l * l
        );
        assert!(off.len() <= n / 100, "seed {seed}: {off:?}");
        if !off.is_empty() {
            assert!((voro_total - l * l * l).abs() > 1e3 * (total - l * l * l).abs());
        }
        for &k in &off {
            let exact = every_plane(&g, &spheres, k, reach);
            let v = cells.cells[k].volume;
            assert!(
                (v - exact).abs() < 1e-13 * exact,
                "seed {seed}, {k}: {v} vs {exact}"
            );
        }
        if seed == 5 {
            assert!(empty > 0, "the dense polydisperse foam has empty cells");
        }
        check_topology(&g, &cells, |_| true);
    }
}

/// Sphere `i`'s cell by brute force: its start cube cut by its clips and then by the
/// power plane of every other sphere, in row order, with a tolerance far below the
/// search's.
fn every_plane(g: &GeometryFrame, spheres: &[(Vec3, f64)], i: usize, reach: f64) -> f64 {
    let mut p = Polytope::default();
    let (c, r) = spheres[i];
    p.reset_cube(reach * r, OPEN);
    for clip in g.clips(i) {
        let n = -clip.plane.normal;
        p.cut(
            &n,
            clip.plane.signed_distance(&c),
            object_code(clip.object),
            1e-15,
        );
    }
    for (j, &(cj, rj)) in spheres.iter().enumerate() {
        if j != i {
            let d = cj - c;
            let len = d.norm();
            let off = 0.5 * (len + (r - rj) * (r + rj) / len);
            p.cut(&(d / len), off, j as i64, 1e-15);
        }
    }
    p.volume()
}

/// Faces of cell `cell` as (code, outward area vector, vertices).
fn faces(cell: &Cell) -> Vec<(i64, Vec3, Vec<Vec3>)> {
    (0..cell.faces())
        .map(|f| {
            let v: Vec<Vec3> = cell
                .face(f)
                .iter()
                .map(|&k| cell.vertices[k as usize])
                .collect();
            let mut a = Vec3::zeros();
            for k in 1..v.len() - 1 {
                a += (v[k] - v[0]).cross(&(v[k + 1] - v[0])) * 0.5;
            }
            (cell.across[f], a, v)
        })
        .collect()
}

/// Every film is shared by exactly two cells with the same polygon and opposite normals;
/// every cell is closed with Euler characteristic 2; and, for generic inputs, every vertex
/// of a cell has three edges there and is a vertex of the three cells across its faces
/// (four cells at a vertex, three faces at an edge). Films are compared only between
/// cells the start cube does not bound.
fn check_topology(g: &GeometryFrame, cells: &Cells, generic: impl Fn(usize) -> bool) {
    let scale = g.radius.iter().fold(0.0f64, |m, &r| m.max(r));
    let tol = 1e-8 * scale;
    let same = |a: &[Vec3], b: &[Vec3]| {
        a.len() == b.len() && a.iter().all(|p| b.iter().any(|q| (p - q).norm() < tol))
    };
    for (i, cell) in cells.cells.iter().enumerate() {
        if cell.is_empty() {
            assert!(cell.neighbours.is_empty());
            continue;
        }
        let fs = faces(cell);
        // Closed: the area vectors sum to zero.
        let total: f64 = cell.area.iter().sum();
        let sum = fs.iter().fold(Vec3::zeros(), |s, f| s + f.1);
        assert!(sum.norm() < 1e-10 * total, "cell {i} not closed: {sum:?}");
        for (f, face) in fs.iter().enumerate() {
            assert!((face.1.norm() - cell.area[f]).abs() < 1e-12 * total);
        }
        // Every directed edge once, with its reverse: a closed 2-manifold; V - E + F = 2.
        let mut edges = std::collections::HashMap::new();
        for f in 0..cell.faces() {
            let v = cell.face(f);
            for k in 0..v.len() {
                let e = (v[k], v[(k + 1) % v.len()]);
                assert!(edges.insert(e, f).is_none(), "cell {i}: edge {e:?} twice");
            }
        }
        for &(a, b) in edges.keys() {
            assert!(edges.contains_key(&(b, a)), "cell {i}: edge {a}-{b} open");
        }
        let (v, e, f) = (cell.vertices.len(), edges.len() / 2, cell.faces());
        assert_eq!(
            v as i64 - e as i64 + f as i64,
            2,
            "cell {i}: V {v} E {e} F {f}"
        );
        let own = g.id[i] as i64;
        let bounded = !cell.across.contains(&OPEN);
        for (code, area, poly) in &fs {
            if *code < 0 {
                continue;
            }
            let j = g.id.iter().position(|&x| x as i64 == *code).unwrap();
            let other = &cells.cells[j];
            if bounded && !other.across.contains(&OPEN) {
                let theirs: Vec<_> = faces(other).into_iter().filter(|f| f.0 == own).collect();
                assert_eq!(theirs.len(), 1, "film {i}|{j} not in both cells once");
                assert!(same(poly, &theirs[0].2), "film {i}|{j}: other polygon");
                assert!((area + theirs[0].1).norm() < 1e-9 * area.norm().max(tol));
            }
        }
        // Symmetric lists: a film in one is in the other.
        for &code in cell.neighbours.iter().filter(|&&c| c >= 0) {
            let j = g.id.iter().position(|&x| x as i64 == code).unwrap();
            assert!(
                cells.cells[j].neighbours.binary_search(&own).is_ok(),
                "film {i}|{j} listed by {i} only"
            );
        }
        if generic(i) {
            let mut degree = vec![0; v];
            for &(a, _) in edges.keys() {
                degree[a as usize] += 1;
            }
            assert!(
                degree.iter().all(|&d| d == 3),
                "cell {i}: degrees {degree:?}"
            );
            for (k, p) in cell.vertices.iter().enumerate() {
                for (code, _, poly) in &fs {
                    if *code >= 0 && poly.iter().any(|q| q == p) {
                        let j = g.id.iter().position(|&x| x as i64 == *code).unwrap();
                        if !bounded || cells.cells[j].across.contains(&OPEN) {
                            continue;
                        }
                        let there = cells.cells[j].vertices.iter().any(|q| (p - q).norm() < tol);
                        assert!(there, "cell {i} vertex {k} not in cell {j}");
                    }
                }
            }
        }
    }
}

#[test]
fn two_spheres_meet_on_the_plane_of_their_circle() {
    // d = 1.5, R = 1 and 0.8: x = (2.25 + 1 - 0.64) / 3 = 0.87, where both spheres pass
    // through the circle of radius sqrt(1 - 0.87²).
    let g = frame(&[(Vec3::zeros(), 1.0), (Vec3::new(1.5, 0.0, 0.0), 0.8)]);
    let cells = power_cells(&g).unwrap();
    let [a, b] = &cells.cells[..] else { panic!() };
    assert_eq!(a.neighbours, vec![OPEN, 13]);
    assert_eq!(b.neighbours, vec![OPEN, 10]);
    assert!(a.open && b.open);
    for (cell, other) in [(a, 13), (b, 10)] {
        let f = cell.across.iter().position(|&c| c == other).unwrap();
        for &v in cell.face(f) {
            assert!((cell.vertices[v as usize].x - 0.87).abs() < 1e-14);
        }
        // The other faces are the start cube's.
        assert_eq!(cell.faces(), 6);
    }
    // The cube of 1.5 radii cut at x = 0.87: 3 x 3 x 2.37.
    let h = REACH;
    assert!((a.volume - (2.0 * h) * (2.0 * h) * (0.87 + h)).abs() < 1e-12);
    let hb = REACH * 0.8;
    assert!((b.volume - (2.0 * hb) * (2.0 * hb) * (1.5 + hb - 0.87)).abs() < 1e-12);
}

/// The cells of lattice points at least 1.5 from the lattice's boundary.
fn inner_cells(spheres: &[(Vec3, f64)], m: usize) -> (GeometryFrame, Cells, Vec<usize>) {
    let g = frame(spheres);
    let cells = power_cells(&g).unwrap();
    let hi = (m - 1) as f64;
    let inner: Vec<usize> = (0..spheres.len())
        .filter(|&k| spheres[k].0.iter().all(|&x| (1.5..=hi - 1.5).contains(&x)))
        .collect();
    assert!(!inner.is_empty());
    (g, cells, inner)
}

#[test]
fn kelvin_and_fcc_lattices_give_truncated_octahedra_and_rhombic_dodecahedra() {
    // BCC: truncated octahedra (8 hexagons, 6 squares, 24 vertices), volume 1/2.
    let bcc = lattice(&[[0.0; 3], [0.5; 3]], 6, 0.6);
    let (g, cells, inner) = inner_cells(&bcc, 6);
    for &k in &inner {
        let c = &cells.cells[k];
        assert_eq!((c.faces(), c.vertices.len()), (14, 24), "bcc {k}");
        assert!((c.volume - 0.5).abs() < 1e-12, "bcc {k}: {}", c.volume);
        let mut sides: Vec<usize> = (0..14).map(|f| c.face(f).len()).collect();
        sides.sort_unstable();
        assert_eq!(sides, [vec![4; 6], vec![6; 8]].concat());
        assert!(!c.open, "the ball of 0.6 holds the cell");
    }
    check_topology(&g, &cells, |k| inner.contains(&k));
    // FCC: rhombic dodecahedra (12 rhombi, 14 vertices: 6 where four faces meet, on
    // the planes of the next shell, which must not cut), volume 1/4.
    let fcc = lattice(
        &[[0.0; 3], [0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.5, 0.5]],
        6,
        0.5,
    );
    let (g, cells, inner) = inner_cells(&fcc, 6);
    for &k in &inner {
        let c = &cells.cells[k];
        assert_eq!((c.faces(), c.vertices.len()), (12, 14), "fcc {k}");
        assert!((c.volume - 0.25).abs() < 1e-12, "fcc {k}: {}", c.volume);
        assert!((0..12).all(|f| c.face(f).len() == 4));
        assert_eq!(c.neighbours.len(), 12);
    }
    check_topology(&g, &cells, |_| false);
}

#[test]
fn mean_faces_of_a_dense_jittered_foam() {
    // A jittered cubic packing, polydisperse and overlapping.
    let m = 14;
    let mut rng = Rng::seed_from_u64(9);
    let mut spheres = vec![];
    for i in 0..m {
        for j in 0..m {
            for k in 0..m {
                let mut p = Vec3::new(i as f64, j as f64, k as f64);
                p += Vec3::new(rng.normal(), rng.normal(), rng.normal()) * 0.3;
                spheres.push((p, 0.75 * rng.uniform(0.8, 1.2)));
            }
        }
    }
    let g = frame(&spheres);
    let cells = power_cells(&g).unwrap();
    // Interior: bounded by other cells only (no face of the start cube).
    let interior: Vec<&Cell> = cells
        .cells
        .iter()
        .filter(|c| !c.is_empty() && !c.across.contains(&OPEN))
        .collect();
    let mean = interior.iter().map(|c| c.faces()).sum::<usize>() as f64 / interior.len() as f64;
    eprintln!(
        "dense jittered foam: {} interior cells of {}, {} empty, mean faces {mean:.3}",
        interior.len(),
        cells.cells.len(),
        cells.empty
    );
    assert!(interior.len() > cells.cells.len() / 2);
    assert!((12.0..16.0).contains(&mean), "{mean}");
    check_topology(&g, &cells, |_| true);
}

#[test]
fn degenerate_inputs_give_errors_or_empty_cells_not_panics() {
    // Coincident centres: an error naming both ids.
    let c = Vec3::new(0.5, 0.1, 0.2);
    let g = frame(&[
        (Vec3::zeros(), 1.0),
        (c, 0.3),
        (Vec3::new(2.0, 0.0, 0.0), 1.0),
        (c, 0.5),
    ]);
    assert_eq!(
        power_cells(&g),
        Err(CellError::CoincidentCentres { a: 13, b: 19 })
    );
    // A small bubble inside a big one: its cell within its cube is empty; the big one's
    // cell is its whole cube, and lists it not.
    let g = frame(&[(Vec3::zeros(), 1.0), (Vec3::new(0.3, 0.0, 0.0), 0.2)]);
    let cells = power_cells(&g).unwrap();
    assert_eq!(cells.empty, 1);
    assert!(cells.cells[1].is_empty() && cells.cells[1].volume == 0.0);
    assert_eq!(cells.cells[0].neighbours, vec![OPEN]);
    assert!((cells.cells[0].volume - 27.0).abs() < 1e-12);
    // A cell squeezed to zero thickness: the planes of the middle bubble with both others
    // fall together at x = 0 (to rounding); it is empty, the others meet there.
    let s2 = 2f64.sqrt();
    let g = frame(&[
        (Vec3::new(-1.0, 0.0, 0.0), s2),
        (Vec3::zeros(), 1.0),
        (Vec3::new(1.0, 0.0, 0.0), s2),
    ]);
    let cells = power_cells(&g).unwrap();
    assert_eq!(cells.empty, 1);
    assert!(cells.cells[1].is_empty());
    let h = REACH * s2;
    for k in [0, 2] {
        let want = 4.0 * h * h * (h + 1.0);
        assert!((cells.cells[k].volume - want).abs() < 1e-9, "{k}");
    }
    // Bad spheres and reach.
    let g = frame(&[(Vec3::zeros(), 1.0), (Vec3::new(f64::NAN, 0.0, 0.0), 1.0)]);
    assert_eq!(power_cells(&g), Err(CellError::BadSphere { id: 13 }));
    let g = frame(&[(Vec3::zeros(), 0.0)]);
    assert_eq!(power_cells(&g), Err(CellError::BadSphere { id: 10 }));
    assert!(matches!(
        power_cells_with(&frame(&[]), 1.0),
        Err(CellError::BadReach { .. })
    ));
    // Bubbles strung along a line a light year long: a coarse grid, two cubes.
    let g = frame(&[(Vec3::zeros(), 1.0), (Vec3::new(1e16, 0.0, 0.0), 1.0)]);
    let cells = power_cells(&g).unwrap();
    assert!(cells.cells.iter().all(|c| (c.volume - 27.0).abs() < 1e-12));
    // No bubbles; one bubble (its cube).
    assert_eq!(power_cells(&frame(&[])).unwrap(), Cells::default());
    let one = power_cells(&frame(&[(Vec3::new(1.0, 2.0, 3.0), 0.5)])).unwrap();
    assert!((one.cells[0].volume - 1.5f64.powi(3)).abs() < 1e-12);
    assert_eq!(one.cells[0].neighbours, vec![OPEN]);
}

#[test]
fn object_cuts_are_faces_against_the_object() {
    // A bubble half sunk into a floor (object 2): its cell's face there is tagged -3, and
    // the face is the floor plane.
    let mut g = frame(&[
        (Vec3::new(0.0, 0.2, 0.0), 0.5),
        (Vec3::new(0.7, 0.3, 0.0), 0.5),
    ]);
    let floor = Plane {
        point: Vec3::zeros(),
        normal: Vec3::y(),
    };
    g.objects = (0..3)
        .map(|k| GeomObject {
            name: format!("o{k}"),
            shape: Shape::Plane(floor),
            visible: true,
        })
        .collect();
    g.clip = vec![
        Clip {
            plane: floor,
            object: 2,
        },
        Clip {
            plane: floor,
            object: 2,
        },
    ];
    g.clip_offsets = vec![0, 1, 2];
    let cells = power_cells(&g).unwrap();
    for cell in &cells.cells {
        assert_eq!(cell.neighbours[..2], [OPEN, object_code(2)]);
        let f = cell.across.iter().position(|&c| c == -3).unwrap();
        assert!(cell
            .face(f)
            .iter()
            .all(|&v| cell.vertices[v as usize].y.abs() < 1e-15));
        assert!(cell.vertices.iter().all(|v| v.y > -1e-15));
    }
    assert_eq!(cells.cells[0].neighbours, vec![OPEN, -3, 13]);
}

#[test]
fn the_cells_do_not_depend_on_the_thread_count() {
    let spheres = random(11, 5000, 1.0, 0.05);
    let g = in_box(&spheres, 1.0);
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| power_cells(&g).unwrap())
    };
    let (a, b) = (run(1), run(3));
    assert_eq!(a.cells.len(), b.cells.len());
    let bits = |c: &Cells| -> Vec<u64> {
        c.cells
            .iter()
            .flat_map(|c| {
                c.vertices
                    .iter()
                    .flat_map(|v| v.iter().copied())
                    .chain(c.area.iter().copied())
                    .chain([c.volume])
                    .map(f64::to_bits)
            })
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a, b);
}

/// The cells' neighbour lists, as a geometry file holds them.
fn lists(cells: &Cells) -> Vec<&[i64]> {
    cells.cells.iter().map(|c| &c.neighbours[..]).collect()
}

/// Foams with and without walls, dense (every cell within its ball but at the walls) and
/// open (most cells reach past their balls), over the generators above.
fn rebuild_foams() -> Vec<(String, GeometryFrame)> {
    let mut foams = vec![];
    for (seed, n, dense) in [(21, 300, true), (22, 300, false), (23, 1500, true)] {
        let spacing = 1.0 / (n as f64).cbrt();
        let r0 = if dense { 1.3 * spacing } else { 0.55 * spacing };
        let spheres = random(seed, n, 1.0, r0);
        foams.push((format!("seed {seed}, in a box"), in_box(&spheres, 1.0)));
        foams.push((format!("seed {seed}, open"), frame(&spheres)));
    }
    foams
}

#[test]
fn cells_rebuilt_from_their_lists_are_the_power_cells_where_the_gas_is() {
    let (mut closed, mut open) = (0, 0);
    for (name, g) in rebuild_foams() {
        let cells = power_cells(&g).unwrap();
        let rebuilt = rebuild_cells(&g, &lists(&cells)).unwrap();
        assert_eq!(rebuilt.empty, cells.empty, "{name}");
        for (i, (want, got)) in cells.cells.iter().zip(&rebuilt.cells).enumerate() {
            let ctx = format!("{name}, bubble {i}");
            // What the rebuilt gas meets is what was listed.
            assert_eq!(got.neighbours, want.neighbours, "{ctx}");
            assert_eq!(got.open, want.open, "{ctx}");
            if want.neighbours.is_empty() {
                assert!(got.is_empty(), "{ctx}");
                continue;
            }
            let (c, r) = (g.center[i], g.radius[i]);
            let scale = r.max(c.norm());
            // Each vertex of `a` (within the ball, for an open cell) is one of `b`'s.
            let matched = |a: &Cell, b: &Cell| -> Vec<Option<usize>> {
                a.vertices
                    .iter()
                    .map(|v| {
                        if a.open && (v - c).norm() > r * (1.0 - 1e-9) {
                            return None;
                        }
                        let k = (0..b.vertices.len())
                            .min_by(|&x, &y| {
                                (b.vertices[x] - v)
                                    .norm()
                                    .total_cmp(&(b.vertices[y] - v).norm())
                            })
                            .unwrap();
                        let d = (b.vertices[k] - v).norm();
                        assert!(d <= 1e-12 * scale, "{ctx}: vertex {v:?} off by {d:e}");
                        Some(k)
                    })
                    .collect()
            };
            let to_want = matched(got, want);
            matched(want, got);
            if want.open {
                open += 1;
                continue;
            }
            closed += 1;
            let rel = (got.volume - want.volume).abs() / want.volume;
            assert!(rel <= 1e-12, "{ctx}: volume off by {rel:e}");
            assert_eq!(got.vertices.len(), want.vertices.len(), "{ctx}");
            // The same faces: code and vertex cycle, up to where the cycle starts.
            let canonical = |cycle: Vec<usize>| {
                let k = (0..cycle.len()).min_by_key(|&k| cycle[k]).unwrap();
                [&cycle[k..], &cycle[..k]].concat()
            };
            let mut got_faces: Vec<(i64, Vec<usize>)> = (0..got.faces())
                .map(|f| {
                    let cycle = got.face(f).iter().map(|&v| to_want[v as usize].unwrap());
                    (got.across[f], canonical(cycle.collect()))
                })
                .collect();
            let mut want_faces: Vec<(i64, Vec<usize>)> = (0..want.faces())
                .map(|f| {
                    let cycle = want.face(f).iter().map(|&v| v as usize);
                    (want.across[f], canonical(cycle.collect()))
                })
                .collect();
            got_faces.sort();
            want_faces.sort();
            assert_eq!(got_faces, want_faces, "{ctx}");
        }
    }
    eprintln!("{closed} closed cells equal, {open} open cells equal within their balls");
    assert!(closed > 1000 && open > 500, "{closed} closed, {open} open");
}

#[test]
fn lists_that_name_nothing_are_errors_not_panics() {
    let spheres = random(24, 40, 1.0, 0.2);
    let g = in_box(&spheres, 1.0);
    let cells = power_cells(&g).unwrap();
    let good = lists(&cells);
    let with = |row: usize, list: &[i64]| {
        let mut l = good.clone();
        l[row] = list;
        rebuild_cells(&g, &l)
    };
    for code in [11, 10 + 3 * 40, 10, -7] {
        assert_eq!(
            with(0, &[code]),
            Err(CellError::BadNeighbour { id: 10, code }),
            "{code}"
        );
    }
    // Object 0 by a bubble without that clip.
    let mut g2 = frame(&spheres);
    g2.objects = g.objects.clone();
    let floor = [object_code(0)];
    let l2 = vec![&floor[..]; 40];
    assert_eq!(
        rebuild_cells(&g2, &l2),
        Err(CellError::BadNeighbour {
            id: 10,
            code: object_code(0)
        })
    );
    assert_eq!(
        rebuild_cells(&g, &good[1..]),
        Err(CellError::ListCount {
            lists: 39,
            rows: 40
        })
    );
    let two = frame(&[(Vec3::zeros(), 1.0), (Vec3::zeros(), 0.5)]);
    assert_eq!(
        rebuild_cells(&two, &[&[13], &[10]]),
        Err(CellError::CoincidentCentres { a: 10, b: 13 })
    );
}

/// The power of `x` with respect to sphere `i`, over its radius squared.
fn power(g: &GeometryFrame, i: usize, x: &Vec3) -> f64 {
    ((x - g.center[i]).norm_squared() - g.radius[i] * g.radius[i]) / (g.radius[i] * g.radius[i])
}

#[test]
fn two_bubbles_share_one_film_the_disc_of_their_circle() {
    let g = frame(&[(Vec3::zeros(), 1.0), (Vec3::new(1.2, 0.3, -0.1), 0.8)]);
    let f = films(&g, &power_cells(&g).unwrap());
    assert_eq!(
        (f.bubble_a.clone(), f.bubble_b.clone()),
        (vec![10], vec![13])
    );
    assert_eq!(f.degenerate, 0);
    let p = f.polygon(0);
    // The whole circle lies within both open cells: a regular polygon on it.
    assert_eq!(p.len(), ARC_SEGMENTS);
    let n = (g.center[1] - g.center[0]).normalize();
    let mut area = Vec3::zeros();
    for k in 0..p.len() {
        assert!(power(&g, 0, &p[k]).abs() < 1e-14, "{k}");
        assert!(power(&g, 1, &p[k]).abs() < 1e-14, "{k}");
        area += p[k].cross(&p[(k + 1) % p.len()]) * 0.5;
    }
    // Wound about the normal from bubble_a to bubble_b, with the area of the inscribed
    // polygon.
    let d = 1.2f64.hypot(0.3).hypot(0.1);
    let a_off = (d * d + 1.0 - 0.64) / (2.0 * d);
    let rho2 = 1.0 - a_off * a_off;
    let want =
        0.5 * ARC_SEGMENTS as f64 * rho2 * (std::f64::consts::TAU / ARC_SEGMENTS as f64).sin();
    assert!((area.dot(&n) - want).abs() < 1e-12, "{area:?} {want}");
    assert!(area.normalize().dot(&n) > 1.0 - 1e-12);
}

#[test]
fn films_lie_on_their_power_planes_within_both_balls_each_once() {
    let mut clipped = 0;
    for (name, g) in rebuild_foams() {
        let cells = power_cells(&g).unwrap();
        let rebuilt = rebuild_cells(&g, &lists(&cells)).unwrap();
        let f = films(&g, &rebuilt);
        // From the power cells themselves: the same films.
        assert_eq!(films(&g, &cells).bubble_b, f.bubble_b, "{name}");
        let pairs: usize = cells
            .cells
            .iter()
            .zip(&g.id)
            .map(|(c, &id)| c.neighbours.iter().filter(|&&j| j > id as i64).count())
            .sum();
        assert_eq!(f.len() + f.degenerate, pairs, "{name}");
        assert!(f.degenerate <= pairs / 1000, "{name}: {}", f.degenerate);
        let mut seen: Vec<(u64, u64)> = f
            .bubble_a
            .iter()
            .copied()
            .zip(f.bubble_b.iter().copied())
            .collect();
        assert!(
            seen.windows(2).all(|w| w[0] < w[1]),
            "{name}: in order, once"
        );
        seen.dedup();
        for k in 0..f.len() {
            let row = |id: u64| g.id.binary_search(&id).unwrap();
            let (a, b) = (row(f.bubble_a[k]), row(f.bubble_b[k]));
            let ctx = format!("{name}, film {k} ({a}, {b})");
            assert!(
                rebuilt.cells[a].neighbours.contains(&(g.id[b] as i64)),
                "{ctx}"
            );
            assert!(
                rebuilt.cells[b].neighbours.contains(&(g.id[a] as i64)),
                "{ctx}"
            );
            let p = f.polygon(k);
            assert!(p.len() >= 3, "{ctx}");
            let scale = 1.0 + g.center[a].norm() / g.radius[a];
            for x in p {
                let (pa, pb) = (power(&g, a, x), power(&g, b, x));
                let rb = g.radius[b] / g.radius[a];
                assert!(
                    (pa - pb * rb * rb).abs() < 1e-12 * scale * scale,
                    "{ctx}: {x:?}"
                );
                assert!(pa < 1e-9 && pb < 1e-9, "{ctx}: {pa:e} {pb:e}");
            }
            // Convex, counter-clockwise about the normal from a to b.
            let n = g.center[b] - g.center[a];
            for j in 0..p.len() {
                let (x, y, z) = (p[j], p[(j + 1) % p.len()], p[(j + 2) % p.len()]);
                let turn = (y - x).cross(&(z - y)).dot(&n);
                assert!(
                    turn > -1e-12 * n.norm() * g.radius[a].powi(2),
                    "{ctx}: corner {j}"
                );
            }
            if rebuilt.cells[a].open && p.len() != rebuilt.cells[a].face(0).len() {
                clipped += 1;
            }
        }
        // Where the first bubble's cell is within its ball, the film is its face.
        for k in 0..f.len() {
            let a = g.id.binary_search(&f.bubble_a[k]).unwrap();
            let cell = &rebuilt.cells[a];
            if !cell.open {
                let face = (0..cell.faces())
                    .find(|&j| cell.across[j] == f.bubble_b[k] as i64)
                    .unwrap();
                let want: Vec<Vec3> = cell
                    .face(face)
                    .iter()
                    .map(|&v| cell.vertices[v as usize])
                    .collect();
                assert_eq!(f.polygon(k), &want[..], "{name}, film {k}");
            }
        }
    }
    assert!(clipped > 100, "{clipped}");
}

#[test]
fn the_films_do_not_depend_on_the_thread_count() {
    let g = frame(&random(25, 3000, 1.0, 0.04));
    let cells = power_cells(&g).unwrap();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| films(&g, &rebuild_cells(&g, &lists(&cells)).unwrap()))
    };
    let (a, b) = (run(1), run(3));
    let bits = |f: &foam_geometry::cells::Films| -> Vec<u64> {
        f.points
            .iter()
            .flat_map(|v| v.iter().map(|x| x.to_bits()))
            .collect()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a, b);
}
