#!/usr/bin/env python3
"""Reads foam.geometry/1 files with an independent reader (pyarrow) and checks them against
schemas/foam.geometry.md: columns and types, the `foam` entry, the checksum computed as the
page says, and the rows against the simulation frame they were made from.

Usage: check_geometry.py BIN_DIR SCENE.toml VIEW.toml COMPAT_DIR
Simulates SCENE with BIN_DIR/foam-sim, makes geometry of every frame with BIN_DIR/foam-geom,
then checks (with a scene that has a film model, each kept bubble's `film_thickness_nm` must be
its bubble's own, from foam.bubbles/1.1; without, the column must be absent); COMPAT_DIR holds
the frozen files: 1.0 (its checksum checked the 1.0 way), 1.1,
and 1.2 with the optional `film_thickness_nm` column (checked wherever a file has it).
Every file foam-geom writes carries the cell network (foam.geometry/1.4, `neighbours`): the
lists are checked for codes, order and symmetry, the `stats` counters of faces per bubble (sum and
distribution), films and empty cells recomputed from them, and, for the last frame, borders and
nodes recomputed from the cells rebuilt as the schema page says (each cell the intersection of
its listed half-spaces, by plain vertex enumeration).
Then makes geometry again with VIEW's camera moved far away and [lod] min_pixels = 1, so that
bubbles are a pixel or two across, and checks the far field (foam.geometry/1.3) against the
simulation frame: the bubbles foam-geom neither kept nor culled are the ones counted in the
cells, with the counts, volume fractions and Sauter diameters the schema page defines.
Prints 'N passed, N failed'.
"""
import hashlib
import json
import itertools
import math
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from checks import check, finish

CLIP = [(f, pa.float64()) for f in ["px", "py", "pz", "nx", "ny", "nz"]] + [("object", pa.uint32())]
SCHEMA = {
    "id": pa.uint64(),
    "x": pa.float64(),
    "y": pa.float64(),
    "z": pa.float64(),
    "radius": pa.float64(),
}

# Optional columns, after `clip`: name -> (type, the minor version that added it).
OPTIONAL = {"film_thickness_nm": (pa.float32(), 2), "neighbours": (pa.list_(pa.int64()), 4)}

# The code of the open-surface bound in `neighbours`.
OPEN = -(2**63)


def sha256(data):
    return "sha256:" + hashlib.sha256(data).hexdigest()


def check_columns(p):
    """Columns, types and nullability as schemas/foam.geometry.md says; returns the optional
    columns the file has."""
    schema = pq.read_schema(p)
    assert schema.names[:6] == ["id", "x", "y", "z", "radius", "clip"], (p, schema.names)
    for name, ty in SCHEMA.items():
        assert schema.field(name).type == ty, (p, name, schema.field(name).type)
    clip = schema.field("clip").type
    assert pa.types.is_list(clip) and pa.types.is_struct(clip.value_type), (p, clip)
    item = clip.value_type
    assert [(f.name, f.type) for f in item] == CLIP, (p, item)
    # Non-nullable, as the page says: the columns, the list items and their fields.
    assert not any(f.nullable for f in schema), (p, schema)
    assert not clip.value_field.nullable and not any(f.nullable for f in item), (p, clip)
    optional = [n for n in schema.names[6:] if n in OPTIONAL]
    for name in optional:
        ty, want = schema.field(name).type, OPTIONAL[name][0]
        if pa.types.is_list(want):
            # A list: its items' type, not nullable (the item's name does not matter).
            assert pa.types.is_list(ty) and ty.value_type == want.value_type, (p, name, ty)
            assert not ty.value_field.nullable, (p, name, ty)
        else:
            assert ty == want, (p, name, ty)
    return optional


def power_plane(ci, ri, cj, rj):
    """The half-space a . x <= b of bubble i's side of its power plane with j (a unit)."""
    a = [2.0 * (y - x) for x, y in zip(ci, cj)]
    b = sum(y * y for y in cj) - sum(x * x for x in ci) - rj * rj + ri * ri
    n = math.sqrt(sum(x * x for x in a))
    return [x / n for x in a], b / n


def solve3(rows, rhs):
    """The solution of a 3x3 system (Cramer), None when it is (nearly) singular."""
    def det(m):
        return (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
    d = det(rows)
    if abs(d) < 1e-9:
        return None
    out = []
    for k in range(3):
        m = [list(r) for r in rows]
        for i in range(3):
            m[i][k] = rhs[i]
        out.append(det(m) / d)
    return out


def borders_and_nodes(cell_id, c, r, planes):
    """The borders and nodes bubble `cell_id` is the smallest id of, from its cell rebuilt as
    schemas/foam.geometry.md says: `planes` are its listed half-spaces (unit a, b, code), to which
    the cube of 1.5 radii around c is added (code None) so that the body is bounded; within the
    ball it is the gas. Vertices are the feasible intersections of three planes, identified by the
    planes they lie on; an edge is two planes sharing two vertices or more."""
    cube = [([(1.0 if k == axis else 0.0) * s for k in range(3)], s * c[axis] + 1.5 * r, None)
            for axis in range(3) for s in (1.0, -1.0)]
    planes = planes + cube
    tol = 1e-9 * r
    on = {}
    for t in itertools.combinations(range(len(planes)), 3):
        x = solve3([planes[k][0] for k in t], [planes[k][1] for k in t])
        if x is None:
            continue
        dist = [sum(a * v for a, v in zip(pa_, x)) - b for pa_, b, _ in planes]
        if max(dist) > tol:
            continue
        key = frozenset(k for k, d in enumerate(dist) if abs(d) <= tol)
        on.setdefault(key, x)
    within = lambda x: math.dist(x, c) <= r * (1.0 + 1e-9)
    film_after = lambda k: planes[k][2] is not None and planes[k][2] > cell_id
    nodes = sum(1 for key, x in on.items() if all(film_after(k) for k in key) and within(x))
    borders = 0
    for a, b in itertools.combinations(range(len(planes)), 2):
        if not (film_after(a) and film_after(b)):
            continue
        pts = [x for key, x in on.items() if a in key and b in key]
        if len(pts) < 2:
            continue
        # The segment between its two farthest vertices, and whether it comes within the ball.
        p, q = max(itertools.combinations(pts, 2), key=lambda pq: math.dist(*pq))
        d = [y - x for x, y in zip(p, q)]
        dd = sum(v * v for v in d)
        s = 0.0 if dd == 0.0 else min(1.0, max(0.0, sum((ci - pi) * di for ci, pi, di in zip(c, p, d)) / dd))
        if math.dist([pi + s * di for pi, di in zip(p, d)], c) <= r * (1.0 + 1e-9):
            borders += 1
    return borders, nodes


def check_checksum(p):
    """foam.checksum as the page computes it, and every column's chunks within the bytes it
    covers (so it covers the optional columns too)."""
    raw = p.read_bytes()
    md = pq.ParquetFile(p).metadata
    kv = md.metadata
    text = kv[b"foam"]
    data_bytes = json.loads(text)["data_bytes"]
    covered = raw[:data_bytes] + text
    assert kv[b"foam.checksum"].decode() == sha256(covered), p
    for g in range(md.num_row_groups):
        for c in range(md.num_columns):
            chunk = md.row_group(g).column(c)
            start = chunk.dictionary_page_offset if chunk.has_dictionary_page else chunk.data_page_offset
            assert start + chunk.total_compressed_size <= data_bytes, (p, chunk.path_in_schema)


# The minor version that added the `far_field` member of the `foam` entry.
FAR_FIELD_MINOR = 3


def check_version_and_film(p, optional):
    """The version is the oldest that has the file's columns and far field; film thicknesses
    are one finite value >= 0 per row, and the entry's rows count them."""
    meta = json.loads(pq.ParquetFile(p).metadata.metadata[b"foam"])
    far = [FAR_FIELD_MINOR] if "far_field" in meta else []
    minor = max([1] + [OPTIONAL[n][1] for n in optional] + far)
    assert meta["schema"] == f"foam.geometry/1.{minor}", (p, meta["schema"], optional)
    if "film_thickness_nm" in optional:
        table = pq.read_table(p)
        film = table.column("film_thickness_nm")
        assert film.null_count == 0 and len(film) == table.num_rows == meta["rows"], p
        for row, v in enumerate(film.to_pylist()):
            assert math.isfinite(v) and v >= 0.0, (p, row, v)


# What docs/inputs.md gives a view.toml that does not set these.
VIEW_DEFAULTS = {"up": [0.0, 1.0, 0.0], "fov_y_deg": 35.0, "width": 800, "height": 630}


def far_view(view, factor):
    """The text of VIEW with its camera `factor` times as far from the point it looks at,
    and level of detail at 1 pixel with a blend band up to 2; with the camera it describes."""
    v = tomllib.loads(view.read_text())
    cam, img = v["camera"], v.get("image", {})
    assert "key" not in cam, f"{view}: a moving camera ([[camera.key]]) is not what this check moves"
    look = [float(x) for x in cam["look_at"]]
    eye = [l + factor * (float(p) - l) for p, l in zip(cam["position"], look)]
    camera = {
        "eye": eye,
        "look_at": look,
        "up": [float(x) for x in cam.get("up", VIEW_DEFAULTS["up"])],
        "fov_y_deg": float(cam.get("fov_y_deg", VIEW_DEFAULTS["fov_y_deg"])),
        "width": int(img.get("width", VIEW_DEFAULTS["width"])),
        "height": int(img.get("height", VIEW_DEFAULTS["height"])),
        "min_pixels": 1.0,
        "band": 2.0,
    }
    text = "\n".join([
        'format = "foam.view/1"',
        "[camera]",
        f"position = {camera['eye']!r}",
        f"look_at = {camera['look_at']!r}",
        f"up = {camera['up']!r}",
        f"fov_y_deg = {camera['fov_y_deg']!r}",
        "[image]",
        f"width = {camera['width']}",
        f"height = {camera['height']}",
        "[lod]",
        f"min_pixels = {camera['min_pixels']!r}",
        f"band = {camera['band']!r}",
        "",
    ])
    return text, camera


def projected_diameter(camera, c, r):
    """A sphere's diameter in pixels as docs/inputs.md defines it: 2 r f / z, with z the depth of
    its centre along the viewing direction and f = height / (2 tan(fov_y / 2)); infinite for one
    that reaches the camera's plane."""
    fwd = [l - e for l, e in zip(camera["look_at"], camera["eye"])]
    n = math.sqrt(sum(x * x for x in fwd))
    z = sum((ci - e) * f / n for ci, e, f in zip(c, camera["eye"], fwd))
    if z <= r:
        return math.inf
    f = camera["height"] / (2.0 * math.tan(math.radians(camera["fov_y_deg"]) / 2.0))
    return 2.0 * r * f / z


def culled_by_an_object(objects, c, r):
    """Whether the objects of a `foam` entry leave nothing of the sphere (c, r) on their own:
    entirely below a plane, or entirely inside a sphere obstacle (the cases this check's scenes
    have; another kind of object is refused, so that the check does not silently mean less)."""
    for o in objects:
        shape = o["shape"]
        if shape["kind"] == "plane":
            p, n = shape["point"], shape["normal"]
            if sum((ci - pi) * ni for ci, pi, ni in zip(c, p, n)) <= -r:
                return True
        elif shape["kind"] == "sphere":
            if math.dist(c, shape["center"]) + r <= shape["radius"]:
                return True
        else:
            raise AssertionError(f"object {o['name']!r} of kind {shape['kind']!r}: this check knows planes and spheres")
    return False


def close(a, b):
    return abs(a - b) <= 1e-12 * abs(b)


def main():
    bin_dir, scene, view, compat = (Path(a) for a in sys.argv[1:5])
    out = Path(tempfile.mkdtemp(prefix="foam-check-geom-"))
    subprocess.run([bin_dir / "foam-sim", "--scene", scene, "--out", out / "sim", "--quiet"], check=True)
    bubbles_pf = pq.ParquetFile(out / "sim" / "bubbles.parquet")
    bubbles_meta = json.loads(bubbles_pf.metadata.metadata[b"foam"])
    bubbles = bubbles_pf.read()
    last = bubbles_meta["frames"][-1]["frame"]
    subprocess.run(
        [bin_dir / "foam-geom", "--sim", out / "sim", "--view", view, "--frames", f"0..{last}",
         "--out", out / "geom", "--quiet"],
        check=True,
    )
    files = sorted((out / "geom").glob("*.parquet"))

    def one_file_per_frame():
        assert [p.name for p in files] == [f"{f:04}.parquet" for f in range(last + 1)], files

    def columns_and_types():
        for p in files:
            check_columns(p)

    def checksum_as_the_schema_page_computes_it():
        for p in files:
            check_checksum(p)

    def foam_entry_describes_the_file():
        for p in files:
            meta = json.loads(pq.ParquetFile(p).metadata.metadata[b"foam"])
            table = pq.read_table(p)
            check_version_and_film(p, check_columns(p))
            assert meta["producer"].startswith("foam-geom "), meta["producer"]
            assert meta["frame"] == int(p.stem), (p, meta["frame"])
            assert meta["rows"] == table.num_rows, (p, meta["rows"], table.num_rows)
            assert meta["clips"] == sum(len(c) for c in table.column("clip").to_pylist()), p
            prov = meta["provenance"]
            assert prov["sim_schema"] == bubbles_meta["schema"], prov
            assert prov["input_hash"] == bubbles_meta["input_hash"], prov
            assert prov["view_hash"].startswith("sha256:"), prov
            names = [o["name"] for o in meta["objects"]]
            assert len(names) == len(set(names)), names
            for clips in table.column("clip").to_pylist():
                for c in clips:
                    assert c["object"] < len(names), c
                    assert abs(math.hypot(c["nx"], c["ny"], c["nz"]) - 1.0) < 1e-12, c

    def rows_are_the_frames_bubbles():
        for p in files:
            table = pq.read_table(p)
            frame = bubbles.filter(pc.equal(bubbles.column("frame"), int(p.stem)))
            by_id = {i: k for k, i in enumerate(frame.column("id").to_pylist())}
            ids = table.column("id").to_pylist()
            assert all(a < b for a, b in zip(ids, ids[1:])), f"{p}: ids not strictly increasing"
            assert 0 < len(ids) <= frame.num_rows, (p, len(ids), frame.num_rows)
            for c in ["x", "y", "z", "radius"]:
                got, want = table.column(c).to_pylist(), frame.column(c).to_pylist()
                for i, v in zip(ids, got):
                    assert v == want[by_id[i]], (p, c, i)

    def film_thicknesses_are_the_bubbles_own():
        films = "film_thickness_nm" in bubbles.column_names
        assert films == (bubbles_meta["schema"] == "foam.bubbles/1.1"), bubbles_meta["schema"]
        for p in files:
            table = pq.read_table(p)
            if not films:
                assert "film_thickness_nm" not in table.column_names, p
                continue
            frame = bubbles.filter(pc.equal(bubbles.column("frame"), int(p.stem)))
            want = dict(zip(frame.column("id").to_pylist(), frame.column("film_thickness_nm").to_pylist()))
            got = zip(table.column("id").to_pylist(), table.column("film_thickness_nm").to_pylist())
            for i, v in got:
                assert v == want[i], (p, i, v, want[i])

    def a_version_1_0_file_checks_the_1_0_way():
        p = compat / "foam.geometry-1.parquet"
        raw = p.read_bytes()
        kv = pq.ParquetFile(p).metadata.metadata
        assert b"foam.checksum" not in kv
        text = kv[b"foam"].decode()
        meta = json.loads(text)
        assert meta["schema"] == "foam.geometry/1", meta["schema"]
        head = text.rpartition(',"checksum":"')[0]
        covered = raw[: meta["data_bytes"]] + (head + "}").encode()
        assert meta["checksum"] == sha256(covered)

    def the_frozen_1_1_and_1_2_files():
        old, new = compat / "foam.geometry-1.1.parquet", compat / "foam.geometry-1.2.parquet"
        assert check_columns(old) == [], old
        assert check_columns(new) == ["film_thickness_nm"], new
        for p in (old, new):
            check_checksum(p)
            check_version_and_film(p, check_columns(p))
        # The same table; the 1.2 file's films are 12.5 nm times the row (tests/compat/README.md).
        a, b = pq.read_table(old), pq.read_table(new)
        assert b.drop_columns(["film_thickness_nm"]).equals(a)
        film = b.column("film_thickness_nm").to_pylist()
        assert film == [12.5 * k for k in range(b.num_rows)], film
        assert len(film) == 41, len(film)

    check("one geometry file per frame", one_file_per_frame)
    check("columns and types as schemas/foam.geometry.md says, no nulls", columns_and_types)
    check("foam.checksum is sha256 of the data and the foam entry", checksum_as_the_schema_page_computes_it)
    check("the foam entry describes the file and its simulation", foam_entry_describes_the_file)
    check("rows are bubbles of the frame they came from, unchanged", rows_are_the_frames_bubbles)
    check("film thicknesses are each kept bubble's own (absent without films)",
          film_thicknesses_are_the_bubbles_own)
    # The same frames again, seen from far away: bubbles a pixel or two across.
    text, camera = far_view(view, 8.0)
    (out / "far-view.toml").write_text(text)
    subprocess.run(
        [bin_dir / "foam-geom", "--sim", out / "sim", "--view", out / "far-view.toml",
         "--frames", f"0..{last}", "--out", out / "far", "--quiet"],
        check=True,
    )
    far_files = sorted((out / "far").glob("*.parquet"))

    def far_field_files_are_1_3_with_their_stats():
        assert [p.name for p in far_files] == [p.name for p in files], far_files
        cells_seen = 0
        for p in far_files:
            meta = json.loads(pq.ParquetFile(p).metadata.metadata[b"foam"])
            check_checksum(p)
            check_version_and_film(p, check_columns(p))
            stats, far = meta["stats"], meta.get("far_field")
            culled = sum(stats[k] for k in stats if k.startswith("culled_"))
            if far is None:
                assert "far_field" not in stats and "far_cells" not in stats, (p, stats)
                assert stats["input"] == stats["kept"] + culled, (p, stats)
                continue
            n = far["cells"]
            for name in ["i", "j", "k", "bubbles", "volume_fraction", "sauter_diameter"]:
                assert len(far[name]) == n, (p, name, len(far[name]), n)
            assert stats["far_cells"] == n > 0, (p, stats, n)
            assert stats["far_field"] == sum(far["bubbles"]), (p, stats, sum(far["bubbles"]))
            assert stats["input"] == stats["kept"] + stats["far_field"] + culled, (p, stats)
            index = list(zip(far["i"], far["j"], far["k"]))
            assert all(a < b for a, b in zip(index, index[1:])), f"{p}: cells not sorted by (i, j, k), each once"
            assert all(b >= 1 for b in far["bubbles"]), p
            h = far["cell_size"]
            assert h > 0 and math.log2(h) == round(math.log2(h)), (p, h, "not a power of two")
            cells_seen += n
        assert cells_seen > 0, "the far view put no bubble in a far field: nothing was checked"

    def far_field_cells_hold_the_bubbles_that_were_neither_kept_nor_culled():
        far_total = kept_total = 0
        for p in far_files:
            meta = json.loads(pq.ParquetFile(p).metadata.metadata[b"foam"])
            stats, far = meta["stats"], meta.get("far_field")
            frame = bubbles.filter(pc.equal(bubbles.column("frame"), int(p.stem)))
            kept = set(pq.read_table(p).column("id").to_pylist())
            rows = zip(*(frame.column(c).to_pylist() for c in ["id", "x", "y", "z", "radius"]))
            # Seen from this far, every bubble is in view: only the objects cull.
            assert stats["culled_frustum"] == 0, (p, stats)
            culled, expected = 0, {}
            for i, x, y, z, r in rows:
                c = (x, y, z)
                if culled_by_an_object(meta["objects"], c, r):
                    assert i not in kept, (p, i, "kept, but nothing of it is left")
                    culled += 1
                    continue
                d = projected_diameter(camera, c, r)
                if i in kept:
                    assert d >= camera["min_pixels"], (p, i, d, "kept below min_pixels")
                    kept_total += 1
                    continue
                assert d < camera["min_pixels"] * camera["band"], (p, i, d, "in the far field above the band")
                assert far is not None, (p, i, "neither kept nor culled, and no far field")
                h = far["cell_size"]
                cell = tuple(math.floor(v / h) for v in c)
                expected.setdefault(cell, []).append(2.0 * r)
            assert culled == sum(stats[k] for k in stats if k.startswith("culled_")), (p, culled, stats)
            if far is None:
                continue
            h = far["cell_size"]
            got = list(zip(zip(far["i"], far["j"], far["k"]), far["bubbles"], far["volume_fraction"],
                           far["sauter_diameter"]))
            assert [g[0] for g in got] == sorted(expected), (p, "the cells are not those of the far bubbles")
            for cell, n, phi, d32 in got:
                d = expected[cell]
                assert n == len(d), (p, cell, n, len(d))
                want_phi = sum(math.pi / 6.0 * x**3 for x in d) / h**3
                want_d32 = sum(x**3 for x in d) / sum(x**2 for x in d)
                assert close(phi, want_phi), (p, cell, phi, want_phi)
                assert close(d32, want_d32), (p, cell, d32, want_d32)
            far_total += sum(far["bubbles"])
        assert far_total > 0 and kept_total > 0, (far_total, kept_total, "the far view must keep some bubbles and not others")

    def cell_networks_are_symmetric_lists_and_their_stats_add_up():
        for p in files:
            meta = json.loads(pq.ParquetFile(p).metadata.metadata[b"foam"])
            stats, table = meta["stats"], pq.read_table(p)
            assert "neighbours" in table.column_names, p
            ids, lists = table.column("id").to_pylist(), table.column("neighbours").to_pylist()
            cells, objects = dict(zip(ids, lists)), len(meta["objects"])
            for i, l in cells.items():
                assert all(a < b for a, b in zip(l, l[1:])), (p, i, l, "not sorted, each code once")
                for j in l:
                    if j >= 0:
                        assert j != i and j in cells and i in cells[j], (p, i, j, "not symmetric")
                    else:
                        assert j == OPEN or -1 - j < objects, (p, i, j)
            faces = [len(l) for l in lists]
            assert stats["cell_faces"] == sum(faces), (p, stats)
            hist = {int(k[len("cell_faces_"):]): v for k, v in stats.items() if k.startswith("cell_faces_")}
            assert hist == {k: faces.count(k) for k in set(faces)}, (p, hist)
            assert stats["cell_empty"] == faces.count(0), (p, stats)
            films = {(i, j) for i, l in cells.items() for j in l if j > i}
            assert stats["films"] == len(films) > 0, (p, stats, len(films))
            assert sum(faces) / len(faces) > 3, (p, "a foam's cells have more than three faces")

    def borders_and_nodes_recomputed_from_the_rebuilt_cells():
        p = files[-1]
        meta = json.loads(pq.ParquetFile(p).metadata.metadata[b"foam"])
        t = pq.read_table(p).to_pylist()
        by_id = {row["id"]: row for row in t}
        borders = nodes = 0
        for row in t:
            c, r = (row["x"], row["y"], row["z"]), row["radius"]
            planes = []
            for j in row["neighbours"]:
                if j >= 0:
                    o = by_id[j]
                    a, b = power_plane(c, r, (o["x"], o["y"], o["z"]), o["radius"])
                    planes.append((a, b, j))
                elif j != OPEN:
                    for cl in row["clip"]:
                        if cl["object"] == -1 - j:
                            n, q = (cl["nx"], cl["ny"], cl["nz"]), (cl["px"], cl["py"], cl["pz"])
                            planes.append(([-x for x in n], -sum(x * y for x, y in zip(n, q)), j))
            if not planes:
                continue
            b, n = borders_and_nodes(row["id"], c, r, planes)
            borders, nodes = borders + b, nodes + n
        stats = meta["stats"]
        assert (stats["borders"], stats["nodes"]) == (borders, nodes), (p, stats, borders, nodes)
        # The test scene's foam is loose: three films meet within the balls, four seldom do.
        assert borders > 0, (p, borders, nodes)

    check("every file has the cell network: symmetric sorted lists, faces, films and empty cells as "
          "its stats say", cell_networks_are_symmetric_lists_and_their_stats_add_up)
    check("the last frame's borders and nodes, recomputed from its cells rebuilt from the lists",
          borders_and_nodes_recomputed_from_the_rebuilt_cells)
    check("the frozen 1.0 file's checksum checks the 1.0 way", a_version_1_0_file_checks_the_1_0_way)
    check("the frozen 1.1 and 1.2 files: columns, versions, checksums, film thicknesses",
          the_frozen_1_1_and_1_2_files)
    check("seen from far away: files name the version of what they hold, cells sorted, stats add up",
          far_field_files_are_1_3_with_their_stats)
    check("the far field's cells hold the bubbles neither kept nor culled: counts, volume fractions, "
          "Sauter diameters", far_field_cells_hold_the_bubbles_that_were_neither_kept_nor_culled)
    finish()


if __name__ == "__main__":
    main()
