#!/usr/bin/env bash
# Time and peak memory of every stage at 10^5 and 10^6 bubbles (BENCHMARKS.md, "Scale"):
# a dense block (a jittered cubic lattice of spacing 1.7 r, r = 0.03 ± 15 %, on a floor,
# as bench_table's dense foams) from a file source, 4 frames simulated, frame 3 flattened
# and rendered at 800×630 in both light models (1 sample a pixel), the camera far enough
# to see the whole 10^6 block; then the 10^6 block from far away with and without level of
# detail.
# Usage: benches/scale.sh [BIN] [WORK]   (BIN: target/release; WORK: a temp folder)
# Needs .venv (make venv) for pyarrow, and GNU time (/usr/bin/time).
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BIN=$(cd "${1:-$ROOT/target/release}" && pwd)
WORK=${2:-$(mktemp -d "${TMPDIR:-/tmp}/foam-scale.XXXXXX")}
mkdir -p "$WORK"
cd "$WORK"
PY=$ROOT/.venv/bin/python
"$PY" - <<'PY'
import random
import pyarrow as pa, pyarrow.parquet as pq
random.seed(1)
h, r = 1.7 * 0.03, 0.03
for n, side in [(100_000, 47), (1_000_000, 100)]:
    cols = {"x": [], "y": [], "z": [], "radius": []}
    for k in range(n):
        i, j, l = k % side, (k // side) % side, k // (side * side)
        cols["x"].append(i * h + random.uniform(-0.003, 0.003))
        cols["y"].append(r + l * h + random.uniform(-0.003, 0.003))
        cols["z"].append(j * h + random.uniform(-0.003, 0.003))
        cols["radius"].append(r * random.uniform(0.85, 1.15))
    pq.write_table(pa.table(cols), f"seed{n}.parquet")
PY
for n in 100000 1000000; do
    cat >"scene$n.toml" <<TOML
format = "foam.scene/1"
[time]
fps = 25
frames = 4
max_step_s = 0.01
cfl = 0.2
[foam]
k_r = 1.0
k_a = 0.3
k_v = 0.5
k_air = 0.5
gravity = [0, -0.05, 0]
[[source]]
name = "packing"
file = "seed$n.parquet"
[[object]]
name = "floor"
kind = "plane"
point = [0, 0, 0]
normal = [0, 1, 0]
k_r = 2.0
k_of = 0.5
TOML
done
# view POSITION FOV WIDTH HEIGHT SAMPLES [MIN_PIXELS]: the views, all looking at the
# block's middle under the same sun and sky (level of detail at its default without
# MIN_PIXELS).
view() {
    cat <<TOML
format = "foam.view/1"
[camera]
position = $1
look_at = [2.5, 1.5, 2.5]
up = [0.0, 1.0, 0.0]
fov_y_deg = $2
[image]
width = $3
height = $4
samples = $5
[[light]]
kind = "directional"
direction = [-0.4, -1.0, -0.5]
intensity = [1.0, 0.97, 0.92]
[environment]
color = [0.3, 0.32, 0.35]
TOML
    if [ $# -gt 5 ]; then printf '[lod]\nmin_pixels = %s\n' "$6"; fi
}
view "[8.0, 6.0, 12.0]" 35.0 800 630 1 >view.toml
printf 'format = "foam.shader/1"\n[foam]\nior = 1.33\nplateau_width = 0.004\n[material.floor]\ncolor = [0.5, 0.5, 0.5]\n' >paper.toml
printf 'format = "foam.shader/1"\nmodel = "physical"\n[foam]\nior = 1.33\nplateau_width = 0.004\n[material.floor]\ncolor = [0.5, 0.5, 0.5]\n' >physical.toml
t() { # t LABEL COMMAND...: wall time and peak resident memory
    local label=$1; shift
    /usr/bin/time -f "$label: %e s, peak %M KB" "$@" 2>&1 >/dev/null | tail -n 1
}
for n in 100000 1000000; do
    t "foam-sim $n, 4 frames, Parquet + MCAP" "$BIN/foam-sim" --scene "scene$n.toml" --out "sim$n" --threads 2 --quiet
    t "foam-sim $n, 4 frames, Parquet only" "$BIN/foam-sim" --scene "scene$n.toml" --out "simp$n" --format parquet --threads 2 --quiet
    t "foam-geom $n, frame 3" "$BIN/foam-geom" --sim "sim$n/bubbles.parquet" --view view.toml --frame 3 --out "geom$n.parquet" --threads 2 --quiet
    t "foam-render $n, paper model" "$BIN/foam-render" --geom "geom$n.parquet" --view view.toml --shader paper.toml --out "paper$n.png" --threads 2 --quiet
    t "foam-render $n, physical, 1 spp" "$BIN/foam-render" --geom "geom$n.parquet" --view view.toml --shader physical.toml --samples 1 --out "physical$n.png" --threads 2 --quiet
    ls -l "sim$n"/bubbles.* | awk '{print "  " $9 ": " $5 " bytes"}'
done
# Level of detail on the 10^6 block seen from far away (a bubble 0.7 px at the block's
# middle, 256x192, 16 spp, physical): every bubble explicit against the default [lod].
for lod in 0 1; do
    view "[46.06, 37.14, 77.74]" 10.0 256 192 16 "$lod" >"far$lod.toml"
    t "foam-geom 1000000 far, min_pixels $lod" "$BIN/foam-geom" --sim sim1000000/bubbles.parquet --view "far$lod.toml" --frame 3 --out "far$lod.parquet" --threads 2 --quiet
    t "foam-render 1000000 far, min_pixels $lod, physical, 16 spp" "$BIN/foam-render" --geom "far$lod.parquet" --view "far$lod.toml" --shader physical.toml --out "far$lod.png" --threads 2 --quiet
    ls -l "far$lod.parquet" | awk '{print "  " $9 ": " $5 " bytes"}'
done
echo "files in $WORK"
