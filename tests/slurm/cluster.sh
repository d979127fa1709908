#!/usr/bin/env bash
# A one-node Slurm cluster on this machine, for the `grainlaw table --slurm` test (issue 16).
#
#   tests/slurm/cluster.sh install           apt packages (slurm-wlm 22.05, munge); cheap when done
#   tests/slurm/cluster.sh start STATE_DIR   munged + slurmctld + slurmd, all files in STATE_DIR;
#                                            prints `export SLURM_CONF=...` on stdout, so a caller
#                                            does  eval "$(tests/slurm/cluster.sh start "$dir")"
#   tests/slurm/cluster.sh stop STATE_DIR    cancels the jobs, stops the three daemons it started
#
# Exit codes: 0 done; 2 bad usage; 77 Slurm cannot be installed or started here (the reason is
# on stderr, the daemons' logs too), so a driver can report "skipped: cannot start Slurm here".
# Only the export line goes to stdout; every message goes to stderr.
#
# Why it is built this way:
# - Everything (munge key and socket, slurm.conf, state, spool, logs, pid files) lives in
#   STATE_DIR, so it neither needs nor touches /etc/slurm, /etc/munge or /run/munge, and a system
#   munged or Slurm, if any, is left alone. Clients find our munged through AuthInfo=socket=...
#   in slurm.conf, which they read through SLURM_CONF.
# - No systemd and no cgroups (a container): proctrack/linuxproc and task/none.
# - select/cons_tres with CR_Core makes each core a consumable, so 1-CPU array tasks share the
#   node; memory is not consumable (CR_Core, not CR_Core_Memory), so a job without --mem, which
#   is booked the whole node's memory, does not keep the others waiting.
# - There is no slurmdbd (it needs MySQL/MariaDB), so accounting_storage/none: plain `sacct`
#   prints "Slurm accounting storage is disabled" and exits 1. jobcomp/filetxt writes one line
#   per finished job (JobId, JobState, ExitCode, ArrayJobId, ArrayTaskId) to
#   STATE_DIR/jobcomp.txt, which `sacct -c` reads (raw job ids only, not JOBID_IDX). squeue
#   (-t all) and `scontrol show job` keep a finished job for MinJobAge seconds. An array task
#   cancelled while still pending inside the array's record leaves no trace in any of them.
# - Unix socket paths are limited to 108 bytes (munge's socket, slurmstepd's sockets in the
#   spool dir), hence the limit on STATE_DIR's length.
set -euo pipefail

PACKAGES=(slurmctld slurmd slurm-client munge)
START_TIMEOUT=60
STATE_DIR_MAX=80
# The daemons live in sbin, which a non-root PATH may lack.
PATH=$PATH:/usr/sbin:/sbin

die() { # code message...
    local code=$1
    shift
    echo "cluster.sh: $*" >&2
    exit "$code"
}

usage() {
    die 2 "usage: $0 install | start STATE_DIR | stop STATE_DIR"
}

as_root() {
    if [ "$(id -u)" -eq 0 ]; then
        "$@"
    elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
        sudo "$@"
    else
        die 77 "cannot install Slurm: not root and no password-less sudo"
    fi
}

cmd_install() {
    local need=() pkg
    for pkg in "${PACKAGES[@]}"; do
        dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
    done
    [ ${#need[@]} -eq 0 ] && return 0
    command -v apt-get >/dev/null || die 77 "cannot install ${need[*]}: no apt-get here"
    echo "cluster.sh: installing ${need[*]}" >&2
    local log
    log=$(mktemp)
    # Debian's postinst would start the system's munged/slurmd where a service manager runs;
    # this script starts its own, so that is harmless, only wasted.
    if ! { as_root apt-get update -qq &&
        as_root env DEBIAN_FRONTEND=noninteractive \
            apt-get install -y -qq --no-install-recommends "${need[@]}"; } >"$log" 2>&1; then
        cat "$log" >&2
        rm -f "$log"
        die 77 "cannot install ${need[*]} with apt-get (log above)"
    fi
    rm -f "$log"
}

# Absolute STATE_DIR, created if missing; checked for the socket-path limit.
state_dir() {
    [ -n "${1:-}" ] || usage
    mkdir -p "$1"
    local dir
    dir=$(cd "$1" && pwd -P)
    [ ${#dir} -le $STATE_DIR_MAX ] ||
        die 2 "STATE_DIR $dir is ${#dir} characters; at most $STATE_DIR_MAX (unix socket paths under it are limited to 108)"
    echo "$dir"
}

alive() { # pid file named after its daemon; checks the name too, against a reused pid
    local pid comm
    [ -s "$1" ] || return 1
    pid=$(cat "$1")
    comm=$(cat "/proc/$pid/comm" 2>/dev/null) || return 1
    [ "$comm" = "$(basename "$1" .pid)" ]
}

port_free() { # port; true when nothing listens on it on loopback
    ! (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null
}

show_logs() {
    local dir=$1 f
    for f in "$dir"/munged.log "$dir"/slurmctld.log "$dir"/slurmd.log; do
        [ -f "$f" ] || continue
        echo "----- $f (last 40 lines)" >&2
        tail -n 40 "$f" >&2
    done
}

cannot_start() { # dir message
    local dir=$1
    shift
    show_logs "$dir"
    stop_daemons "$dir"
    die 77 "cannot start Slurm here: $*"
}

cmd_start() {
    local dir
    dir=$(state_dir "${1:-}")
    local d
    for d in munged mungekey munge unmunge slurmctld slurmd sinfo squeue; do
        command -v "$d" >/dev/null ||
            die 77 "cannot start Slurm here: $d not found (run: $0 install)"
    done
    for d in munged slurmctld slurmd; do
        alive "$dir/$d.pid" && die 1 "$d already runs for $dir (pid $(cat "$dir/$d.pid")); stop it first"
    done
    local user
    user=$(id -un)
    local conf=$dir/slurm.conf
    local t0=$SECONDS

    # munge: a key of our own, a socket of our own. munged wants the key private and every
    # directory above its socket searchable by all (clients of any user connect to it).
    mkdir -p "$dir/munge" "$dir/run"
    chmod 755 "$dir" "$dir/run"
    chmod 700 "$dir/munge"
    if [ ! -s "$dir/munge/munge.key" ]; then
        mungekey --create --keyfile="$dir/munge/munge.key" >&2 ||
            cannot_start "$dir" "mungekey could not create $dir/munge/munge.key"
    fi
    chmod 400 "$dir/munge/munge.key"
    local socket=$dir/run/munge.socket.2
    munged --socket="$socket" --key-file="$dir/munge/munge.key" \
        --pid-file="$dir/munged.pid" --log-file="$dir/munged.log" \
        --seed-file="$dir/munge/munged.seed" >&2 ||
        cannot_start "$dir" "munged did not start"
    munge --socket="$socket" -n </dev/null | unmunge --socket="$socket" >/dev/null ||
        cannot_start "$dir" "munged runs but a credential does not round-trip"

    # Two free ports, in case another cluster (or an old one) holds the default ones.
    local port=6817
    while ! { port_free "$port" && port_free $((port + 1)); }; do
        port=$((port + 2))
        [ $port -lt 6917 ] || cannot_start "$dir" "no free port pair in 6817-6916"
    done

    # The node as slurmd sees it: CPUs, sockets, cores, threads, RealMemory.
    local node hw
    node=$(hostname -s)
    hw=$(slurmd -C 2>/dev/null | head -n 1) || true
    [[ $hw == NodeName=* ]] || cannot_start "$dir" "slurmd -C printed no node line: $hw"
    hw=${hw#NodeName=* }

    mkdir -p "$dir/ctld" "$dir/spool"
    : >"$dir/jobcomp.txt"
    cat >"$conf" <<EOF
# Written by tests/slurm/cluster.sh start; all paths under $dir.
ClusterName=grainlaw
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
StateSaveLocation=$dir/ctld
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/slurmctld.log
SlurmdLogFile=$dir/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$dir/jobcomp.txt
MailProg=/bin/true
ReturnToService=2
MinJobAge=300
NodeName=$node NodeAddr=127.0.0.1 $hw State=UNKNOWN
PartitionName=debug Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
    export SLURM_CONF=$conf

    slurmctld -f "$conf" >>"$dir/slurmctld.log" 2>&1 ||
        cannot_start "$dir" "slurmctld exited at start"
    slurmd -f "$conf" >>"$dir/slurmd.log" 2>&1 ||
        cannot_start "$dir" "slurmd exited at start"

    local state=""
    while [ $((SECONDS - t0)) -lt $START_TIMEOUT ]; do
        state=$(sinfo -h -N -n "$node" -o '%T' 2>/dev/null || true)
        [ "$state" = idle ] && break
        for d in munged slurmctld slurmd; do
            # slurmctld/slurmd write their pid file only once daemonised; give them a moment.
            if [ $((SECONDS - t0)) -gt 5 ] && ! alive "$dir/$d.pid"; then
                cannot_start "$dir" "$d died (its log above)"
            fi
        done
        sleep 0.2
    done
    [ "$state" = idle ] ||
        cannot_start "$dir" "node $node not idle after ${START_TIMEOUT}s (sinfo: '${state}')"
    echo "cluster.sh: Slurm up in $((SECONDS - t0))s: node $node ($hw), partition debug, port $port" >&2
    printf 'export SLURM_CONF=%q\n' "$conf"
}

# Stop what the pid files in dir name: jobs first (their slurmstepd outlive slurmd), then the
# daemons.
stop_daemons() {
    local dir=$1 i
    if [ -f "$dir/slurm.conf" ] && alive "$dir/slurmctld.pid"; then
        export SLURM_CONF=$dir/slurm.conf
        local jobs
        jobs=$(squeue -h -o '%A' 2>/dev/null || true)
        if [ -n "$jobs" ]; then
            # shellcheck disable=SC2086 # one job id a word
            scancel $jobs 2>/dev/null || true
            for ((i = 0; i < 100; i++)); do
                [ -z "$(squeue -h -t R,CG,S -o '%A' 2>/dev/null)" ] && break
                sleep 0.2
            done
        fi
    fi
    # The Slurm daemons together (each takes a second or two to save its state), munged last:
    # they may still need credentials while they shut down.
    stop_pids "$dir" slurmd slurmctld
    stop_pids "$dir" munged
}

stop_pids() { # dir name... : TERM the daemons named, wait for all, KILL those left after 20 s
    local dir=$1 d i pid pids=() left=()
    shift
    for d in "$@"; do
        alive "$dir/$d.pid" && pids+=("$(cat "$dir/$d.pid")")
        rm -f "$dir/$d.pid"
    done
    [ ${#pids[@]} -gt 0 ] || return 0
    kill -TERM "${pids[@]}" 2>/dev/null || true
    for ((i = 0; i < 100; i++)); do
        left=()
        for pid in "${pids[@]}"; do
            kill -0 "$pid" 2>/dev/null && left+=("$pid")
        done
        [ ${#left[@]} -gt 0 ] || return 0
        sleep 0.2
    done
    echo "cluster.sh: $* (pids ${pids[*]}) ignored TERM for 20 s; killing ${left[*]}" >&2
    kill -KILL "${left[@]}" 2>/dev/null || true
}

cmd_stop() {
    [ -n "${1:-}" ] || usage
    [ -d "$1" ] || return 0
    local dir
    dir=$(cd "$1" && pwd -P)
    stop_daemons "$dir"
}

case "${1:-}" in
install) cmd_install ;;
start) cmd_start "${2:-}" ;;
stop) cmd_stop "${2:-}" ;;
*) usage ;;
esac
