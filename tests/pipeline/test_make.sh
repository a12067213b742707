#!/usr/bin/env bash
# The Make caching promise of pipelines/common.mk, on a tiny copy of the slant shot (30
# bubbles, 3 frames, 64x48 pixels) in a temp folder, with the real common.mk and the
# repository's binaries:
#   - a full `make` builds every frame and the contact sheet; right after it, `make -n`
#     runs no stage;
#   - `touch shader.toml`: only foam-render (no foam-sim, no foam-geom);
#   - `touch view.toml`: foam-geom and foam-render, no foam-sim;
#   - `touch scene.toml`: foam-sim, foam-geom and foam-render;
#   - with an environment map named in view.toml, `touch` of the map: only foam-render, and
#     the frames' provenance names the map's hash;
#   - `make -j2` from scratch builds every frame, byte-identical to the plain `make`;
#   - `LAUNCH=prefix` runs every stage command through the prefix (same frames);
#   - a failing stage (broken shader.toml, broken scene.toml) makes `make` fail and leaves
#     no final-named file for what failed, and nothing Make takes as up to date.
# Usage: tests/pipeline/test_make.sh [BIN]   (BIN defaults to target/release; build first)
# COMMON_MK=path tests another copy of common.mk (to check that this test catches a bug).
# Exits non-zero if any check fails; the last line is "N passed, N failed".
set -u

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=$(cd "${1:-$ROOT/target/release}" 2>/dev/null && pwd || echo "${1:-$ROOT/target/release}")
MAKE=${MAKE:-make}
COMMON_MK=$(cd "$(dirname "${COMMON_MK:-$ROOT/pipelines/common.mk}")" && pwd)/$(basename "${COMMON_MK:-common.mk}")
FRAMES=3
IDS="0000 0001 0002"

# shellcheck source=../checks.sh
. "$ROOT/tests/checks.sh"

for b in foam-sim foam-geom foam-render foam-sheet; do
    if [ ! -x "$BIN/$b" ]; then
        bad "binary $BIN/$b exists (run: cargo build --release --bins)"
        finish
    fi
done

TMP=$(mktemp -d "${TMPDIR:-/tmp}/foam-make-test.XXXXXX")
trap 'rm -rf "$TMP"' EXIT
SHOT=$TMP/shot
tiny_slant "$SHOT" "$FRAMES" "$COMMON_MK"
cd "$SHOT" || exit 1

# The stage commands `make -n` would run: how many of each.
dry_run() { $MAKE -n 2>&1; }
count() { grep -c -- "$1" <<<"$2"; }
expect_stages() { # expect_stages WHAT SIM GEOM RENDER: exact counts in `make -n`
    local what=$1 out
    out=$(dry_run)
    local s g r
    s=$(count "/foam-sim " "$out"); g=$(count "/foam-geom " "$out"); r=$(count "/foam-render " "$out")
    if [ "$s" -eq "$2" ] && [ "$g" -eq "$3" ] && [ "$r" -eq "$4" ]; then
        ok "$what: make -n runs foam-sim x$2, foam-geom x$3, foam-render x$4"
    else
        bad "$what: make -n should run foam-sim x$2, foam-geom x$3, foam-render x$4; runs x$s, x$g, x$r" "$out"
    fi
}
build() { # build WHAT [make args]: a real build that must succeed
    local what=$1 out; shift
    if out=$($MAKE "$@" 2>&1); then ok "$what: make${*:+ $*} succeeds"; else bad "$what: make${*:+ $*} succeeds" "$out"; fi
}
all_frames() {
    local i
    for i in $IDS; do [ -s "out/frames/$i.png" ] && [ -s "out/geom/$i.parquet" ] || return 1; done
    [ -s out/sim/bubbles.parquet ] && [ -s out/contact-sheet.png ]
}
no_temp_files() { [ -z "$(find out -name '*.tmp*' -o -name '*.partial.*' 2>/dev/null)" ]; }

# 1. A full build, then nothing to do.
build "full build"
check "full build: every frame, geometry, sim and contact sheet present" all_frames
check "full build: no temp files left" no_temp_files
expect_stages "right after a full build" 0 0 0
out=$(dry_run)
check "right after a full build: make -n runs no foam-sheet" test "$(count '/foam-sheet ' "$out")" -eq 0
mkdir -p "$TMP/serial" && cp out/frames/*.png "$TMP/serial/"

# 2. touch shader.toml: only renders (and the sheet from them).
touch shader.toml
expect_stages "after touch shader.toml" 0 0 $FRAMES
build "after touch shader.toml"
expect_stages "after re-rendering" 0 0 0

# 3. touch view.toml: geometry and renders, no sim.
touch view.toml
expect_stages "after touch view.toml" 0 $FRAMES $FRAMES
build "after touch view.toml"
expect_stages "after redoing geometry and frames" 0 0 0

# 4. touch scene.toml: everything.
touch scene.toml
expect_stages "after touch scene.toml" 1 $FRAMES $FRAMES
build "after touch scene.toml"
expect_stages "after redoing everything" 0 0 0

# 5. make -j2 from scratch: every frame, the same bytes as the plain build.
rm -rf out
build "from scratch" -j2
check "make -j2 from scratch: every frame, geometry, sim and contact sheet present" all_frames
same=1
for i in $IDS; do cmp -s "out/frames/$i.png" "$TMP/serial/$i.png" || same=0; done
check "make -j2 frames are byte-identical to the plain make's" test $same -eq 1
expect_stages "right after make -j2" 0 0 0

# 5b. A render variant on the same geometry: another shader file renders only frames,
# into out/frames/<its stem>/, with --samples from SAMPLES; the default frames stay.
sed 's/^model = .*/model = "physical"/' shader.toml | grep -v -E '^(plateau_exponent|diffusion|plateau_opacity|plateau_color|film_tint)' >shader-physical.toml
out=$($MAKE -n SHADER=shader-physical.toml SAMPLES=2 2>&1)
check "variant: make -n SHADER=shader-physical.toml runs no foam-sim or foam-geom" test "$(count '/foam-sim ' "$out")$(count '/foam-geom ' "$out")" = "00"
check "variant: it renders every frame with the variant's shader and --samples 2" test "$(grep -c -- '--shader shader-physical.toml --samples 2 --out out/frames/shader-physical/' <<<"$out")" -eq "$FRAMES"
build "variant" SHADER=shader-physical.toml SAMPLES=2
variant_frames() {
    local i
    for i in $IDS; do [ -s "out/frames/shader-physical/$i.png" ] || return 1; done
    [ -s out/contact-sheet-shader-physical.png ]
}
check "variant: every frame in out/frames/shader-physical and its contact sheet" variant_frames
same=1
for i in $IDS; do cmp -s "out/frames/$i.png" "$TMP/serial/$i.png" || same=0; done
check "variant: the default frames are untouched" test $same -eq 1
expect_stages "right after the variant" 0 0 0

# 5c. LAUNCH prefixes every stage command: a launcher that logs its command and runs it
# sees each stage once per target, and the frames are the plain build's.
printf '#!/usr/bin/env bash\necho "$*" >>"%s"\nexec "$@"\n' "$TMP/launch.log" >"$TMP/launch.sh"
chmod +x "$TMP/launch.sh"
rm -rf out
build "with a launcher" -j2 LAUNCH="$TMP/launch.sh"
launched() { grep -c -- "/$1 " "$TMP/launch.log"; }
check "LAUNCH: the launcher ran foam-sim x1, foam-geom x$FRAMES, foam-render x$FRAMES, foam-sheet x1" \
    test "$(launched foam-sim) $(launched foam-geom) $(launched foam-render) $(launched foam-sheet)" = "1 $FRAMES $FRAMES 1"
same=1
for i in $IDS; do cmp -s "out/frames/$i.png" "$TMP/serial/$i.png" || same=0; done
check "LAUNCH: the frames are byte-identical to the plain make's" test $same -eq 1
expect_stages "right after the launched build" 0 0 0

# 5d. An environment map (here a frame's own EXR, an RGB image like any other) named in
# view.toml: a new map re-renders the frames, and only them.
cp view.toml "$TMP/view.good"
cp out/frames/0000.exr sky.exr
sed -i '/^\[environment\]/,/^\[/s/^color = .*/map = "sky.exr"/' view.toml
check "map: view.toml names sky.exr" grep -q '^map = "sky.exr"' view.toml
build "with an environment map"
expect_stages "right after the build with a map" 0 0 0
map_hash="sha256:$(sha256sum sky.exr | cut -c1-64)"
check "map: the frames' provenance names the map's hash" grep -q -a -- "$map_hash" out/frames/0001.png
touch sky.exr
expect_stages "after touch sky.exr" 0 0 $FRAMES
build "after touch sky.exr"
expect_stages "after re-rendering with the map" 0 0 0
cp "$TMP/view.good" view.toml
rm sky.exr

# 6. A failing render (unknown key in shader.toml), from scratch: make fails, no frame.
cp shader.toml "$TMP/shader.good"
printf '\n[foam.bogus]\nkey = 1\n' >>shader.toml
rm -rf out
if out=$($MAKE 2>&1); then bad "broken shader.toml: make fails" "$out"; else ok "broken shader.toml: make fails"; fi
check "broken shader.toml: geometry of frame 0000 was made (the failure is the render's)" test -s out/geom/0000.parquet
leftover=$(ls out/frames/*.png out/frames/*.exr 2>/dev/null)
check "broken shader.toml: no out/frames/NNNN.png or .exr left" test -z "$leftover"
check "broken shader.toml: no contact sheet" test ! -e out/contact-sheet.png
check "broken shader.toml: no temp files left" no_temp_files

# 6b. The same failure over a finished build: the old frame may stay, but Make must not
# take it as up to date (the next make re-renders every frame).
cp "$TMP/shader.good" shader.toml
build "repaired shader.toml"
printf '\n[foam.bogus]\nkey = 1\n' >>shader.toml
if out=$($MAKE 2>&1); then bad "broken shader.toml over a build: make fails" "$out"; else ok "broken shader.toml over a build: make fails"; fi
expect_stages "after the failed re-render" 0 0 $FRAMES
cp "$TMP/shader.good" shader.toml
build "repaired shader.toml again"
check "repaired shader.toml: every frame present" all_frames

# 7. A failing sim (unknown key in scene.toml): make fails, no bubbles file, no frames.
printf '\n[foam_typo]\nk = 1\n' >>scene.toml
rm -rf out
if out=$($MAKE 2>&1); then bad "broken scene.toml: make fails" "$out"; else ok "broken scene.toml: make fails"; fi
leftover=$(ls out/sim/bubbles.parquet out/sim/bubbles.mcap out/geom/*.parquet out/frames/*.png 2>/dev/null)
check "broken scene.toml: no bubbles.parquet/.mcap, geometry or frames" test -z "$leftover"

finish
