# A one-node Slurm cluster in a scratch folder, for the farm tests (sourced, not run).
#
#   . tests/farm/cluster.sh
#   cluster_start DIR     # munged, slurmctld, slurmd, all files under DIR; exports SLURM_CONF
#   ...                   # sbatch, squeue, scontrol now talk to it
#   cluster_stop          # stops the three daemons by the PIDs in their pid files
#
# Run as root (the daemons run as root, SlurmUser=root). The ports are picked free on
# 127.0.0.1, so a cluster of this kind already running elsewhere on the machine is left
# alone. Two settings are for short test jobs: AuthInfo's cred_expire=5 makes a requeued
# job eligible again after about 5 s (Slurm's default is 120 s), and SchedulerParameters
# schedule every second with no batch delay (a chain of dependent jobs then waits about a
# second per link, not tens of seconds).

CLUSTER_DIR=
CLUSTER_PIDS=()

# The tools the cluster needs; prints what is missing and returns 1 if any is.
cluster_tools() {
    local t missing=
    for t in munged mungekey slurmctld slurmd sbatch squeue scontrol sinfo; do
        command -v "$t" >/dev/null 2>&1 || missing="$missing $t"
    done
    if [ -n "$missing" ]; then
        echo "missing:$missing"
        return 1
    fi
}

# A TCP port on 127.0.0.1 that nothing listens on.
_cluster_free_port() {
    local p i
    for i in $(seq 1 50); do
        p=$((20000 + RANDOM % 30000))
        if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
            echo "$p"
            return 0
        fi
    done
    return 1
}

# cluster_start DIR: starts the cluster; returns 1 (with the logs' tails on stderr) if it
# does not come up within 30 s.
cluster_start() {
    CLUSTER_DIR=$1
    local d=$CLUSTER_DIR ctld_port slurmd_port
    mkdir -p "$d/state" "$d/spool" "$d/log" "$d/run" || return 1
    ctld_port=$(_cluster_free_port) && slurmd_port=$(_cluster_free_port) || return 1
    [ "$ctld_port" != "$slurmd_port" ] || slurmd_port=$((ctld_port + 1))
    cat >"$d/slurm.conf" <<CONF
ClusterName=foamtest
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$d/munge.sock,cred_expire=5
CredType=cred/munge
StateSaveLocation=$d/state
SlurmdSpoolDir=$d/spool
SlurmctldPidFile=$d/run/slurmctld.pid
SlurmdPidFile=$d/run/slurmd.pid
SlurmctldLogFile=$d/log/slurmctld.log
SlurmdLogFile=$d/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
MailProg=/bin/true
SchedulerParameters=sched_interval=1,bf_interval=1,sched_min_interval=0,batch_sched_delay=0
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$(nproc) RealMemory=1000 State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF=$d/slurm.conf
    mungekey -c -k "$d/munge.key" >/dev/null 2>&1 || { echo "mungekey -c -k $d/munge.key failed" >&2; return 1; }
    munged --force --key-file="$d/munge.key" --socket="$d/munge.sock" \
        --pid-file="$d/run/munged.pid" --log-file="$d/log/munged.log" \
        --seed-file="$d/munge.seed" || { _cluster_logs >&2; return 1; }
    _cluster_pid munged
    slurmctld -f "$d/slurm.conf" -i || { _cluster_logs >&2; return 1; }
    _cluster_pid slurmctld
    slurmd -f "$d/slurm.conf" -N localhost || { _cluster_logs >&2; return 1; }
    _cluster_pid slurmd
    local i st=
    for i in $(seq 1 150); do
        st=$(sinfo -h -N -o %T 2>/dev/null)
        [ "$st" = idle ] && return 0
        sleep 0.2
    done
    echo "the test cluster's node is '${st:-unknown}', not idle, after 30 s" >&2
    _cluster_logs >&2
    return 1
}

# Records a daemon's PID from its pid file (waiting up to 5 s for the file).
_cluster_pid() {
    local f=$CLUSTER_DIR/run/$1.pid i
    for i in $(seq 1 50); do
        if [ -s "$f" ]; then
            CLUSTER_PIDS+=("$(cat "$f")")
            return 0
        fi
        sleep 0.1
    done
    echo "$1 wrote no pid file $f" >&2
}

_cluster_logs() {
    local f
    for f in "$CLUSTER_DIR"/log/*.log; do
        [ -f "$f" ] && { echo "--- $f"; tail -n 20 "$f"; }
    done
}

# Stops the daemons by their PIDs (slurmd, slurmctld, munged), waits up to 10 s for each.
cluster_stop() {
    local i p n
    for ((i = ${#CLUSTER_PIDS[@]} - 1; i >= 0; i--)); do
        p=${CLUSTER_PIDS[$i]}
        kill "$p" 2>/dev/null || continue
        for n in $(seq 1 100); do
            # Gone, or a zombie waiting for a parent that is not us.
            [ -d "/proc/$p" ] || break
            grep -q '^[0-9]* ([^)]*) Z' "/proc/$p/stat" 2>/dev/null && break
            sleep 0.1
        done
    done
    CLUSTER_PIDS=()
}
