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
Prints 'N passed, N failed'.
"""
import hashlib
import json
import math
import subprocess
import sys
import tempfile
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
OPTIONAL = {"film_thickness_nm": (pa.float32(), 2)}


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
        assert schema.field(name).type == OPTIONAL[name][0], (p, name, schema.field(name).type)
    return optional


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


def check_version_and_film(p, optional):
    """The version is the oldest that has the file's columns; film thicknesses are one
    finite value >= 0 per row, and the entry's rows count them."""
    meta = json.loads(pq.ParquetFile(p).metadata.metadata[b"foam"])
    minor = max([1] + [OPTIONAL[n][1] for n in optional])
    assert meta["schema"] == f"foam.geometry/1.{minor}", (p, meta["schema"], optional)
    if "film_thickness_nm" in optional:
        table = pq.read_table(p)
        film = table.column("film_thickness_nm")
        assert film.null_count == 0 and len(film) == table.num_rows == meta["rows"], p
        for row, v in enumerate(film.to_pylist()):
            assert math.isfinite(v) and v >= 0.0, (p, row, v)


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
    check("the frozen 1.0 file's checksum checks the 1.0 way", a_version_1_0_file_checks_the_1_0_way)
    check("the frozen 1.1 and 1.2 files: columns, versions, checksums, film thicknesses",
          the_frozen_1_1_and_1_2_files)
    finish()


if __name__ == "__main__":
    main()
