#!/usr/bin/env bash
# The README's test command on a busy and on a slow machine, as a lab's PC may be:
#   1. quiet: `cargo test --release --workspace` alone;
#   2. busy:  the same with both cores loaded by `stress-ng --cpu 2` (Debian's stress-ng,
#             installed here if missing);
#   3. slow:  the same with the suite's processes limited to half a core (a cgroup's CPU
#             quota: cgroup v2 `cpu.max`, or v1 `cpu.cfs_quota_us`, 50 ms per 100 ms).
# Prints the wall time of each. With `--faults N` it then runs the SIGSTOP and SIGKILL fault
# tests N times in a row under `stress-ng --cpu 2` instead (not in CI: it takes minutes) and
# prints how many passed. It stops what it started, by pid, and removes its cgroup.
#
# Usage: scripts/test-under-load.sh [--faults N] [--skip-quiet]
set -euo pipefail
cd "$(dirname "$0")/.."

faults=0
skip_quiet=0
while [ $# -gt 0 ]; do
    case "$1" in
        --faults) faults="$2"; shift 2 ;;
        --skip-quiet) skip_quiet=1; shift ;;
        *) echo "usage: $0 [--faults N] [--skip-quiet]" >&2; exit 2 ;;
    esac
done

if ! command -v stress-ng >/dev/null 2>&1; then
    echo "== installing stress-ng (Debian)"
    if [ "$(id -u)" -ne 0 ]; then
        echo "stress-ng is missing and this is not root: apt-get install stress-ng" >&2
        exit 1
    fi
    apt-get update -qq >/dev/null
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq stress-ng >/dev/null
fi

stress_pid=""
cgroup=""
cleanup() {
    if [ -n "$stress_pid" ]; then
        kill -TERM "$stress_pid" 2>/dev/null || true
        wait "$stress_pid" 2>/dev/null || true
        stress_pid=""
    fi
    if [ -n "$cgroup" ] && [ -d "$cgroup" ]; then
        # Whatever is left in it goes back to the root group before the group is removed.
        while read -r p; do echo "$p" > "$(dirname "$cgroup")/cgroup.procs" 2>/dev/null || true; done < "$cgroup/cgroup.procs"
        rmdir "$cgroup" 2>/dev/null || true
        cgroup=""
    fi
}
trap cleanup EXIT INT TERM

start_stress() {
    stress-ng --cpu 2 --timeout 3600s --quiet &
    stress_pid=$!
    sleep 1
}

stop_stress() {
    kill -TERM "$stress_pid" 2>/dev/null || true
    wait "$stress_pid" 2>/dev/null || true
    stress_pid=""
}

# A cgroup with half a core; prints its folder.
half_core_cgroup() {
    local base
    if [ -f /sys/fs/cgroup/cgroup.controllers ]; then
        base=/sys/fs/cgroup
        grep -qw cpu "$base/cgroup.subtree_control" || echo "+cpu" > "$base/cgroup.subtree_control"
        mkdir -p "$base/hil-half-core"
        echo "50000 100000" > "$base/hil-half-core/cpu.max"
    else
        base=/sys/fs/cgroup/cpu
        mkdir -p "$base/hil-half-core"
        echo 100000 > "$base/hil-half-core/cpu.cfs_period_us"
        echo 50000 > "$base/hil-half-core/cpu.cfs_quota_us"
    fi
    echo "$base/hil-half-core"
}

echo "== building the tests (release)"
cargo test --release --workspace --no-run -q 2>&1 | grep -v "^  Executable" || true

timed() {
    local name="$1"; shift
    local t0 t1 rc=0
    t0=$(date +%s.%N)
    "$@" > "target/test-under-load-$name.log" 2>&1 || rc=$?
    t1=$(date +%s.%N)
    local wall
    wall=$(python3 -c "print(f'{$t1 - $t0:.0f}')")
    grep -E "^test result:" "target/test-under-load-$name.log" | awk '{p+=$4; f+=$6} END {printf "   %d passed, %d failed\n", p, f}'
    echo "   $name: exit $rc, wall ${wall} s (log: target/test-under-load-$name.log)"
    if [ "$rc" -ne 0 ]; then
        grep -E "panicked|FAILED|^failures:" "target/test-under-load-$name.log" | head -20
        return "$rc"
    fi
}

if [ "$faults" -gt 0 ]; then
    echo "== the SIGSTOP and SIGKILL fault tests, $faults times in a row under stress-ng --cpu 2"
    start_stress
    passed=0
    for i in $(seq 1 "$faults"); do
        if cargo test --release -q -p hil-cli --test ipc_run -- \
            a_killed_process_brings_the_others_to_their_safe_state \
            a_process_that_stops_answering_is_lost_after_the_peer_timeout \
            > "target/test-under-load-faults-$i.log" 2>&1; then
            passed=$((passed + 1))
        else
            echo "   run $i failed:"; grep -E "panicked" -A3 "target/test-under-load-faults-$i.log" | head -8
        fi
    done
    stop_stress
    echo "   faults: $passed of $faults runs passed (each run: both tests)"
    [ "$passed" -eq "$faults" ]
    exit
fi

rc=0
if [ "$skip_quiet" -eq 0 ]; then
    echo "== 1. quiet: cargo test --release --workspace"
    timed quiet cargo test --release --workspace --no-fail-fast || rc=1
fi
echo "== 2. busy: the same under stress-ng --cpu 2"
start_stress
timed busy cargo test --release --workspace --no-fail-fast || rc=1
stop_stress
echo "== 3. slow: the same limited to half a core"
cgroup=$(half_core_cgroup)
timed half-core sh -c "echo \$\$ > '$cgroup/cgroup.procs' && exec cargo test --release --workspace --no-fail-fast" || rc=1
cleanup
exit "$rc"
