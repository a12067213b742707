#!/usr/bin/env bash
# What the farm tests need on this machine, set up when missing: Debian's slurm-wlm and
# munge (the one-node test cluster of tests/farm/cluster.sh), installed with apt-get when
# this runs as root and they are not on PATH. Where they cannot be installed (not root, no
# apt-get, the install fails, or the tools are still not on PATH afterwards) it exits 1
# saying what is missing; it never skips.
# Usage: tests/farm/setup.sh   (`make test-farm` and `make test` run it first)
set -u
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
. "$ROOT/tests/farm/cluster.sh"

msg=$(cluster_tools) && exit 0
fail() {
    echo "tests/farm/setup.sh: the farm tests need Slurm and munge: $msg; $1" >&2
    exit 1
}
[ "$(id -u)" -eq 0 ] || fail "install them as root (apt-get install slurm-wlm munge); the tests also need root"
command -v apt-get >/dev/null 2>&1 || fail "no apt-get here: install Slurm (slurmctld, slurmd, sbatch, squeue, scontrol, sinfo) and munge (munged, mungekey)"
echo "tests/farm/setup.sh: $msg: installing slurm-wlm and munge with apt-get"
export DEBIAN_FRONTEND=noninteractive
if ! { apt-get -o DPkg::Lock::Timeout=600 update -qq &&
    apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends slurm-wlm munge >/dev/null; }; then
    fail "apt-get install slurm-wlm munge failed (see above)"
fi
msg=$(cluster_tools) || fail "still missing after apt-get installed slurm-wlm and munge (is /usr/sbin on PATH?)"
echo "tests/farm/setup.sh: slurm-wlm and munge installed"
