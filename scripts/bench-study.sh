#!/usr/bin/env bash
# The speed of a study's local executor: the same study with --jobs 1 and --jobs 2, each into
# a fresh folder, interleaved REPEATS times; prints each wall time, the best of each and the
# ratio jobs 2 / jobs 1 (goal on 2 cores: <= 0.6), and checks the two give the same bytes.
#   [NO_RECORD=1] bash scripts/bench-study.sh [STUDY.toml] [REPEATS]   (default: configs/studies/quick.toml, 3)
# The load average is printed too: other work on the machine takes cores from --jobs 2 first.
set -euo pipefail
cd "$(dirname "$0")/.."
STUDY=${1:-configs/studies/quick.toml}
REPEATS=${2:-3}
# NO_RECORD=1: the study without its recordings (each run's MCAP writer is a second thread
# that compresses: with it one run keeps ~1.25 cores busy, which bounds what a second job gains
# on two cores).
if [ "${NO_RECORD:-0}" = 1 ]; then
    mkdir -p target/bench-study
    sed 's/^record = true/record = false/' "$STUDY" >target/bench-study/study.toml
    sed -i "s|^base = \"\(.*\)\"|base = \"$(cd "$(dirname "$STUDY")" && pwd)/\1\"|" target/bench-study/study.toml
    STUDY=target/bench-study/study.toml
fi
cargo build --release -q -p hil-cli
BIN=target/release/hil-cli
W=target/bench-study
best1=""; best2=""
for r in $(seq "$REPEATS"); do
    for j in 1 2; do
        rm -rf "$W/j$j"
        c0=$(awk '{print $14 + $15 + $16 + $17}' /proc/$$/stat)
        t0=$(date +%s.%N)
        "$BIN" study run "$STUDY" --jobs "$j" --out "$W/j$j" >/dev/null
        t1=$(date +%s.%N)
        c1=$(awk '{print $14 + $15 + $16 + $17}' /proc/$$/stat)
        t=$(echo "$t1 - $t0" | bc -l)
        # CPU time of the study's processes (children's user + system, clock ticks).
        cpu=$(echo "($c1 - $c0) / $(getconf CLK_TCK)" | bc -l)
        printf 'repeat %d --jobs %d: %.2f s wall, %.2f s CPU (CPU / wall %.2f; load average %s)\n' \
            "$r" "$j" "$t" "$cpu" "$(echo "$cpu / $t" | bc -l)" "$(cut -d' ' -f1 /proc/loadavg)"
        if [ "$j" = 1 ]; then
            if [ -z "$best1" ] || (( $(echo "$t < $best1" | bc -l) )); then best1=$t; fi
        else
            if [ -z "$best2" ] || (( $(echo "$t < $best2" | bc -l) )); then best2=$t; fi
        fi
    done
    diff -r "$W/j1/runs" "$W/j2/runs" >/dev/null
    cmp "$W/j1/study.json" "$W/j2/study.json"
done
printf 'best: --jobs 1 %.2f s, --jobs 2 %.2f s; ratio jobs 2 / jobs 1 = %.3f (results identical)\n' \
    "$best1" "$best2" "$(echo "$best2 / $best1" | bc -l)"
