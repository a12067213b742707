#!/usr/bin/env python3
"""Reads foam.bubbles/1 files with independent readers (pyarrow, mcap + protobuf) and
checks them against the schema and against each other.

Usage: check_bubbles.py FOAM_SIM_BINARY SCENE.toml
Runs the simulation into a temporary folder, then checks. A scene with a film model
(`[films] model` other than "none") must give the film columns of foam.bubbles/1.1
(film_thickness_nm, parent_a, parent_b) with the meaning schemas/foam.bubbles.md gives
them, and its films must drain by the law of docs/model.md §11; one without must give
none of them (foam.bubbles/1). Prints 'N passed, N failed'.
"""
import json
import math
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from mcap.reader import make_reader
from google.protobuf import descriptor_pb2
from mcap_protobuf.decoder import DecoderFactory

from checks import check, finish

COLUMNS = ["frame", "time_s", "id", "x", "y", "z", "radius", "vx", "vy", "vz", "neighbours", "contacts"]
# The optional film columns of 1.1, after `contacts`; all three or none.
FILM_COLUMNS = ["film_thickness_nm", "parent_a", "parent_b"]
# The film law's inputs and their defaults (docs/inputs.md), and its g (docs/model.md §11).
FILM_DEFAULTS = {
    "initial_thickness_nm": 2000.0, "critical_thickness_nm": 50.0, "viscosity_pa_s": 1e-3,
    "capillary_pressure_pa": 100.0, "liquid_density_kg_m3": 1000.0, "length_unit_m": 1.0,
}
G_M_S2 = 9.81
TYPES = {
    "frame": pa.uint32(), "id": pa.uint64(), "neighbours": pa.uint32(), "contacts": pa.uint32(),
    "film_thickness_nm": pa.float32(), "parent_a": pa.uint64(), "parent_b": pa.uint64(),
}

def main():
    foam_sim, scene = sys.argv[1], sys.argv[2]
    with open(scene, "rb") as fh:
        doc = tomllib.load(fh)
    fps = doc.get("time", {}).get("fps", 25.0)
    films = doc.get("films", {}).get("model", "none") != "none"
    columns = COLUMNS + (FILM_COLUMNS if films else [])
    out = Path(tempfile.mkdtemp(prefix="foam-check-"))
    subprocess.run([foam_sim, "--scene", scene, "--out", str(out), "--quiet"], check=True)
    pf = pq.ParquetFile(out / "bubbles.parquet")
    meta = json.loads(pf.metadata.metadata[b"foam"])
    table = pf.read()

    def parquet_schema():
        assert table.column_names == columns, table.column_names
        for c in columns:
            assert table.schema.field(c).type == TYPES.get(c, pa.float64()), (c, table.schema.field(c).type)
        assert not any(f.nullable for f in table.schema), table.schema
        assert meta["schema"] == ("foam.bubbles/1.1" if films else "foam.bubbles/1"), meta["schema"]
        assert meta["producer"].startswith("foam-sim ")
        assert meta["input_hash"].startswith("sha256:")
        assert meta["complete"] is True
        assert meta["substeps"] > 0
        assert "format = \"foam.scene/1\"" in meta["scene"]
        assert pf.metadata.row_group(0).column(0).compression == "ZSTD"

    def one_row_group_per_frame():
        nonempty = [f for f in meta["frames"] if f["rows"] > 0]
        assert pf.metadata.num_row_groups == len(nonempty)
        for k, f in enumerate(nonempty):
            rg = pf.read_row_group(k)
            assert rg.num_rows == f["rows"]
            frames = set(rg.column("frame").to_pylist())
            assert frames == {f["frame"]}, frames
            assert set(rg.column("time_s").to_pylist()) == {f["time_s"]}
            ids = rg.column("id").to_pylist()
            assert ids == sorted(ids) and len(set(ids)) == len(ids)

    def frame_times_are_frame_over_fps():
        for f in meta["frames"]:
            assert abs(f["time_s"] - f["frame"] / fps) < 1e-12, (f, fps)

    def mcap_matches_parquet():
        with open(out / "bubbles.mcap", "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            schemas = {s.name for s in summary.schemas.values()}
            assert schemas == {"foam.BubbleFrame", "foxglove.SceneUpdate"}, schemas
            assert all(s.encoding == "protobuf" for s in summary.schemas.values())
            # The descriptor declares each column as field k + 1 (k its position), the film
            # columns only in a file that has them.
            frame_schema = next(s for s in summary.schemas.values() if s.name == "foam.BubbleFrame")
            fds = descriptor_pb2.FileDescriptorSet.FromString(frame_schema.data)
            msg = next(m for f in fds.file for m in f.message_type if m.name == "BubbleFrame")
            numbers = {f.name: f.number for f in msg.field}
            assert numbers == {c: k + 1 for k, c in enumerate(columns)}, numbers
            md = {m.name: m.metadata for m in reader.iter_metadata()}
            assert md["scene"]["text"] == meta["scene"]
            assert json.loads(md["foam"]["json"]) == meta
            n_tables = n_scenes = 0
            for schema, channel, message, decoded in reader.iter_decoded_messages():
                f = message.sequence
                assert message.log_time == round(meta["frames"][f]["time_s"] * 1e9)
                rows = table.filter(pc.equal(table.column("frame"), f))
                if channel.topic == "/bubbles":
                    n_tables += 1
                    assert decoded.frame == f
                    for c in columns[2:]:
                        assert list(getattr(decoded, c)) == rows.column(c).to_pylist(), c
                elif channel.topic == "/foam/scene":
                    n_scenes += 1
                    ent = {e.id: e for e in decoded.entities}
                    spheres = ent["bubbles"].spheres
                    assert len(spheres) == rows.num_rows
                    for s, r, x in zip(spheres, rows.column("radius").to_pylist(), rows.column("x").to_pylist()):
                        assert math.isclose(s.size.x, 2 * r) and s.pose.position.x == x
            assert n_tables == n_scenes == len(meta["frames"])

    def file_source_reads_a_pyarrow_table():
        # A packing made elsewhere: pyarrow's defaults (snappy, int64 frame column).
        seed_dir = Path(tempfile.mkdtemp(prefix="foam-seed-"))
        last = table.filter(pc.equal(table.column("frame"), meta["frames"][-1]["frame"]))
        pq.write_table(last.select(["x", "y", "z", "radius"]), seed_dir / "packing.parquet", compression="snappy")
        scene = "\n".join([
            'format = "foam.scene/1"',
            "[time]", "frames = 2",
            "[[source]]", 'name = "packing"', 'file = "packing.parquet"',
        ]) + "\n"
        (seed_dir / "scene.toml").write_text(scene)
        subprocess.run([foam_sim, "--scene", str(seed_dir / "scene.toml"), "--out", str(seed_dir / "sim"), "--quiet"], check=True)
        first = pq.ParquetFile(seed_dir / "sim" / "bubbles.parquet").read_row_group(0)
        assert first.column("x").to_pylist() == last.column("x").to_pylist()
        assert first.column("radius").to_pylist() == last.column("radius").to_pylist()

    def film_columns_mean_what_the_schema_page_says():
        if not films:
            assert not set(FILM_COLUMNS) & set(table.column_names), table.column_names
            return
        rows = table.select(["frame", "id", "film_thickness_nm", "parent_a", "parent_b"]).to_pylist()
        by_frame = {}
        for r in rows:
            by_frame.setdefault(r["frame"], {})[r["id"]] = r
            t = r["film_thickness_nm"]
            assert math.isfinite(t) and t >= 0.0, r
        parents = {}
        merged = 0
        for f in sorted(by_frame):
            now, before = by_frame[f], by_frame.get(f - 1, {})
            for i, r in now.items():
                a, b = r["parent_a"], r["parent_b"]
                # A bubble keeps its parents for its life.
                assert parents.setdefault(i, (a, b)) == (a, b), (f, r, parents[i])
                if a == i or b == i:
                    assert a == b == i, ("a source's bubble is its own parent, twice", f, r)
                    continue
                # A merge: two other bubbles, gone from the frame where it appears.
                assert a != b, (f, r)
                if i not in before and f > 0:
                    merged += 1
                    assert a not in now and b not in now, ("the parents merged away", f, r)
        assert merged > 0, "the scene's films should rupture and merge bubbles within the run"
        # The page's query: merges are the rows with parent_a <> id.
        merges = table.filter(pc.not_equal(table.column("parent_a"), table.column("id")))
        assert len(set(merges.column("id").to_pylist())) >= merged, merges.num_rows

    def films_drain_by_reynolds_law():
        """docs/model.md §11: over a frame of dt every living film thins as
        h <- h [1 + 4 dP h^2 dt / (3 eta R^2)]^(-1/2), under the suction dP = P_c + rho g z at
        the height z above the foam's lowest point. Each bubble seen in two frames (or made
        by a source during the frame, from the initial thickness) gives the dP of its
        thinning; by the law dP - rho g (height) is one number for the whole frame,
        P_c - rho g (the lowest point's height)."""
        if not films:
            return
        law = FILM_DEFAULTS | doc["films"]
        eta, unit = law["viscosity_pa_s"], law["length_unit_m"]
        rho_g = law["liquid_density_kg_m3"] * G_M_S2
        gravity = doc.get("foam", {}).get("gravity", [0.0, -0.5, 0.0])
        norm = math.sqrt(sum(g * g for g in gravity))
        up = [-g / norm for g in gravity] if norm > 0 else [0.0, 1.0, 0.0]
        rows = table.select(["frame", "id", "x", "y", "z", "radius", "vx", "vy", "vz",
                             "film_thickness_nm", "parent_a", "parent_b"]).to_pylist()
        by_frame = {}
        for r in rows:
            r["height"] = up[0] * r["x"] + up[1] * r["y"] + up[2] * r["z"]
            by_frame.setdefault(r["frame"], {})[r["id"]] = r
        initial = law["initial_thickness_nm"]
        # What a float32 column holds of the initial thickness.
        initial_f32 = pa.array([initial], pa.float32()).to_pylist()[0]
        assert all(r["film_thickness_nm"] == initial_f32 for r in by_frame.get(0, {}).values())
        frames = sorted(by_frame)
        checked = 0
        for f in frames[1:]:
            now, before = by_frame[f], by_frame.get(f - 1, {})
            dt = f / fps - (f - 1) / fps
            offsets, lowest = [], math.inf
            for i, r in now.items():
                h = r["film_thickness_nm"]
                assert h >= law["critical_thickness_nm"], ("a film below the critical thickness survived", f, r)
                if i in before:
                    h0, h0_exact = before[i]["film_thickness_nm"], False
                elif r["parent_a"] == r["parent_b"] == i:
                    h0, h0_exact = initial, True
                else:
                    # A merge keeps the thicker parent's films, thinned this frame.
                    a, b = before.get(r["parent_a"]), before.get(r["parent_b"])
                    if a and b:
                        assert h <= max(a["film_thickness_nm"], b["film_thickness_nm"]), (f, r, a, b)
                    continue
                assert h < h0, ("a film did not thin over the frame", f, r, h0)
                k = (h0 / h) ** 2 - 1.0
                rf_m, h0_m = r["radius"] * unit, h0 * 1e-9
                suction = k * 3.0 * eta * rf_m * rf_m / (4.0 * h0_m * h0_m * dt)
                # float32 columns: h (and h0 when read from the file) hold 2^-24 relative.
                ulps = 1 if h0_exact else 2
                err = suction * (ulps * 2.0 ** -23 * (1.0 + k) / k + 2.0 ** -22)
                offsets.append((suction - rho_g * r["height"] * unit, err, i))
                lowest = min(lowest, r["height"] - r["radius"])
                checked += 1
            if not offsets:
                continue
            c, c_err, ref = min(offsets, key=lambda o: o[1])
            for o, err, i in offsets:
                assert abs(o - c) <= err + c_err, ("not one suction profile for the frame", f, i, o, ref, c, err + c_err)
            # The lowest point is a living bubble's: no higher than the lowest thinned bubble
            # shown, and, if it burst or merged away, no lower than the lowest bubble of the
            # two frames by more than twice the fastest one's distance over the frame.
            seen = [*before.values(), *now.values()]
            reach = 2.0 * dt * max(math.sqrt(r["vx"] ** 2 + r["vy"] ** 2 + r["vz"] ** 2) for r in seen)
            floor = min(r["height"] - r["radius"] for r in seen) - reach
            p_c = law["capillary_pressure_pa"]
            assert p_c - rho_g * lowest * unit <= c + c_err, ("less suction than the law's", f, c, lowest)
            assert c - c_err <= p_c - rho_g * floor * unit, ("more suction than the law's", f, c, floor)
        assert checked > 0

    check("parquet schema and foam metadata", parquet_schema)
    check("film columns: present with a film model only, meaning what the schema page says",
          film_columns_mean_what_the_schema_page_says)
    check("films drain by Reynolds' law under the hydrostatic suction (docs/model.md §11)",
          films_drain_by_reynolds_law)
    check("a file source reads a table written by pyarrow (snappy)", file_source_reads_a_pyarrow_table)
    check("one row group per frame, rows sorted by id", one_row_group_per_frame)
    check("frame times are frame / fps", frame_times_are_frame_over_fps)
    check("mcap decodes (protobuf) and matches the parquet table", mcap_matches_parquet)
    finish()


if __name__ == "__main__":
    main()
