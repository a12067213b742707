#!/usr/bin/env python3
"""Clean frames measured: denoising and adaptive sampling against a reference.

On frames of pipelines/glass and pipelines/slant with their physically based shader
(`shader-physical.toml`), at a reduced size (the shot's view.toml copied with a smaller
image.width/height), this renders with foam-render and measures each image against a
reference: the same view at twice the width and height with --ref-spp samples,
box-halved (4 × as many samples a pixel, on random streams of their own, since a sample's
stream is seeded by its pixel: a reference at the same size would share its first
streams with every image).

The error: the relative RMSE, the RMS over pixels of |brightness − reference's| over the
reference's brightness held at 0.03 from below (brightness: the mean of R, G, B; 0.03 is
the renderer's DARK_FLOOR, so this is the measure adaptive sampling's noise threshold
bounds, as in lib/foam-optics/examples/adaptive_error.rs); beside it the plain RMSE over
the reference's mean brightness. The raw frame is the EXR's R, G, B, the denoised one
its denoised.R/G/B. Flicker: the same relative measure of the change between consecutive
frames of glass (a still camera), for 16 samples and --flicker-spp, raw and denoised.

Times are the foam-render process's CPU seconds (user + system, all threads). The
denoiser's share is measured once per size (the same 16-sample frame with and without
denoising, the median of three) and taken off for the raw frames: it does not depend on
the samples.

    make oidn   # the denoiser, into .venv
    cargo build --release --workspace --bin foam-render --bin foam-sim --bin foam-geom
    FOAM_OIDN_LIB=$PWD/.venv python3 benches/clean_frames.py [--work DIR] [--width W --height H]
        [--ref-spp N] [--flicker-spp N] [--parts error,curves,flicker] [--lighting shot|sky]
        [--uniform 16,32,...] [--thresholds 0.1,0.05,...]   (see --help; BENCHMARKS.md
        "Clean frames" for the runs and their numbers)

Renders are kept in DIR (default /tmp/clean_frames) and reused when their EXR and time
file are there, so a rerun only reprints. Pure Python (the standard library): the EXR is
read by the small reader below (scanline, ZIP or none, half or float channels).
"""

import argparse
import json
import os
import re
import resource
import struct
import subprocess
import sys
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DARK_FLOOR = 0.03


# --- The EXR reader -------------------------------------------------------------------

def _half(h):
    s, e, m = h >> 15, (h >> 10) & 0x1F, h & 0x3FF
    if e == 0:
        v = m / 1024.0 * 2.0 ** -14
    elif e == 31:
        v = float("inf") if m == 0 else float("nan")
    else:
        v = (1.0 + m / 1024.0) * 2.0 ** (e - 15)
    return -v if s else v


_HALF = [_half(i) for i in range(65536)]


def read_exr(path):
    """The channels of a single-part scanline EXR: {name: [floats, row-major]}, w, h."""
    data = Path(path).read_bytes()
    assert data[:4] == b"\x76\x2f\x31\x01", f"{path}: not an OpenEXR file"
    pos = 8
    attrs = {}
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode()
        end2 = data.index(b"\0", end + 1)
        kind = data[end + 1:end2].decode()
        (size,) = struct.unpack_from("<i", data, end2 + 1)
        attrs[name] = (kind, data[end2 + 5:end2 + 5 + size])
        pos = end2 + 5 + size
    pos += 1
    channels = []
    raw = attrs["channels"][1]
    p = 0
    while raw[p] != 0:
        end = raw.index(b"\0", p)
        (ptype,) = struct.unpack_from("<i", raw, end + 1)
        channels.append((raw[p:end].decode(), ptype))
        p = end + 17
    x0, y0, x1, y1 = struct.unpack("<4i", attrs["dataWindow"][1])
    w, h = x1 - x0 + 1, y1 - y0 + 1
    compression = attrs["compression"][1][0]
    lines = {0: 1, 2: 1, 3: 16}[compression]
    chunks = (h + lines - 1) // lines
    offsets = struct.unpack_from(f"<{chunks}Q", data, pos)
    out = {name: [] for name, _ in channels}
    for off in offsets:
        y, size = struct.unpack_from("<ii", data, off)
        block = data[off + 8:off + 8 + size]
        n_lines = min(lines, y1 + 1 - y)
        expected = sum(w * (2 if t == 1 else 4) for _, t in channels) * n_lines
        if compression and size < expected:
            t = bytearray(zlib.decompress(block))
            for i in range(1, len(t)):
                t[i] = (t[i - 1] + t[i] - 128) & 0xFF
            half = (len(t) + 1) // 2
            block = bytearray(len(t))
            block[0::2] = t[:half]
            block[1::2] = t[half:]
        q = 0
        for _ in range(n_lines):
            for name, ptype in channels:
                if ptype == 1:
                    vals = struct.unpack_from(f"<{w}H", block, q)
                    out[name].extend(_HALF[v] for v in vals)
                    q += 2 * w
                else:
                    vals = struct.unpack_from(f"<{w}{'f' if ptype == 2 else 'I'}", block, q)
                    out[name].extend(vals)
                    q += 4 * w
    return out, w, h


def brightness(ch, prefix=""):
    r, g, b = ch[prefix + "R"], ch[prefix + "G"], ch[prefix + "B"]
    return [(x + y + z) / 3.0 for x, y, z in zip(r, g, b)]


def halved(img, w, h):
    """A 2w × 2h image's box-filtered w × h."""
    out = [0.0] * (w * h)
    for i, v in enumerate(img):
        x, y = i % (2 * w), i // (2 * w)
        out[(y // 2) * w + x // 2] += v / 4.0
    return out


def relative_rmse(img, ref):
    s = sum(((p - r) / max(r, DARK_FLOOR)) ** 2 for p, r in zip(img, ref))
    return (s / len(ref)) ** 0.5


def rmse_over_mean(img, ref):
    """The plain RMSE over the reference's mean brightness: the bright pixels weigh."""
    s = sum((p - r) ** 2 for p, r in zip(img, ref))
    return (s / len(ref)) ** 0.5 / (sum(ref) / len(ref))


def relative_change(a, b, ref_a, ref_b):
    """Flicker: the RMS over pixels of the change between two consecutive frames, each
    pixel's over the steadier sequence's mean of the two (`ref_a`, `ref_b`) held at 0.03
    from below, as the error is measured."""
    s = sum(((x - y) / max((ra + rb) / 2, DARK_FLOOR)) ** 2
            for x, y, ra, rb in zip(a, b, ref_a, ref_b))
    return (s / len(a)) ** 0.5


# --- Rendering ------------------------------------------------------------------------

SKY = "[environment]\ncolor = [0.8, 0.85, 0.9]\n"


def small_view(args, shot, w, h):
    """The shot's view.toml with image.width/height replaced (and with `--lighting sky`,
    its lights and environment replaced by a bright sky), written into the work dir."""
    text = (ROOT / "pipelines" / shot / "view.toml").read_text()
    text = re.sub(r"(?m)^width\s*=.*$", f"width = {w}", text, count=1)
    text = re.sub(r"(?m)^height\s*=.*$", f"height = {h}", text, count=1)
    if args.lighting == "sky":
        start = text.index("[[light]]")
        assert text.rstrip().endswith("]") and "map" not in text[start:], shot
        text = text[:start] + SKY
    path = args.work / f"{shot}-view-{w}x{h}-{args.lighting}.toml"
    path.write_text(text)
    return path


def geometry(shot, work, frame):
    """The shot's geometry of one frame, through its Makefile (the shot's own view)."""
    out = work / shot
    target = out / "geom" / f"{frame:04d}.parquet"
    if not target.exists():
        subprocess.run(["make", "-C", str(ROOT / "pipelines" / shot), f"OUT={out}",
                        str(target)], check=True, stdout=subprocess.DEVNULL)
    return target


def cpu_children():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def render(args, shot, frame, view, spp, name, threshold=None, denoise=True):
    """Renders (or reuses) one EXR; returns its channels, size and times."""
    work = args.work
    exr = work / f"renders-{args.width}x{args.height}-{args.lighting}" / f"{name}.exr"
    meta = exr.with_suffix(".json")
    if not (exr.exists() and meta.exists()):
        exr.parent.mkdir(parents=True, exist_ok=True)
        cmd = [str(args.bin / "foam-render"), "--geom", str(geometry(shot, work, frame)),
               "--view", str(view), "--shader",
               str(ROOT / "pipelines" / shot / "shader-physical.toml"),
               "--samples", str(spp), "--threads", str(args.threads),
               "--out", str(exr.with_suffix(".png")), "--exr", str(exr),
               "--denoise" if denoise else "--no-denoise"]
        if threshold is not None:
            cmd += ["--noise-threshold", str(threshold)]
        t = cpu_children()
        p = subprocess.run(cmd, check=True, capture_output=True, text=True)
        cpu = cpu_children() - t
        line = (p.stdout + p.stderr).strip().splitlines()[-1]
        m = re.search(r"([\d.]+) s render \(([\d.]+) s in all\)", line)
        d = re.search(r"denoised \([^,]*, ([\d.]+) s\)", line)
        s = re.search(r"([\d.]+) samples/px", line)
        meta.write_text(json.dumps({
            "cpu_s": cpu, "render_wall_s": float(m.group(1)),
            "all_wall_s": float(m.group(2)),
            "denoise_wall_s": float(d.group(1)) if d else 0.0,
            "samples_px": float(s.group(1)), "summary": line}))
        print(f"  {name}: {cpu:.2f} CPU s; {line}", file=sys.stderr)
    ch, w, h = read_exr(exr)
    return ch, w, h, json.loads(meta.read_text())


def reference(args, shot, frame):
    view = small_view(args, shot, 2 * args.width, 2 * args.height)
    ch, w, h, t = render(args, shot, frame, view, args.ref_spp,
                         f"{shot}-{frame:04d}-ref{args.ref_spp}", denoise=False)
    return halved(brightness(ch), w // 2, h // 2), t


def denoise_cpu(args, shot, frame, view):
    """The denoiser's CPU seconds at this size: with minus without, median of three."""
    diffs = []
    for i in range(3):
        _, _, _, on = render(args, shot, frame, view, 16, f"{shot}-{frame:04d}-dn-on{i}")
        _, _, _, off = render(args, shot, frame, view, 16, f"{shot}-{frame:04d}-dn-off{i}",
                              denoise=False)
        diffs.append(on["cpu_s"] - off["cpu_s"])
    return sorted(diffs)[1]


def time_to(points, target):
    """The time at which error reaches `target`, interpolated log-log between the first
    two points that straddle it (points: (time, error), sorted by time); None if never."""
    from math import exp, log
    for (t0, e0), (t1, e1) in zip(points, points[1:]):
        if e0 <= target:
            return t0
        if e1 <= target < e0:
            f = (log(target) - log(e0)) / (log(e1) - log(e0))
            return exp(log(t0) + f * (log(t1) - log(t0)))
    return points[-1][0] if points and points[-1][1] <= target else None


def extrapolated(points, target, own):
    """Where error = a · time^b, fitted (least squares in logs) to `points` with the
    reference's own error `own` taken off each in quadrature, reaches `target`; and b."""
    from math import exp, log
    pts = [(log(t), 0.5 * log(e * e - own * own)) for t, e in points if e > own]
    if len(pts) < 2:
        return None, None
    mx = sum(x for x, _ in pts) / len(pts)
    my = sum(y for _, y in pts) / len(pts)
    b = sum((x - mx) * (y - my) for x, y in pts) / sum((x - mx) ** 2 for x, _ in pts)
    return (exp(mx + (log(target) - my) / b) if b < 0 else None), b


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, default=Path("/tmp/clean_frames"))
    ap.add_argument("--bin", type=Path, default=Path(
        os.environ.get("CARGO_TARGET_DIR", ROOT / "target")) / "release")
    ap.add_argument("--width", type=int, default=100)
    ap.add_argument("--height", type=int, default=79)
    ap.add_argument("--ref-spp", type=int, default=1024,
                    help="samples of the 2x-size reference (a pixel gets 4x as many)")
    ap.add_argument("--flicker-spp", type=int, default=256)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--glass-frame", type=int, default=100)
    ap.add_argument("--slant-frame", type=int, default=60)
    ap.add_argument("--flicker-frames", type=int, default=8)
    ap.add_argument("--shots", default="glass,slant", help="the shots of the error part")
    ap.add_argument("--uniform", default="16,32,64,128,256")
    ap.add_argument("--thresholds", default="0.2,0.1,0.05,0.03")
    ap.add_argument("--max-spp", type=int, default=1024, help="adaptive sampling's most")
    ap.add_argument("--target", type=float, default=0.02)
    ap.add_argument("--parts", default="error,curves,flicker")
    ap.add_argument("--lighting", choices=["shot", "sky"], default="shot",
                    help="the shot's lights, or a bright sky alone (environment [0.8, 0.85, "
                    "0.9], no lights: no highlights of small lights in the films)")
    args = ap.parse_args()
    args.work.mkdir(parents=True, exist_ok=True)
    parts = args.parts.split(",")
    w, h = args.width, args.height
    print(f"{w}x{h}, {args.lighting} lighting, reference {2 * w}x{2 * h} at {args.ref_spp} samples halved "
          f"({4 * args.ref_spp} a pixel), {args.threads} threads, load {os.getloadavg()}")

    if "error" in parts:
        print("\n| shot, frame | raw 16 spp | denoised 16 spp | ratio | RMSE/mean raw "
              "| denoised | ratio |\n|---|---:|---:|---:|---:|---:|---:|")
        frames = {"glass": args.glass_frame, "slant": args.slant_frame}
        for shot in args.shots.split(","):
            frame = frames[shot]
            ref, _ = reference(args, shot, frame)
            view = small_view(args, shot, w, h)
            ch, _, _, _ = render(args, shot, frame, view, 16, f"{shot}-{frame:04d}-u16")
            raw = relative_rmse(brightness(ch), ref)
            dn = relative_rmse(brightness(ch, "denoised."), ref)
            m_raw = rmse_over_mean(brightness(ch), ref)
            m_dn = rmse_over_mean(brightness(ch, "denoised."), ref)
            print(f"| {shot} {frame} | {raw:.4f} | {dn:.4f} | {dn / raw:.2f} | {m_raw:.4f} "
                  f"| {m_dn:.4f} | {m_dn / m_raw:.2f} |")

    if "curves" in parts:
        shot, frame = "glass", args.glass_frame
        ref, _ = reference(args, shot, frame)
        view = small_view(args, shot, w, h)
        dn_cpu = denoise_cpu(args, shot, frame, view)
        print(f"\nglass {frame}: the denoiser's CPU s at {w}x{h}: {dn_cpu:.2f}")
        print("\n| sampling | samples/px | CPU s raw | relative RMSE raw | CPU s denoised "
              "| relative RMSE denoised | RMSE/mean raw | denoised |"
              "\n|---|---:|---:|---:|---:|---:|---:|---:|")
        curves = {}
        runs = [("uniform", int(n), None) for n in args.uniform.split(",") if n]
        runs += [("adaptive", args.max_spp, float(t)) for t in args.thresholds.split(",") if t]
        for kind, spp, thr in runs:
            name = f"{shot}-{frame:04d}-" + (f"u{spp}" if thr is None else f"a{thr}-{spp}")
            ch, _, _, t = render(args, shot, frame, view, spp, name, threshold=thr)
            raw = relative_rmse(brightness(ch), ref)
            dn = relative_rmse(brightness(ch, "denoised."), ref)
            m_raw = rmse_over_mean(brightness(ch), ref)
            m_dn = rmse_over_mean(brightness(ch, "denoised."), ref)
            c_raw, c_dn = t["cpu_s"] - dn_cpu, t["cpu_s"]
            label = kind if thr is None else f"adaptive {thr}"
            print(f"| {label} | {t['samples_px']:.1f} | {c_raw:.2f} | {raw:.4f} | {c_dn:.2f} "
                  f"| {dn:.4f} | {m_raw:.4f} | {m_dn:.4f} |")
            for metric, e_raw, e_dn in [("relative", raw, dn), ("over mean", m_raw, m_dn)]:
                curves.setdefault((metric, kind, "raw"), []).append((c_raw, e_raw))
                curves.setdefault((metric, kind, "denoised"), []).append((c_dn, e_dn))
        print(f"\n| error | sampling | CPU s to {args.target:.0%} raw | denoised |"
              "\n|---|---|---:|---:|")
        for metric in ["relative", "over mean"]:
            for kind in sorted({k for _, k, _ in curves}, reverse=True):
                cells = []
                for which in ["raw", "denoised"]:
                    pts = sorted(curves[(metric, kind, which)])
                    t = time_to(pts, args.target)
                    cells.append(f"{t:.2f}" if t is not None else
                                 f"not reached (best {min(e for _, e in pts):.4f})")
                print(f"| {metric} | {kind} | {cells[0]} | {cells[1]} |")
        # The reference's own relative RMSE: uniform sampling's error falls as 1/N, so
        # E(n)² = v/n + v/(4 · ref_spp) at the first count n, the reference's v/(4 · ref_spp).
        n = int(args.uniform.split(",")[0])
        e_n = curves[("relative", "uniform", "raw")][0][1]
        own = e_n * (n / (n + 4 * args.ref_spp)) ** 0.5
        print(f"\nthe reference's own relative RMSE, from uniform's {n} samples: {own:.4f}; "
              f"extrapolated (error = a·time^b, that taken off in quadrature), CPU s to "
              f"{args.target:.0%}:\n\n| sampling | raw | b | denoised | b |\n|---|---:|---:|---:|---:|")
        for kind in sorted({k for _, k, _ in curves}, reverse=True):
            cells = []
            for which in ["raw", "denoised"]:
                t, b = extrapolated(curves[("relative", kind, which)], args.target, own)
                cells += [f"{t:.0f}" if t else "-", f"{b:.2f}" if b else "-"]
            print(f"| {kind} | " + " | ".join(cells) + " |")

    if "flicker" in parts:
        shot, f0, n = "glass", args.glass_frame, args.flicker_frames
        view = small_view(args, shot, w, h)
        seqs = {"raw 16": [], "denoised 16": [], f"raw {args.flicker_spp}": [],
                f"denoised {args.flicker_spp}": []}
        for f in range(f0, f0 + n):
            ch, _, _, _ = render(args, shot, f, view, 16, f"{shot}-{f:04d}-u16")
            seqs["raw 16"].append(brightness(ch))
            seqs["denoised 16"].append(brightness(ch, "denoised."))
            ch, _, _, _ = render(args, shot, f, view, args.flicker_spp,
                                 f"{shot}-{f:04d}-u{args.flicker_spp}")
            seqs[f"raw {args.flicker_spp}"].append(brightness(ch))
            seqs[f"denoised {args.flicker_spp}"].append(brightness(ch, "denoised."))
        print(f"\nflicker, glass frames {f0}-{f0 + n - 1}: mean relative frame-to-frame "
              "change\n\n| sequence | mean | min | max |\n|---|---:|---:|---:|")
        steady = seqs[f"denoised {args.flicker_spp}"]
        for name, seq in seqs.items():
            c = [relative_change(a, b, ra, rb)
                 for a, b, ra, rb in zip(seq, seq[1:], steady, steady[1:])]
            print(f"| {name} | {sum(c) / len(c):.4f} | {min(c):.4f} | {max(c):.4f} |")


if __name__ == "__main__":
    main()
