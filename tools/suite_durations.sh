#!/usr/bin/env bash
# Runs the test directories one at a time with --durations=30 and prints, beside
# each, the machine calibration (tools/calibration.py: wall time of the fixed 1e7-iteration
# pure-Python loop .ci/run prints) and the load average, so durations from different machines compare.
#   tools/suite_durations.sh [OUTDIR] [DIR ...]     (default: every test/ directory)
set -uo pipefail
cd "$(dirname "$0")/.."
out=${1:-/tmp/suite_durations}; shift || true
mkdir -p "$out"
eval "$(./dev.sh env | tail -1)"
dirs=("$@"); [ ${#dirs[@]} -eq 0 ] && dirs=(test/*/)
calib() { python tools/calibration.py | cut -d' ' -f1; }    # the s += i loop .ci/run prints
for d in "${dirs[@]}"; do
    name=$(basename "$d")
    c0=$(calib); l0=$(cut -d' ' -f1-3 /proc/loadavg)
    t0=$(date +%s.%N)
    python -m pytest "$d" --durations=30 -q -p no:cacheprovider > "$out/$name.log" 2>&1; rc=$?
    t1=$(date +%s.%N)
    c1=$(calib); l1=$(cut -d' ' -f1-3 /proc/loadavg)
    printf '%-12s %7.1f s  rc=%d  calib %s/%s s  load %s / %s  %s\n' "$name" "$(echo "$t1 - $t0" | bc)" "$rc" "$c0" "$c1" "$l0" "$l1" "$(tail -1 "$out/$name.log")" | tee -a "$out/summary.txt"
done
