//! The cell network of a dense, relaxed, nearly monodisperse foam made by foam-sim
//! (`tests/scenes/relaxed.toml`): faces per interior bubble, sides per face and the
//! dihedral angles at its borders, measured and reported (docs/model.md §13).

use clap::Parser;
use foam_formats::geometry::{read_geometry_with_optional, NEIGHBOURS};
use foam_geometry::cells::power_cells;
use foam_testkit::{arg, fixture, Bin, Workdir};
use std::collections::BTreeMap;
use std::f64::consts::PI;

/// Mean faces of the cells of a Poisson (uncorrelated) point set, the limit of a foam
/// with no order at all (Meijering 1953: 2 + 48π²/35 = 15.535). Relaxation orders a foam,
/// so its cells have fewer.
const POISSON_FACES: f64 = 2.0 + 48.0 * PI * PI / 35.0;

/// The mean of `v` and its standard deviation.
fn mean_sd(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

#[test]
fn a_relaxed_dense_foam_has_the_faces_sides_and_angles_of_a_foam() {
    let dir = Workdir::new();
    let sim = dir.join("sim");
    let scene = fixture::scene("relaxed.toml");
    let argv = [
        "foam-sim",
        "--scene",
        arg(&scene),
        "--out",
        arg(&sim),
        "--quiet",
    ];
    foam_sim::run(&foam_sim::Args::try_parse_from(argv).unwrap()).unwrap();
    let geom = dir.join("geom.parquet");
    let view = fixture::scene("relaxed-view.toml");
    Bin::new(env!("CARGO_BIN_EXE_foam-geom"))
        .run([
            "--sim",
            arg(&sim.join("bubbles.parquet")),
            "--view",
            arg(&view),
            "--frame",
            "199",
            "--out",
            arg(&geom),
            "--quiet",
        ])
        .assert_ok();
    let (g, _, extra) = read_geometry_with_optional(&geom).unwrap();
    let lists = extra.get_lists(NEIGHBOURS).unwrap();
    let cells = power_cells(&g).unwrap();
    // Interior: a cell whose gas meets other bubbles only (no object, not the open
    // surface), so its whole polytope lies within its ball and every face is a film.
    let interior: Vec<usize> = (0..g.len())
        .filter(|&i| !lists.row(i).is_empty() && lists.row(i).iter().all(|&c| c >= 0))
        .collect();

    let row_of: BTreeMap<i64, usize> = (0..g.len()).map(|i| (g.id[i] as i64, i)).collect();
    let mut faces = BTreeMap::<usize, usize>::new();
    let mut sides = BTreeMap::<usize, usize>::new();
    // Each border by the three bubbles around it: the interior angle of each of its
    // cells there.
    let mut borders = BTreeMap::<[i64; 3], Vec<f64>>::new();
    for &i in &interior {
        let cell = &cells.cells[i];
        assert_eq!(lists.row(i), &cell.neighbours[..]);
        *faces.entry(cell.faces()).or_default() += 1;
        // A film's outward normal: its power plane's, towards the other bubble.
        let normal = |f: usize| (g.center[row_of[&cell.across[f]]] - g.center[i]).normalize();
        let mut edge_faces = BTreeMap::<(u32, u32), usize>::new();
        for f in 0..cell.faces() {
            let v = cell.face(f);
            *sides.entry(v.len()).or_default() += 1;
            for k in 0..v.len() {
                let (a, b) = (v[k], v[(k + 1) % v.len()]);
                match edge_faces.remove(&(b, a)) {
                    Some(h) => {
                        let cos = normal(f).dot(&normal(h)).clamp(-1.0, 1.0);
                        let mut key = [g.id[i] as i64, cell.across[f], cell.across[h]];
                        key.sort_unstable();
                        borders.entry(key).or_default().push(PI - cos.acos());
                    }
                    None => {
                        edge_faces.insert((a, b), f);
                    }
                }
            }
        }
        assert!(edge_faces.is_empty(), "cell {i} not closed");
    }
    let n = interior.len();
    let mean_faces = faces.iter().map(|(k, c)| k * c).sum::<usize>() as f64 / n as f64;
    let face_count: usize = sides.values().sum();
    let mean_sides = sides.iter().map(|(k, c)| k * c).sum::<usize>() as f64 / face_count as f64;
    let angles: Vec<f64> = borders.values().flatten().map(|a| a.to_degrees()).collect();
    let (angle, angle_sd) = mean_sd(&angles);
    eprintln!(
        "relaxed foam: {n} interior cells of {}; faces per cell {mean_faces:.3} {faces:?}; \
         sides per face {mean_sides:.3} {sides:?}; dihedral angle at borders {angle:.2} ± \
         {angle_sd:.2} deg over {} cell edges",
        g.len(),
        angles.len()
    );
    assert!(n > g.len() / 4, "only {n} interior cells");
    // Simple polyhedra with three faces at each vertex: 2E = 3V and V - E + F = 2, so a
    // cell's faces have 6 - 12 / F sides on average; over all cells, exactly.
    let euler: f64 = faces
        .iter()
        .map(|(&f, &c)| (6.0 - 12.0 / f as f64) * (f * c) as f64)
        .sum::<f64>()
        / face_count as f64;
    assert!((mean_sides - euler).abs() < 1e-12, "{mean_sides} {euler}");
    // Between a real relaxed foam (13.7, Matzke 1946) and no order at all.
    assert!(
        (13.5..POISSON_FACES).contains(&mean_faces),
        "{mean_faces} faces per interior cell"
    );
    // Around a border whose three cells are all interior the three angles fill the turn
    // (Plateau's 120° each on average, however the films lean).
    let full: Vec<&Vec<f64>> = borders.values().filter(|a| a.len() == 3).collect();
    assert!(full.len() > n);
    let worst = full
        .iter()
        .map(|a| (a.iter().sum::<f64>() - 2.0 * PI).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-9,
        "three angles at a border miss the turn by {worst}"
    );
}
