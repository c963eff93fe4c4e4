#!/usr/bin/env bash
# A real single-node SLURM on this host, for testing `aec study slurm` (tests/it/slurm_study.rs,
# scripts/slurm-study-test.sh). Debian's packages (slurm-wlm 22.05 on Debian 12), the daemons
# started as plain processes (no systemd: this runs in containers and VMs without it).
#
#   scripts/slurm-local.sh start    install if missing, write the configuration, start munged,
#                                   slurmctld and slurmd, wait until the node is idle
#   scripts/slurm-local.sh stop     cancel every job, stop the daemons (packages stay)
#   scripts/slurm-local.sh status   sinfo and squeue
#   scripts/slurm-local.sh logs     the tails of the daemons' logs
#
# Needs root (apt-get, /etc/slurm, the daemons). `start` is idempotent: daemons that already run
# are left alone, unless the configuration it writes differs from the one they run with (then
# they are restarted). The cluster: ClusterName=aec-test, one node (this host, its CPUs and
# memory as `slurmd -C` reports them), one partition `debug` (the default), consumable cores
# (two 1-CPU tasks run at once on 2 cores), no cgroups, no accounting (no sacct: finished jobs
# are known to `scontrol show job` for MinJobAge seconds only).
#
# Environment: SLURM_LOCAL_TIMEOUT (seconds to wait for the node, default 60).
#
# Exit status: 0 done; 1 a daemon did not start or the node did not become idle (the logs'
# tails are printed); 2 a usage error or not root.

set -euo pipefail

readonly CONF_DIR=/etc/slurm
readonly CONF=$CONF_DIR/slurm.conf
readonly CTLD_SPOOL=/var/spool/slurmctld
readonly SLURMD_SPOOL=/var/spool/slurmd
readonly LOG_DIR=/var/log/slurm
readonly CTLD_LOG=$LOG_DIR/slurmctld.log
readonly SLURMD_LOG=$LOG_DIR/slurmd.log
readonly CTLD_PID=/run/slurmctld.pid
readonly SLURMD_PID=/run/slurmd.pid
readonly MUNGE_RUN=/run/munge
readonly MUNGE_PID=$MUNGE_RUN/munged.pid
readonly MUNGE_KEY=/etc/munge/munge.key
readonly MUNGE_LOG=/var/log/munge/munged.log
readonly TIMEOUT=${SLURM_LOCAL_TIMEOUT:-60}

say() { printf 'slurm-local: %s\n' "$*"; }
die() { printf 'slurm-local: %s\n' "$*" >&2; exit "${2:-1}"; }

usage() {
    sed -n '2,/^$/{s/^# \{0,1\}//;p}' "$0" >&2
    exit 2
}

need_root() {
    [[ $(id -u) -eq 0 ]] || die "must run as root (apt-get, /etc/slurm, the daemons)" 2
}

# The pid in a pid file when that process is alive, else nothing (status 1).
live_pid() {
    local file=$1 pid
    [[ -s $file ]] || return 1
    pid=$(<"$file")
    [[ $pid =~ ^[0-9]+$ ]] && kill -0 "$pid" 2>/dev/null || return 1
    # A daemon that exited stays a zombie until its parent reaps it, and a container's init
    # may take its time (or never do it): a zombie is not running.
    [[ $(sed 's/.*) //' "/proc/$pid/stat" 2>/dev/null | cut -d' ' -f1) != Z ]] || return 1
    printf '%s\n' "$pid"
}

# Waits until the process of a pid file is gone (up to $2 seconds); status 1 if it is not.
wait_gone() {
    local file=$1 seconds=$2 i
    for ((i = 0; i < seconds * 5; i++)); do
        live_pid "$file" >/dev/null || return 0
        sleep 0.2
    done
    return 1
}

# Stops the daemon of a pid file: SIGTERM, then SIGKILL after 15 s.
stop_pid() {
    local name=$1 file=$2 pid
    pid=$(live_pid "$file") || return 0
    say "stopping $name (pid $pid)"
    kill -TERM "$pid" 2>/dev/null || true
    if ! wait_gone "$file" 15; then
        say "$name (pid $pid) ignored SIGTERM; SIGKILL"
        kill -KILL "$pid" 2>/dev/null || true
        wait_gone "$file" 5 || die "$name (pid $pid) does not stop"
    fi
    rm -f "$file"
}

log_tails() {
    local log
    for log in "$MUNGE_LOG" "$CTLD_LOG" "$SLURMD_LOG"; do
        [[ -f $log ]] || continue
        printf '\n---- last 25 lines of %s ----\n' "$log" >&2
        tail -n 25 "$log" >&2
    done
}

# ---- installation -----------------------------------------------------------------------------

install_packages() {
    local missing=() pkg
    for pkg in slurm-wlm slurmctld slurmd slurm-client munge; do
        dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed' ||
            missing+=("$pkg")
    done
    ((${#missing[@]})) || return 0
    say "installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    # The packages' maintainer scripts try to start the services; without systemd or an init
    # that fails harmlessly ("policy-rc.d denied execution"); this script starts them itself.
    apt-get update -q >/dev/null
    apt-get install -y -q --no-install-recommends "${missing[@]}" >/dev/null
}

# ---- munge ------------------------------------------------------------------------------------

start_munge() {
    # Debian's munge package creates the key on installation; a key made elsewhere may be gone.
    if [[ ! -s $MUNGE_KEY ]]; then
        say "creating $MUNGE_KEY"
        install -d -o munge -g munge -m 0700 /etc/munge
        if command -v mungekey >/dev/null; then
            mungekey --create --keyfile="$MUNGE_KEY" --force
        else
            dd if=/dev/urandom of="$MUNGE_KEY" bs=1 count=1024 status=none
        fi
    fi
    chown munge:munge "$MUNGE_KEY"
    chmod 0400 "$MUNGE_KEY"
    # systemd would create /run/munge (RuntimeDirectory=munge); /run is a fresh tmpfs at boot.
    install -d -o munge -g munge -m 0755 "$MUNGE_RUN"
    install -d -o munge -g munge -m 0700 /var/log/munge /var/lib/munge
    if live_pid "$MUNGE_PID" >/dev/null; then
        say "munged already running (pid $(live_pid "$MUNGE_PID"))"
    else
        # A stale socket or pid file from a killed munged makes it refuse to start.
        rm -f "$MUNGE_PID" "$MUNGE_RUN"/munge.socket.2 "$MUNGE_RUN"/munge.socket.2.lock
        say "starting munged (as the munge user)"
        # munged forks into the background itself and writes its pid file.
        runuser -u munge -- /usr/sbin/munged ||
            { log_tails; die "munged did not start"; }
    fi
    local i
    for ((i = 0; i < 50; i++)); do
        munge -n </dev/null 2>/dev/null | unmunge >/dev/null 2>&1 && return 0
        sleep 0.2
    done
    log_tails
    die "munge does not work (munge -n | unmunge fails)"
}

# ---- slurm.conf -------------------------------------------------------------------------------

# The node's line: what `slurmd -C` detects (CPUs, sockets, cores, threads, memory), at this
# host's short name, addressed at 127.0.0.1 so that the name need not resolve.
node_line() {
    local host=$1 detected
    detected=$(slurmd -C | head -n 1) || die "slurmd -C failed"
    [[ $detected == NodeName=* ]] || die "unexpected slurmd -C output: $detected"
    # RealMemory a little below what is detected: a node whose memory reads lower than its
    # configured RealMemory is drained ("Low RealMemory").
    local memory
    memory=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$detected")
    detected=$(sed -e "s/RealMemory=[0-9]*/RealMemory=$((memory * 95 / 100))/" \
        -e "s/^NodeName=[^ ]*/NodeName=$host/" <<<"$detected")
    printf '%s NodeAddr=127.0.0.1 NodeHostname=%s State=UNKNOWN\n' "$detected" "$host"
}

write_conf() {
    local host=$1 file=$2
    cat >"$file" <<EOF
# Written by scripts/slurm-local.sh: a single-node test cluster on $host. Rewritten by each
# 'slurm-local.sh start'; edits here are lost.
ClusterName=aec-test
SlurmctldHost=$host(127.0.0.1)
AuthType=auth/munge
CryptoType=crypto/munge
SlurmUser=slurm
SlurmdUser=root
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=$CTLD_SPOOL
SlurmdSpoolDir=$SLURMD_SPOOL
SlurmctldPidFile=$CTLD_PID
SlurmdPidFile=$SLURMD_PID
SlurmctldLogFile=$CTLD_LOG
SlurmdLogFile=$SLURMD_LOG
SlurmctldDebug=info
SlurmdDebug=info

# No cgroups (a container may not delegate them): processes are tracked by their parent pids,
# tasks are not bound to CPUs.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobContainerType=job_container/none
MpiDefault=none
SwitchType=switch/none

# Cores are the consumable resource (memory is not): two 1-CPU tasks run at once on 2 cores.
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core

# No accounting: no slurmdbd, no sacct. Finished jobs stay visible to 'scontrol show job' for
# MinJobAge seconds.
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MinJobAge=300

# A node that was down comes back by itself when its slurmd registers with a valid
# configuration; timeouts short enough for tests.
ReturnToService=2
SlurmctldTimeout=60
SlurmdTimeout=60
InactiveLimit=0
KillWait=10
Waittime=0
MaxArraySize=10001
MailProg=/bin/true

$(node_line "$host")
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

# ---- slurmctld, slurmd ------------------------------------------------------------------------

prepare_dirs() {
    install -d -m 0755 "$CONF_DIR"
    install -d -o slurm -g slurm -m 0755 "$CTLD_SPOOL" "$LOG_DIR"
    install -d -o root -g root -m 0755 "$SLURMD_SPOOL"
    # slurmctld (as SlurmUser=slurm) writes its log; slurmd (root) writes its own.
    touch "$CTLD_LOG" "$SLURMD_LOG"
    chown slurm:slurm "$CTLD_LOG"
}

start_daemons() {
    if live_pid "$CTLD_PID" >/dev/null; then
        say "slurmctld already running (pid $(live_pid "$CTLD_PID"))"
    else
        say "starting slurmctld"
        # Daemonises itself (no -D); started as root, it drops to SlurmUser.
        /usr/sbin/slurmctld || { log_tails; die "slurmctld did not start"; }
    fi
    if live_pid "$SLURMD_PID" >/dev/null; then
        say "slurmd already running (pid $(live_pid "$SLURMD_PID"))"
    else
        say "starting slurmd"
        /usr/sbin/slurmd || { log_tails; die "slurmd did not start"; }
    fi
}

# Waits until sinfo shows the node up (idle, or mixed/allocated when jobs run). A node left
# down or drained by an earlier run is resumed once.
wait_idle() {
    local host=$1 state="" deadline=$((SECONDS + TIMEOUT)) resumed=0
    while ((SECONDS < deadline)); do
        state=$(sinfo -h -n "$host" -o '%T' 2>/dev/null | head -n 1) || state=""
        case $state in
        idle | mixed | allocated | completing)
            say "node $host is $state"
            return 0
            ;;
        down* | drain*)
            if ((!resumed)) && live_pid "$SLURMD_PID" >/dev/null; then
                say "node $host is $state; resuming it"
                scontrol update NodeName="$host" State=RESUME 2>/dev/null || true
                resumed=1
            fi
            ;;
        esac
        for d in "$CTLD_PID" "$SLURMD_PID"; do
            live_pid "$d" >/dev/null || { log_tails; die "a daemon died ($d has no live process)"; }
        done
        sleep 1
    done
    sinfo -N -l >&2 || true
    scontrol show node "$host" >&2 || true
    log_tails
    die "timed out after ${TIMEOUT}s waiting for node $host to be idle (last state: ${state:-none})"
}

cmd_start() {
    need_root
    install_packages
    start_munge
    local host
    host=$(hostname -s)
    prepare_dirs
    local new
    new=$(mktemp)
    write_conf "$host" "$new"
    if [[ -f $CONF ]] && cmp -s "$new" "$CONF"; then
        rm -f "$new"
    else
        say "writing $CONF"
        if live_pid "$CTLD_PID" >/dev/null || live_pid "$SLURMD_PID" >/dev/null; then
            say "the configuration changed: restarting the daemons"
            stop_daemons
        fi
        install -m 0644 "$new" "$CONF"
        rm -f "$new"
    fi
    start_daemons
    wait_idle "$host"
}

stop_daemons() {
    if live_pid "$CTLD_PID" >/dev/null; then
        # Stops slurmctld and every registered slurmd.
        scontrol shutdown >/dev/null 2>&1 || true
        wait_gone "$CTLD_PID" 15 || true
        wait_gone "$SLURMD_PID" 15 || true
    fi
    stop_pid slurmctld "$CTLD_PID"
    stop_pid slurmd "$SLURMD_PID"
}

cmd_stop() {
    need_root
    if live_pid "$CTLD_PID" >/dev/null; then
        # Jobs would outlive the daemons (their slurmstepd keeps running); a test cluster is
        # left empty.
        local jobs
        jobs=$(squeue -h -o '%A' 2>/dev/null | sort -u | tr '\n' ' ') || jobs=""
        if [[ -n ${jobs// /} ]]; then
            say "cancelling jobs: $jobs"
            # shellcheck disable=SC2086
            scancel $jobs 2>/dev/null || true
            local i
            for ((i = 0; i < 30; i++)); do
                [[ -z $(squeue -h -o '%A' 2>/dev/null) ]] && break
                sleep 1
            done
        fi
    fi
    stop_daemons
    stop_pid munged "$MUNGE_PID"
    say "stopped"
}

cmd_status() {
    if ! live_pid "$CTLD_PID" >/dev/null; then
        say "slurmctld is not running"
        return 1
    fi
    sinfo
    echo
    squeue
}

case ${1:-} in
start) cmd_start ;;
stop) cmd_stop ;;
status) cmd_status ;;
logs) log_tails 2>&1 ;;
*) usage ;;
esac
