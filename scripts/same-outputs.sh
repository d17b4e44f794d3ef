#!/usr/bin/env bash
# Do two hil-cli binaries give the same outputs? For a refactoring that must change nothing
# (issue 18): the default run, a 3-stride run, a safety-stopped rigid-foot run (all in one
# process), the four-process lockstep run and `gait find`; for each, the MCAP file (cmp), the
# summary, stdout, stderr, and `report` / `replay` of the recording.
#
#   scripts/same-outputs.sh OLD_HIL_CLI NEW_HIL_CLI [WORK_DIR]
#
# Exit 0 when everything is identical; otherwise lists what differs (diff of the text files)
# and exits 1. Wall-clock figures (the summary's and the table's timing lines) are the only
# lines filtered out, and the filter is printed.
set -uo pipefail
old=${1:?usage: same-outputs.sh OLD_HIL_CLI NEW_HIL_CLI [WORK_DIR]}
new=${2:?usage: same-outputs.sh OLD_HIL_CLI NEW_HIL_CLI [WORK_DIR]}
work=${3:-$(mktemp -d)}
root=$(cd "$(dirname "$0")/.." && pwd)
# Lines that carry wall-clock time or a temporary path: never physics.
timing='[0-9] s\)$|wall|elapsed|real[ _-]time factor|x real time|_per_s\b|took|seconds of wall|/tmp/'
echo "filtered from text outputs (wall-clock lines): /$timing/"

cases=(
    "default|run --in-process"
    "strides3|run --in-process --strides 3"
    "rigid|run --in-process --foot rigid --strides 2"
    "ipc|run"
    "gait|gait find --free cop_shift.heel_length_m=0.03..0.12 --free cop_shift.forefoot_length_m=0.05..0.2 --free cop_shift.takeoff_angle_deg=100..135 --free stabiliser.speed_gain_deg_per_mps=-60..0"
)
fail=0
for side in old new; do
    bin=${!side}
    for c in "${cases[@]}"; do
        name=${c%%|*}
        args=${c#*|}
        d="$work/$side/$name"
        mkdir -p "$d"
        extra=(--summary-json "$d/summary.json")
        case $args in
            run*) extra+=(--out "$d/run.mcap") ;;
            gait*) extra+=(--out "$d/found.toml") ;;
        esac
        (cd "$root" && $bin $args "${extra[@]}" >"$d/stdout" 2>"$d/stderr"; echo $? >"$d/rc")
        if [ -f "$d/run.mcap" ]; then
            (cd "$root" && $bin report "$d/run.mcap" >"$d/report" 2>&1; echo $? >>"$d/rc")
            (cd "$root" && $bin replay "$d/run.mcap" >"$d/replay" 2>&1; echo $? >>"$d/rc")
        fi
        # The work dir's name differs between the two sides: write it as WORK.
        for f in "$d"/stdout "$d"/stderr "$d"/report "$d"/replay "$d"/summary.json; do
            [ -f "$f" ] && sed -i -e "s#$work/$side#WORK#g" "$f"
        done
    done
done
for c in "${cases[@]}"; do
    name=${c%%|*}
    for f in rc run.mcap found.toml; do
        a="$work/old/$name/$f" b="$work/new/$name/$f"
        [ -f "$a" ] || [ -f "$b" ] || continue
        if cmp -s "$a" "$b"; then echo "same  $name/$f"; else echo "DIFF  $name/$f"; fail=1; fi
    done
    for f in stdout stderr report replay summary.json; do
        a="$work/old/$name/$f" b="$work/new/$name/$f"
        [ -f "$a" ] || [ -f "$b" ] || continue
        if diff -q <(grep -Ev "$timing" "$a") <(grep -Ev "$timing" "$b") >/dev/null; then
            echo "same  $name/$f"
        else
            echo "DIFF  $name/$f"
            diff <(grep -Ev "$timing" "$a") <(grep -Ev "$timing" "$b") | head -20
            fail=1
        fi
    done
done
echo "work dir: $work"
exit $fail
