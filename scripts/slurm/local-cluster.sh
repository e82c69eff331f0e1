#!/usr/bin/env bash
# A single-node Slurm cluster on loopback, for tests: writes a minimal slurm.conf for this host,
# starts munged (unless one already answers), slurmctld and slurmd, and stops them again.
#
#   scripts/slurm/local-cluster.sh start     # prints the SLURM_CONF line to export
#   eval "$(scripts/slurm/local-cluster.sh env)"
#   sbatch ... / squeue / sinfo
#   scripts/slurm/local-cluster.sh stop      # stops exactly the daemons start started
#   scripts/slurm/local-cluster.sh status
#
# Needs Debian's slurm-wlm and munge (apt-get install slurm-wlm munge) and root (the daemons run
# as root, SlurmUser=root). Everything lives under $SLURM_LOCAL_DIR (default
# /tmp/pvrnn-slurm): slurm.conf, state, spool, logs, pid files. The node gets all CPUs of the
# host and 90 % of its memory; jobs are tracked by process (proctrack/linuxproc, no cgroups).
set -euo pipefail

DIR=${SLURM_LOCAL_DIR:-/tmp/pvrnn-slurm}
CONF=$DIR/slurm.conf
HOST=$(hostname -s)

die() { echo "local-cluster.sh: $*" >&2; exit 1; }

write_conf() {
    local cpus mem_mb
    cpus=$(nproc)
    mem_mb=$(awk '/MemTotal/ {printf "%d", $2 / 1024 * 0.9}' /proc/meminfo)
    mkdir -p "$DIR/state" "$DIR/spool" "$DIR/log"
    cat >"$CONF.tmp" <<EOF
# written by scripts/slurm/local-cluster.sh for host $HOST
ClusterName=pvrnn-local
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=${SLURM_LOCAL_CTLD_PORT:-6817}
SlurmdPort=${SLURM_LOCAL_SLURMD_PORT:-6818}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=task=2
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$DIR/log/jobcomp.txt
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=1
ReturnToService=2
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
MinJobAge=300
KillWait=5
Waittime=0
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/slurmctld.pid
SlurmdPidFile=$DIR/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=local Nodes=$HOST Default=YES MaxTime=INFINITE State=UP OverSubscribe=NO
EOF
    mv "$CONF.tmp" "$CONF"
}

munge_ok() { command -v munge >/dev/null && munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }

pid_alive() { [[ -f $1 ]] && kill -0 "$(cat "$1")" 2>/dev/null; }

start() {
    [[ $(id -u) == 0 ]] || die "run as root (the daemons run as SlurmUser=root)"
    command -v slurmctld >/dev/null || die "slurmctld not found: apt-get install slurm-wlm munge"
    if pid_alive "$DIR/slurmctld.pid"; then die "already running (pid $(cat "$DIR/slurmctld.pid")); stop first"; fi
    write_conf
    if munge_ok; then
        echo "munged already running; leaving it alone"
        rm -f "$DIR/munged.started"
    else
        mkdir -p /run/munge /var/lib/munge /var/log/munge
        [[ -f /etc/munge/munge.key ]] || die "/etc/munge/munge.key missing (reinstall munge)"
        munged --force --pid-file="$DIR/munged.pid" --log-file="$DIR/log/munged.log"
        touch "$DIR/munged.started"
        for _ in $(seq 50); do munge_ok && break; sleep 0.1; done
        munge_ok || die "munged does not answer (see $DIR/log/munged.log)"
    fi
    # a clean controller state each time (-c): no jobs left over from an earlier test
    slurmctld -f "$CONF" -c
    slurmd -f "$CONF"
    export SLURM_CONF=$CONF
    for _ in $(seq 60); do
        if sinfo -h -N -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
            echo "local cluster up: node $HOST, $(nproc) CPUs; export SLURM_CONF=$CONF"
            return 0
        fi
        sleep 0.5
    done
    sinfo -N -l >&2 || true
    tail -n 20 "$DIR/log/slurmctld.log" "$DIR/log/slurmd.log" >&2 || true
    stop || true
    die "the node did not become idle within 30 s"
}

stop_pid() {
    local f=$1 name=$2 pid
    if [[ -f $f ]]; then
        pid=$(cat "$f")
        if kill -0 "$pid" 2>/dev/null; then
            kill "$pid"
            for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
            if kill -0 "$pid" 2>/dev/null; then kill -9 "$pid" 2>/dev/null || true; fi
            echo "stopped $name ($pid)"
        fi
        rm -f "$f"
    fi
}

stop() {
    if [[ -f $CONF ]] && pid_alive "$DIR/slurmctld.pid"; then
        # cancel what is left so slurmd has no job steps to keep alive
        SLURM_CONF=$CONF scancel --full --quiet --user="$(id -un)" 2>/dev/null || true
    fi
    stop_pid "$DIR/slurmd.pid" slurmd
    stop_pid "$DIR/slurmctld.pid" slurmctld
    if [[ -f $DIR/munged.started ]]; then
        stop_pid "$DIR/munged.pid" munged
        rm -f "$DIR/munged.started"
    fi
}

status() {
    for d in slurmctld slurmd munged; do
        if pid_alive "$DIR/$d.pid"; then echo "$d: running (pid $(cat "$DIR/$d.pid"))"; else echo "$d: stopped"; fi
    done
    if pid_alive "$DIR/slurmctld.pid"; then SLURM_CONF=$CONF sinfo -N -l; fi
}

case ${1:-} in
    start) start ;;
    stop) stop ;;
    status) status ;;
    env) echo "export SLURM_CONF=$CONF" ;;
    *) die "usage: $0 start|stop|status|env" ;;
esac
