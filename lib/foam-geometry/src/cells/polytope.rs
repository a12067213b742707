//! A convex polytope as a list of faces, each a cycle of vertex indices counter-clockwise
//! seen from outside and tagged with what lies across it, cut by one half-space at a time.
//!
//! A cut classifies every vertex by its signed distance `s` to the plane: *out* when
//! `s > tol`, *in* when `s < -tol`, *on* otherwise. On vertices are kept where they are, and
//! new vertices are made only on edges from an in vertex to an out vertex; so a plane
//! through a vertex, an edge or a face (within `tol`) neither moves it nor adds a sliver or
//! a second copy of it, and a plane with no out vertex changes nothing.

use foam_core::Vec3;

/// What a cut did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cut {
    /// No vertex beyond the plane: unchanged.
    Missed,
    /// Part of the polytope removed; the plane is now one of its faces (or several, in the
    /// rare case where tolerance splits the section into several loops).
    Cut,
    /// No vertex strictly inside: nothing of positive thickness is left.
    Emptied,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    In,
    On,
    Out,
}

/// The polytope and the scratch space its cuts reuse.
#[derive(Clone, Debug, Default)]
pub struct Polytope {
    pub verts: Vec<Vec3>,
    /// Face `f`'s vertices are `face_verts[face_start[f]..face_start[f + 1]]`.
    pub face_start: Vec<u32>,
    pub face_verts: Vec<u32>,
    pub across: Vec<i64>,
    // Scratch.
    dist: Vec<f64>,
    side: Vec<Side>,
    /// Old vertex index to new, `u32::MAX` for removed ones.
    remap: Vec<u32>,
    /// Edges from an in vertex to an out vertex (lower index first) and their new vertex.
    crossing: Vec<(u32, u32, u32)>,
    /// Section edges: the clipped faces' edges in the plane, reversed.
    section: Vec<(u32, u32)>,
    used: Vec<bool>,
    /// Per new vertex: whether it lies in the cutting plane.
    next_on: Vec<bool>,
    next_verts: Vec<Vec3>,
    next_start: Vec<u32>,
    next_face_verts: Vec<u32>,
    next_across: Vec<i64>,
}

impl Polytope {
    /// The axis-aligned cube of half-side `h` around the origin, every face tagged `code`.
    pub fn reset_cube(&mut self, h: f64, code: i64) {
        self.verts.clear();
        for k in 0..8 {
            let s = |bit: usize| if k & bit != 0 { h } else { -h };
            self.verts.push(Vec3::new(s(1), s(2), s(4)));
        }
        // Counter-clockwise seen from outside: -x, +x, -y, +y, -z, +z.
        const FACES: [[u32; 4]; 6] = [
            [0, 4, 6, 2],
            [1, 3, 7, 5],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 2, 3, 1],
            [4, 5, 7, 6],
        ];
        self.face_start.clear();
        self.face_verts.clear();
        self.across.clear();
        self.face_start.push(0);
        for f in FACES {
            self.face_verts.extend_from_slice(&f);
            self.face_start.push(self.face_verts.len() as u32);
            self.across.push(code);
        }
    }

    pub fn is_empty(&self) -> bool {
        self.across.is_empty()
    }

    pub fn clear(&mut self) {
        self.verts.clear();
        self.face_start.clear();
        self.face_start.push(0);
        self.face_verts.clear();
        self.across.clear();
    }

    pub fn face(&self, f: usize) -> &[u32] {
        &self.face_verts[self.face_start[f] as usize..self.face_start[f + 1] as usize]
    }

    /// The largest squared distance of a vertex from the origin.
    pub fn max_norm2(&self) -> f64 {
        self.verts.iter().fold(0.0, |m, v| m.max(v.norm_squared()))
    }

    /// Keeps the half-space `n·x <= off` (`n` a unit vector); the new face is tagged
    /// `code`.
    pub fn cut(&mut self, n: &Vec3, off: f64, code: i64, tol: f64) -> Cut {
        self.dist.clear();
        self.side.clear();
        let (mut any_in, mut any_out) = (false, false);
        for v in &self.verts {
            let s = n.dot(v) - off;
            let side = if s > tol {
                any_out = true;
                Side::Out
            } else if s < -tol {
                any_in = true;
                Side::In
            } else {
                Side::On
            };
            self.dist.push(s);
            self.side.push(side);
        }
        if !any_out {
            return Cut::Missed;
        }
        if !any_in {
            self.clear();
            return Cut::Emptied;
        }
        self.clip_faces();
        self.close_section(code);
        self.compact();
        Cut::Cut
    }

    /// Each face with an in vertex, clipped to the kept side; the others dropped. The edges
    /// the clipped faces leave in the plane go to `section`, reversed.
    fn clip_faces(&mut self) {
        self.remap.clear();
        self.next_verts.clear();
        self.next_on.clear();
        for (v, s) in self.verts.iter().zip(&self.side) {
            if *s == Side::Out {
                self.remap.push(u32::MAX);
            } else {
                self.remap.push(self.next_verts.len() as u32);
                self.next_verts.push(*v);
                self.next_on.push(*s == Side::On);
            }
        }
        self.crossing.clear();
        self.section.clear();
        self.next_start.clear();
        self.next_start.push(0);
        self.next_face_verts.clear();
        self.next_across.clear();
        for f in 0..self.across.len() {
            let (a, b) = (self.face_start[f] as usize, self.face_start[f + 1] as usize);
            if !self.face_verts[a..b]
                .iter()
                .any(|&v| self.side[v as usize] == Side::In)
            {
                continue;
            }
            let start = self.next_face_verts.len();
            for k in a..b {
                let v = self.face_verts[k];
                let w = self.face_verts[if k + 1 == b { a } else { k + 1 }];
                let (sv, sw) = (self.side[v as usize], self.side[w as usize]);
                if sv != Side::Out {
                    self.next_face_verts.push(self.remap[v as usize]);
                }
                if (sv == Side::In && sw == Side::Out) || (sv == Side::Out && sw == Side::In) {
                    let x = self.crossing_vertex(v, w);
                    self.next_face_verts.push(x);
                }
            }
            // The clipped face's edges with both ends in the plane bound the section,
            // which runs along them the other way.
            let m = self.next_face_verts.len() - start;
            for k in 0..m {
                let p = self.next_face_verts[start + k];
                let q = self.next_face_verts[start + (k + 1) % m];
                if self.next_on[p as usize] && self.next_on[q as usize] {
                    self.push_section_edge(q, p);
                }
            }
            self.next_start.push(self.next_face_verts.len() as u32);
            self.next_across.push(self.across[f]);
        }
    }

    /// The new vertex on the edge `v`–`w` (one in, one out), made once for both faces of
    /// the edge, from the lower index to the higher so that both get the same point.
    fn crossing_vertex(&mut self, v: u32, w: u32) -> u32 {
        let (a, b) = (v.min(w), v.max(w));
        if let Some(&(_, _, x)) = self.crossing.iter().find(|c| c.0 == a && c.1 == b) {
            return x;
        }
        let (sa, sb) = (self.dist[a as usize], self.dist[b as usize]);
        let (pa, pb) = (self.verts[a as usize], self.verts[b as usize]);
        let x = self.next_verts.len() as u32;
        self.next_verts.push(pa + (pb - pa) * (sa / (sa - sb)));
        self.next_on.push(true);
        self.crossing.push((a, b, x));
        x
    }

    /// Adds the section edge `p`→`q`, unless `q`→`p` is there: then the edge lies in the
    /// plane between two kept faces (the plane only grazes it) and bounds no section.
    fn push_section_edge(&mut self, p: u32, q: u32) {
        if let Some(k) = self.section.iter().position(|&(a, b)| a == q && b == p) {
            self.section.swap_remove(k);
        } else {
            self.section.push((p, q));
        }
    }

    /// The section's loops become faces tagged `code`. The section edges are the boundary
    /// of the clipped surface, so they close into loops (one, for a convex polytope,
    /// unless tolerance makes several); an edge that does not close (numerically
    /// impossible, kept as a guard) is dropped with its partial loop.
    fn close_section(&mut self, code: i64) {
        self.used.clear();
        self.used.resize(self.section.len(), false);
        for e in 0..self.section.len() {
            if self.used[e] {
                continue;
            }
            self.used[e] = true;
            let (first, mut cur) = self.section[e];
            let start = self.next_face_verts.len();
            self.next_face_verts.push(first);
            let mut closed = false;
            while self.next_face_verts.len() - start <= self.section.len() {
                if cur == first {
                    closed = true;
                    break;
                }
                let Some(k) =
                    (0..self.section.len()).find(|&k| !self.used[k] && self.section[k].0 == cur)
                else {
                    break;
                };
                self.used[k] = true;
                self.next_face_verts.push(cur);
                cur = self.section[k].1;
            }
            if closed && self.next_face_verts.len() - start >= 3 {
                self.next_start.push(self.next_face_verts.len() as u32);
                self.next_across.push(code);
            } else {
                self.next_face_verts.truncate(start);
            }
        }
    }

    /// Drops the kept vertices no face uses any more (on vertices whose faces were all
    /// dropped) and makes the new polytope the current one.
    fn compact(&mut self) {
        self.used.clear();
        self.used.resize(self.next_verts.len(), false);
        for &v in &self.next_face_verts {
            self.used[v as usize] = true;
        }
        if self.used.iter().any(|u| !u) {
            self.remap.clear();
            let mut kept = 0u32;
            for k in 0..self.next_verts.len() {
                if self.used[k] {
                    self.next_verts[kept as usize] = self.next_verts[k];
                    self.remap.push(kept);
                    kept += 1;
                } else {
                    self.remap.push(u32::MAX);
                }
            }
            self.next_verts.truncate(kept as usize);
            for v in &mut self.next_face_verts {
                *v = self.remap[*v as usize];
            }
        }
        std::mem::swap(&mut self.verts, &mut self.next_verts);
        std::mem::swap(&mut self.face_start, &mut self.next_start);
        std::mem::swap(&mut self.face_verts, &mut self.next_face_verts);
        std::mem::swap(&mut self.across, &mut self.next_across);
    }

    /// Face `f`'s area vector (outward, of length its area).
    pub fn area_vector(&self, f: usize) -> Vec3 {
        let face = self.face(f);
        let p0 = self.verts[face[0] as usize];
        let mut a = Vec3::zeros();
        for k in 1..face.len() - 1 {
            let (p, q) = (
                self.verts[face[k] as usize],
                self.verts[face[k + 1] as usize],
            );
            a += (p - p0).cross(&(q - p0));
        }
        a * 0.5
    }

    /// Whether face `f` comes within `r` of the origin: the nearest point of the (convex)
    /// polygon is the origin's projection when that lies inside it, else on an edge.
    pub fn face_meets_ball(&self, f: usize, r: f64) -> bool {
        let face = self.face(f);
        let a = self.area_vector(f);
        let n = a / a.norm();
        let foot = n * n.dot(&self.verts[face[0] as usize]);
        let mut inside = a.norm() > 0.0;
        let mut nearest2 = f64::INFINITY;
        for k in 0..face.len() {
            let p = self.verts[face[k] as usize];
            let q = self.verts[face[(k + 1) % face.len()] as usize];
            let e = q - p;
            inside &= e.cross(&(foot - p)).dot(&n) >= 0.0;
            let t = (-p.dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
            let t = if t.is_finite() { t } else { 0.0 };
            nearest2 = nearest2.min((p + e * t).norm_squared());
        }
        let nearest2 = if inside {
            foot.norm_squared()
        } else {
            nearest2
        };
        nearest2 <= r * r
    }

    /// The volume, by the divergence theorem: a third of the sum over faces of a face's
    /// area vector dotted with one of its points.
    pub fn volume(&self) -> f64 {
        (0..self.across.len())
            .map(|f| {
                self.area_vector(f)
                    .dot(&self.verts[self.face(f)[0] as usize])
            })
            .sum::<f64>()
            / 3.0
    }
}

/// Each edge of a closed polytope once, as `(a, b, f, g)`: its vertices `a < b`, the face
/// `f` whose cycle runs from `a` to `b` and the face `g` whose cycle runs back. `face(k)`
/// is face `k`'s vertex cycle, for `k` in `0..faces` (a [`Polytope`]'s or a
/// [`super::Cell`]'s).
pub fn edges<'a>(faces: usize, face: impl Fn(usize) -> &'a [u32]) -> Vec<(u32, u32, usize, usize)> {
    let mut directed: Vec<(u32, u32, usize)> = vec![];
    for f in 0..faces {
        let cycle = face(f);
        for (k, &a) in cycle.iter().enumerate() {
            directed.push((a, cycle[(k + 1) % cycle.len()], f));
        }
    }
    directed.sort_unstable();
    directed
        .iter()
        .filter(|e| e.0 < e.1)
        .filter_map(|&(a, b, f)| {
            let k = directed
                .binary_search_by(|e| (e.0, e.1).cmp(&(b, a)))
                .ok()?;
            Some((a, b, f, directed[k].2))
        })
        .collect()
}
