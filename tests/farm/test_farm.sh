#!/usr/bin/env bash
# foam-farm on a real one-node Slurm cluster (munged, slurmctld and slurmd started in a
# scratch folder by tests/farm/cluster.sh and stopped by their PIDs at the end), on a tiny
# copy of the slant shot (30 bubbles, 3 frames, 64x48 pixels), against `make -j2` of the
# same shot with the real common.mk:
#   1. a submit with two shader variants, --wait: every file make writes (sim, geometry,
#      frames, EXRs, contact sheets) is byte-identical; a log per task under OUT/logs;
#   2. up to date: the same submit again submits nothing; with a third variant it submits
#      only that variant's renders and sheet, and leaves the other frames untouched;
#   3. a render task whose foam-render is killed (SIGKILL) is requeued, runs again
#      (attempt 2, skipping the frame it had made) and the shot completes, same bytes;
#   4. a render task that fails twice is not requeued again: --wait exits 1 naming the
#      task's log, the contact sheet that depends on it is cancelled;
#   5. make with LAUNCH="srun ..." on the cluster gives the same frames;
#   6. jobs that could never run: --sim-cpus beyond the node's CPUs is refused at submit,
#      naming the partition and what it has (the default fits the node); a job pending
#      for a reason that cannot clear (PartitionTimeLimit) makes --wait fail at once,
#      naming the job and the reason.
# Each run on the cluster is given 300 s (a hung cluster fails the test, it does not hang).
# Needs root and the Debian packages slurm-wlm and munge (tests/farm/setup.sh, which
# `make test-farm` runs first, installs them): without them the test fails, saying what
# is missing.
# Usage: tests/farm/test_farm.sh [BIN]   (BIN defaults to target/release; build first)
# Exits non-zero if any check fails; the last line is "N passed, N failed".
set -u

ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BIN=$(cd "${1:-$ROOT/target/release}" 2>/dev/null && pwd || echo "${1:-$ROOT/target/release}")
MAKE=${MAKE:-make}
IDS="0000 0001 0002"

# shellcheck source=../checks.sh
. "$ROOT/tests/checks.sh"

. "$ROOT/tests/farm/cluster.sh"

if [ "$(id -u)" -ne 0 ]; then
    bad "the test cluster needs root (its daemons run as root, SlurmUser=root)"
    finish
fi
if ! msg=$(cluster_tools); then
    bad "Slurm and munge are installed: $msg (Debian packages slurm-wlm and munge: tests/farm/setup.sh, run by make test-farm, installs them)"
    finish
fi
for b in foam-sim foam-geom foam-render foam-sheet foam-farm; do
    if [ ! -x "$BIN/$b" ]; then
        bad "binary $BIN/$b exists (run: cargo build --release --bins)"
        finish
    fi
done

TMP=$(mktemp -d "${TMPDIR:-/tmp}/foam-farm-test.XXXXXX")
cleanup() {
    local p
    for p in "$TMP"/victim.pid; do [ -s "$p" ] && kill -KILL "$(cat "$p")" 2>/dev/null; done
    cluster_stop
    rm -rf "$TMP"
}
trap cleanup EXIT

# The shot, and the make reference of both variants.
SHOT=$TMP/shot
tiny_slant "$SHOT" 3 "$ROOT/pipelines/common.mk" shader-iridescent.toml
sed 's/^plateau_opacity = .*/plateau_opacity = 0.6/' "$SHOT/shader.toml" >"$SHOT/shader-soft.toml"
REF=$TMP/make
for shader in shader.toml shader-iridescent.toml shader-soft.toml; do
    if ! out=$($MAKE -C "$SHOT" -j2 OUT="$REF" SHADER=$shader 2>&1); then
        bad "the make reference (SHADER=$shader) builds" "$out"
        finish
    fi
done

# same_as_make OUT [PATHS...]: every file of make's output under PATHS (default: all but
# the third variant) is in OUT with the same bytes. Prints the differences.
same_as_make() {
    local out=$1 f n=0 diff=
    shift
    local files
    if [ $# -eq 0 ]; then
        files=$(cd "$REF" && find . -type f ! -path './frames/shader-soft/*' ! -name 'contact-sheet-shader-soft.png' | sort)
    else
        files=$(cd "$REF" && find "$@" -type f | sort)
    fi
    for f in $files; do
        n=$((n + 1))
        cmp -s "$REF/$f" "$out/$f" || diff="$diff $f"
    done
    [ -z "$diff" ] && [ "$n" -gt 0 ] && return 0
    echo "differ or missing ($n compared):$diff"
    return 1
}

if ! cluster_start "$TMP/cluster"; then
    bad "the one-node test cluster starts"
    finish
fi
ok "the one-node test cluster starts (slurmctld, slurmd, munged in $TMP/cluster)"

FARM=$BIN/foam-farm
# A run that waits on the cluster for more than this has hung (exit 124: a failed check).
LIMIT="timeout 300"
TWO=(--shader "$SHOT/shader.toml" --shader "$SHOT/shader-iridescent.toml")

# 0. The dry run: render task i waits for geometry task i (aftercorr), geometry for the sim.
out=$($LIMIT "$FARM" submit --shot "$SHOT" --out "$TMP/farm" --chunk 2 --sim-cpus 2 "${TWO[@]}" --dry-run 2>&1)
check "dry run: geometry after the sim (afterok), renders after their geometry task (aftercorr)" \
    test "$(grep -c -- '--dependency=afterok:${job0}' <<<"$out") $(grep -c -- '--dependency=aftercorr:${job1}' <<<"$out")" = "1 2"
check "dry run: nothing written" test ! -e "$TMP/farm"

# 1. Two variants on the cluster, byte for byte against make.
# No --sim-cpus: its default fits the node (min(4, its CPUs); checked in 6).
if out=$($LIMIT "$FARM" submit --shot "$SHOT" --out "$TMP/farm" --chunk 2 "${TWO[@]}" --wait --poll-s 0.5 2>&1); then
    ok "submit --wait with two variants exits 0"
else
    bad "submit --wait with two variants exits 0" "$out"
fi
check "the summary ends with 'shot done'" grep -q 'foam-farm: shot done' <<<"$out"
if msg=$(same_as_make "$TMP/farm"); then
    ok "every file make writes (sim, geometry, frames, EXRs, sheets of both variants) is byte-identical"
else
    bad "every file make writes is byte-identical" "$msg"$'\n'"$out"
fi
logs=$(ls "$TMP/farm/logs"/*.log 2>/dev/null | wc -l)
# sim 1, geom 2, two renders of 2 tasks, two sheets: 9.
check "a log per task under OUT/logs (9)" test "$logs" -eq 9

# 2. Up to date: nothing to submit; a third variant renders only.
out=$($LIMIT "$FARM" submit --shot "$SHOT" --out "$TMP/farm" --chunk 2 --sim-cpus 2 "${TWO[@]}" --wait --poll-s 0.5 2>&1)
check "the same submit again submits nothing" grep -q 'nothing submitted' <<<"$out"
touch "$TMP/stamp"
sleep 0.01
if out=$($LIMIT "$FARM" submit --shot "$SHOT" --out "$TMP/farm" --chunk 2 --sim-cpus 2 "${TWO[@]}" \
    --shader "$SHOT/shader-soft.toml" --wait --poll-s 0.5 2>&1); then
    ok "a third variant: submit --wait exits 0"
else
    bad "a third variant: submit --wait exits 0" "$out"
fi
submitted=$(grep -o 'submitted [a-z-]*' <<<"$out" | tr '\n' ' ')
check "a third variant: only its render and sheet are submitted (got: $submitted)" \
    test "$submitted" = "submitted render-shader-soft submitted sheet-shader-soft "
if msg=$(same_as_make "$TMP/farm" ./frames/shader-soft ./contact-sheet-shader-soft.png 2>&1); then
    ok "a third variant: its frames and sheet are make's"
else
    bad "a third variant: its frames and sheet are make's" "$msg"
fi
newer=$(find "$TMP/farm/sim" "$TMP/farm/geom" "$TMP/farm/frames" -maxdepth 1 -type f -newer "$TMP/stamp")
newer="$newer$(find "$TMP/farm/frames/shader-iridescent" -type f -newer "$TMP/stamp")"
check "a third variant: the sim, geometry and other variants' frames are untouched" test -z "$newer"

# A stage folder with a foam-render that misbehaves: the other stages are the real ones.
wrapped() { # wrapped DIR SCRIPT: DIR holds links to the real stages and SCRIPT as foam-render
    mkdir -p "$1"
    local b
    for b in foam-sim foam-geom foam-sheet; do ln -sf "$BIN/$b" "$1/$b"; done
    printf '%s\n' "$2" >"$1/foam-render"
    chmod +x "$1/foam-render"
}

# 3. Kill a render task's foam-render: the task is requeued and the shot completes.
wrapped "$TMP/kill-bin" "#!/usr/bin/env bash
# Frame 0001, first attempt: wait here to be killed.
case \" \$* \" in *'/frames/0001.png '*)
    if [ \"\${SLURM_RESTART_COUNT:-0}\" = 0 ]; then echo \$\$ >'$TMP/victim.pid.tmp'; mv '$TMP/victim.pid.tmp' '$TMP/victim.pid'; exec sleep 300; fi ;;
esac
exec '$BIN/foam-render' \"\$@\""
$LIMIT "$FARM" submit --shot "$SHOT" --out "$TMP/kill" --chunk 2 --sim-cpus 2 --bin "$TMP/kill-bin" \
    --wait --poll-s 0.5 >"$TMP/kill.out" 2>&1 &
farm_pid=$!
for _ in $(seq 1 600); do [ -s "$TMP/victim.pid" ] && break; sleep 0.1; done
if [ -s "$TMP/victim.pid" ]; then
    kill -KILL "$(cat "$TMP/victim.pid")" && ok "killed the foam-render of frame 0001 (SIGKILL)"
    rm -f "$TMP/victim.pid"
else
    bad "the render of frame 0001 started within 60 s" "$(cat "$TMP/kill.out")"
fi
if wait "$farm_pid"; then ok "killed task: submit --wait exits 0"; else bad "killed task: submit --wait exits 0" "$(cat "$TMP/kill.out")"; fi
status=$(cat "$TMP"/kill/logs/status/render-*_0 2>/dev/null)
check "killed task: its status file says ok on attempt 2 (got: $status)" grep -q '^ok attempt=2 ' <<<"$status"
log=$(ls "$TMP"/kill/logs/render-*_0.log 2>/dev/null)
check "killed task: its log shows the kill (exit 137) and the requeue" \
    grep -q 'failed (exit 137): requeued for a second attempt' "$log"
check "killed task: the second attempt skipped frame 0000, made on the first" \
    grep -q '/frames/0000.png is up to date' "$log"
check "killed task: the summary counts one task done after a requeue" grep -q '(1 after a requeue)' "$TMP/kill.out"
if msg=$(same_as_make "$TMP/kill" ./sim ./geom ./frames/0000.png ./frames/0001.png ./frames/0002.png ./contact-sheet.png); then
    ok "killed task: the shot completes, byte-identical to make's"
else
    bad "killed task: the shot completes, byte-identical to make's" "$msg"$'\n'"$(cat "$TMP/kill.out")"
fi

# 4. A render that fails every time: reported after its one requeue, dependents cancelled.
wrapped "$TMP/fail-bin" "#!/usr/bin/env bash
case \" \$* \" in *'/frames/0002.png '*) echo 'foam-render: error: a test failure' >&2; exit 1 ;; esac
exec '$BIN/foam-render' \"\$@\""
if out=$($LIMIT "$FARM" submit --shot "$SHOT" --out "$TMP/fail" --chunk 1 --sim-cpus 2 --bin "$TMP/fail-bin" --wait --poll-s 0.5 2>&1); then
    bad "failing task: submit --wait exits non-zero" "$out"
else
    ok "failing task: submit --wait exits non-zero ($?)"
fi
line=$(grep 'FAILED task 2 ' <<<"$out")
flog=$(sed -n 's/.*; log //p' <<<"$line")
check "failing task: the summary names task 2, exit 1 on attempt 2 and its log" \
    grep -q "FAILED task 2 (frames 2..2): exit 1 on attempt 2; log $TMP/fail/logs/render-[0-9]*_2.log" <<<"$line"
check "failing task: its log holds both attempts" test "$(grep -c 'a test failure' "$flog" 2>/dev/null)" -eq 2
check "failing task: the contact sheet did not run" grep -q 'DID NOT FINISH task 0' <<<"$out"
check "failing task: no contact sheet, the other frames made" \
    test ! -e "$TMP/fail/contact-sheet.png" -a -s "$TMP/fail/frames/0000.png" -a -s "$TMP/fail/frames/0001.png"
check "failing task: the queue is empty afterwards" test -z "$(squeue -h)"

# 5. make in charge, each recipe through srun on the cluster.
if out=$($LIMIT $MAKE -C "$SHOT" -j4 OUT="$TMP/srun" LAUNCH="srun --quiet -n1 -c1" 2>&1); then
    ok "make -j4 LAUNCH=\"srun --quiet -n1 -c1\" succeeds"
else
    bad "make -j4 LAUNCH=\"srun --quiet -n1 -c1\" succeeds" "$out"
fi
check "make through srun: its commands went through srun" test "$(grep -c '^srun --quiet -n1 -c1 .*/foam-render ' <<<"$out")" -eq 3
if msg=$(same_as_make "$TMP/srun" ./sim ./geom ./frames/0000.png ./frames/0001.png ./frames/0002.png ./contact-sheet.png); then
    ok "make through srun: the same bytes as make here"
else
    bad "make through srun: the same bytes as make here" "$msg"
fi

# 6. Jobs that could never run.
cpus=$(nproc)
want=$((cpus < 4 ? cpus : 4))
out=$($LIMIT "$FARM" submit --shot "$SHOT" --out "$TMP/never" --dry-run 2>&1)
check "the default --sim-cpus fits the node's $cpus CPUs ($want)" \
    grep -q -- "--job-name=foam-shot-sim .*--cpus-per-task=$want " <<<"$out"
if out=$($LIMIT "$FARM" submit --shot "$SHOT" --out "$TMP/never" --sim-cpus $((cpus + 1)) --wait 2>&1); then
    bad "--sim-cpus $((cpus + 1)) on a node of $cpus CPUs: refused" "$out"
else
    ok "--sim-cpus $((cpus + 1)) on a node of $cpus CPUs: refused (exit $?)"
fi
check "the refusal names the partition and its node's CPUs" \
    grep -q -- "--sim-cpus $((cpus + 1)): the sim job could never run.*(debug: its largest node has $cpus CPUs); ask for $cpus or fewer" <<<"$out"
check "the refusal submitted and wrote nothing" test -z "$(squeue -h)" -a ! -e "$TMP/never/farm"
scontrol update PartitionName=debug MaxTime=1
start=$SECONDS
if out=$(timeout 60 "$FARM" submit --shot "$SHOT" --out "$TMP/never" --sbatch-arg=--time=10 --wait --poll-s 0.5 2>&1); then
    bad "a job over the partition's time limit: --wait fails" "$out"
else
    ok "a job over the partition's time limit: --wait fails (exit $?, after $((SECONDS - start)) s)"
fi
# Slurm gives such a job PartitionTimeLimit at submit, and its scheduler may later call it
# PartitionConfig (seen here on Debian's slurm-wlm): both can never clear.
if grep -Eq "job [0-9]+ \(sim\) can never start: Slurm holds it pending with reason Partition(TimeLimit|Config)" <<<"$out"; then
    ok "--wait names the job and its reason"
else
    bad "--wait names the job and its reason" "$out"
fi
check "--wait did not wait for the timeout" test "$((SECONDS - start))" -lt 50
jobs=$(squeue -h -o %F | sort -u | tr '\n' ' ')
check "the jobs are left in the queue, and the error says how to remove them ($jobs)" \
    grep -q "scancel $(sed 's/ $//' <<<"$jobs")" <<<"$out"
[ -n "$jobs" ] && scancel $jobs
scontrol update PartitionName=debug MaxTime=INFINITE

finish
