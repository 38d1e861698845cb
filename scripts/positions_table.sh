#!/bin/bash
# The heading error against the number of calibration positions: D-optimal designs
# (`plan --positions N`) beside the hand-written protocols, each simulated on the built-in `paper` compass
# (imperfect platform and mount), calibrated with `--method joint` and evaluated against the truth, over a few
# seeds. Prints a Markdown table. Usage: scripts/positions_table.sh [BUILD_DIR] [SEEDS] [REPEATS]
set -euo pipefail
B="${1:-build}/bin/compasscal"
SEEDS="${2:-5}"
REPEATS="${3:-20}"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
row() {  # row LABEL PLAN_FILE
  local label=$1 plan=$2 pred
  pred=$(awk -F': ' '/^# predicted_heading_max_deg/{m=$2} /^# predicted_heading_rms_deg/{r=$2} END{if (m!="") printf "%.3f / %.3f", m, r; else printf "-"}' "$plan")
  local ncal
  ncal=$(awk -F, '!/^#/ && NR>1 && $2!="eval" && $1!="position"{n++} END{print n}' "$plan")
  for s in $(seq 1 "$SEEDS"); do
    "$B" simulate --compass paper --plan "$plan" --repeats "$REPEATS" --seed "$s" --out "$T/s.csv" 2>/dev/null
    "$B" calibrate "$T/s.csv" --method joint --out "$T/c.json" >/dev/null 2>&1
    "$B" evaluate --cal "$T/c.json" --truth paper "$T/s.csv" --json > "$T/e$s.json"
  done
  python3 - "$label" "$ncal" "$pred" "$T" "$SEEDS" <<'PY'
import json, math, sys
label, ncal, pred, d, seeds = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5])
own_max, own_ms, over, ratio = [], 0.0, [], []
for s in range(1, seeds + 1):
    o = json.load(open(f"{d}/e{s}.json"))["overall"]
    own_max.append(o["calibration_error_deg"]["max"])
    own_ms += o["calibration_error_deg"]["rms"] ** 2 / seeds
    over.append(o["heading_error_deg"]["all"]["max"] - o["noise_floor_deg"]["max"])
    ratio.append(o["heading_error_deg"]["all"]["rms"] / o["noise_floor_deg"]["rms"])
print(f"| {label} | {ncal} | {pred} | {sum(own_max)/seeds:.3f} / {max(own_max):.3f} / {math.sqrt(own_ms):.3f} "
      f"| {max(over):+.3f} | {max(ratio):.3f} |")
PY
}
echo "| protocol | positions | predicted own error max / rms (deg) | measured own error max (mean / worst) / rms (deg) | worst (max heading error - noise floor max) (deg) | worst RMS / floor |"
echo "|---|---|---|---|---|---|"
for n in 12 18 24 36 48 60; do
  "$B" plan --positions "$n" --repeats "$REPEATS" --out "$T/p$n.csv" 2>/dev/null
  row "plan --positions $n" "$T/p$n.csv"
done
"$B" plan --mountings 0 --step 60 --repeats "$REPEATS" --out "$T/h24.csv" 2>/dev/null
row "plan --mountings 0 --step 60 (one mounting)" "$T/h24.csv"
"$B" plan --mountings 0 --repeats "$REPEATS" --out "$T/h42.csv" 2>/dev/null
row "plan --mountings 0 (one mounting)" "$T/h42.csv"
"$B" plan --mounting-sweeps --repeats "$REPEATS" --out "$T/h74.csv" 2>/dev/null
row "plan --mounting-sweeps (three mountings)" "$T/h74.csv"
"$B" plan --repeats "$REPEATS" --out "$T/h90.csv" 2>/dev/null
row "plan (the default: three mountings, 48 designed)" "$T/h90.csv"
echo
echo "($SEEDS seeds, $REPEATS readings per position; own error: the estimated against the true calibration on the same readings, over the 108 eval positions up to +-60 deg)"
