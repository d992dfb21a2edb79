#!/usr/bin/env bash
# A one-node Slurm cluster on this host, for `launcher pipeline --executor slurm` and its test.
#
#   scripts/slurm-local.sh start   # installs slurm-wlm + munge (Debian) if missing, starts munged,
#                                  # slurmctld and slurmd; returns once the node is idle
#   scripts/slurm-local.sh stop    # cancels every job, stops the daemons
#
# Needs root. State, spool and logs live under /tmp/clad-slurm; the config is /etc/slurm/slurm.conf
# (no accounting storage: use squeue/scontrol, not sacct).
set -euo pipefail

state=/tmp/clad-slurm
conf=/etc/slurm/slurm.conf

die() { echo "slurm-local: $*" >&2; exit 1; }

install() {
    if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null; then
        return
    fi
    command -v apt-get >/dev/null || die "slurm-wlm is not installed and there is no apt-get to install it"
    echo "slurm-local: installing slurm-wlm and munge" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq >/dev/null || die "apt-get update failed"
    apt-get install -y -qq slurm-wlm munge >/dev/null || die "apt-get install slurm-wlm munge failed"
}

start_munge() {
    if pgrep -x munged >/dev/null; then
        return
    fi
    mkdir -p /run/munge /var/lib/munge /var/log/munge /etc/munge
    if [ ! -s /etc/munge/munge.key ]; then
        if command -v mungekey >/dev/null; then mungekey --create --force >/dev/null 2>&1 || true; fi
        [ -s /etc/munge/munge.key ] || dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
    fi
    chown -R munge:munge /run/munge /var/lib/munge /var/log/munge /etc/munge
    chmod 0700 /etc/munge /var/lib/munge /var/log/munge
    chmod 0755 /run/munge
    chmod 0400 /etc/munge/munge.key
    runuser -u munge -- /usr/sbin/munged 9>&- || die "munged did not start"
    munge -n | unmunge >/dev/null || die "munge does not work"
}

write_config() {
    local host node
    host=$(hostname -s)
    # slurmd -C prints this host's NodeName line (CPUs, sockets, cores, memory).
    node=$(slurmd -C | head -n 1)
    [ -n "$node" ] || die "slurmd -C printed nothing"
    mkdir -p /etc/slurm "$state/state" "$state/spool"
    cat >"$conf" <<EOF
ClusterName=clad-local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
StateSaveLocation=$state/state
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/slurmctld.log
SlurmdLogFile=$state/slurmd.log
SlurmctldTimeout=30
SlurmdTimeout=30
$node State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

start() {
    [ "$(id -u)" = 0 ] || die "needs root (it installs packages and starts daemons)"
    # One start at a time: two at once (e.g. two tests) would run apt-get side by side, and the
    # second fails on apt's lock, or start the daemons twice. The daemons do not inherit the lock.
    exec 9>"$state.lock"
    flock -w 900 9 || die "another slurm-local.sh start held $state.lock for 15 min"
    install
    start_munge
    if ! pgrep -x slurmctld >/dev/null; then
        write_config
        slurmctld 9>&- || die "slurmctld did not start (see $state/slurmctld.log)"
    fi
    pgrep -x slurmd >/dev/null || slurmd 9>&- || die "slurmd did not start (see $state/slurmd.log)"
    local host
    host=$(hostname -s)
    for _ in $(seq 1 60); do
        local s
        s=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
        case "$s" in
            idle* | mixed* | allocated*) echo "slurm-local: node $host is $s" >&2; return ;;
            down* | drain*) scontrol update nodename="$host" state=resume >/dev/null 2>&1 || true ;;
        esac
        sleep 1
    done
    die "the node did not become idle in 60 s (sinfo: $(sinfo -h 2>&1 | head -n 1); see $state/*.log)"
}

stop() {
    scancel --full --user="$(id -un)" >/dev/null 2>&1 || true
    for d in slurmd slurmctld; do
        if [ -f "$state/$d.pid" ]; then kill "$(cat "$state/$d.pid")" 2>/dev/null || true; fi
        pkill -x "$d" 2>/dev/null || true
    done
    echo "slurm-local: stopped" >&2
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    *) die "usage: $0 start|stop" ;;
esac
