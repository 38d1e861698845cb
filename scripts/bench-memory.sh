#!/usr/bin/env bash
# Peak memory and wall time of `compasscal calibrate --method auto` on long simulated hand-held logs (HH15 of
# docs/method-handheld.md): 1 M and 10 M readings (free orientations with short rests and turns, the six
# poses; 44 MB and 450 MB of CSV, written to a temporary folder and removed), each calibration a process of
# its own, its peak resident memory from getrusage. Prints `VALIDATION handheld_log.<rows>.<figure> <value>`
# lines for scripts/validation.sh.
# Usage: scripts/bench-memory.sh [BUILD_DIR]   (default build/; needs build/bin/compasscal and python3)
set -euo pipefail
cd "$(dirname "$0")/.."
tool=${1:-build}/bin/compasscal
[[ -x $tool ]] || { echo "bench-memory: $tool is not built" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for rows in 1m 10m; do
  samples=$([[ $rows == 1m ]] && echo 20000 || echo 200000)
  "$tool" simulate --compass paper --handheld --samples "$samples" --rest-readings 10 --turn-readings 40 \
    --motion 0.02 --seed 4 --out "$work/log.csv" >/dev/null
  # On 1 M readings also every reading held (--max-readings 0), for comparison; on 10 M that takes ~7 GB.
  for limit in default $([[ $rows == 1m ]] && echo 0); do
    python3 - "$tool" "$work" "$rows" "$limit" <<'PY'
import resource, subprocess, sys, time
tool, work, rows, limit = sys.argv[1:]
extra, name = ([], rows) if limit == "default" else (["--max-readings", limit], rows + ".whole")
t0 = time.monotonic()
subprocess.run([tool, "calibrate", f"{work}/log.csv", "--method", "auto", "--out", f"{work}/cal.json"] + extra,
               check=True, stdout=subprocess.DEVNULL)
wall = time.monotonic() - t0
peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
print(f"VALIDATION handheld_log.{name}.peak_mb {peak_mb:.0f}")
print(f"VALIDATION handheld_log.{name}.wall_s {wall:.1f}")
PY
  done
  rm -f "$work/log.csv"
done
