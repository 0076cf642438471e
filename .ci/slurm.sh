#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for tests/slurm.rs: `.ci/slurm.sh start` installs
# Debian's slurm-wlm and munge if they are missing, writes a slurm.conf for this host into
# $ROULETTE_SLURM_DIR (default /tmp/roulette-slurm), starts munged, slurmctld and slurmd, and
# waits until the node takes jobs; `.ci/slurm.sh stop` stops them. Needs root (as CI runs).
# Clients find the cluster with SLURM_CONF=$ROULETTE_SLURM_DIR/slurm.conf.
set -euo pipefail
dir=${ROULETTE_SLURM_DIR:-/tmp/roulette-slurm}
conf=$dir/slurm.conf
case "${1:-}" in
start)
    if ! command -v slurmctld >/dev/null 2>&1 || ! command -v munged >/dev/null 2>&1; then
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null
    fi
    mkdir -p "$dir/state" "$dir/spool" "$dir/log"
    host=$(hostname)
    node=$(slurmd -C | head -1)   # NodeName=HOST CPUs=… RealMemory=…: what this machine has
    cat > "$conf" <<CONF
ClusterName=roulette-ci
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
$node State=UNKNOWN
PartitionName=ci Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
    # munge: its socket folder must exist and belong to munge.
    mkdir -p /run/munge && chown munge:munge /run/munge
    if ! pgrep -x munged >/dev/null; then
        runuser -u munge -- munged
    fi
    export SLURM_CONF=$conf
    slurmctld -f "$conf"
    slurmd -f "$conf"
    for _ in $(seq 1 60); do
        if sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
            echo "slurm: one-node cluster '$host' up ($conf)"
            exit 0
        fi
        sleep 1
    done
    echo "slurm: the node did not come up; logs in $dir/log" >&2
    tail -20 "$dir/log/"*.log >&2 || true
    exit 1
    ;;
stop)
    for d in slurmd slurmctld; do
        [ -f "$dir/$d.pid" ] && kill "$(cat "$dir/$d.pid")" 2>/dev/null || true
    done
    pkill -x munged 2>/dev/null || true
    ;;
*)
    echo "usage: .ci/slurm.sh start|stop" >&2
    exit 2
    ;;
esac
