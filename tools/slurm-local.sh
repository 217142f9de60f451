#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for emsus's Slurm tests and for trying
# `emsus sweep --slurm` without a cluster: munged, slurmctld and slurmd from Debian's `munge` and
# `slurm-wlm`, started directly (no systemd), with their own key, configuration, state, spool, logs
# and free ports in one directory. As root it installs the packages when they are missing.
#
#   tools/slurm-local.sh start    # prints `export SLURM_CONF=...` for sbatch, squeue, scancel
#   tools/slurm-local.sh status
#   tools/slurm-local.sh stop
set -euo pipefail
DIR="${EMSUS_SLURM_DIR:-/tmp/emsus-slurm}"
CONF="$DIR/slurm.conf"
cmd="${1:-status}"
host="$(hostname -s)"

install() {
    if command -v slurmctld >/dev/null && command -v munged >/dev/null; then
        return
    fi
    if [ "$(id -u)" != 0 ]; then
        echo "slurm-local: slurm-wlm and munge are missing; install them (as root: apt-get install slurm-wlm munge)" >&2
        exit 1
    fi
    echo "slurm-local: installing slurm-wlm and munge" >&2
    apt-get update -qq >&2
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >&2
}

free_port() {
    python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

stop() {
    for d in slurmd slurmctld munged; do
        if alive "$DIR/run/$d.pid"; then
            kill "$(cat "$DIR/run/$d.pid")" 2>/dev/null || true
        fi
    done
    for d in slurmd slurmctld munged; do
        for _ in $(seq 100); do
            alive "$DIR/run/$d.pid" || break
            sleep 0.1
        done
        rm -f "$DIR/run/$d.pid"
    done
}

start() {
    install
    if alive "$DIR/run/slurmctld.pid" && alive "$DIR/run/slurmd.pid"; then
        echo "export SLURM_CONF=$CONF"
        return
    fi
    stop
    mkdir -p "$DIR"/{munge,state,spool,log,run}
    chmod 700 "$DIR/munge"
    if [ ! -f "$DIR/munge/munge.key" ]; then
        dd if=/dev/urandom of="$DIR/munge/munge.key" bs=1024 count=1 status=none
        chmod 400 "$DIR/munge/munge.key"
    fi
    munged --force --key-file="$DIR/munge/munge.key" --socket="$DIR/munge/munge.socket" \
        --pid-file="$DIR/run/munged.pid" --log-file="$DIR/log/munged.log" \
        --seed-file="$DIR/munge/munged.seed"
    cat > "$CONF" <<CONF
ClusterName=emsus-local
SlurmctldHost=$host
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$DIR/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$DIR/state
SlurmdSpoolDir=$DIR/spool
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
# Tasks start once a CPU is free: the default batch_sched_delay (3 s) held the second wave of an
# array on this node's CPUs for 3 s.
SchedulerParameters=batch_sched_delay=0
MpiDefault=none
ReturnToService=2
MaxArraySize=100000
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF="$CONF"
    slurmctld -f "$CONF"
    slurmd -f "$CONF"
    # Ready once the node takes jobs.
    for _ in $(seq 300); do
        if sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
            echo "export SLURM_CONF=$CONF"
            return
        fi
        sleep 0.1
    done
    echo "slurm-local: the node did not come up; logs in $DIR/log" >&2
    tail -n 20 "$DIR/log/slurmctld.log" "$DIR/log/slurmd.log" >&2 || true
    exit 1
}

case "$cmd" in
    start) start ;;
    stop) stop ;;
    status)
        if alive "$DIR/run/slurmctld.pid"; then
            SLURM_CONF="$CONF" sinfo
        else
            echo "slurm-local: not running"
            exit 1
        fi
        ;;
    *) echo "usage: tools/slurm-local.sh start|stop|status" >&2; exit 2 ;;
esac
