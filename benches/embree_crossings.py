#!/usr/bin/env python3
"""Times Embree 4 (through embreex) listing every sphere crossing of the primary rays of
foam's 3 000-bubble benchmark frame (BENCHMARKS.md, "The physical model, and peers").

    cargo run --release -p foam-optics --example dump_synthetic -- 3000 > out/bench/frame3000.json
    out/peers-venv/bin/python benches/embree_crossings.py out/bench/frame3000.json

The rays are foam's camera rays at 1 sample per pixel (through the pixel centres, as
foam_optics::camera builds them), 800x630. Each ray is intersected again and again, its
origin moved just past each sphere hit, until it meets the floor or leaves the scene: the
crossings foam's BVH hands its shader as sphere events (the floor stops both).

embreex exposes only triangle meshes (no Embree sphere or point geometry), so each bubble
is an icosphere of 20 * 4^subdivisions triangles scaled to its radius; a single
`intersect` per call (rtcIntersect1 in a loop over the rays, one thread per process), so
the rays are split between worker processes (as many as the machine has cores by
default), each with its own copy of the scene. Two times are reported: Embree's own
(the sum of the `run` calls, slowest worker) and the whole pass loop (with numpy moving
the ray origins and dropping finished rays). Building the scene is timed apart.
"""

import argparse
import json
import multiprocessing as mp
import os
import time

import numpy as np

# Past a hit, the ray starts again this far along it (scene units: bubble radii are about
# 0.04 in the 3 000-bubble frame; float32 positions near 1 resolve about 1e-7).
ADVANCE = 2e-5


def icosphere(subdivisions):
    """Unit sphere: vertices (V, 3) and triangles (F, 3), outward winding."""
    t = (1.0 + 5.0**0.5) / 2.0
    verts = [
        (-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0),
        (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
        (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1),
    ]
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11),
        (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6), (7, 1, 8),
        (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9),
        (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]
    verts = [np.array(v, dtype=np.float64) / np.linalg.norm(v) for v in verts]
    for _ in range(subdivisions):
        cache = {}

        def middle(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = middle(a, b), middle(b, c), middle(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(verts), np.array(faces, dtype=np.int64)


def camera_rays(cam):
    """foam's pinhole camera (foam_scene::Camera::frame, foam_optics::camera): one ray
    through each pixel centre, row-major from the top-left pixel."""
    eye = np.array(cam["position"], dtype=np.float64)
    forward = np.array(cam["look_at"]) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, cam["up"])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    w, h = cam["width"], cam["height"]
    tan_y = np.tan(np.radians(cam["fov_y_deg"]) / 2)
    tan_x = tan_y * w / h
    x = (np.arange(w) + 0.5) * (2 * tan_x / w) - tan_x
    y = tan_y - (np.arange(h) + 0.5) * (2 * tan_y / h)
    xx, yy = np.meshgrid(x, y)
    d = forward + xx[..., None] * right + yy[..., None] * up
    d = d.reshape(-1, 3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return eye, d


def build_mesh(frame, subdivisions, floor_half_size):
    unit_v, unit_f = icosphere(subdivisions)
    b = np.array(frame["bubbles"], dtype=np.float64)
    centres, radii = b[:, :3], b[:, 3]
    verts = (centres[:, None, :] + radii[:, None, None] * unit_v[None]).reshape(-1, 3)
    faces = (unit_f[None] + (np.arange(len(b)) * len(unit_v))[:, None, None]).reshape(-1, 3)
    floor = frame["floor"]
    if floor["normal"] != [0.0, 1.0, 0.0]:
        raise SystemExit("embree_crossings.py: expected the floor plane y = 0, normal +y")
    s, y = floor_half_size, floor["point"][1]
    first = len(verts)
    verts = np.vstack([verts, [[-s, y, -s], [s, y, -s], [s, y, s], [-s, y, s]]])
    faces = np.vstack([faces, [[first, first + 2, first + 1], [first, first + 3, first + 2]]])
    sphere_triangles = len(b) * len(unit_f)
    return verts.astype(np.float32), faces.astype(np.int32), sphere_triangles


def crossings(scene, eye, dirs, sphere_triangles):
    """Walks every ray through all its sphere crossings. Returns (crossings per ray,
    seconds inside Embree, seconds for the whole loop, passes)."""
    n = len(dirs)
    orig = np.repeat(eye[None].astype(np.float32), n, axis=0)
    dirs = dirs.astype(np.float32)
    count = np.zeros(n, dtype=np.int64)
    active = np.arange(n)
    in_embree = 0.0
    passes = 0
    t0 = time.perf_counter()
    while len(active):
        o, d = orig[active], dirs[active]
        t = time.perf_counter()
        hit = scene.run(o, d, output=1)
        in_embree += time.perf_counter() - t
        passes += 1
        prim, tfar = hit["primID"], hit["tfar"]
        on_sphere = (prim >= 0) & (prim < sphere_triangles)
        active = active[on_sphere]
        count[active] += 1
        orig[active] = o[on_sphere] + (tfar[on_sphere, None] + ADVANCE) * d[on_sphere]
    return count, in_embree, time.perf_counter() - t0, passes


def worker(frame_path, subdivisions, floor_half_size, share, parts, barrier, repeats, queue):
    """One process: its own scene, the rays `share` of `parts` (every parts-th row), timed
    after a barrier so that all workers run together; puts its results on `queue`."""
    from embreex.mesh_construction import TriangleMesh
    from embreex.rtcore_scene import EmbreeScene

    with open(frame_path) as f:
        frame = json.load(f)
    t = time.perf_counter()
    verts, faces, sphere_triangles = build_mesh(frame, subdivisions, floor_half_size)
    # Embree's default scene flags (embreex would otherwise ask for robust traversal,
    # slower and here giving the same crossings).
    scene = EmbreeScene(robust=False)
    TriangleMesh(scene, verts, faces)
    eye, dirs = camera_rays(frame["camera"])
    dirs = dirs[share::parts]
    # The first run commits the scene (builds Embree's BVH).
    scene.run(eye[None].astype(np.float32), dirs[:1].astype(np.float32))
    build_s = time.perf_counter() - t
    results = []
    for _ in range(repeats):
        barrier.wait()
        start = time.perf_counter()
        count, in_embree, loop_s, passes = crossings(scene, eye, dirs, sphere_triangles)
        results.append((start, start + loop_s, in_embree, passes))
    queue.put((share, (build_s, int(count.sum()), len(dirs), len(faces), results)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("frame", help="JSON written by the dump_synthetic example")
    ap.add_argument(
        "--subdivisions", type=int, default=3, help="icosphere level (3: 1280 triangles a sphere)"
    )
    ap.add_argument("--processes", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--repeats", type=int, default=3, help="timed walks; the best is reported")
    ap.add_argument("--floor-half-size", type=float, default=100.0)
    args = ap.parse_args()

    parts = args.processes
    ctx = mp.get_context("fork")
    barrier = ctx.Barrier(parts)
    queue = ctx.Queue()
    procs = [
        ctx.Process(
            target=worker,
            args=(args.frame, args.subdivisions, args.floor_half_size, k, parts, barrier,
                  args.repeats, queue),
        )
        for k in range(parts)
    ]
    for p in procs:
        p.start()
    # A worker that dies never puts its result: wait a bounded time, then check them.
    out = [queue.get(timeout=3600) for _ in procs]
    for p in procs:
        p.join()
        if p.exitcode != 0:
            raise SystemExit(f"embree_crossings.py: a worker failed (exit code {p.exitcode})")
    out = [o for _, o in sorted(out)]
    build_s = max(o[0] for o in out)
    total_crossings = sum(o[1] for o in out)
    rays = sum(o[2] for o in out)
    triangles = out[0][3]
    walls, embrees = [], []
    for r in range(args.repeats):
        runs = [o[4][r] for o in out]
        walls.append(max(e for _, e, _, _ in runs) - min(s for s, _, _, _ in runs))
        embrees.append(max(t for _, _, t, _ in runs))
    passes = max(o[4][0][3] for o in out)
    print(
        f"embreex (Embree 4) triangles, icosphere level {args.subdivisions} "
        f"({triangles - 2} sphere triangles + 2 floor), {parts} processes, {rays} rays"
    )
    print(f"scene build + commit (slowest process): {build_s:.3f} s")
    print(f"crossings: {total_crossings} ({total_crossings / rays:.2f} per ray), {passes} passes")
    print("Embree time (slowest process): " + ", ".join(f"{t:.3f}" for t in embrees) + " s")
    print("whole loop (wall): " + ", ".join(f"{t:.3f}" for t in walls) + " s")
    best_e, best_w = min(embrees), min(walls)
    print(
        f"best: Embree {best_e:.3f} s ({total_crossings / best_e:.3e} crossings/s), "
        f"whole loop {best_w:.3f} s"
    )


if __name__ == "__main__":
    main()
