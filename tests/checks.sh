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
