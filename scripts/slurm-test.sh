#!/usr/bin/env bash
# A study through Slurm for real, on this machine: installs Debian's slurm-wlm and munge if
# missing, writes a single-node slurm.conf (localhost, no cgroups), starts munged, slurmctld
# and slurmd (their pids kept; a trap stops exactly those), runs configs/studies/quick.toml
# (4 runs) with `--executor slurm --wait` and with the local executor, and compares their
# study.json, runs/ (results and recordings) and report/ byte for byte. Needs root.
#   bash scripts/slurm-test.sh            (CI: bounded by `timeout` in .ci/run)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    echo "== installing slurm-wlm and munge"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -q >/dev/null
    apt-get install -y -q slurm-wlm munge >/dev/null
fi

cargo build --release -q -p hil-cli
BIN="$ROOT/target/release/hil-cli"
STUDY="$ROOT/configs/studies/quick.toml"
W="$ROOT/target/slurm-test"
rm -rf "$W"
mkdir -p "$W/state" "$W/spool" "$W/munge" "$W/out"
HOST=$(hostname -s)
CPUS=$(nproc)
PIDS=()

stop_daemons() {
    # Only the daemons this script started, by their pids, the last started first.
    for ((i = ${#PIDS[@]} - 1; i >= 0; i--)); do
        kill "${PIDS[i]}" 2>/dev/null || true
    done
    for p in "${PIDS[@]}"; do
        for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$p" 2>/dev/null || true
    done
}
trap stop_daemons EXIT

# munge: a key of our own and a socket in the work folder.
dd if=/dev/urandom of="$W/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$W/munge/munge.key"
SOCK="$W/munge/munge.socket"
munged --foreground --force --key-file="$W/munge/munge.key" --socket="$SOCK" \
    --pid-file="$W/munge/munged.pid" --seed-file="$W/munge/seed" --log-file="$W/munge/munged.log" &
PIDS+=($!)
for _ in $(seq 50); do [ -S "$SOCK" ] && break; sleep 0.1; done

cat >"$W/slurm.conf" <<EOF
ClusterName=hilstudy
SlurmctldHost=$HOST(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
AuthInfo=socket=$SOCK
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
StateSaveLocation=$W/state
SlurmdSpoolDir=$W/spool
SlurmctldPidFile=$W/slurmctld.pid
SlurmdPidFile=$W/slurmd.pid
SlurmctldLogFile=$W/slurmctld.log
SlurmdLogFile=$W/slurmd.log
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=1000 State=UNKNOWN
PartitionName=study Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$W/slurm.conf"

slurmctld -D -i -f "$SLURM_CONF" &
PIDS+=($!)
slurmd -D -N "$HOST" -f "$SLURM_CONF" &
PIDS+=($!)
echo "== waiting for the node"
for _ in $(seq 100); do
    if sinfo -h -N -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then break; fi
    sleep 0.2
done
sinfo -N

echo "== the study through Slurm (one array task per run)"
"$BIN" study run "$STUDY" --executor slurm --dry-run --out "$W/out/slurm" | tail -n 4
"$BIN" study run "$STUDY" --executor slurm --wait --partition study --max-parallel "$CPUS" \
    --out "$W/out/slurm"
"$BIN" study status "$W/out/slurm"
echo "== the same study with the local executor"
"$BIN" study run "$STUDY" --jobs "$CPUS" --out "$W/out/local"
"$BIN" study report "$W/out/slurm" >/dev/null
"$BIN" study report "$W/out/local" >/dev/null

echo "== slurm against local, byte for byte"
files=0
for dir in "$W/out/local" "$W/out/slurm"; do
    (cd "$dir" && find study.json runs report -type f | sort) >"$dir.files"
done
cmp "$W/out/local.files" "$W/out/slurm.files"
while read -r f; do
    cmp "$W/out/local/$f" "$W/out/slurm/$f"
    files=$((files + 1))
done <"$W/out/local.files"
runs=$(ls "$W/out/slurm/runs" | grep -c '\.json$')
echo "slurm-test: $runs runs, $files files identical (study.json, runs/, report/)"
[ "$runs" -eq 4 ]
