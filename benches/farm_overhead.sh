#!/usr/bin/env bash
# The farm's overhead: the same shot from scratch with `make -j2` and with
# `foam-farm submit --wait` on a one-node Slurm cluster of this machine's cores (started
# in a scratch folder by tests/farm/cluster.sh, stopped at the end), rounds alternating.
# The same work both ways: make -j2 gives every stage one thread, and so does the farm
# here (--sim-cpus 1, --task-cpus 1, two tasks at a time on 2 cores). Every farm round's
# frames are checked byte for byte against make's.
# Shots: "tiny" (the tests' copy of slant: 30 bubbles, 3 frames, 64x48) and "short" (the
# first 25 frames of pipelines/slant as it is: 700 bubbles, 800x630), with --chunk 1
# and --chunk 5.
# Usage: benches/farm_overhead.sh [ROUNDS] [BIN]   (default 3 rounds, target/release;
# needs root, slurm-wlm and munge)
set -u
ROOT=$(cd "$(dirname "$0")/.." && pwd)
ROUNDS=${1:-3}
BIN=$(cd "${2:-$ROOT/target/release}" && pwd) || exit 1
. "$ROOT/tests/farm/cluster.sh"
cluster_tools || exit 1

TMP=$(mktemp -d "${TMPDIR:-/tmp}/foam-farm-bench.XXXXXX")
trap 'cluster_stop; rm -rf "$TMP"' EXIT
cluster_start "$TMP/cluster" || exit 1

shot() { # shot NAME FRAMES COUNT SIZE: a copy of slant in $TMP/NAME
    local d=$TMP/$1
    mkdir -p "$d"
    cp "$ROOT/pipelines/slant/view.toml" "$ROOT/pipelines/slant/shader.toml" "$d/"
    sed -e "s/^frames = .*/frames = $2/" ${3:+-e "s/^count = .*/count = $3/"} \
        "$ROOT/pipelines/slant/scene.toml" >"$d/scene.toml"
    [ -n "$4" ] && sed -i -e "s/^width = .*/width = ${4%x*}/" -e "s/^height = .*/height = ${4#*x}/" "$d/view.toml"
    printf 'OUT ?= out\nBIN = %s\ninclude %s/pipelines/common.mk\n' "$BIN" "$ROOT" >"$d/Makefile"
}
shot tiny 3 30 64x48
shot short 25 "" ""

now() { date +%s.%N; }
median() { sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
fastest() { sort -g | head -n 1; }
minus() { awk -v a="$1" -v b="$2" 'BEGIN {print a - b}'; }

echo "| shot | frames | --chunk | jobs, tasks | make -j2 s (fastest, median) | farm s (fastest, median) | farm - make s (medians) |"
echo "|---|---:|---:|---|---:|---:|---:|"
for case in "tiny 3 1" "short 25 1" "short 25 5"; do
    set -- $case
    name=$1 frames=$2 chunk=$3
    d=$TMP/$name
    : >"$TMP/make.t"
    : >"$TMP/farm.t"
    for r in $(seq 1 "$ROUNDS"); do
        rm -rf "$TMP/make-out" "$TMP/farm-out"
        t0=$(now)
        make -C "$d" -j2 OUT="$TMP/make-out" >/dev/null 2>&1 || { echo "make failed"; exit 1; }
        t1=$(now)
        "$BIN/foam-farm" submit --shot "$d" --out "$TMP/farm-out" --chunk "$chunk" \
            --sim-cpus 1 --task-cpus 1 --wait --poll-s 0.2 >"$TMP/farm.log" 2>&1 ||
            { cat "$TMP/farm.log"; exit 1; }
        t2=$(now)
        for f in $(cd "$TMP/make-out" && find . -type f); do
            cmp -s "$TMP/make-out/$f" "$TMP/farm-out/$f" || { echo "farm's $f differs from make's"; exit 1; }
        done
        minus "$t1" "$t0" >>"$TMP/make.t"
        minus "$t2" "$t1" >>"$TMP/farm.t"
    done
    m=$(median <"$TMP/make.t")
    f=$(median <"$TMP/farm.t")
    jobs=$(grep -c '^foam-farm: submitted' "$TMP/farm.log")
    tasks=$((1 + 2 * ((frames + chunk - 1) / chunk) + 1))
    printf '| %s | %s | %s | %s, %s | %.2f, %.2f | %.2f, %.2f | %.2f |\n' "$name" "$frames" \
        "$chunk" "$jobs" "$tasks" "$(fastest <"$TMP/make.t")" "$m" "$(fastest <"$TMP/farm.t")" "$f" "$(minus "$f" "$m")"
done
echo
echo "rounds: $ROUNDS; every farm run's files byte-identical to make's"
