# The pass/fail bookkeeping of the shell test scripts (tests/pipeline, tests/farm), sourced
# by each: `ok NAME`, `bad NAME [DETAIL]`, `check NAME COMMAND...` (passes if the command
# succeeds), and `finish`, which prints "N passed, N failed" and exits non-zero if any
# check failed.
passed=0
failed=0
ok() { passed=$((passed + 1)); echo "ok   $1"; }
bad() { failed=$((failed + 1)); echo "FAIL $1"; [ -n "${2:-}" ] && sed 's/^/     | /' <<<"$2"; }
check() { # check NAME COMMAND...: pass if the command succeeds
    local name=$1; shift
    if "$@"; then ok "$name"; else bad "$name"; fi
}
finish() {
    echo "$passed passed, $failed failed"
    [ "$failed" -eq 0 ]
    exit
}

# tiny_slant SHOT FRAMES MAKEFILE_INCLUDE [SHADER...]: a tiny copy of pipelines/slant in the
# folder SHOT (FRAMES frames of 30 bubbles at 64x48, with shader.toml and the other slant
# shader files named), whose Makefile includes MAKEFILE_INCLUDE with BIN=$BIN.
tiny_slant() {
    local shot=$1 frames=$2 mk=$3 slant=$ROOT/pipelines/slant
    shift 3
    mkdir -p "$shot"
    cp "$slant/view.toml" "$slant/shader.toml" "${@/#/$slant/}" "$shot/"
    sed -e "s/^frames = .*/frames = $frames/" -e 's/^count = .*/count = 30/' \
        "$slant/scene.toml" >"$shot/scene.toml"
    sed -i -e 's/^width = .*/width = 64/' -e 's/^height = .*/height = 48/' "$shot/view.toml"
    # At 64x48 the slant bubbles are 1-2 pixels across: keep every one explicit, since the
    # paper's shader, which these frames use, draws no far field (docs/model.md §12).
    printf '\n[lod]\nmin_pixels = 0\n' >>"$shot/view.toml"
    cat >"$shot/Makefile" <<MK
OUT ?= out
BIN = $BIN
include $mk
MK
}
