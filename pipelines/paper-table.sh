#!/usr/bin/env bash
# Reproduces the paper's §6.1 timings on this machine: seconds per frame for simulation
# and for rendering at 800×630, for its 700-bubble (pipelines/slant) and 3 000-bubble
# (pipelines/glass) scenes, beside the paper's numbers. Prints a Markdown table.
#
#   pipelines/paper-table.sh [THREADS]      (run from the repository root, after `make build`)
set -euo pipefail
BIN=${BIN:-target/release}
THREADS=${1:-2}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

now() { date +%s.%N; }

row() { # name shot paper_sim paper_render
    local name=$1 shot=pipelines/$2 out=$work/$2
    local t0 t1 frames sim_s render_s k n=0 total=0
    t0=$(now)
    "$BIN/foam-sim" --scene "$shot/scene.toml" --out "$out/sim" --threads "$THREADS" --quiet
    t1=$(now)
    frames=$(sed -n 's/^[[:space:]]*frames[[:space:]]*=[[:space:]]*\([0-9]*\).*/\1/p' "$shot/scene.toml" | head -n1)
    sim_s=$(awk "BEGIN { print ($t1 - $t0) / $frames }")
    local bubbles=0
    for k in $(seq $((frames / 2)) $(( (frames + 9) / 10 )) $((frames - 1)) | head -n 5); do
        "$BIN/foam-geom" --sim "$out/sim" --view "$shot/view.toml" --frame "$k" --out "$out/g.parquet" --threads "$THREADS" 2>"$out/geom.log"
        bubbles=$((bubbles + $(sed -n 's/.* kept [0-9]* of \([0-9]*\) bubbles.*/\1/p' "$out/geom.log" | tail -n 1)))
        t0=$(now)
        "$BIN/foam-render" --geom "$out/g.parquet" --view "$shot/view.toml" --shader "$shot/shader.toml" --out "$out/f.png" --threads "$THREADS" --quiet
        t1=$(now)
        total=$(awk "BEGIN { print $total + $t1 - $t0 }")
        n=$((n + 1))
    done
    render_s=$(awk "BEGIN { print $total / $n }")
    bubbles=$((bubbles / n))
    printf '| %s | %s | %.3f | %.3f | %s | %s |\n' "$name" "$bubbles" "$sim_s" "$render_s" "$3" "$4"
}

echo "| scene | bubbles (mean of the rendered frames) | sim s/frame | render s/frame (800×630, 1 spp) | paper sim | paper render |"
echo "|---|---:|---:|---:|---:|---:|"
row "700 bubbles (slant, Fig. 9)" slant 4 40
row "3 000 bubbles (glass)" glass 28 90
