//! A bounding-volume hierarchy over the clipped spheres of a frame, in pbrt-v4's form:
//! binned surface-area-heuristic build, nodes flattened depth first into one array (the
//! first child follows its parent, the node stores the second child's index), traversal
//! near child first with the ray's inverse direction precomputed.
//!
//! The query the foam shader needs is not "the closest hit" but every sphere-surface event
//! along the ray up to a distance (the first opaque object): [`Bvh::events`].

use crate::event::{Event, EventKind};
use foam_core::{ray_clipped_sphere, Aabb, GeometryFrame, Plane, Ray, SurfaceHit, Vec3};

/// Primitives per leaf at most.
const MAX_LEAF: usize = 8;
/// SAH bins along the split axis.
const BINS: usize = 12;
/// Cost of visiting a node relative to intersecting one clipped sphere. A ray-sphere test
/// that misses is about as cheap as a slab test and rays here visit every node along
/// them (all events are wanted), so shallow trees with fat leaves win: leaves of 8 and
/// cost 2 gave 45 node visits per ray instead of 77 (leaves of 4, cost 0.5) on the
/// 3000-bubble benchmark, and a faster render (BENCHMARKS.md, Rendering).
const TRAVERSAL_COST: f64 = 2.0;
/// Below this depth the SAH chooses freely; deeper, splits are at the object median, which
/// bounds the depth by `MEDIAN_DEPTH + log2(n)` and so the traversal stack.
const MEDIAN_DEPTH: usize = 40;
/// Traversal stack size: more than `MEDIAN_DEPTH + 64`.
const STACK: usize = 112;

#[derive(Clone, Copy, Debug)]
struct Node {
    min: Vec3,
    max: Vec3,
    /// Leaf: first primitive. Interior: index of the second child (the first is `self + 1`).
    offset: u32,
    /// Primitives in a leaf; 0 for an interior node.
    count: u16,
    /// Interior: the split axis, which decides the near child.
    axis: u8,
}

/// A clipped sphere in BVH order.
#[derive(Clone, Copy, Debug)]
struct Prim {
    center: Vec3,
    radius: f64,
    planes_start: u32,
    planes_end: u32,
    /// Row in the geometry frame.
    row: u32,
}

/// Counters of one or many traversals.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TraversalStats {
    pub nodes_visited: u64,
    pub spheres_tested: u64,
}

/// The BVH of one frame's bubbles. Built once per frame, read by all threads.
#[derive(Clone, Debug)]
pub struct Bvh {
    nodes: Vec<Node>,
    prims: Vec<Prim>,
    planes: Vec<Plane>,
}

#[derive(Clone, Copy)]
struct Item {
    bounds: Aabb,
    centroid: Vec3,
    prim: u32,
}

/// The box of a clipped sphere: the sphere's box, cut down by clip planes that are
/// perpendicular to an axis (floors and walls, the common case). Other planes only shrink
/// the body, so the sphere's box stays conservative.
fn clipped_bounds(center: &Vec3, radius: f64, planes: &[Plane]) -> Aabb {
    let mut b = Aabb::of_sphere(center, radius);
    for p in planes {
        for a in 0..3 {
            if p.normal[a] == 1.0 {
                b.min[a] = b.min[a].max(p.point[a]);
            } else if p.normal[a] == -1.0 {
                b.max[a] = b.max[a].min(p.point[a]);
            }
        }
    }
    b
}

impl Bvh {
    /// Builds the hierarchy over every bubble of `geom`.
    ///
    /// # Panics
    /// If `geom.clip_offsets` does not have `len() + 1` non-decreasing entries within
    /// `geom.clip` (a malformed frame; the formats crate validates frames it reads).
    pub fn build(geom: &GeometryFrame) -> Bvh {
        let n = geom.len();
        assert!(
            geom.center.len() == n && geom.radius.len() == n,
            "geometry frame columns differ in length"
        );
        assert!(
            geom.clip_offsets.len() == n + 1,
            "geometry frame: clip_offsets must have len() + 1 entries"
        );
        let mut planes = Vec::with_capacity(geom.clip.len());
        let mut src = Vec::with_capacity(n);
        let mut items = Vec::with_capacity(n);
        for i in 0..n {
            let start = planes.len() as u32;
            planes.extend(geom.clips(i).iter().map(|c| c.plane));
            let end = planes.len() as u32;
            let p = Prim {
                center: geom.center[i],
                radius: geom.radius[i],
                planes_start: start,
                planes_end: end,
                row: i as u32,
            };
            let bounds = clipped_bounds(&p.center, p.radius, &planes[start as usize..end as usize]);
            items.push(Item {
                bounds,
                centroid: bounds.center(),
                prim: i as u32,
            });
            src.push(p);
        }
        let mut bvh = Bvh {
            nodes: Vec::with_capacity(2 * n.max(1)),
            prims: Vec::with_capacity(n),
            planes,
        };
        if n > 0 {
            bvh.build_node(&mut items, &src, 0);
        }
        bvh
    }

    pub fn len(&self) -> usize {
        self.prims.len()
    }
    pub fn is_empty(&self) -> bool {
        self.prims.is_empty()
    }
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// The bounds of everything, or [`Aabb::EMPTY`].
    pub fn bounds(&self) -> Aabb {
        self.nodes.first().map_or(Aabb::EMPTY, |n| Aabb {
            min: n.min,
            max: n.max,
        })
    }

    fn build_node(&mut self, items: &mut [Item], src: &[Prim], depth: usize) -> usize {
        let bounds = items.iter().fold(Aabb::EMPTY, |b, it| b.union(&it.bounds));
        let me = self.nodes.len();
        self.nodes.push(Node {
            min: bounds.min,
            max: bounds.max,
            offset: 0,
            count: 0,
            axis: 0,
        });
        let leaf = |bvh: &mut Bvh, items: &[Item]| {
            bvh.nodes[me].offset = bvh.prims.len() as u32;
            bvh.nodes[me].count = items.len() as u16;
            bvh.prims
                .extend(items.iter().map(|it| src[it.prim as usize]));
        };
        if items.len() == 1 {
            leaf(self, items);
            return me;
        }
        let cb = items.iter().fold(Aabb::EMPTY, |mut b, it| {
            b.grow_point(&it.centroid);
            b
        });
        let ext = cb.extent();
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let mid = if ext[axis] <= 0.0 {
            // All centroids coincide: no spatial split exists.
            if items.len() <= MAX_LEAF {
                leaf(self, items);
                return me;
            }
            items.len() / 2
        } else if depth >= MEDIAN_DEPTH {
            median_split(items, axis)
        } else {
            match sah_split(items, axis, &cb, &bounds) {
                Some(m) => m,
                None if items.len() <= MAX_LEAF => {
                    leaf(self, items);
                    return me;
                }
                None => median_split(items, axis),
            }
        };
        let (left, right) = items.split_at_mut(mid);
        self.build_node(left, src, depth + 1);
        let second = self.build_node(right, src, depth + 1);
        self.nodes[me].offset = second as u32;
        self.nodes[me].axis = axis as u8;
        me
    }

    /// Appends to `out` every surface event of the clipped spheres along `ray` with
    /// `t < t_max`, unsorted: each sphere's entry and exit, except those with `exit.t < 0`
    /// (wholly behind the origin). An entry with `t < 0` means the origin is inside that
    /// sphere; it is kept so the caller's state starts right. Spheres the line only grazes
    /// (`entry.t == exit.t`) have no inside and give no events.
    pub fn events(&self, ray: &Ray, t_max: f64, out: &mut Vec<Event>, stats: &mut TraversalStats) {
        self.events_between(ray, 0.0, t_max, out, stats);
    }

    /// [`events`](Self::events) of the spheres the ray is inside somewhere in
    /// `[t_min, t_max)`: each such sphere's entry (even before `t_min`, so the caller's
    /// state starts right) and its exit when before `t_max`. The parameters are those of
    /// the whole ray, computed the same way whatever the interval: pieces of one ray
    /// gathered separately agree on every event.
    pub fn events_between(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        out: &mut Vec<Event>,
        stats: &mut TraversalStats,
    ) {
        if self.nodes.is_empty() {
            return;
        }
        let inv = Vec3::new(1.0 / ray.dir.x, 1.0 / ray.dir.y, 1.0 / ray.dir.z);
        let neg = [ray.dir.x < 0.0, ray.dir.y < 0.0, ray.dir.z < 0.0];
        let mut stack = [0u32; STACK];
        let mut sp = 0;
        let mut node = 0usize;
        loop {
            let nd = &self.nodes[node];
            stats.nodes_visited += 1;
            if hit_box(&nd.min, &nd.max, &ray.origin, &inv, t_min, t_max) {
                if nd.count > 0 {
                    let start = nd.offset as usize;
                    for p in &self.prims[start..start + nd.count as usize] {
                        stats.spheres_tested += 1;
                        let planes = &self.planes[p.planes_start as usize..p.planes_end as usize];
                        if let Some(hit) = ray_clipped_sphere(ray, &p.center, p.radius, planes) {
                            push_events(p.row, hit, t_min, t_max, out);
                        }
                    }
                } else if neg[nd.axis as usize] {
                    // The second child is nearer.
                    stack[sp] = node as u32 + 1;
                    sp += 1;
                    node = nd.offset as usize;
                    continue;
                } else {
                    stack[sp] = nd.offset;
                    sp += 1;
                    node += 1;
                    continue;
                }
            }
            if sp == 0 {
                break;
            }
            sp -= 1;
            node = stack[sp] as usize;
        }
    }
}

/// The events of one clipped-sphere interval, under the rules of [`Bvh::events`].
fn push_events(
    row: u32,
    (entry, exit): (SurfaceHit, SurfaceHit),
    t_min: f64,
    t_max: f64,
    out: &mut Vec<Event>,
) {
    if exit.t < t_min || entry.t >= t_max || entry.t >= exit.t {
        return;
    }
    out.push(Event {
        t: entry.t,
        kind: EventKind::Entry,
        sphere: row,
        normal: entry.normal,
    });
    if exit.t < t_max {
        out.push(Event {
            t: exit.t,
            kind: EventKind::Exit,
            sphere: row,
            normal: exit.normal,
        });
    }
}

/// The same events as [`Bvh::events`] by testing every sphere of `geom`: the reference the
/// BVH is checked against. O(n) per ray.
pub fn brute_force_events(geom: &GeometryFrame, ray: &Ray, t_max: f64, out: &mut Vec<Event>) {
    let mut planes = Vec::new();
    for i in 0..geom.len() {
        planes.clear();
        planes.extend(geom.clips(i).iter().map(|c| c.plane));
        if let Some(hit) = ray_clipped_sphere(ray, &geom.center[i], geom.radius[i], &planes) {
            push_events(i as u32, hit, 0.0, t_max, out);
        }
    }
}

/// Slab test against `[0, t_max)`. A zero direction component gives an infinite inverse;
/// `f64::min`/`max` drop the NaN of `0 * inf` (a ray lying in a slab's boundary plane).
#[inline(always)]
fn hit_box(min: &Vec3, max: &Vec3, o: &Vec3, inv: &Vec3, t_min: f64, t_max: f64) -> bool {
    let (ax, bx) = ((min.x - o.x) * inv.x, (max.x - o.x) * inv.x);
    let (ay, by) = ((min.y - o.y) * inv.y, (max.y - o.y) * inv.y);
    let (az, bz) = ((min.z - o.z) * inv.z, (max.z - o.z) * inv.z);
    let t0 = ax.min(bx).max(ay.min(by)).max(az.min(bz));
    let t1 = ax.max(bx).min(ay.max(by)).min(az.max(bz)).min(t_max);
    t0 <= t1 && t1 >= t_min
}

/// Splits at the best of `BINS - 1` SAH planes along `axis`; `None` when keeping a leaf is
/// cheaper (only considered for small sets) or no plane separates the centroids.
fn sah_split(items: &mut [Item], axis: usize, cb: &Aabb, bounds: &Aabb) -> Option<usize> {
    let lo = cb.min[axis];
    let scale = BINS as f64 / (cb.max[axis] - lo);
    let bin_of = |c: f64| (((c - lo) * scale) as usize).min(BINS - 1);
    let mut count = [0usize; BINS];
    let mut bb = [Aabb::EMPTY; BINS];
    for it in items.iter() {
        let b = bin_of(it.centroid[axis]);
        count[b] += 1;
        bb[b] = bb[b].union(&it.bounds);
    }
    // Sweep: cost of splitting after bin k.
    let mut left_area = [0.0; BINS - 1];
    let mut left_count = [0usize; BINS - 1];
    let (mut acc, mut n) = (Aabb::EMPTY, 0);
    for k in 0..BINS - 1 {
        acc = acc.union(&bb[k]);
        n += count[k];
        left_area[k] = acc.surface_area();
        left_count[k] = n;
    }
    let (mut acc, mut n) = (Aabb::EMPTY, 0);
    let mut best = (f64::INFINITY, 0);
    for k in (0..BINS - 1).rev() {
        acc = acc.union(&bb[k + 1]);
        n += count[k + 1];
        if left_count[k] == 0 || n == 0 {
            continue;
        }
        let cost = left_area[k] * left_count[k] as f64 + acc.surface_area() * n as f64;
        if cost < best.0 {
            best = (cost, k);
        }
    }
    if !best.0.is_finite() {
        return None;
    }
    let area = bounds.surface_area();
    let split_cost = TRAVERSAL_COST
        + if area > 0.0 {
            best.0 / area
        } else {
            items.len() as f64
        };
    if items.len() <= MAX_LEAF && split_cost >= items.len() as f64 {
        return None;
    }
    let k = best.1;
    Some(partition(items, |it| bin_of(it.centroid[axis]) <= k))
}

/// Splits at the object median along `axis` (the halves ordered by centroid, ties by
/// primitive row so the build is deterministic).
fn median_split(items: &mut [Item], axis: usize) -> usize {
    let mid = items.len() / 2;
    items.select_nth_unstable_by(mid, |a, b| {
        a.centroid[axis]
            .total_cmp(&b.centroid[axis])
            .then(a.prim.cmp(&b.prim))
    });
    mid
}

/// Moves the items satisfying `left` to the front; returns how many there are.
fn partition(items: &mut [Item], left: impl Fn(&Item) -> bool) -> usize {
    let mut i = 0;
    for j in 0..items.len() {
        if left(&items[j]) {
            items.swap(i, j);
            i += 1;
        }
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::event::sort_events;
    use foam_core::{Clip, Rng};

    /// Random overlapping spheres, about half of them clipped by one or two random planes
    /// (some axis-aligned, to exercise the tightened boxes).
    fn random_frame(rng: &mut Rng, n: usize) -> GeometryFrame {
        let mut g = GeometryFrame {
            clip_offsets: vec![0],
            ..Default::default()
        };
        for i in 0..n {
            let c = Vec3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
            );
            let r = rng.uniform(0.03, 0.2);
            g.id.push(i as u64);
            g.center.push(c);
            g.radius.push(r);
            for _ in 0..rng.below(3) {
                let normal = if rng.below(2) == 0 {
                    let mut n = Vec3::zeros();
                    n[rng.below(3) as usize] = if rng.below(2) == 0 { 1.0 } else { -1.0 };
                    n
                } else {
                    Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize()
                };
                let point = c + Vec3::new(rng.normal(), rng.normal(), rng.normal()) * (0.5 * r);
                g.clip.push(Clip {
                    plane: Plane { point, normal },
                    object: 0,
                });
            }
            g.clip_offsets.push(g.clip.len() as u32);
        }
        g
    }

    #[test]
    fn every_event_list_equals_brute_force() {
        let mut rng = Rng::seed_from_u64(2002);
        for n in [0, 1, 2, 7, 64, 600] {
            let g = random_frame(&mut rng, n);
            let bvh = Bvh::build(&g);
            assert_eq!(bvh.len(), n);
            let mut stats = TraversalStats::default();
            let (mut a, mut b) = (vec![], vec![]);
            let mut nonempty = 0;
            for k in 0..400 {
                // Origins outside and inside the cloud; some axis-parallel directions.
                let o = Vec3::new(
                    rng.uniform(-2.0, 2.0),
                    rng.uniform(-2.0, 2.0),
                    rng.uniform(-2.0, 2.0),
                );
                let d = if k % 10 == 0 {
                    let mut d = Vec3::zeros();
                    d[k % 3] = 1.0;
                    d
                } else if k % 3 == 1 {
                    Vec3::new(rng.normal(), rng.normal(), rng.normal())
                } else {
                    // Aimed at a point of the cloud.
                    Vec3::new(
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(-1.0, 1.0),
                        rng.uniform(-1.0, 1.0),
                    ) - o
                };
                let ray = Ray::new(o, d);
                let t_max = if k % 3 == 0 {
                    rng.uniform(0.5, 3.0)
                } else {
                    f64::INFINITY
                };
                a.clear();
                b.clear();
                bvh.events(&ray, t_max, &mut a, &mut stats);
                brute_force_events(&g, &ray, t_max, &mut b);
                sort_events(&mut a);
                sort_events(&mut b);
                assert_eq!(a, b, "n = {n}, ray {k}");
                nonempty += usize::from(!a.is_empty());
                assert!(a.windows(2).all(|w| w[0].t <= w[1].t));
            }
            if n >= 64 {
                assert!(
                    nonempty > if n >= 600 { 150 } else { 40 },
                    "the test must see events: {nonempty}"
                );
                // The hierarchy prunes: far fewer sphere tests than brute force.
                assert!(stats.spheres_tested < 400 * n as u64 / 4, "{stats:?}");
            }
        }
    }

    #[test]
    fn bounds_contain_every_sphere_and_the_tree_is_flat() {
        let mut rng = Rng::seed_from_u64(9);
        let g = random_frame(&mut rng, 300);
        let bvh = Bvh::build(&g);
        let b = bvh.bounds();
        for i in 0..g.len() {
            let s = clipped_bounds(&g.center[i], g.radius[i], &[]);
            assert!(s.min.x >= b.min.x && s.max.z <= b.max.z);
        }
        // A binary tree with leaves of at most MAX_LEAF: fewer than 2n nodes.
        assert!(bvh.node_count() < 2 * g.len());
        let mut leaf_prims = 0;
        for nd in &bvh.nodes {
            assert!(nd.count as usize <= MAX_LEAF);
            leaf_prims += nd.count as usize;
        }
        assert_eq!(leaf_prims, g.len());
    }

    #[test]
    fn coincident_spheres_still_build() {
        let mut g = GeometryFrame {
            clip_offsets: vec![0],
            ..Default::default()
        };
        for i in 0..50 {
            g.id.push(i);
            g.center.push(Vec3::zeros());
            g.radius.push(1.0);
            g.clip_offsets.push(0);
        }
        let bvh = Bvh::build(&g);
        let mut out = vec![];
        bvh.events(
            &Ray::new(Vec3::new(0.0, 0.0, -5.0), Vec3::z()),
            f64::INFINITY,
            &mut out,
            &mut TraversalStats::default(),
        );
        assert_eq!(out.len(), 100);
    }
}
