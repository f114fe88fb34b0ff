#!/usr/bin/env bash
# A real one-node Slurm cluster for `reachtab batch --shard`: installs Debian's slurm-wlm and
# munge if missing, configures a single node on this machine, starts munged, slurmctld and
# slurmd, submits a 3-task job array over six small specs (one part each, `--shard
# $SLURM_ARRAY_TASK_ID/3`), waits for it, checks that every spec was solved exactly once
# and that every table is intact, and stops the daemons. Needs root (it writes
# /etc/slurm and /etc/munge). Exit code 0 when every check passes.
#
#   tools/slurm_batch_test.sh [path/to/reachtab]   # default: target/release/reachtab
#
# It takes about a minute once the packages are installed (docs/batch.md, "On a scheduler").
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
bin="$(realpath "${1:-$here/target/release/reachtab}")"
[ -x "$bin" ] || { echo "no reachtab binary at $bin (cargo build --release first)" >&2; exit 2; }
[ "$(id -u)" = 0 ] || { echo "run as root: it configures and starts slurm and munge" >&2; exit 2; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt-get install -y slurm-wlm munge >/dev/null
fi

work="$(mktemp -d /tmp/reachtab-slurm.XXXXXX)"
chmod 755 "$work"
node="$(hostname -s)"
cpus="$(nproc)"
mem_mb="$(awk '/MemTotal/ {print int($2 / 1024 * 0.8)}' /proc/meminfo)"

fail=1
cleanup() {
    scancel --quiet --user=root >/dev/null 2>&1 || true
    for d in slurmd slurmctld munged; do
        [ -f "$work/$d.pid" ] && kill "$(cat "$work/$d.pid")" 2>/dev/null || true
    done
    sleep 1
    # Kept for a look when something failed.
    if [ "$fail" = 0 ]; then rm -rf "$work"; else echo "logs and tables kept in $work" >&2; fi
}
trap cleanup EXIT

# munge: a key, its directories, the daemon.
mkdir -p /etc/munge /var/lib/munge /var/log/munge /run/munge
[ -s /etc/munge/munge.key ] || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
chown -R munge:munge /etc/munge /var/lib/munge /var/log/munge /run/munge 2>/dev/null || true
chmod 400 /etc/munge/munge.key
chmod 755 /run/munge
munged --force --pid-file="$work/munged.pid" || { echo "munged did not start" >&2; exit 1; }

# One node, this machine; state and logs under $work.
mkdir -p /etc/slurm "$work/spool/ctld" "$work/spool/d"
cat > /etc/slurm/slurm.conf <<EOF
ClusterName=reachtab-test
SlurmctldHost=$node
SlurmUser=root
AuthType=auth/munge
StateSaveLocation=$work/spool/ctld
SlurmdSpoolDir=$work/spool/d
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
NodeName=$node CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=test Nodes=$node Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld
slurmd
for _ in $(seq 60); do
    sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)' && break
    sleep 1
done
sinfo -h -o '%N %T %c' | grep -qE 'idle|mixed' || { echo "the node did not come up:"; sinfo; tail "$work"/slurm*.log; exit 1; } >&2

# Six small specs from the shipped ones.
specs="$work/specs"
mkdir -p "$specs"
for n in 1 2 3; do
    sed -e "s/n = \[51, 40, 50\]/n = [2$n, 21, 20]/" -e "s/horizon = 2.8/horizon = 0.$n/" \
        -e "s/name = \"air3d\"/name = \"air3d_$n\"/" "$here/specs/air3d.toml" > "$specs/air3d_$n.toml"
done
cp "$here/specs/acc_full.toml" "$here/specs/intersection.toml" "$here/specs/fastrack_quad10d_z.toml" "$specs/"
out="$work/tables"
mkdir -p "$out"

cat > "$work/job.sh" <<EOF
#!/bin/bash
#SBATCH --array=0-2
#SBATCH --cpus-per-task=1
#SBATCH --output=$work/job.%a.out
"$bin" batch "$specs" -o "$out" --threads 1 --shard "\$SLURM_ARRAY_TASK_ID/3" \\
    --log "$out/batch.\$SLURM_ARRAY_TASK_ID.jsonl" --quiet
EOF
chmod +x "$work/job.sh"
start=$(date +%s)
sbatch --wait --chdir="$work" "$work/job.sh" || { echo "the array failed:"; cat "$work"/job.*.out; exit 1; } >&2
echo "the 3-task array ran in $(( $(date +%s) - start )) s"

# Every spec in exactly one part's log, solved, and its table intact.
fail=0
for s in "$specs"/*.toml; do
    name="$(sed -n 's/^name = "\(.*\)"/\1/p' "$s" | head -1)"
    hits=$(cat "$out"/batch.*.jsonl | grep -c "\"name\":\"$name\"" || true)
    solved=$(cat "$out"/batch.*.jsonl | grep "\"name\":\"$name\"" | grep -c '"status":"solved"' || true)
    if [ "$hits" != 1 ] || [ "$solved" != 1 ]; then
        echo "FAIL $name: in $hits logs, solved $solved times"; fail=1; continue
    fi
    if ! "$bin" inspect "$out/$name.rtab" >/dev/null; then
        echo "FAIL $name: table missing or invalid"; fail=1; continue
    fi
    part=$(grep -l "\"name\":\"$name\"" "$out"/batch.*.jsonl | sed 's/.*batch\.\([0-9]\)\.jsonl/\1/')
    echo "ok   $name: solved by array task $part, table intact"
done
for i in 0 1 2; do
    [ -s "$out/batch.$i.jsonl" ] || { echo "FAIL array task $i logged nothing"; fail=1; }
done
[ "$fail" = 0 ] && echo "slurm batch test passed" || echo "slurm batch test FAILED"
exit "$fail"
