#!/usr/bin/env bash
# The Slurm test: `grainlaw table --slurm` on a real one-node Slurm (tests/slurm/cluster.sh
# starts munged, slurmctld and slurmd on this machine), against the local run of the same
# sweep:
#   1. the sweep submitted with --slurm completes, one array task cancelled midway
#      (scancel of one index while it runs), and the merge job, which depends on the
#      array, is then removed by Slurm;
#   2. `grainlaw status` counts the tasks right during the run and after the cancel;
#   3. `--slurm --resume` submits exactly the missing task (the test counts what it
#      submitted and what ran), and the merged tables are byte-identical to the local
#      run's.
# Exit 0: passed; 1: failed; 77: Slurm cannot be started here (said plainly).
# Usage: tests/slurm/run.sh [SWEEP [LOCAL]] (default tests/fem/small_sweep.toml; LOCAL:
# the output folder of `grainlaw table SWEEP` run here, which scripts/test.sh has already
# made; without it the test runs it); needs target/release/grainlaw.
set -euo pipefail
cd "$(dirname "$0")/../.."
sweep=${1:-tests/fem/small_sweep.toml}
local=${2:-}
bin=$PWD/target/release/grainlaw
cluster=tests/slurm/cluster.sh
work=$(mktemp -d /tmp/grainlaw-slurm.XXXXXX)
# munged wants every folder above its socket searchable by all.
chmod 755 "$work"
fail() {
    echo "slurm test FAILED: $*" >&2
    exit 1
}

rc=0
bash "$cluster" install || rc=$?
if [ "$rc" -ne 0 ]; then
    echo "slurm test skipped: the Slurm packages cannot be installed here (exit $rc)" >&2
    exit 77
fi
rc=0
env=$(bash "$cluster" start "$work/cluster") || rc=$?
if [ "$rc" -ne 0 ]; then
    echo "slurm test skipped: a one-node Slurm cannot be started here (exit $rc)" >&2
    bash "$cluster" stop "$work/cluster" >/dev/null 2>&1 || true
    exit 77
fi
eval "$env"
trap 'bash "$cluster" stop "$work/cluster" >/dev/null 2>&1 || true; rm -rf "$work"' EXIT

# The reference: the same sweep run here, on rayon.
if [ -z "$local" ]; then
    local=$work/local
    "$bin" table "$sweep" --out "$local" --quiet --threads 2 >/dev/null
fi

out=$work/slurm
"$bin" table "$sweep" --out "$out" --slurm --max-parallel 2 | tee "$work/submit.log"
total=$(python3 -c 'import json,sys; print(len(json.load(open(sys.argv[1]))["tasks"]))' "$out/plan.json")
runs=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[0]["runs"])' "$out/slurm/jobs.json")
merge=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[0]["merge"])' "$out/slurm/jobs.json")

# `grainlaw status` prints "DIR: N tasks: D done, R running, P pending, F failed, M missing; …".
counts() {
    "$bin" status "$out" | head -1 | sed -E 's/.*: ([0-9]+) tasks: ([0-9]+) done, ([0-9]+) running, ([0-9]+) pending, ([0-9]+) failed, ([0-9]+) missing.*/\1 \2 \3 \4 \5 \6/'
}

# Wait for a probe or path task to run, then cancel it while it runs.
victim=
for _ in $(seq 1 600); do
    victim=$(squeue -h -r -j "$runs" -t R -o '%i' | head -1 | sed 's/.*_//')
    [ -n "$victim" ] && break
    sleep 0.2
done
[ -n "$victim" ] || fail "no array task of job $runs ran within 120 s"
read -r n done_ running pending failed missing < <(counts)
echo "status while running: $n tasks, $done_ done, $running running, $pending pending, $failed failed, $missing missing"
[ "$n" -eq "$total" ] || fail "status counts $n tasks, the plan has $total"
[ $((done_ + running + pending + failed + missing)) -eq "$total" ] || fail "status counts do not add up to $total"
[ "$running" -ge 1 ] || fail "status shows no task running while task $victim runs"
scancel "${runs}_${victim}"
echo "cancelled array task ${runs}_${victim}"

# Wait until the sweep's jobs have left the queue: the array done, the merge removed.
for _ in $(seq 1 1800); do
    [ -z "$(squeue -h -j "$runs,$merge" -o '%i' 2>/dev/null)" ] && break
    sleep 0.5
done
[ -z "$(squeue -h -j "$runs,$merge" -o '%i' 2>/dev/null)" ] || fail "jobs $runs, $merge still queued after 15 min"
[ ! -e "$out/table.csv" ] || fail "the merge ran although task $victim was cancelled"
read -r n done_ running pending failed missing < <(counts)
echo "status after the cancel: $done_ done, $failed failed, $missing missing of $n"
[ "$done_" -eq $((total - 1)) ] || fail "expected $((total - 1)) tasks done after cancelling one, status says $done_"
[ $((failed + missing)) -eq 1 ] || fail "expected the cancelled task failed or missing, status says $failed failed, $missing missing"

# What ran: one log per array task. A resume must add exactly one.
logs_before=$(ls "$out/slurm/logs" | wc -l)
"$bin" table "$sweep" --out "$out" --slurm --resume --max-parallel 2 | tee "$work/resume.log"
grep -q "1 of $total tasks to run" "$work/resume.log" || fail "--resume did not submit exactly the one missing task"
resubmitted=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[1]["tasks"])' "$out/slurm/jobs.json")
[ "$resubmitted" = "[$victim]" ] || fail "--resume submitted tasks $resubmitted, not [$victim]"
merge=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))[1]["merge"])' "$out/slurm/jobs.json")
for _ in $(seq 1 1200); do
    [ -z "$(squeue -h -j "$merge" -o '%i' 2>/dev/null)" ] && break
    sleep 0.5
done
[ -e "$out/table.csv" ] || { cat "$out"/slurm/logs/*merge* >&2 || true; fail "no table after the resumed submission's merge"; }
logs_after=$(ls "$out/slurm/logs" | wc -l)
# One more array task and one more merge job ran.
[ "$logs_after" -eq $((logs_before + 2)) ] || fail "$((logs_after - logs_before)) jobs ran on --resume, expected 2 (the task and the merge)"
read -r n done_ running pending failed missing < <(counts)
[ "$done_" -eq "$total" ] || fail "after the merge status says $done_ of $total done"
"$bin" status "$out"

# Byte for byte against the local run.
for f in table.csv table.nc params.json report.png; do
    cmp -s "$local/$f" "$out/$f" || fail "$f differs between the local and the Slurm run"
done
diff -r "$local/paths" "$out/paths" >/dev/null || fail "paths/ differ between the local and the Slurm run"
echo "slurm test passed: $total tasks, task $victim cancelled and rerun alone; table.csv, table.nc, params.json, report.png and paths/ identical to the local run"
