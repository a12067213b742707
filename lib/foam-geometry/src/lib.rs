//! The geometry stage (docs/model.md §8): per frame, each bubble becomes a sphere plus the
//! clipping half-spaces that flatten it against the objects it penetrates ([`flatten`]),
//! and spheres no camera ray can reach are culled ([`Frustum`], and empty flattened
//! bodies). The kept bubbles' power cells, the foam's cell network, come from [`cells`].
//!
//! Culling is conservative: a culled bubble is either outside the camera's view pyramid or
//! has nothing left after its cuts, so every camera ray hits the same clipped spheres, in
//! the same order, with or without the culled ones (the property test
//! `tests/conservative.rs` checks it with random rays).
//!
//! Deterministic: bubbles are processed in fixed blocks of [`BLOCK`] in parallel, and the
//! blocks' results are joined in block order, so the output does not depend on the thread
//! count.

pub mod cells;
pub mod flatten;
pub mod frustum;
pub mod liquid;
pub mod lod;

pub use flatten::{Cutter, Fate};
pub use frustum::Frustum;
pub use lod::Detail;

use foam_core::{BubbleFrame, Clip, GeomObject, GeometryFrame, Vec3};
use foam_scene::{Scene, View};
use rayon::prelude::*;

/// Bubbles per parallel block. Fixed, never derived from the thread count.
pub const BLOCK: usize = 2048;

/// What happened to a frame's bubbles. `input` is `kept` plus `far_field` plus the culled
/// counts: a culled bubble counts once, under what its cuts did (first object in scene
/// order) before the frustum, so those counts do not depend on the view.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GeomStats {
    pub input: usize,
    /// Drawn one by one (the file's rows).
    pub kept: usize,
    /// Seen, but too small on screen: counted into the far field's cells (level of
    /// detail).
    pub far_field: usize,
    /// Entirely outside the view pyramid, or entirely behind the camera.
    pub culled_frustum: usize,
    /// Entirely inside a sphere obstacle, or entirely below a plane object.
    pub culled_swallowed: usize,
    /// Entirely outside one face plane of a container.
    pub culled_outside_container: usize,
    /// Cut to nothing by several planes together.
    pub culled_empty: usize,
    /// Clipping planes of the kept bubbles.
    pub clips: usize,
    /// Cells of the far field.
    pub far_cells: usize,
}

impl GeomStats {
    pub fn culled(&self) -> usize {
        self.culled_frustum
            + self.culled_swallowed
            + self.culled_outside_container
            + self.culled_empty
    }

    /// The counters by name, for provenance metadata; the far field's only when there is
    /// one, so that a frame without it keeps the metadata it had before level of detail.
    pub fn named(&self) -> Vec<(&'static str, usize)> {
        let mut v = vec![
            ("input", self.input),
            ("kept", self.kept),
            ("culled_frustum", self.culled_frustum),
            ("culled_swallowed", self.culled_swallowed),
            ("culled_outside_container", self.culled_outside_container),
            ("culled_empty", self.culled_empty),
            ("clips", self.clips),
        ];
        if self.far_cells > 0 {
            v.extend([("far_field", self.far_field), ("far_cells", self.far_cells)]);
        }
        v
    }

    /// Adds another frame's (or block's) counters.
    pub fn add(&mut self, o: &GeomStats) {
        self.input += o.input;
        self.kept += o.kept;
        self.far_field += o.far_field;
        self.far_cells += o.far_cells;
        self.culled_frustum += o.culled_frustum;
        self.culled_swallowed += o.culled_swallowed;
        self.culled_outside_container += o.culled_outside_container;
        self.culled_empty += o.culled_empty;
        self.clips += o.clips;
    }
}

/// The render geometry of one frame: the objects placed at the frame's time (all of them,
/// with their visibility; clip `object` indices refer to this list, which is the scene's
/// object order), and the bubbles that survive culling, in input (id) order, each with its
/// cuts and, when the frame carries films ([`BubbleFrame::films`]), its film thickness
/// ([`GeometryFrame::film_thickness_nm`], `None` otherwise). With level of detail on
/// (`view.lod`), the seen bubbles too small on screen go to the far field instead
/// ([`lod`]).
pub fn build_geometry(
    frame: &BubbleFrame,
    scene: &Scene,
    view: &View,
) -> (GeometryFrame, GeomStats) {
    build(
        frame,
        scene,
        Some(&Frustum::from_view(view)),
        Detail::from_view(view).as_ref(),
    )
}

/// Every bubble of the frame flattened, nothing culled, not even bubbles whose cuts leave
/// nothing: the reference [`build_geometry`]'s culling must agree with.
pub fn flatten_all(frame: &BubbleFrame, scene: &Scene) -> GeometryFrame {
    build(frame, scene, None, None).0
}

/// One block's rows.
#[derive(Default)]
struct Part {
    id: Vec<u64>,
    center: Vec<Vec3>,
    radius: Vec<f64>,
    /// Clips per kept row.
    count: Vec<u32>,
    /// Film thickness per kept row, nm (empty when the frame has no films).
    film_nm: Vec<f32>,
    /// Liquid fraction per kept row (empty when the frame has none).
    liquid: Vec<f32>,
    clip: Vec<Clip>,
    /// The block's far-field bubbles: centre and radius.
    far: Vec<(Vec3, f64)>,
    stats: GeomStats,
}

fn build(
    frame: &BubbleFrame,
    scene: &Scene,
    frustum: Option<&Frustum>,
    detail: Option<&Detail>,
) -> (GeometryFrame, GeomStats) {
    let n = frame.len();
    assert!(
        frame.pos.len() == n && frame.radius.len() == n,
        "BubbleFrame columns of unequal length"
    );
    let film = frame.films.as_ref().map(|f| &f.thickness_nm[..]);
    assert!(
        film.is_none_or(|t| t.len() == n),
        "BubbleFrame film thicknesses of another length than its rows"
    );
    let liquid = frame.liquid_fraction.as_deref();
    assert!(
        liquid.is_none_or(|e| e.len() == n),
        "BubbleFrame liquid fractions of another length than its rows"
    );
    let t = frame.time_s;
    let objects: Vec<GeomObject> = scene
        .objects
        .iter()
        .map(|o| GeomObject {
            name: o.name.clone(),
            shape: o.shape_at(t),
            visible: o.visible,
        })
        .collect();
    let cutters: Vec<Cutter> = objects.iter().map(|o| Cutter::new(&o.shape)).collect();
    let cull = frustum.is_some();
    // The far field's grid, and whether a bubble may go into it.
    let cell = lod::cell_size(&frame.radius);
    let far = |i: usize, c: &Vec3, r: f64| match (detail, cell) {
        (Some(d), Some(h)) => d.is_far(frame.id[i], c, r) && lod::cell_of(c, h).is_some(),
        _ => false,
    };
    let parts: Vec<Part> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let mut p = Part::default();
            for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                let (c, r) = (frame.pos[i], frame.radius[i]);
                p.stats.input += 1;
                let start = p.clip.len();
                let fate = flatten::flatten_bubble(&c, r, &cutters, &mut p.clip);
                if cull {
                    let gone = match fate {
                        Fate::Kept => false,
                        Fate::Swallowed => {
                            p.stats.culled_swallowed += 1;
                            true
                        }
                        Fate::OutsideContainer => {
                            p.stats.culled_outside_container += 1;
                            true
                        }
                        Fate::Empty => {
                            p.stats.culled_empty += 1;
                            true
                        }
                    };
                    let gone = gone
                        || match frustum {
                            Some(f) if !f.may_see_sphere(&c, r) => {
                                p.stats.culled_frustum += 1;
                                true
                            }
                            _ => false,
                        };
                    if gone {
                        p.clip.truncate(start);
                        continue;
                    }
                }
                if far(i, &c, r) {
                    p.clip.truncate(start);
                    p.stats.far_field += 1;
                    p.far.push((c, r));
                    continue;
                }
                p.stats.kept += 1;
                p.stats.clips += p.clip.len() - start;
                p.id.push(frame.id[i]);
                p.center.push(c);
                p.radius.push(r);
                p.count.push((p.clip.len() - start) as u32);
                if let Some(t) = film {
                    p.film_nm.push(t[i]);
                }
                if let Some(e) = liquid {
                    p.liquid.push(e[i]);
                }
            }
            p
        })
        .collect();
    let mut stats = GeomStats::default();
    let kept: usize = parts.iter().map(|p| p.id.len()).sum();
    let clips: usize = parts.iter().map(|p| p.clip.len()).sum();
    assert!(
        clips <= u32::MAX as usize,
        "more than 2^32 clipping planes in one frame"
    );
    let mut g = GeometryFrame {
        frame: frame.frame,
        time_s: t,
        id: Vec::with_capacity(kept),
        center: Vec::with_capacity(kept),
        radius: Vec::with_capacity(kept),
        clip_offsets: Vec::with_capacity(kept + 1),
        clip: Vec::with_capacity(clips),
        objects,
        // Each kept bubble's own thickness, in the same row order; without films, the
        // renderer's default.
        film_thickness_nm: film.map(|_| Vec::with_capacity(kept)),
        liquid_fraction: liquid.map(|_| Vec::with_capacity(kept)),
        far_field: None,
    };
    g.clip_offsets.push(0);
    let mut far_bubbles = vec![];
    for p in &parts {
        far_bubbles.extend_from_slice(&p.far);
    }
    if let (false, Some(h)) = (far_bubbles.is_empty(), cell) {
        let f = lod::far_field(&far_bubbles, h);
        stats.far_cells = f.cells.len();
        g.far_field = Some(f);
    }
    for p in parts {
        stats.add(&p.stats);
        g.id.extend_from_slice(&p.id);
        g.center.extend_from_slice(&p.center);
        g.radius.extend_from_slice(&p.radius);
        if let Some(t) = &mut g.film_thickness_nm {
            t.extend_from_slice(&p.film_nm);
        }
        if let Some(e) = &mut g.liquid_fraction {
            e.extend_from_slice(&p.liquid);
        }
        let mut off = g.clip.len() as u32;
        for k in &p.count {
            off += k;
            g.clip_offsets.push(off);
        }
        g.clip.extend_from_slice(&p.clip);
    }
    (g, stats)
}

/// What the cell network of a frame's kept bubbles holds (docs/model.md, the cell
/// network; `schemas/foam.geometry.md`, `stats`). Counted from each cell's neighbour list
/// ([`cells::Cell::neighbours`], what its gas meets) and from its polytope where it lies
/// within the bubble's ball (the gas); each film, border and node is counted once, at the
/// cell of the smallest id among the bubbles it joins. In general position the cells
/// around a border or node agree on it; at exact ties (a lattice's coincident planes) the
/// counts follow the faces' tags.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct CellStats {
    /// Bubbles whose cell is empty ([`cells::Cells::empty`]).
    pub empty: usize,
    /// Faces of all cells: the entries of the neighbour lists (films, faces against
    /// objects, the open-surface bound), each cell's distinct codes.
    pub faces: usize,
    /// `faces_per_bubble[k]`: the bubbles whose list has `k` entries.
    pub faces_per_bubble: Vec<usize>,
    /// Films: pairs of bubbles that list each other.
    pub films: usize,
    /// Borders: polytope edges between two films (so three bubbles meet there) that come
    /// within the ball.
    pub borders: usize,
    /// Nodes: polytope vertices within the ball all of whose faces are films (four
    /// bubbles, or more at a tie, meet there).
    pub nodes: usize,
}

impl CellStats {
    /// The counters by name, for the file's `stats`: `cell_empty`, `cell_faces` (their
    /// sum), `cell_faces_K` (the bubbles with K faces, for each K that occurs), `films`,
    /// `borders`, `nodes`.
    pub fn named(&self) -> Vec<(String, usize)> {
        let mut v = vec![
            ("cell_empty".to_string(), self.empty),
            ("cell_faces".to_string(), self.faces),
        ];
        v.extend(
            self.faces_per_bubble
                .iter()
                .enumerate()
                .filter(|(_, &b)| b > 0)
                .map(|(k, &b)| (format!("cell_faces_{k}"), b)),
        );
        v.extend([
            ("films".to_string(), self.films),
            ("borders".to_string(), self.borders),
            ("nodes".to_string(), self.nodes),
        ]);
        v
    }

    /// Adds another frame's counters.
    pub fn add(&mut self, o: &CellStats) {
        self.empty += o.empty;
        self.faces += o.faces;
        self.films += o.films;
        self.borders += o.borders;
        self.nodes += o.nodes;
        if self.faces_per_bubble.len() < o.faces_per_bubble.len() {
            self.faces_per_bubble.resize(o.faces_per_bubble.len(), 0);
        }
        for (a, b) in self.faces_per_bubble.iter_mut().zip(&o.faces_per_bubble) {
            *a += b;
        }
    }

    /// The mean number of faces per bubble (0 without bubbles).
    pub fn mean_faces(&self) -> f64 {
        let n: usize = self.faces_per_bubble.iter().sum();
        self.faces as f64 / n.max(1) as f64
    }
}

/// The power cells of the frame's rows ([`cells::power_cells`]) and what they hold.
pub fn cell_network(g: &GeometryFrame) -> Result<(cells::Cells, CellStats), cells::CellError> {
    let cells = cells::power_cells(g)?;
    let per: Vec<[usize; 4]> = cells
        .cells
        .par_iter()
        .enumerate()
        .map(|(i, c)| count_cell(g.id[i] as i64, &g.center[i], g.radius[i], c))
        .collect();
    let mut stats = CellStats {
        empty: cells.empty,
        ..Default::default()
    };
    for [faces, films, borders, nodes] in per {
        if stats.faces_per_bubble.len() <= faces {
            stats.faces_per_bubble.resize(faces + 1, 0);
        }
        stats.faces_per_bubble[faces] += 1;
        stats.faces += faces;
        stats.films += films;
        stats.borders += borders;
        stats.nodes += nodes;
    }
    Ok((cells, stats))
}

/// One cell's faces, and the films, borders and nodes it is the smallest id of (see
/// [`CellStats`]).
fn count_cell(id: i64, c: &Vec3, r: f64, cell: &cells::Cell) -> [usize; 4] {
    let faces = cell.neighbours.len();
    let films = cell.neighbours.iter().filter(|&&j| j > id).count();
    // Within the ball as the cells module decides it (its tolerance times the farthest
    // vertex).
    let rho = cell
        .vertices
        .iter()
        .fold(0.0f64, |m, v| m.max((v - c).norm()));
    let within = r + cells::TOLERANCE * rho;
    // The faces around each vertex.
    let mut at_vertex: Vec<Vec<usize>> = vec![vec![]; cell.vertices.len()];
    for f in 0..cell.faces() {
        for &a in cell.face(f) {
            at_vertex[a as usize].push(f);
        }
    }
    let film_after = |f: usize| cell.across[f] > id;
    let borders = cells::polytope::edges(cell.faces(), |f| cell.face(f))
        .into_iter()
        .filter(|&(a, b, f, g)| {
            let (va, vb) = (cell.vertices[a as usize] - c, cell.vertices[b as usize] - c);
            film_after(f) && film_after(g) && segment_distance(&va, &vb) <= within
        })
        .count();
    let nodes = at_vertex
        .iter()
        .enumerate()
        .filter(|(v, fs)| {
            !fs.is_empty()
                && fs.iter().all(|&f| film_after(f))
                && (cell.vertices[*v] - c).norm() <= within
        })
        .count();
    [faces, films, borders, nodes]
}

/// The distance from the origin to the segment `[a, b]`.
fn segment_distance(a: &Vec3, b: &Vec3) -> f64 {
    let d = b - a;
    let t = (-a.dot(&d) / d.norm_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
    (a + d * t).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use foam_core::{Motion, Plane, Shape};
    use foam_scene::{ObjectCoefficients, SceneObject};

    pub(crate) fn scene(objects: Vec<(&str, Shape, Vec3)>) -> Scene {
        let mut s = Scene::parse("format = \"foam.scene/1\"\n", "t.toml", None).unwrap();
        s.objects = objects
            .into_iter()
            .map(|(name, shape, velocity)| SceneObject {
                name: name.into(),
                shape,
                motion: Motion::Constant { velocity },
                coefficients: ObjectCoefficients {
                    k_r: 1.0,
                    k_a: 0.0,
                    k_of: 0.0,
                },
                visible: true,
            })
            .collect();
        s
    }

    fn view() -> View {
        View::parse("format = \"foam.view/1\"\n[camera]\nposition = [0, 1, 5]\nlook_at = [0, 1, 0]\nfov_y_deg = 40\n[image]\nwidth = 320\nheight = 240\n", "v.toml")
            .unwrap()
    }

    #[test]
    fn objects_move_to_the_frame_time_and_rows_keep_id_order() {
        let floor = Plane {
            point: Vec3::zeros(),
            normal: Vec3::y(),
        };
        let sc = scene(vec![
            ("floor", Shape::Plane(floor), Vec3::zeros()),
            (
                "rock",
                Shape::Sphere {
                    center: Vec3::new(-1.0, 0.0, 0.0),
                    radius: 0.5,
                },
                Vec3::new(1.0, 0.0, 0.0),
            ),
        ]);
        let frame = BubbleFrame {
            liquid_fraction: None,
            frame: 2,
            time_s: 1.0,
            id: vec![3, 5, 8, 9, 12],
            pos: vec![
                Vec3::new(0.0, 0.6, 0.0),  // on the rock (now at the origin): cut
                Vec3::new(2.0, 0.05, 0.0), // half on the floor: cut
                Vec3::new(0.0, 0.1, 0.0),  // inside the rock: swallowed
                Vec3::new(0.0, 1.0, 20.0), // behind the camera
                Vec3::new(1.0, 1.0, 0.0),  // free
            ],
            radius: vec![0.2, 0.1, 0.2, 0.3, 0.2],
            ..Default::default()
        };
        let (g, st) = build_geometry(&frame, &sc, &view());
        assert_eq!(
            g.objects[1].shape,
            Shape::Sphere {
                center: Vec3::zeros(),
                radius: 0.5
            }
        );
        assert_eq!((g.frame, g.time_s), (2, 1.0));
        assert_eq!(g.id, vec![3, 5, 12]);
        assert_eq!(g.clip_offsets, vec![0, 1, 2, 2]);
        assert_eq!(g.clips(0)[0].object, 1);
        assert_eq!(
            g.clips(1)[0],
            Clip {
                plane: floor,
                object: 0
            }
        );
        let want = GeomStats {
            input: 5,
            kept: 3,
            culled_frustum: 1,
            culled_swallowed: 1,
            clips: 2,
            ..Default::default()
        };
        assert_eq!(st, want);
        assert_eq!(st.kept + st.culled(), st.input);
        // Unculled: everything, with the swallowed bubble's clip that leaves nothing.
        let all = flatten_all(&frame, &sc);
        assert_eq!(all.id, frame.id);
        assert_eq!(all.clip_offsets, vec![0, 1, 2, 4, 4, 4]);
        // Without films, no film thicknesses: the renderer's default.
        assert_eq!((g.film_thickness_nm, all.film_thickness_nm), (None, None));
    }

    #[test]
    fn each_kept_bubble_keeps_its_own_film_thickness_and_liquid_across_blocks() {
        let sc = scene(vec![]);
        // Three blocks of bubbles in a row along z; every third one behind the camera.
        let n = 2 * BLOCK + 7;
        let id: Vec<u64> = (0..n as u64).map(|k| 10 + 3 * k).collect();
        let frame = BubbleFrame {
            liquid_fraction: Some(id.iter().map(|&i| 1e-3 * i as f32).collect()),
            frame: 1,
            time_s: 0.04,
            pos: (0..n)
                .map(|k| Vec3::new(0.0, 1.0, if k % 3 == 0 { 20.0 } else { -(k as f64) * 1e-3 }))
                .collect(),
            radius: vec![0.01; n],
            films: Some(foam_core::FilmColumns {
                thickness_nm: id.iter().map(|&i| 0.5 * i as f32).collect(),
                parent_a: id.clone(),
                parent_b: id.clone(),
            }),
            id,
            ..Default::default()
        };
        let (g, st) = build_geometry(&frame, &sc, &view());
        assert_eq!(st.culled_frustum, n.div_ceil(3));
        let want: Vec<f32> = g.id.iter().map(|&i| 0.5 * i as f32).collect();
        assert_eq!(g.film_thickness_nm.as_deref(), Some(&want[..]));
        // The liquid fraction travels the same way.
        let want: Vec<f32> = g.id.iter().map(|&i| 1e-3 * i as f32).collect();
        assert_eq!(g.liquid_fraction.as_deref(), Some(&want[..]));
        let all = flatten_all(&frame, &sc);
        assert_eq!(
            all.film_thickness_nm,
            frame.films.as_ref().map(|f| f.thickness_nm.clone())
        );
        // A frame with films but no bubble kept: an empty column, not none.
        let mut behind = frame.clone();
        behind.pos.iter_mut().for_each(|p| p.z = 20.0);
        let (g, _) = build_geometry(&behind, &sc, &view());
        assert_eq!((g.len(), g.film_thickness_nm), (0, Some(vec![])));
    }

    /// Four bubbles on a regular tetrahedron of edge 1.2 radii: each pair shares a film, each
    /// triple a border (from the centre outward), all four a node at the centre (0.73
    /// radii from each centre, within the balls), and each bubble's gas reaches the open
    /// surface. Spread apart to edge 1.9 radii, the films' circles no longer meet: films
    /// only. A lone bubble far away has the open surface alone.
    #[test]
    fn the_cell_network_of_a_tetrahedron_of_bubbles() {
        let frame = |edge: f64| {
            let s = edge / 8f64.sqrt();
            GeometryFrame {
                id: vec![3, 5, 8, 13, 21],
                center: vec![
                    Vec3::new(s, s, s),
                    Vec3::new(s, -s, -s),
                    Vec3::new(-s, s, -s),
                    Vec3::new(-s, -s, s),
                    Vec3::new(50.0, 0.0, 0.0),
                ],
                radius: vec![1.0; 5],
                clip_offsets: vec![0; 6],
                ..Default::default()
            }
        };
        let open = cells::OPEN;
        let (cells, stats) = cell_network(&frame(1.2)).unwrap();
        assert_eq!(cells.cells[0].neighbours, [open, 5, 8, 13]);
        assert_eq!(cells.cells[4].neighbours, [open]);
        assert_eq!(
            stats,
            CellStats {
                empty: 0,
                faces: 4 * 4 + 1,
                faces_per_bubble: vec![0, 1, 0, 0, 4],
                films: 6,
                borders: 4,
                nodes: 1,
            }
        );
        assert_eq!(stats.mean_faces(), 17.0 / 5.0);
        let (_, apart) = cell_network(&frame(1.9)).unwrap();
        assert_eq!(
            (apart.films, apart.borders, apart.nodes, apart.faces),
            (6, 0, 0, 17)
        );
        let named = stats.named();
        assert!(named.contains(&("cell_faces_4".to_string(), 4)));
        assert!(!named.iter().any(|(k, _)| k == "cell_faces_2"));
        // Two bubbles on one centre: no power plane, an error naming both.
        let mut g = frame(1.2);
        g.center[2] = g.center[1];
        assert_eq!(
            cell_network(&g).unwrap_err(),
            cells::CellError::CoincidentCentres { a: 5, b: 8 }
        );
    }

    #[test]
    fn output_does_not_depend_on_the_thread_count() {
        let sc = scene(vec![
            (
                "floor",
                Shape::Plane(Plane {
                    point: Vec3::zeros(),
                    normal: Vec3::y(),
                }),
                Vec3::zeros(),
            ),
            (
                "rock",
                Shape::Sphere {
                    center: Vec3::new(0.0, 0.2, 0.0),
                    radius: 0.4,
                },
                Vec3::zeros(),
            ),
        ]);
        let mut rng = foam_core::Rng::seed_from_u64(11);
        let n = 3 * BLOCK + 17;
        let frame = BubbleFrame {
            liquid_fraction: None,
            frame: 0,
            time_s: 0.0,
            id: (0..n as u64).collect(),
            pos: (0..n)
                .map(|_| {
                    Vec3::new(
                        rng.uniform(-3.0, 3.0),
                        rng.uniform(-0.2, 2.0),
                        rng.uniform(-3.0, 3.0),
                    )
                })
                .collect(),
            radius: (0..n).map(|_| rng.uniform(0.02, 0.2)).collect(),
            ..Default::default()
        };
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| build_geometry(&frame, &sc, &view()))
        };
        let one = run(1);
        assert_eq!(one, run(3));
        assert_eq!(one.1.input, n);
        assert_eq!(one.1.kept + one.1.far_field + one.1.culled(), n);
        assert!(one.1.culled_frustum > 0 && one.1.culled_swallowed > 0 && one.1.kept > 0);
        // The far field too (the smallest, farthest bubbles).
        assert!(one.1.far_field > 0 && one.0.far_field.is_some());
    }
}
