#!/usr/bin/env bash
# A sweep on a real Slurm: installs Debian's Slurm and munge, starts munged, slurmctld and
# slurmd on this one machine, submits configs/sweep-slurm-smoke.toml as the job array and merge
# job that `sweep --sbatch` writes, waits for both, and checks that the merged results.csv has
# the rows of a local `sweep` of the same file (the wall-time column aside). Then it stops the
# daemons it started by their PIDs and removes its state (all under one temporary directory).
#
#   tests/slurm/run.sh [--bin target/release/flightschool] [--keep]
#
# Needs root (it installs packages and starts daemons); CI runs it on a fresh machine. The
# daemons listen on ports 16817/16818 so that they stay clear of an installed Slurm.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$PWD
bin="${CARGO_TARGET_DIR:-target}/release/flightschool"
keep=0
while [ $# -gt 0 ]; do
    case "$1" in
        --bin) bin=$2; shift 2 ;;
        --keep) keep=1; shift ;;
        *) echo "usage: $0 [--bin PATH] [--keep]" >&2; exit 2 ;;
    esac
done
bin=$(readlink -m "$bin")
[ -x "$bin" ] || { echo "slurm test: no flightschool binary at $bin (cargo build --release)" >&2; exit 2; }
[ "$(id -u)" = 0 ] || { echo "slurm test: needs root (installs packages, starts slurmctld/slurmd)" >&2; exit 2; }
start=$(date +%s)
say() { echo "[slurm test $(( $(date +%s) - start ))s] $*"; }

# --- packages
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    say "installing slurmctld slurmd slurm-client munge"
    export DEBIAN_FRONTEND=noninteractive
    pkgs=(slurmctld slurmd slurm-client munge)
    apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >/dev/null 2>&1 \
        || { apt-get update -qq >/dev/null && apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >/dev/null; }
fi
PATH="$PATH:/usr/sbin:/sbin"

tmp=$(mktemp -d /tmp/flightschool-slurm.XXXXXX)
chmod 755 "$tmp"
export SLURM_CONF="$tmp/slurm.conf"
munged_pid="" ctld_pid="" slurmd_pid=""

stop_pid() {  # stop_pid PID NAME: SIGTERM, wait up to 10 s, then SIGKILL
    local pid=$1 i
    [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null || return 0
    kill "$pid" 2>/dev/null || true
    for i in $(seq 50); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.2; done
    say "$2 ($pid) did not stop: SIGKILL"
    kill -9 "$pid" 2>/dev/null || true
}
cleanup() {
    local rc=$?
    set +e
    if [ -n "$ctld_pid" ] && kill -0 "$ctld_pid" 2>/dev/null; then
        # Every job on this private controller is ours: cancel them so that no step outlives slurmd.
        local jobs
        jobs=$(squeue -h -o %A 2>/dev/null | sort -u | tr '\n' ' ')
        # shellcheck disable=SC2086  # one word per job id
        [ -n "$jobs" ] && scancel --quiet --full $jobs 2>/dev/null
        for _ in $(seq 25); do [ -z "$(squeue -h 2>/dev/null)" ] && break; sleep 0.2; done
    fi
    stop_pid "$slurmd_pid" slurmd
    stop_pid "$ctld_pid" slurmctld
    stop_pid "$munged_pid" munged
    if [ $rc -ne 0 ]; then
        for f in "$tmp"/slurmctld.log "$tmp"/slurmd.log "$tmp"/run*/slurm/*; do
            [ -f "$f" ] && { echo "--- $f (last lines)"; tail -n 15 "$f"; }
        done
    fi
    if [ $keep = 1 ]; then say "kept $tmp"; else rm -rf "$tmp"; fi
    exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# --- munge: reuse a running munged, else start one as the munge user
if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
    say "munged already running: reusing it"
else
    if [ ! -s /etc/munge/munge.key ]; then
        dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 2>/dev/null
        chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
    fi
    mkdir -p /run/munge /var/log/munge /var/lib/munge
    chown munge:munge /run/munge /var/log/munge /var/lib/munge
    chmod 755 /run/munge
    rm -f /run/munge/munged.pid
    runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/munged.pid
    for _ in $(seq 50); do [ -s /run/munge/munged.pid ] && break; sleep 0.1; done
    munged_pid=$(cat /run/munge/munged.pid)
    munge -n | unmunge >/dev/null || { echo "slurm test: munge does not work" >&2; exit 1; }
    say "started munged ($munged_pid)"
fi

# --- slurm.conf for one node, no cgroups, no accounting; state and logs under $tmp
mkdir -p "$tmp/state" "$tmp/spool"
node=$(slurmd -C | head -n 1 | tr ' ' '\n' | grep -v -e '^NodeName=' -e '^UpTime=' | tr '\n' ' ')
cat > "$SLURM_CONF" <<CONF
ClusterName=flightschool-test
SlurmctldHost=localhost
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
JobRequeue=1
NodeName=localhost NodeAddr=127.0.0.1 $node State=UNKNOWN
PartitionName=test Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld -D -c -i -f "$SLURM_CONF" >"$tmp/slurmctld.stdout" 2>&1 &
ctld_pid=$!
slurmd -D -N localhost -f "$SLURM_CONF" >"$tmp/slurmd.stdout" 2>&1 &
slurmd_pid=$!
for i in $(seq 150); do
    state=$(sinfo -h -n localhost -o %t 2>/dev/null || true)
    [ "$state" = idle ] && break
    [ "$i" = 150 ] && { echo "slurm test: node not idle after 30 s (state '$state')" >&2; exit 1; }
    sleep 0.2
done
say "slurmctld ($ctld_pid) and slurmd ($slurmd_pid) up, node idle: $node"

# --- the sweep: generated script, submitted as the array plus its merge job
sweep_file="$repo/configs/sweep-slurm-smoke.toml"
script="$tmp/smoke.sh"
"$bin" sweep "$sweep_file" --sbatch "$script" --out "$tmp/run"
grep -q '^#SBATCH --array=0-3$' "$script" || { echo "slurm test: expected --array=0-3 in $script" >&2; exit 1; }
submitted=$(cd "$tmp" && bash "$script")
echo "$submitted"
array_job=$(sed -n 's/^submitted array job \([0-9]*\) .* merge job \([0-9]*\)$/\1/p' <<<"$submitted")
merge_job=$(sed -n 's/^submitted array job \([0-9]*\) .* merge job \([0-9]*\)$/\2/p' <<<"$submitted")
if [ -z "$array_job" ] || [ -z "$merge_job" ]; then
    echo "slurm test: could not read the job ids" >&2
    exit 1
fi

# The same sweep locally, meanwhile (one run at a time beside the two Slurm tasks).
"$bin" sweep "$sweep_file" --out "$tmp/local" --jobs 1 --quiet >"$tmp/local.log"
say "local sweep done"

for i in $(seq 600); do
    [ -z "$(squeue -h -j "$array_job,$merge_job" 2>/dev/null)" ] && break
    [ "$i" = 600 ] && { echo "slurm test: jobs still queued after 120 s:" >&2; squeue >&2; exit 1; }
    sleep 0.2
done
say "array job $array_job and merge job $merge_job left the queue"

# --- checks
array_states=$(scontrol -o show job "$array_job" | grep -o 'JobState=[A-Z_]*' || true)
merge_state=$(scontrol -o show job "$merge_job" | grep -o 'JobState=[A-Z_]*' || true)
say "array tasks: $(paste -s -d ' ' <<<"$array_states"); merge job: $merge_state"
if [ "$(grep -c '^JobState=COMPLETED$' <<<"$array_states")" != 4 ] || [ "$merge_state" != JobState=COMPLETED ]; then
    echo "slurm test: expected 4 completed array tasks and a completed merge job" >&2
    exit 1
fi
n_out=0
for f in "$tmp"/run/slurm/fs-slurm-smoke-"$array_job"_*.out; do
    head -n 1 "$f" | grep -q "from Slurm array task" \
        || { echo "slurm test: $f does not start by naming its Slurm shard:" >&2; head -n 3 "$f" >&2; exit 1; }
    n_out=$((n_out + 1))
done
[ "$n_out" = 4 ] || { echo "slurm test: expected 4 task logs, found $n_out" >&2; exit 1; }
head -n 1 "$tmp"/run/slurm/fs-slurm-smoke-"$array_job"_0.out
drop_wall() { sed 's/,[^,]*$//' "$1"; }   # wall_s is the last column
[ -f "$tmp/run/results.csv" ] || { echo "slurm test: the merge job wrote no results.csv" >&2; exit 1; }
if ! diff <(drop_wall "$tmp/run/results.csv") <(drop_wall "$tmp/local/results.csv"); then
    echo "slurm test: merged Slurm results differ from the local sweep (above)" >&2
    exit 1
fi
[ "$(wc -l <"$tmp/run/results.csv")" = 5 ] || { echo "slurm test: expected 4 result rows" >&2; exit 1; }
say "merged results.csv equals the local sweep's (4 runs, wall time aside)"

# --- requeue: one task runs all four runs; Slurm requeues it after its first finished run.
# Submitted with plain `sbatch` (the array alone), merged by hand afterwards.
"$bin" sweep "$sweep_file" --sbatch "$tmp/one.sh" --out "$tmp/run1" --tasks 1 >/dev/null
job=$(cd "$tmp" && sbatch --parsable "$tmp/one.sh")
job=${job%%;*}
for i in $(seq 600); do
    first=$(find "$tmp/run1/runs" -name result.json 2>/dev/null | head -n 1 || true)
    [ -n "$first" ] && break
    [ "$i" = 600 ] && { echo "slurm test: no run of job $job finished within 120 s" >&2; exit 1; }
    sleep 0.2
done
before=$(sha256sum "$first")
scontrol requeue "$job"
say "requeued job $job after $(dirname "$first" | xargs basename) finished"
for i in $(seq 600); do
    [ -z "$(squeue -h -j "$job" 2>/dev/null)" ] && break
    # Slurm holds a requeued job back for a while (reason BeginTime); let it start now.
    if squeue -h -j "$job" -t PD -o %r 2>/dev/null | grep -q BeginTime; then
        scontrol update JobId="${job}_0" StartTime=now || true
    fi
    [ "$i" = 600 ] && { echo "slurm test: requeued job $job still queued after 120 s" >&2; squeue >&2; exit 1; }
    sleep 0.2
done
log=$(ls "$tmp"/run1/slurm/fs-slurm-smoke-"$job"_0.out)
cat "$log"
grep -q "requeued 1×" "$log" || { echo "slurm test: the requeued task did not say it was requeued" >&2; exit 1; }
grep -q "resume: [1-4] of 4 runs already finished" "$log" \
    || { echo "slurm test: the requeued task did not skip its finished runs" >&2; exit 1; }
[ "$(sha256sum "$first")" = "$before" ] || { echo "slurm test: $first was run again" >&2; exit 1; }
"$bin" sweep --summarise "$tmp/run1" --out "$tmp/run1" >/dev/null
if ! diff <(drop_wall "$tmp/run1/results.csv") <(drop_wall "$tmp/local/results.csv"); then
    echo "slurm test: the requeued sweep's results differ from the local sweep (above)" >&2
    exit 1
fi
say "requeued task skipped its finished runs; merged by hand it equals the local sweep"
say "ok"
