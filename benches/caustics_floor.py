#!/usr/bin/env python3
"""The floor's brightness in foam-render EXRs against a reference (BENCHMARKS.md,
"Caustics off"): per image the floor's mean (and its difference from the reference's, the
bias), the RMS of its pixels against the reference, their 99.9th percentile and maximum,
and the RMS of their standard errors (the EXR's variance channels).

    python3 benches/caustics_floor.py REF.exr IMG.exr...

The floor is where the reference's normal (N.X/Y/Z, the first hit's) is the slant shot's
slope normal; brightness is the mean of R, G and B, the raw (not denoised) mean. Standard
library only: a reader of foam-render's EXRs (one scanline part, ZIP or no compression;
half, float and uint channels), not of EXR in general.
"""

import math
import struct
import sys
import zlib

SLOPE_NORMAL = (0.0, 0.94, 0.34)


def read_exr(path):
    """(width, height, {channel: [values, row by row]})."""
    b = open(path, "rb").read()
    assert b[:4] == b"\x76\x2f\x31\x01", f"{path}: not an OpenEXR file"
    p, attrs = 8, {}
    while b[p] != 0:
        e = b.index(b"\0", p)
        name = b[p:e].decode()
        p = b.index(b"\0", e + 1) + 1
        (size,) = struct.unpack_from("<i", b, p)
        attrs[name] = b[p + 4 : p + 4 + size]
        p += 4 + size
    p += 1
    channels, v, q = [], attrs["channels"], 0
    while v[q] != 0:
        e = v.index(b"\0", q)
        (kind,) = struct.unpack_from("<i", v, e + 1)
        channels.append((v[q:e].decode(), kind))
        q = e + 17
    x0, y0, x1, y1 = struct.unpack("<4i", attrs["dataWindow"])
    w, h = x1 - x0 + 1, y1 - y0 + 1
    lines = {0: 1, 2: 1, 3: 16}[attrs["compression"][0]]
    size, fmt = {0: 4, 1: 2, 2: 4}, {0: "I", 1: "e", 2: "f"}
    offsets = struct.unpack_from("<%dQ" % ((h + lines - 1) // lines), b, p)
    out = {name: [0.0] * (w * h) for name, _ in channels}
    for o in offsets:
        y, n = struct.unpack_from("<ii", b, o)
        d = b[o + 8 : o + 8 + n]
        rows = min(lines, y1 + 1 - y)
        if len(d) < rows * w * sum(size[k] for _, k in channels):
            # ZIP: inflate, undo the byte predictor, de-interleave the two halves.
            t = bytearray(zlib.decompress(d))
            for i in range(1, len(t)):
                t[i] = (t[i - 1] + t[i] - 128) & 255
            half = (len(t) + 1) // 2
            r = bytearray(len(t))
            r[0::2], r[1::2] = t[:half], t[half:]
            d = bytes(r)
        q = 0
        for row in range(y - y0, y - y0 + rows):
            for name, k in channels:
                out[name][row * w : (row + 1) * w] = struct.unpack_from(
                    "<%d%s" % (w, fmt[k]), d, q
                )
                q += w * size[k]
    return w, h, out


def brightness(c, i, prefix=""):
    return sum(c[prefix + k][i] for k in "RGB") / 3


def main():
    ref_path, *images = sys.argv[1:]
    w, h, ref = read_exr(ref_path)
    length = math.sqrt(sum(x * x for x in SLOPE_NORMAL))
    n = [x / length for x in SLOPE_NORMAL]
    floor = [
        i
        for i in range(w * h)
        if all(abs(ref["N." + a][i] - n[k]) < 2e-3 for k, a in enumerate("XYZ"))
    ]
    rb = [brightness(ref, i) for i in floor]
    m0 = sum(rb) / len(rb)
    print(f"floor: {len(floor)} of {w * h} pixels")
    print(f"{'image':28} {'mean':>8} {'bias':>8} {'RMS':>8} {'p99.9':>8} {'max':>8} {'stderr':>8}")
    for path in [ref_path] + images:
        _, _, c = read_exr(path)
        v = [brightness(c, i) for i in floor]
        m = sum(v) / len(v)
        rms = math.sqrt(sum((a - r) ** 2 for a, r in zip(v, rb)) / len(v))
        s = sorted(v)
        se = math.sqrt(sum(brightness(c, i, "variance.") for i in floor) / len(floor))
        print(
            f"{path:28} {m:8.4f} {100 * (m - m0) / m0:+7.2f}% {rms:8.4f} "
            f"{s[int(0.999 * (len(s) - 1))]:8.4f} {s[-1]:8.4f} {se:8.4f}"
        )


if __name__ == "__main__":
    main()
