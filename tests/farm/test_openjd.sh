#!/usr/bin/env bash
# foam-farm's Open Job Description template, checked and run by the reference tools
# (openjd-cli, in the test venv), on a tiny copy of the slant shot (30 bubbles, 3 frames,
# 64x48 pixels) with two shader variants, against `make -j2` of the same shot:
#   - `openjd check` accepts the template; `openjd summary` counts its steps and tasks;
#   - `openjd run TEMPLATE --step Sheet --run-dependencies` runs Sim, Geometry, Render and
#     Sheet here, and every file make writes is byte-identical;
#   - run again, its tasks find everything up to date and rewrite nothing.
# Usage: tests/farm/test_openjd.sh [BIN] [OPENJD]   (defaults: target/release and
# .venv/bin/openjd, which `make venv` installs from tests/python/requirements.txt)
# Exits non-zero if any check fails; the last line is "N passed, N failed".
set -u

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=$(cd "${1:-$ROOT/target/release}" 2>/dev/null && pwd || echo "${1:-$ROOT/target/release}")
OPENJD=${2:-$ROOT/.venv/bin/openjd}
MAKE=${MAKE:-make}

# shellcheck source=../checks.sh
. "$ROOT/tests/checks.sh"

if [ ! -x "$OPENJD" ]; then
    bad "openjd exists at $OPENJD (openjd-cli: run make venv, which installs tests/python/requirements.txt)"
    finish
fi
for b in foam-sim foam-geom foam-render foam-sheet foam-farm; do
    if [ ! -x "$BIN/$b" ]; then
        bad "binary $BIN/$b exists (run: cargo build --release --bins)"
        finish
    fi
done

TMP=$(mktemp -d "${TMPDIR:-/tmp}/foam-openjd-test.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
SHOT=$TMP/shot
tiny_slant "$SHOT" 3 "$ROOT/pipelines/common.mk" shader-iridescent.toml
REF=$TMP/make
for shader in shader.toml shader-iridescent.toml; do
    if ! out=$($MAKE -C "$SHOT" -j2 OUT="$REF" SHADER=$shader 2>&1); then
        bad "the make reference (SHADER=$shader) builds" "$out"
        finish
    fi
done

OUT=$TMP/out
JOB=$TMP/job.json
if out=$("$BIN/foam-farm" openjd --shot "$SHOT" --out "$OUT" --chunk 2 --sim-cpus 2 \
    --shader "$SHOT/shader.toml" --shader "$SHOT/shader-iridescent.toml" --template "$JOB" 2>&1); then
    ok "foam-farm openjd writes the template"
else
    bad "foam-farm openjd writes the template" "$out"
    finish
fi
if out=$("$OPENJD" check "$JOB" 2>&1); then ok "openjd check accepts it"; else bad "openjd check accepts it" "$out"; fi
out=$("$OPENJD" summary "$JOB" 2>&1)
# Sim 1, Geometry 2 chunks, Render 2 variants x 2 chunks, Sheet 2 variants.
check "openjd summary: 4 steps, 9 tasks" grep -q 'Total tasks: 9' <<<"$out"
check "openjd summary: steps Sim, Geometry, Render, Sheet in order" \
    test "$(grep -o "^[0-9]*\. '[A-Za-z]*'" <<<"$out" | tr '\n' ' ')" = "1. 'Sim' 2. 'Geometry' 3. 'Render' 4. 'Sheet' "

if out=$(timeout 300 "$OPENJD" run "$JOB" --step Sheet --run-dependencies 2>&1); then
    ok "openjd run --step Sheet --run-dependencies succeeds"
else
    bad "openjd run --step Sheet --run-dependencies succeeds" "$(tail -n 40 <<<"$out")"
fi
diff=
n=0
for f in $(cd "$REF" && find . -type f | sort); do
    n=$((n + 1))
    cmp -s "$REF/$f" "$OUT/$f" || diff="$diff $f"
done
if [ -z "$diff" ] && [ "$n" -eq 19 ]; then
    ok "every file make writes ($n: sim, geometry, frames, EXRs, both sheets) is byte-identical"
else
    bad "every file make writes (19) is byte-identical; $n compared, differ or missing:$diff"
fi

touch "$TMP/stamp"
sleep 0.01
if out=$(timeout 300 "$OPENJD" run "$JOB" --step Sheet --run-dependencies 2>&1); then
    ok "openjd run again succeeds"
else
    bad "openjd run again succeeds" "$(tail -n 40 <<<"$out")"
fi
newer=$(find "$OUT" -type f -newer "$TMP/stamp")
check "openjd run again: everything up to date, nothing rewritten" test -z "$newer"
check "openjd run again: the tasks said so" grep -q 'sim/bubbles.parquet is up to date' <<<"$out"

finish
