#!/usr/bin/env python3
"""Reads foam-export's films mesh (`--geom FILE --films OUT`) with Pixar's own USD reader
(usd-core's pxr) and an independent PLY reader (plyfile), and checks it against the geometry
file it was made from (read with pyarrow) as docs/films.md says.

Usage: check_films.py BIN_DIR SCENE.toml VIEW.toml
Simulates SCENE with BIN_DIR/foam-sim, makes geometry of every frame with BIN_DIR/foam-geom,
exports each frame's films as .usda and .ply with BIN_DIR/foam-export, and checks, in both:
the stage's metres and up axis and its two prims (a Mesh and a Points), the counts (as many
faces as the geometry's `stats` count films, each pair of bubbles that list each other in
`neighbours` once), every face's bubble_a < bubble_b a film pair, every face on the power
plane of its two bubbles (|x - c_a|² - R_a² = |x - c_b|² - R_b², to 1e-9 of R_a² in the PLY's
doubles, to float32 rounding in USD's float points) and inside both balls, wound about the
normal from bubble_a toward bubble_b and convex; the bubbles' centres, diameters and ids;
USD's validators (which find a mistyped attribute); the same bytes for 1 and 3 threads. Each mesh check is run on
mutated copies too, and must fail there. Prints 'N passed, N failed'.
"""
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import plyfile
import pyarrow.parquet as pq
from pxr import Usd, UsdGeom, UsdValidation

from checks import check, finish

# The code of the open-surface bound in `neighbours`.
OPEN = -(2**63)
# float32's relative rounding.
F32 = 2.0**-24


class Geometry:
    """One foam.geometry/1 frame: ids, centres, radii, neighbour lists, stats."""

    def __init__(self, path):
        table = pq.read_table(path)
        self.meta = json.loads(pq.ParquetFile(path).metadata.metadata[b"foam"])
        self.ids = np.array(table.column("id").to_pylist(), dtype=np.int64)
        self.center = np.stack([table.column(a).to_numpy() for a in "xyz"], axis=1)
        self.radius = table.column("radius").to_numpy()
        self.row = {int(i): k for k, i in enumerate(self.ids)}
        self.neighbours = table.column("neighbours").to_pylist()
        self.pairs = sorted(
            (int(a), int(b))
            for a, nb in zip(self.ids, self.neighbours)
            for b in nb
            if b > a and int(a) in self.neighbours[self.row[b]]
        )


class Mesh:
    """A films mesh as read: points (n, 3), per-face vertex indices, and the two ids."""

    def __init__(self, points, faces, a, b):
        self.points = np.asarray(points, dtype=np.float64)
        self.faces = [list(f) for f in faces]
        self.a = [int(x) for x in a]
        self.b = [int(x) for x in b]


def mesh_faults(g, m, plane_tol):
    """What is wrong with mesh `m` for geometry `g`, by kind (an empty dict when nothing):
    `count`, `pair`, `once`, `plane`, `ball`, `winding`. `plane_tol(x, ca, cb)` is the
    tolerance of a point's power difference."""
    faults = {}

    def fault(kind, what):
        faults.setdefault(kind, what)

    if len(m.faces) != g.meta["stats"]["films"] or len(m.faces) != len(g.pairs):
        fault("count", (len(m.faces), g.meta["stats"]["films"], len(g.pairs)))
    pairs = list(zip(m.a, m.b))
    if sorted(pairs) != sorted(set(pairs)):
        fault("once", "a pair twice")
    film = set(g.pairs)
    for k, (a, b, face) in enumerate(zip(m.a, m.b, m.faces)):
        if (a, b) not in film:
            fault("pair", (k, a, b))
            continue
        ia, ib = g.row[a], g.row[b]
        ca, cb, ra, rb = g.center[ia], g.center[ib], g.radius[ia], g.radius[ib]
        x = m.points[face]
        pa = np.sum((x - ca) ** 2, axis=1) - ra * ra
        pb = np.sum((x - cb) ** 2, axis=1) - rb * rb
        if np.any(np.abs(pa - pb) > plane_tol(x, ca, cb) + 1e-9 * ra * ra):
            fault("plane", (k, a, b, float(np.max(np.abs(pa - pb)))))
        tol = plane_tol(x, ca, cb) + 1e-9 * np.maximum(ra, rb) ** 2
        if np.any(pa > tol) or np.any(pb > tol):
            fault("ball", (k, a, b, float(max(pa.max(), pb.max()))))
        # Every corner turns left about the normal from a to b (convex, counter-clockwise),
        # to the rounding of the points.
        n = cb - ca
        e = np.roll(x, -1, axis=0) - x
        turn = np.cross(e, np.roll(e, -1, axis=0)) @ n
        if np.any(turn < -1e-6 * np.linalg.norm(n) * ra * ra) or turn.sum() <= 0:
            fault("winding", (k, a, b, float(turn.min())))
    return faults


def mutants(g, m, shift):
    """Copies of `m`, each broken in one way, with the fault it must show; `shift` is how
    far off its plane one point is moved, in radii."""
    k = len(m.faces) // 2
    a, b = m.a[k], m.b[k]
    ia, ib = g.row[a], g.row[b]
    n = (g.center[ib] - g.center[ia]) / np.linalg.norm(g.center[ib] - g.center[ia])
    r = g.radius[ia]

    def copy():
        return Mesh(m.points.copy(), [list(f) for f in m.faces], list(m.a), list(m.b))

    off_plane = copy()
    off_plane.points[m.faces[k][0]] += shift * r * n
    # Along the plane, away from the circle's centre, past both balls.
    outside = copy()
    x = outside.points[m.faces[k]]
    centroid = x.mean(axis=0)
    v = x[0] - centroid
    outside.points[m.faces[k][0]] = centroid + v * (3.0 * r / np.linalg.norm(v))
    reversed_ = copy()
    reversed_.faces[k] = reversed_.faces[k][::-1]
    twice = copy()
    twice.faces.append(m.faces[k])
    twice.a.append(a)
    twice.b.append(b)
    twice.faces.pop(0)
    twice.a.pop(0)
    twice.b.pop(0)
    not_film = copy()
    not_film.b[k] = next(int(i) for i in g.ids if int(i) > a and (a, int(i)) not in set(g.pairs))
    dropped = copy()
    dropped.faces.pop()
    dropped.a.pop()
    dropped.b.pop()
    return [
        ("a point off the plane", off_plane, "plane"),
        ("a point outside the balls", outside, "ball"),
        ("a face wound the other way", reversed_, "winding"),
        ("a film twice", twice, "once"),
        ("a pair that is no film", not_film, "pair"),
        ("a film left out", dropped, "count"),
    ]


def ply_mesh(path):
    d = plyfile.PlyData.read(str(path))
    assert d.text is False and d.byte_order == "<", (path, d.text, d.byte_order)
    vertex, face = d["vertex"], d["face"]
    assert [p.name for p in vertex.properties] == ["x", "y", "z"], vertex.properties
    assert all(vertex[c].dtype == np.float64 for c in "xyz"), vertex.data.dtype
    assert [p.name for p in face.properties] == ["vertex_indices", "bubble_a", "bubble_b"]
    points = np.stack([vertex[c] for c in "xyz"], axis=1)
    return Mesh(points, face["vertex_indices"], face["bubble_a"], face["bubble_b"])


def usd_mesh(path):
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert stage.GetDefaultPrim().GetPath() == "/foam"
    prim = stage.GetPrimAtPath("/foam/films")
    assert prim.IsA(UsdGeom.Mesh), prim
    mesh = UsdGeom.Mesh(prim)
    points = np.array(mesh.GetPointsAttr().Get(), dtype=np.float64)
    counts = list(mesh.GetFaceVertexCountsAttr().Get())
    indices = list(mesh.GetFaceVertexIndicesAttr().Get())
    assert sum(counts) == len(indices), (sum(counts), len(indices))
    starts = np.concatenate([[0], np.cumsum(counts)])
    faces = [indices[starts[k] : starts[k + 1]] for k in range(len(counts))]
    assert mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.rightHanded
    ids = {}
    for name in ["bubble_a", "bubble_b"]:
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
        assert pv and pv.GetInterpolation() == UsdGeom.Tokens.uniform, name
        assert str(pv.GetTypeName()) == "int[]", pv.GetTypeName()
        ids[name] = list(pv.Get())
        assert len(ids[name]) == len(counts), name
    return stage, Mesh(points, faces, ids["bubble_a"], ids["bubble_b"])


def plane_tol_f64(x, ca, cb):
    return 0.0


def plane_tol_f32(x, ca, cb):
    """The power difference's error from points rounded to float32: 2 |dx| (|x - c_a| +
    |x - c_b|), |dx| up to sqrt(3) F32 |x| (each coordinate rounded)."""
    dx = 2.0 * np.sqrt(3.0) * F32 * np.linalg.norm(x, axis=1)
    return 2.0 * dx * (np.linalg.norm(x - ca, axis=1) + np.linalg.norm(x - cb, axis=1))


def main():
    bin_dir, scene, view = (Path(a) for a in sys.argv[1:4])
    out = Path(tempfile.mkdtemp(prefix="foam-check-films-"))
    subprocess.run([bin_dir / "foam-sim", "--scene", scene, "--out", out / "sim", "--quiet"], check=True)
    meta = json.loads(pq.ParquetFile(out / "sim" / "bubbles.parquet").metadata.metadata[b"foam"])
    last = meta["frames"][-1]["frame"]
    subprocess.run(
        [bin_dir / "foam-geom", "--sim", out / "sim", "--view", view, "--frames", f"0..{last}",
         "--out", out / "geom", "--quiet"],
        check=True,
    )
    files = sorted((out / "geom").glob("*.parquet"))
    frames = []
    for p in files:
        g = Geometry(p)
        ply, usda = out / f"{p.stem}.ply", out / f"{p.stem}.usda"
        for o, threads in [(ply, "3"), (usda, "3"), (out / "t1.ply", "1"), (out / "t1.usda", "1")]:
            subprocess.run(
                [bin_dir / "foam-export", "--geom", p, "--films", o, "--threads", threads],
                check=True,
                capture_output=True,
            )
        same = (ply.read_bytes() == (out / "t1.ply").read_bytes(),
                usda.read_bytes() == (out / "t1.usda").read_bytes())
        frames.append((p, g, ply, usda, same))
    films = sum(len(g.pairs) for _, g, _, _, _ in frames)
    print(f"{len(frames)} frames, {films} films")

    def there_are_films_to_check():
        assert films > 1000 and all(g.pairs for _, g, _, _, _ in frames[1:]), films

    def the_same_bytes_for_1_and_3_threads():
        assert all(s == (True, True) for *_, s in frames), [(p.name, s) for p, *_, s in frames]

    def usd_stage_mesh_and_points():
        for p, g, _, usda, _ in frames:
            stage, m = usd_mesh(usda)
            faults = mesh_faults(g, m, plane_tol_f32)
            assert not faults, (usda, faults)
            prim = stage.GetPrimAtPath("/foam/bubbles")
            assert prim.IsA(UsdGeom.Points), prim
            pts = UsdGeom.Points(prim)
            assert list(pts.GetIdsAttr().Get()) == list(g.ids), usda
            centres = np.array(pts.GetPointsAttr().Get(), dtype=np.float64)
            assert np.array_equal(centres, g.center.astype(np.float32).astype(np.float64)), usda
            widths = np.array(pts.GetWidthsAttr().Get(), dtype=np.float64)
            assert np.array_equal(widths, (2.0 * g.radius).astype(np.float32)), "diameters"
            assert pts.GetWidthsInterpolation() == UsdGeom.Tokens.vertex
            # A geometry file holds no velocities: none authored.
            assert not pts.GetVelocitiesAttr().HasAuthoredValue(), usda

    def usd_validators_find_nothing_and_would_find_a_mistyped_attribute():
        ctx = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
        for _, _, _, usda, _ in frames[-2:]:
            errors = ctx.Validate(Usd.Stage.Open(str(usda)))
            assert not errors, [e.GetMessage() for e in errors]
        bad = out / "mistyped.usda"
        bad.write_text(frames[-1][3].read_text().replace("point3f[] points", "double3[] points", 1))
        errors = ctx.Validate(Usd.Stage.Open(str(bad)))
        assert any("points" in e.GetMessage() for e in errors), [e.GetMessage() for e in errors]

    def ply_mesh_in_doubles():
        for _, g, ply, _, _ in frames:
            faults = mesh_faults(g, ply_mesh(ply), plane_tol_f64)
            assert not faults, (ply, faults)

    def ply_and_usd_hold_the_same_films():
        for _, _, ply, usda, _ in frames:
            a, (_, b) = ply_mesh(ply), usd_mesh(usda)
            assert (a.a, a.b, a.faces) == (b.a, b.b, b.faces), ply
            assert np.array_equal(a.points.astype(np.float32), b.points.astype(np.float32)), ply

    def every_mesh_check_fails_on_a_broken_mesh():
        p, g, ply, _, _ = frames[-1]
        m = ply_mesh(ply)
        for what, bad, kind in mutants(g, m, 1e-8):
            faults = mesh_faults(g, bad, plane_tol_f64)
            assert kind in faults, (what, faults)
        for what, bad, kind in mutants(g, m, 1e-4):
            bad.points = bad.points.astype(np.float32).astype(np.float64)
            faults = mesh_faults(g, bad, plane_tol_f32)
            assert kind in faults, (what, "float32", faults)

    check("there are films to check", there_are_films_to_check)
    check("the same bytes for 1 and 3 threads", the_same_bytes_for_1_and_3_threads)
    check("USD (pxr): stage, films mesh and bubble points", usd_stage_mesh_and_points)
    check("USD validators find nothing", usd_validators_find_nothing_and_would_find_a_mistyped_attribute)
    check("PLY (plyfile): the films mesh in doubles", ply_mesh_in_doubles)
    check("PLY and USD hold the same films", ply_and_usd_hold_the_same_films)
    check("every mesh check fails on a broken mesh", every_mesh_check_fails_on_a_broken_mesh)
    finish()


if __name__ == "__main__":
    main()
