#!/usr/bin/env bash
# A batch of simulated units through the calibration station (docs/station.md, "Batch"): unit k on the
# simulated station with the paper's compass, the table's base tilt x drifting linearly by DRIFT deg over the
# batch, each unit's own seed (the sensors unquantised); then `compasscal batch` on the batch log.
#   scripts/station_batch.sh BUILD_DIR OUT_DIR [UNITS=30] [DRIFT_DEG=0.02] [SPEED=400] [PLAN_ARGS="--no-eval"]
set -euo pipefail
build=$(cd "$1" && pwd)
out=$2
units=${3:-30}
drift=${4:-0.02}
speed=${5:-400}
plan_args=${6:---no-eval}
cc="$build/bin/compasscal"
mkdir -p "$out"
cd "$out"
rm -f batch.csv
"$cc" plan $plan_args --out plan.csv 2>/dev/null
"$cc" demo --out demo >/dev/null 2>&1  # the paper compass as a file (demo/truth.json)
start=$(date +%s.%N)
for ((k = 0; k < units; ++k)); do
  python3 - "$k" "$units" "$drift" <<'PY' >unit.json
import json, sys
k, n, drift = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])
c = json.load(open("demo/truth.json"))
c["platform"]["base_tilt_deg"][0] += drift * k / max(1, n - 1)
# Unquantised sensors: on quantised ones, many equal repeats at an axis's extreme can look clipped to the
# calibration's check (and refuse the unit), which is not what this batch is about.
c["magnetometer"]["resolution_lsb"] = 0.0
c["accelerometer"]["resolution_lsb"] = 0.0
print(json.dumps(c))
PY
  rm -rf "unit$k"
  "$cc" simulate --station --compass unit.json --seed $((100 + k)) --listen tcp:127.0.0.1:0 --speed "$speed" \
    >sim.out 2>sim.err &
  sim=$!
  for _ in $(seq 100); do [[ -s sim.out ]] && break; sleep 0.05; done
  "$cc" station --plan plan.csv --from "$(head -1 sim.out)" --platform line --out "unit$k" --unit "SN$k" \
    --batch batch.csv >"unit$k.out" 2>"unit$k.err" || echo "unit $k: exit $?"
  kill "$sim"
  wait "$sim" 2>/dev/null || true
  rm -f sim.out
done
end=$(date +%s.%N)
echo "$units units in $(echo "$end - $start" | bc) s"
"$cc" batch batch.csv --html batch.html
