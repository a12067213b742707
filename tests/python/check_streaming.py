#!/usr/bin/env python3
"""Checks that a foam.bubbles/1 Parquet file streams by frame: one row group per frame with
`frame` statistics, so a reader can take the file one frame at a time and a query that
filters on one frame reads only that frame's row group.

Usage: check_streaming.py FOAM_SIM_BINARY SCENE.toml
Runs the simulation into a temporary folder, then checks with independent readers:
pyarrow (row groups, statistics, batches), DuckDB and polars. For the last two, each frame
k gets a copy of the file in which the column chunks of every other row group are
overwritten with garbage, the footer left as it was: a query filtered on frame k must
still give what it gives on the intact file, and one on any other frame must fail or
give something else. Prints 'N passed, N failed'; duckdb or polars missing is a failure.
"""
import json
import math
import random
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import pyarrow.compute as pc
import pyarrow.parquet as pq

from checks import check, finish


def need(module):
    """The module, or an error saying how to get it (never a skip)."""
    try:
        return __import__(module)
    except ImportError as e:
        raise RuntimeError(
            f"the Python package `{module}` is missing ({e}); install tests/python/requirements.txt "
            f"(`make venv`) and run with .venv/bin/python"
        ) from None


def chunk_ranges(md, k):
    """(start, length) of each column chunk of row group k: from its first page (the
    dictionary page where there is one) over its compressed size."""
    ranges = []
    rg = md.row_group(k)
    for c in range(rg.num_columns):
        col = rg.column(c)
        start = col.data_page_offset
        if col.has_dictionary_page and col.dictionary_page_offset is not None:
            start = min(start, col.dictionary_page_offset)
        ranges.append((start, col.total_compressed_size))
    return ranges


def footer_start(path):
    """Where the footer's metadata begins: file length - 8 - its length."""
    data = path.read_bytes()
    assert data[-4:] == b"PAR1", "not a Parquet file"
    (n,) = struct.unpack("<I", data[-8:-4])
    return len(data) - 8 - n


def damaged_copy(src, dest, md, keep):
    """A copy of src with every column chunk of every row group but `keep` overwritten with
    random bytes (fixed seed); returns the number of bytes overwritten."""
    shutil.copyfile(src, dest)
    rng = random.Random(1000 + keep)
    overwritten = 0
    with open(dest, "r+b") as fh:
        for k in range(md.num_row_groups):
            if k == keep:
                continue
            for start, length in chunk_ranges(md, k):
                fh.seek(start)
                fh.write(rng.randbytes(length))
                overwritten += length
    return overwritten


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    foam_sim, scene = sys.argv[1], sys.argv[2]
    if not Path(foam_sim).is_file():
        sys.exit(f"{foam_sim}: no such binary (build it: cargo build --release --bin foam-sim)")
    # The copies are as large as the file: removed at the end, whatever happens.
    with tempfile.TemporaryDirectory(prefix="foam-stream-") as tmp:
        run(foam_sim, scene, Path(tmp))


def run(foam_sim, scene, out):
    subprocess.run([foam_sim, "--scene", scene, "--out", str(out / "sim"), "--quiet"], check=True)
    path = out / "sim" / "bubbles.parquet"
    pf = pq.ParquetFile(path)
    md = pf.metadata
    meta = json.loads(md.metadata[b"foam"])
    frames = [f for f in meta["frames"] if f["rows"] > 0]
    n = md.num_row_groups
    size = path.stat().st_size
    print(f"     {path.name}: {size} bytes, {md.num_rows} rows, {n} row groups")
    for k in range(n):
        rg = md.row_group(k)
        frame = frames[k]["frame"] if k < len(frames) else "?"
        print(f"     row group {k}: frame {frame}, {rg.num_rows} rows, "
              f"{sum(length for _, length in chunk_ranges(md, k))} bytes of column chunks")
    frame_col = pf.schema_arrow.get_field_index("frame")
    # Frame k's rows as pyarrow reads them, the reference for the other readers.
    truth = {}
    for k, f in enumerate(frames[:n]):
        t = pf.read_row_group(k, columns=["frame", "x"])
        truth[f["frame"]] = (t.num_rows, math.fsum(t.column("x").to_pylist()))

    def enough_to_matter():
        assert n >= 3, f"the scene should write at least 3 non-empty frames, it wrote {n}"
        assert min(f["rows"] for f in frames) >= 10_000, [f["rows"] for f in frames]

    def one_row_group_per_frame_with_statistics():
        assert n == len(frames), (n, len(frames))
        last = None
        for k, f in enumerate(frames):
            rg = md.row_group(k)
            assert rg.num_rows == f["rows"], (k, rg.num_rows, f["rows"])
            st = rg.column(frame_col).statistics
            assert st is not None and st.has_min_max, f"row group {k}: no min/max of `frame`"
            assert st.min == st.max == f["frame"], (k, st.min, st.max, f["frame"])
            assert last is None or st.min > last, f"row group {k}: frame {st.min} after {last}"
            last = st.min

    def row_group_k_is_frame_k():
        for k, f in enumerate(frames):
            t = pf.read_row_group(k, columns=["frame", "id"])
            assert t.num_rows == f["rows"]
            assert pc.min_max(t.column("frame")).as_py() == {"min": f["frame"], "max": f["frame"]}
            streamed = list(pf.iter_batches(batch_size=4096, row_groups=[k], columns=["frame", "id"]))
            assert sum(b.num_rows for b in streamed) == f["rows"]
            assert all(set(b.column(0).to_pylist()) == {f["frame"]} for b in streamed)
            ids = [i for b in streamed for i in b.column(1).to_pylist()]
            assert ids == t.column("id").to_pylist()

    def whole_file_streams_in_frame_order():
        counts = {}
        last = -1
        for b in pf.iter_batches(batch_size=4096, columns=["frame"]):
            col = b.column(0).to_pylist()
            assert col[0] >= last and col == sorted(col), "frames out of order in a batch"
            last = col[-1]
            for v in col:
                counts[v] = counts.get(v, 0) + 1
        assert counts == {f["frame"]: f["rows"] for f in frames}, counts

    copies = {}

    def damaged_copies_hide_every_other_frame():
        # The chunk ranges are disjoint and end before the footer, so the footer survives.
        ranges = sorted(r for k in range(n) for r in chunk_ranges(md, k))
        for (a, la), (b, _) in zip(ranges, ranges[1:]):
            assert a + la <= b, ("column chunks overlap", a, la, b)
        end = footer_start(path)
        assert ranges[-1][0] + ranges[-1][1] <= end, "a column chunk runs into the footer"
        overwritten = []
        for k in range(n):
            dest = out / f"only-frame-{frames[k]['frame']}.parquet"
            overwritten.append(damaged_copy(path, dest, md, k))
            assert overwritten[-1] > 0.5 * size * (n - 1) / n, (overwritten, size)
            dpf = pq.ParquetFile(dest)
            assert dpf.metadata.equals(md), "the footer of the damaged copy changed"
            # pyarrow finds the damage in every other row group, and not in row group k.
            assert dpf.read_row_group(k).equals(pf.read_row_group(k))
            for j in range(n):
                if j != k:
                    try:
                        dpf.read_row_group(j)
                    except Exception:  # noqa: BLE001 - any read error shows the damage
                        continue
                    raise AssertionError(f"copy for frame {k}: row group {j} still reads")
            copies[k] = dest
        print(f"     damaged copies: {min(overwritten)} to {max(overwritten)} of {size} bytes overwritten")

    def query_prunes(engine, query):
        """`query(file, frame) -> (count, sum of x)` on each damaged copy: right for its
        frame, failing or wrong for every other."""
        assert len(copies) == n, "no damaged copies (an earlier check failed)"
        for k, dest in copies.items():
            fk = frames[k]["frame"]
            intact = query(path, fk)
            assert intact[0] == truth[fk][0], (engine, fk, intact, truth[fk])
            assert math.isclose(intact[1], truth[fk][1], rel_tol=1e-12), (engine, fk, intact, truth[fk])
            got = query(dest, fk)
            assert got == intact, f"{engine}, frame {fk} on its copy: {got}, intact {intact}"
            for j in range(n):
                if j == k:
                    continue
                fj = frames[j]["frame"]
                try:
                    other = query(dest, fj)
                except Exception:  # noqa: BLE001 - any read error shows the damage
                    continue
                assert other != query(path, fj), (
                    f"{engine}: frame {fj} reads right from the copy that keeps frame {fk} only: "
                    "the check cannot tell pruning from not")
        print(f"     {engine}: " + ", ".join(
            f"frame {frames[k]['frame']}: count {truth[frames[k]['frame']][0]}" for k in range(n)))

    def duckdb_reads_only_the_frame():
        duckdb = need("duckdb")
        con = duckdb.connect()

        def query(file, frame):
            return con.execute(
                "SELECT count(*), sum(x) FROM read_parquet(?) WHERE frame = ?", [str(file), frame]
            ).fetchone()

        query_prunes(f"duckdb {duckdb.__version__}", query)

    def polars_reads_only_the_frame():
        pl = need("polars")

        def query(file, frame):
            df = (pl.scan_parquet(file).filter(pl.col("frame") == frame)
                  .select(pl.len(), pl.col("x").sum()).collect())
            return tuple(df.row(0))

        query_prunes(f"polars {pl.__version__}", query)

    check("enough frames and rows to matter", enough_to_matter)
    check("one row group per frame, `frame` min == max, increasing", one_row_group_per_frame_with_statistics)
    check("pyarrow: row group k and its batches hold frame k's rows only", row_group_k_is_frame_k)
    check("pyarrow: iter_batches streams the whole file in frame order", whole_file_streams_in_frame_order)
    check("damaged copies: every row group but one overwritten, footer intact",
          damaged_copies_hide_every_other_frame)
    check("duckdb: WHERE frame = k reads row group k only", duckdb_reads_only_the_frame)
    check("polars: filter(frame == k) reads row group k only", polars_reads_only_the_frame)
    finish()


if __name__ == "__main__":
    main()
