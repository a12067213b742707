#!/usr/bin/env python3
"""Renders foam's 3 000-bubble benchmark frame in Mitsuba 3 and times it (BENCHMARKS.md,
"The physical model, and peers").

    cargo run --release -p foam-optics --example dump_synthetic -- 3000 > out/bench/frame3000.json
    DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \
        out/peers-venv/bin/python benches/mitsuba_foam.py out/bench/frame3000.json

(install: benches/requirements-mitsuba.txt). The llvm variants compile their kernels with
the system's libLLVM: Debian 12's libllvm19 works; the libLLVM 14 or 15 that Dr.Jit finds
by default aborts the process while compiling ("LLVM ERROR: Cannot select ... fminimum"),
hence DRJIT_LIBLLVM_PATH. `--variant scalar_rgb` needs no LLVM.

The frame is foam_optics::synthetic's jammed_foam(3000, 7) through foam_view(800, 630):
every bubble a Mitsuba `sphere` with the `thindielectric` BSDF (int_ior 1.33, ext_ior 1.0),
the floor a large diffuse `rectangle` (reflectance 0.7, foam's default object colour),
the same pinhole camera (vertical field of view, box filter), the point and directional
lights and the constant environment. The `path` integrator at 16 samples per pixel.

What is not the same as foam's physical model: Mitsuba's spheres are whole (foam cuts the
bubbles that reach below the floor by the floor plane; those parts are under the opaque
floor), every sphere surface is a film (foam's decision makes films, separating films and
Plateau borders out of the crossings, and borders scatter), each film crossing is a
path vertex counted against max_depth (foam walks straight through transmitting films on
one ray and counts only reflections, border scatterings and diffuse bounces), and
Mitsuba's lights fall off with distance (foam's point lights do not: their intensity is
scaled here by the squared distance to the camera's look-at point to match there).

Scene loading (building the scene and its acceleration structure) is timed apart from
rendering; the first render (which for the llvm variants includes compiling the kernel)
is reported apart from the best of the following ones.
"""

import argparse
import json
import math
import sys
import time


def pick_variant(asked):
    import mitsuba as mi

    candidates = [asked] if asked else ["llvm_ad_rgb", "scalar_rgb"]
    errors = []
    for v in candidates:
        if v not in mi.variants():
            errors.append(f"{v}: not in this build ({', '.join(mi.variants())})")
            continue
        try:
            mi.set_variant(v)
            return mi, v
        except Exception as e:  # e.g. no libLLVM for the llvm variants
            errors.append(f"{v}: {e}")
    sys.exit("mitsuba_foam.py: no usable variant:\n  " + "\n  ".join(errors))


def scene_dict(mi, frame, spp, max_depth, floor_half_size):
    cam = frame["camera"]
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": max_depth},
        "sensor": {
            "type": "perspective",
            "fov": cam["fov_y_deg"],
            "fov_axis": "y",
            "to_world": mi.ScalarTransform4f().look_at(
                origin=cam["position"], target=cam["look_at"], up=cam["up"]
            ),
            "sampler": {"type": "independent", "sample_count": spp},
            "film": {
                "type": "hdrfilm",
                "width": cam["width"],
                "height": cam["height"],
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },
        },
        "film_bsdf": {"type": "thindielectric", "int_ior": 1.33, "ext_ior": 1.0},
        "env": {"type": "constant", "radiance": {"type": "rgb", "value": frame["environment"]}},
    }
    floor = frame["floor"]
    if floor["normal"] != [0.0, 1.0, 0.0]:
        sys.exit("mitsuba_foam.py: expected the floor plane y = 0 with normal +y")
    # A rectangle is the square [-1, 1]^2 of z = 0 facing +z: turned to face +y.
    scene["floor"] = {
        "type": "rectangle",
        "to_world": mi.ScalarTransform4f()
        .translate(floor["point"])
        .rotate(axis=[1, 0, 0], angle=-90)
        .scale(floor_half_size),
        "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.7, 0.7, 0.7]}},
    }
    for k, light in enumerate(frame["lights"]):
        rgb = light["intensity"]
        if light["type"] == "point":
            # foam: irradiance pi * I at normal incidence, no fall-off. Mitsuba: I / d^2.
            d2 = sum((p - q) ** 2 for p, q in zip(light["position"], cam["look_at"]))
            scene[f"light{k}"] = {
                "type": "point",
                "position": light["position"],
                "intensity": {"type": "rgb", "value": [math.pi * d2 * c for c in rgb]},
            }
        elif light["type"] == "directional":
            scene[f"light{k}"] = {
                "type": "directional",
                "direction": light["direction"],
                "irradiance": {"type": "rgb", "value": [math.pi * c for c in rgb]},
            }
        else:
            sys.exit(f"mitsuba_foam.py: unknown light type {light['type']!r}")
    for k, (x, y, z, r) in enumerate(frame["bubbles"]):
        scene[f"bubble{k}"] = {
            "type": "sphere",
            "center": [x, y, z],
            "radius": r,
            "bsdf": {"type": "ref", "id": "film_bsdf"},
        }
    return scene


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("frame", help="JSON written by the dump_synthetic example")
    ap.add_argument("--variant", help="Mitsuba variant (default: llvm_ad_rgb, else scalar_rgb)")
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--max-depth", type=int, default=64)
    ap.add_argument("--runs", type=int, default=3, help="timed renders after the first")
    ap.add_argument("--floor-half-size", type=float, default=100.0)
    ap.add_argument("--out", help="write the last image here (.exr, or .png tone-mapped)")
    args = ap.parse_args()

    with open(args.frame) as f:
        frame = json.load(f)
    mi, variant = pick_variant(args.variant)
    import drjit as dr

    t0 = time.perf_counter()
    scene = mi.load_dict(scene_dict(mi, frame, args.spp, args.max_depth, args.floor_half_size))
    load_s = time.perf_counter() - t0

    def render_once():
        t = time.perf_counter()
        img = mi.render(scene, spp=args.spp)
        dr.eval(img)
        dr.sync_thread()
        return time.perf_counter() - t, img

    first_s, img = render_once()
    times = []
    for _ in range(args.runs):
        s, img = render_once()
        times.append(s)
    best = min(times) if times else first_s
    cam = frame["camera"]
    samples = cam["width"] * cam["height"] * args.spp
    print(
        f"mitsuba {mi.__version__} {variant}, {dr.thread_count()} threads, "
        f"{len(frame['bubbles'])} spheres, {cam['width']}x{cam['height']}, "
        f"{args.spp} spp, path max_depth {args.max_depth}"
    )
    print(f"scene load (incl. acceleration structure): {load_s:.3f} s")
    print(f"first render (incl. kernel compilation for llvm): {first_s:.3f} s")
    print("renders: " + ", ".join(f"{s:.3f}" for s in times) + " s")
    print(f"best render: {best:.3f} s/frame, {samples / best:.3e} camera samples/s")
    if args.out:
        mi.util.write_bitmap(args.out, img)


if __name__ == "__main__":
    main()
