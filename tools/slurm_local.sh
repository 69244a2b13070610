#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine (slurmctld, slurmd, munge from Debian's
# slurm-wlm and munge packages), for running sweeps as job arrays exactly as on a cluster.
#   tools/slurm_local.sh start   # configure and start the daemons (root; ~5 s)
#   tools/slurm_local.sh stop    # stop them, by their pid files
# Needs: apt-get install -y slurm-wlm munge. Settings avoid cgroups and systemd (containers,
# CI); see docs/sweeps.md. Every failure says which step failed.
set -euo pipefail

die() { echo "slurm_local: $*" >&2; exit 1; }

start() {
    [ "$(id -u)" = 0 ] || die "must run as root (it writes /etc/slurm and starts daemons)"
    for b in /usr/sbin/munged /usr/sbin/slurmctld /usr/sbin/slurmd sbatch sinfo; do
        command -v "$b" >/dev/null || die "$b not found: apt-get install -y slurm-wlm munge"
    done
    local h; h=$(hostname)
    mkdir -p /etc/slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /run/munge
    [ -f /etc/munge/munge.key ] || dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
    chown munge:munge /etc/munge/munge.key /run/munge
    chmod 400 /etc/munge/munge.key
    cat > /etc/slurm/slurm.conf <<CONF
ClusterName=local
SlurmctldHost=$h
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmUser=root
ReturnToService=2
NodeName=$h CPUs=$(nproc) RealMemory=4000 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
    if ! [ -f /run/munge/munged.pid ] || ! kill -0 "$(cat /run/munge/munged.pid)" 2>/dev/null; then
        # --force: the log folder's ownership warning is harmless here.
        /usr/sbin/munged --force || die "munged did not start"
    fi
    /usr/sbin/slurmctld || die "slurmctld did not start (see /var/log/slurm)"
    /usr/sbin/slurmd || die "slurmd did not start (see /var/log/slurm)"
    for _ in $(seq 1 60); do
        if sinfo -h -o '%t' 2>/dev/null | grep -q idle; then
            echo "slurm_local: up: $(sinfo -h -o '%P %a %D %t %N')"
            return 0
        fi
        sleep 0.5
    done
    die "the node did not become idle within 30 s: $(sinfo 2>&1 | tr '\n' ' ')"
}

stop() {
    for f in /run/slurmd.pid /run/slurmctld.pid /run/munge/munged.pid; do
        if [ -f "$f" ]; then
            local pid; pid=$(cat "$f")
            kill "$pid" 2>/dev/null || true
            for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        fi
    done
    echo "slurm_local: stopped"
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    *) die "usage: $0 start|stop" ;;
esac
