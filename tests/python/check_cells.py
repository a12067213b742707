#!/usr/bin/env python3
"""Checks the cell network foam-geom writes (foam.geometry/1.4, `neighbours`) against an
independent power diagram: voro++ through pyvoro2, which shares no code with foam.

Usage: check_cells.py BIN_DIR SCENE.toml VIEW.toml FRAME
Simulates SCENE with BIN_DIR/foam-sim, makes the geometry of FRAME with BIN_DIR/foam-geom, and
computes the radical (power) tessellation of the file's rows with pyvoro2 in a box that holds
every ball with room to spare. For every bubble that no object cuts (a row without clipping
planes), as docs/model.md §13 defines the list (the faces of the cell that come within the
bubble's ball, and the open-surface code when the ball cuts the cell):
- a cell within its ball (no open-surface code) lists exactly pyvoro2's neighbours, and the cell
  rebuilt from its list alone (pyvoro2 on the bubble and the bubbles it lists) has pyvoro2's
  volume to 1e-9 relative;
- a cell that reaches past its ball lists the open-surface code, and of pyvoro2's neighbours
  exactly those whose face comes within the ball (to 1e-9 of the radius);
- an empty list is a cell pyvoro2 finds empty, or one no larger than 1e-9 of the ball.
Prints 'N passed, N failed'.
"""
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pyvoro2

from checks import check, finish

OPEN = -(2**63)
TOL = 1e-9


def tessellate(points, radii, ids, lo, hi):
    """pyvoro2's power cells of the spheres, by id: (volume, sorted neighbour ids >= 0,
    vertices, faces)."""
    box = pyvoro2.Box(tuple((lo[k], hi[k]) for k in range(3)))
    cells = pyvoro2.compute(
        np.asarray(points), domain=box, ids=list(ids), mode="power", radii=np.asarray(radii),
        output="cells", include_empty=True,
    )
    return {c["id"]: c for c in cells}


def face_distance(c, vertices, face):
    """The distance from point c to a convex planar polygon (its vertices in order)."""
    p = np.array([vertices[k] for k in face["vertices"]])
    n = np.cross(p[1] - p[0], p[2] - p[0])
    for k in range(2, len(p) - 1):
        if np.linalg.norm(n) > 0:
            break
        n = np.cross(p[k] - p[0], p[k + 1] - p[0])
    n = n / np.linalg.norm(n)
    q = c - np.dot(c - p[0], n) * n  # c projected onto the plane
    inside = True
    for k in range(len(p)):
        a, b = p[k], p[(k + 1) % len(p)]
        if np.dot(np.cross(b - a, q - a), n) < 0:
            inside = False
            break
    if inside:
        return abs(np.dot(c - p[0], n))
    best = np.inf
    for k in range(len(p)):
        a, b = p[k], p[(k + 1) % len(p)]
        t = np.clip(np.dot(c - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        best = min(best, np.linalg.norm(c - (a + t * (b - a))))
    return best


def main():
    bins, scene, view, frame = Path(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4])
    tmp = Path(tempfile.mkdtemp(prefix="check_cells-"))
    subprocess.run(
        [str(bins / "foam-sim"), "--scene", scene, "--out", str(tmp / "sim"), "--quiet"],
        check=True,
    )
    geom = tmp / "geom.parquet"
    subprocess.run(
        [str(bins / "foam-geom"), "--sim", str(tmp / "sim" / "bubbles.parquet"), "--view", view,
         "--frame", str(frame), "--out", str(geom), "--quiet"],
        check=True,
    )
    t = pq.read_table(geom).to_pydict()
    ids = t["id"]
    centres = np.array([t["x"], t["y"], t["z"]]).T
    radii = np.array(t["radius"])
    lists = t["neighbours"]
    row = {i: k for k, i in enumerate(ids)}
    pad = 4.0 * radii.max()
    lo, hi = centres.min(axis=0) - pad, centres.max(axis=0) + pad
    cells = tessellate(centres, radii, ids, lo, hi)
    free = [k for k in range(len(ids)) if not t["clip"][k]]
    closed = [k for k in free if lists[k] and OPEN not in lists[k]]
    reaching = [k for k in free if OPEN in lists[k]]
    empty = [k for k in free if not lists[k]]
    print(f"{geom}: {len(ids)} rows, {len(free)} without object cuts: {len(closed)} cells within "
          f"their balls, {len(reaching)} reaching past them, {len(empty)} empty")

    def neighbours_of(cell):
        return sorted({f["adjacent_cell"] for f in cell["faces"] if f["adjacent_cell"] >= 0})

    def cells_within_their_balls_list_every_face_and_rebuild_to_the_same_volume():
        assert len(closed) > len(free) // 4, len(closed)
        worst = 0.0
        for k in closed:
            c = cells[ids[k]]
            assert lists[k] == neighbours_of(c), (ids[k], lists[k], neighbours_of(c))
            mine = [k] + [row[j] for j in lists[k]]
            alone = tessellate(centres[mine], radii[mine], [ids[m] for m in mine], lo, hi)
            rebuilt = alone[ids[k]]["volume"]
            worst = max(worst, abs(rebuilt - c["volume"]) / c["volume"])
        assert worst < TOL, worst
        print(f"  rebuilt from the lists: volumes within {worst:.1e} of the full diagram's")

    def cells_past_their_balls_list_the_faces_that_come_within_them():
        assert reaching
        for k in reaching:
            c = cells[ids[k]]
            centre, r = centres[k], radii[k]
            vertices = np.array(c["vertices"])
            assert np.linalg.norm(vertices - centre, axis=1).max() > r * (1 - TOL), ids[k]
            within = sorted(
                f["adjacent_cell"] for f in c["faces"]
                if f["adjacent_cell"] >= 0 and face_distance(centre, vertices, f) < r * (1 - TOL)
            )
            near = {
                f["adjacent_cell"] for f in c["faces"]
                if f["adjacent_cell"] >= 0 and abs(face_distance(centre, vertices, f) - r) <= TOL * r
            }
            listed = [j for j in lists[k] if j != OPEN]
            assert all(j >= 0 for j in listed), (ids[k], listed)
            # Faces that merely touch the ball (within the tolerance) may go either way.
            assert set(within) <= set(listed) <= set(within) | near, (ids[k], listed, within)

    def empty_lists_are_empty_cells():
        for k in empty:
            c = cells.get(ids[k])
            ball = 4.0 / 3.0 * np.pi * radii[k] ** 3
            assert c is None or c["volume"] <= TOL * ball or not c["faces"], (ids[k], c["volume"])

    for f in (
        cells_within_their_balls_list_every_face_and_rebuild_to_the_same_volume,
        cells_past_their_balls_list_the_faces_that_come_within_them,
        empty_lists_are_empty_cells,
    ):
        check(f.__name__, f)
    finish()


if __name__ == "__main__":
    main()
