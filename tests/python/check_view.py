#!/usr/bin/env python3
"""The PNG's view transform (view.toml `image.view`, `image.exposure`) against an independent
implementation of the published formulas, with foam-render's own 16-bit PNGs read by a PNG
reader written here.

Usage: check_view.py BIN_DIR SCENE.toml VIEW.toml
Simulates SCENE, makes frame 0's geometry for VIEW, then renders it many times with a camera
that looks up into the empty sky (every pixel is the environment colour, known exactly) over
a grid of HDR colours (greys, primaries and secondaries, saturated and pastel, from 2^-12 to
2^16 times white through the exposure) and checks every pixel to 1e-3 of:
  - "agx": Blender 4.x's AgX base as its LUT generator (Eary Chow's AgX_LUT_Gen, from Troy
    Sobotka's SB2383 scripts) forms it, without the LUT's hue mix and guard rails: the
    Rec.709 -> Rec.2020 matrix derived here from the primaries and white, the inset matrix,
    the log2 encoding (-10..+6.5 stops about 0.18, the LUT's domain -10..+15), the
    generator's general sigmoid (pivots, slope 2.4, powers 1.5, zero-length linear section,
    limits (0, 0) and (1, 1)), the 2.4 power, the inverse outset matrix, back to Rec.709,
    clipped, and the sRGB transfer function;
  - "standard": the sRGB transfer function of the exposed, clipped value.
Also: `--view-transform` and `--exposure` give the same PNG as the keys; the PNG's text chunks
name the view and exposure (and a default view names neither); the EXR is the same bytes
whatever the view and exposure. Prints 'N passed, N failed'.

`check_view.py --table` prints the reference on inputs a render cannot make (negative, NaN,
infinite, beyond +15 stops) as the rows of the table that foam-render's view_transform unit
test compares with.
"""
import struct
import subprocess
import sys
import tempfile
import zlib
from pathlib import Path

import numpy as np

from checks import check, finish

# ---- the reference -------------------------------------------------------------------------


def rgb_to_xyz(primaries, white):
    """The normalised primary matrix of an RGB space from its xy chromaticities."""
    def xyz(x, y):
        return np.array([x / y, 1.0, (1.0 - x - y) / y])
    p = np.stack([xyz(*c) for c in primaries], axis=1)
    return p * np.linalg.solve(p, xyz(*white))


D65 = (0.3127, 0.3290)
REC709 = rgb_to_xyz([(0.64, 0.33), (0.30, 0.60), (0.15, 0.06)], D65)
REC2020 = rgb_to_xyz([(0.708, 0.292), (0.170, 0.797), (0.131, 0.046)], D65)
TO_2020 = np.linalg.solve(REC2020, REC709)

# AgXBaseRec2020.py: the inset (SB2383, rotate [3, -1, -2], inset [0.4, 0.22, 0.13]) and the
# matrix whose inverse is the outset (rotate 0, inset [0.4, 0.22, 0.04]).
INSET = np.array([[0.856627153315983, 0.0951212405381588, 0.0482516061458583],
                  [0.137318972929847, 0.761241990602591, 0.101439036467562],
                  [0.11189821299995, 0.0767994186031903, 0.811302368396859]])
OUTSET = np.linalg.inv(np.array([[0.899796955911611, 0.0871996192028351, 0.013003424885555],
                                 [0.11142098895748, 0.875575586156966, 0.0130034248855548],
                                 [0.11142098895748, 0.0871996192028349, 0.801379391839686]]))

MIDGREY, LOG2_MIN, LOG2_MAX, LUT_MAX = 0.18, -10.0, 6.5, 15.0


def sigmoid(x, pivots, slope, lengths, powers, limits):
    """Jed Smith's tunable sigmoid in the general form of the SB2383 scripts: a line of
    `slope` through `pivots`, `lengths` long either side, then toe and shoulder curves of
    `powers` that end at `limits`."""
    px, py = pivots
    run = 1.0 / np.sqrt(slope**2 + 1.0)
    toe = (px - lengths[0] * run, py - slope * lengths[0] * run)
    shoulder = (px + lengths[1] * run, py + slope * lengths[1] * run)

    def scale(limit, transition, power):
        a = (slope * (limit[0] - transition[0])) ** -power
        b = (slope * (limit[0] - transition[0]) / (limit[1] - transition[1])) ** power - 1.0
        return (a * b) ** (-1.0 / power)

    def curve(x, s, power, transition):
        t = slope * (x - transition[0]) / s
        return s * t / (1.0 + t**power) ** (1.0 / power) + transition[1]

    # The toe's scale is the shoulder's of the curve turned half a turn about (0.5, 0.5).
    toe_scale = -scale((1.0 - limits[0][0], 1.0 - limits[0][1]),
                       (1.0 - toe[0], 1.0 - toe[1]), powers[0])
    shoulder_scale = scale(limits[1], shoulder, powers[1])
    with np.errstate(invalid="ignore"):
        return np.where(
            x < toe[0], curve(x, toe_scale, powers[0], toe),
            np.where(x <= shoulder[0], slope * (x - toe[0]) + toe[1],
                     curve(x, shoulder_scale, powers[1], shoulder)))


def srgb(v):
    """The sRGB transfer function of values clipped to [0, 1]."""
    c = np.clip(np.nan_to_num(v, nan=0.0), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1.0 / 2.4) - 0.055)


def agx(rgb):
    """Linear Rec.709 (any shape ending in 3) to AgX's display values."""
    rgb = np.nan_to_num(np.asarray(rgb, dtype=np.float64), nan=0.0, posinf=np.inf)
    c = np.maximum(rgb, 0.0) @ (INSET @ TO_2020).T
    with np.errstate(divide="ignore"):
        log = (np.log2(c / MIDGREY) - LOG2_MIN) / (LOG2_MAX - LOG2_MIN)
    log = np.clip(log, 0.0, (LUT_MAX - LOG2_MIN) / (LOG2_MAX - LOG2_MIN))
    y = sigmoid(log, pivots=(-LOG2_MIN / (LOG2_MAX - LOG2_MIN), MIDGREY ** (1.0 / 2.4)),
                slope=2.4, lengths=(0.0, 0.0), powers=(1.5, 1.5), limits=((0.0, 0.0), (1.0, 1.0)))
    linear = (y**2.4) @ (np.linalg.inv(TO_2020) @ OUTSET).T
    return srgb(linear)


# ---- a PNG reader --------------------------------------------------------------------------


def read_png(path):
    """An RGB PNG of 8 or 16 bits: (rows of [r, g, b] in [0, 1], {keyword: text})."""
    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, text = 8, b"", {}
    while pos < len(data):
        (n,), kind = struct.unpack(">I", data[pos:pos + 4]), data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + n]
        assert zlib.crc32(kind + body) == struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]
        pos += 12 + n
        if kind == b"IHDR":
            w, h, bits, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert colour == 2 and interlace == 0 and bits in (8, 16), (colour, bits)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"tEXt":
            k, v = body.split(b"\0", 1)
            text[k.decode("latin-1")] = v.decode("latin-1")
    raw = zlib.decompress(idat)
    bpp, stride = 3 * bits // 8, w * 3 * bits // 8
    rows, prev = [], bytearray(stride)
    for r in range(h):
        f, line = raw[r * (stride + 1)], bytearray(raw[r * (stride + 1) + 1:(r + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b, c = prev[i], prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
            else:
                assert f == 0, f
        rows.append(bytes(line))
        prev = line
    dtype, top = (">u2", 65535.0) if bits == 16 else ("u1", 255.0)
    px = np.frombuffer(b"".join(rows), dtype=dtype).astype(np.float64) / top
    return px.reshape(h * w, 3), text


# ---- the renders ---------------------------------------------------------------------------

SKY_VIEW = """format = "foam.view/1"
# Straight up from above the foam: every ray leaves the scene.
[camera]
position = [0, 5, 0]
look_at = [0, 6, 0]
up = [0, 0, -1]
fov_y_deg = 20
[image]
width = 3
height = 2
{image}
[environment]
color = [{r!r}, {g!r}, {b!r}]
"""

# Greys, primaries, secondaries, saturated and pastel mixes and a near-black blue, each at
# white's level or below; the exposures take them from 2^-12 to 2^16 times that.
COLOURS = [(1.0, 1.0, 1.0), (0.18, 0.18, 0.18), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0),
           (0.0, 0.0, 1.0), (1.0, 1.0, 0.0), (0.0, 1.0, 1.0), (1.0, 0.0, 1.0),
           (1.0, 0.05, 0.0), (0.02, 0.3, 1.0), (0.9, 0.6, 0.5), (0.25, 0.5, 0.125),
           (0.0, 0.0, 0.003)]
EXPOSURES = [-12.0, -3.5, 0.0, 2.0, 6.0, 16.0]
TOL = 1e-3


def main():
    if sys.argv[1:] == ["--table"]:
        print_table()
        return
    bin_dir, scene, view = (Path(a) for a in sys.argv[1:4])
    out = Path(tempfile.mkdtemp(prefix="foam-check-view-"))
    subprocess.run([bin_dir / "foam-sim", "--scene", scene, "--out", out / "sim", "--quiet"],
                   check=True)
    geom = out / "geom.parquet"
    subprocess.run([bin_dir / "foam-geom", "--sim", out / "sim", "--view", view, "--frame", "0",
                    "--out", geom, "--quiet"], check=True)
    shader = out / "shader.toml"
    shader.write_text('format = "foam.shader/1"\n')
    runs = [0]

    def render(colour, image, *flags, exr=None):
        v = out / "view.toml"
        v.write_text(SKY_VIEW.format(image=image, r=colour[0], g=colour[1], b=colour[2]))
        png = out / "out.png"
        cmd = [bin_dir / "foam-render", "--geom", geom, "--view", v, "--shader", shader,
               "--out", png, "--png-depth", "16", "--quiet", *flags]
        if exr:
            cmd += ["--exr", exr]
        subprocess.run(cmd, check=True)
        runs[0] += 1
        return read_png(png)

    def worst(px, want):
        return float(np.max(np.abs(px - want)))

    def agx_matches_the_reference_over_the_grid():
        errors = []
        for c in COLOURS:
            for e in EXPOSURES:
                px, _ = render(c, f'view = "agx"\nexposure = {e!r}')
                want = agx(np.array(c, dtype=np.float32).astype(np.float64) * 2.0**e)
                if worst(px, want) > TOL:
                    errors.append((c, e, px[0].tolist(), want.tolist()))
        assert not errors, errors[:5]

    def the_grid_spans_the_curve():
        # Not a test that cannot fail: the grid reaches the toe, the shoulder and clipping.
        inputs = np.array([np.array(c) * 2.0**e for c in COLOURS for e in EXPOSURES])
        shown = agx(inputs)
        assert shown.min() < 0.02 and shown.max() > 0.999, (shown.min(), shown.max())
        assert np.any((shown > 0.3) & (shown < 0.7))
        # Bright saturated red goes towards white, where the standard view clips per channel.
        red = agx(np.array([2.0**16, 0.0, 0.0]))
        assert red.min() > 0.7, red

    def standard_matches_the_srgb_curve_with_exposure():
        for c in COLOURS[:6]:
            for e in [-2.0, 0.0, 1.5]:
                px, _ = render(c, f'view = "standard"\nexposure = {e!r}')
                want = srgb(np.array(c, dtype=np.float32).astype(np.float64) * 2.0**e)
                assert worst(px, want) < 1e-4, (c, e, px[0], want)

    def flags_give_the_keys_png_and_text_names_view_and_exposure():
        c = COLOURS[9]
        _, default_text = render(c, "")
        assert "foam:view" not in default_text and "foam:exposure" not in default_text
        keys = (out / "keys.png")
        px_keys, text = render(c, 'view = "agx"\nexposure = -1.5')
        assert (text["foam:view"], text["foam:exposure"]) == ("agx", "-1.5"), text
        (out / "out.png").rename(keys)
        px_flags, text_flags = render(c, "", "--view-transform", "agx", "--exposure", "-1.5")
        assert np.array_equal(px_keys, px_flags)
        assert (text_flags["foam:view"], text_flags["foam:exposure"]) == ("agx", "-1.5")

    def the_exr_is_the_same_whatever_the_view():
        a, b = out / "a.exr", out / "b.exr"
        render(COLOURS[2], "", exr=a)
        render(COLOURS[2], "", "--view-transform", "agx", "--exposure", "3", exr=b)
        assert a.read_bytes() == b.read_bytes()

    check("agx matches the reference over the HDR grid", agx_matches_the_reference_over_the_grid)
    check("the grid spans the toe, the shoulder and clipping", the_grid_spans_the_curve)
    check("standard is the sRGB curve of the exposed value", standard_matches_the_srgb_curve_with_exposure)
    check("--view-transform/--exposure give the keys' PNG; text names view and exposure",
          flags_give_the_keys_png_and_text_names_view_and_exposure)
    check("the EXR is the same bytes whatever the view", the_exr_is_the_same_whatever_the_view)
    print(f"{runs[0]} renders")
    finish()


# Inputs no render makes (the renderer's radiance is never negative or NaN), for the table of
# foam-render's unit test.
TABLE_INPUTS = [(-1.0, 0.5, 0.2), (0.3, -0.2, -5.0), (float("nan"), 0.1, 0.1),
                (float("inf"), 1.0, 0.0), (1e6, 2e5, 3e4), (1e-5, 2e-5, 1e-3),
                (0.8, 0.02, 0.01), (0.01, 0.02, 40.0), (3.0, 3.0, 3.0), (0.0, 0.0, 0.0)]


def print_table():
    def f(x):
        return "f32::NAN" if np.isnan(x) else "f32::INFINITY" if np.isinf(x) else repr(float(x))
    for rgb in TABLE_INPUTS:
        shown = agx(np.array(rgb, dtype=np.float32).astype(np.float64))
        print(f"([{', '.join(f(x) for x in rgb)}], [{', '.join(f'{v:.9f}' for v in shown)}]),")


if __name__ == "__main__":
    main()
