#!/usr/bin/env bash
# Generates docs/validation.md from docs/validation.md.in and what the tests and benchmarks print.
#
# The template names what to run in directives, one a line:
#   <!-- run: tests --gtest_filter=PATTERN -->       build/bin/compasscal_tests with those arguments
#   <!-- run: bench --benchmark_filter=REGEX -->     build/bin/compasscal_bench, 5 repetitions, medians
#   <!-- run: script NAME ARGS -->                   scripts/NAME ARGS (its VALIDATION lines, as the tests')
# and where each figure goes, as {{key}}. The tests print figures as `VALIDATION <key> <value>` lines
# (tests/support/validation.hpp); each benchmark gives `bench.<name>` (its median CPU time, 3 significant
# digits and its unit; `/` in the name becomes `.`, settings such as `iterations:3` are left out),
# `bench.<name>.real` (the median wall time) and, for one that counts items, `bench.<name>.per_item` (the CPU
# time of one). A key the template names and no run printed fails the script, and so does a key printed twice
# with two values: the document says only what this tree measured. Directives are left out of the output; a header says
# which commit, when, and at what load it was generated.
# Usage: scripts/validation.sh [BUILD_DIR]   (default build/, configured and built here in Release)
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
template=docs/validation.md.in
out=docs/validation.md
if [[ ! -f "$build/CMakeCache.txt" ]]; then
  cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DCOMPASSCAL_BUILD_TESTS=ON -DCOMPASSCAL_BUILD_BENCH=ON \
    -DCOMPASSCAL_BUILD_APPS=ON >/dev/null
fi
cmake --build "$build" -j"$(nproc)" --target compasscal_tests compasscal_bench compasscal_cli
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
load_before=$(cut -d' ' -f1-3 /proc/loadavg)
n=0
while IFS= read -r line; do
  [[ $line =~ ^\<!--\ run:\ (tests|bench|script)\ (.*)\ --\>$ ]] || continue
  kind=${BASH_REMATCH[1]}
  read -r -a args <<<"${BASH_REMATCH[2]}"
  n=$((n + 1))
  echo "validation: $kind ${args[*]}"
  if [[ $kind == script ]]; then
    bash "scripts/${args[0]}" "${args[@]:1}" >"$work/run$n.txt" || {
      tail -n 30 "$work/run$n.txt"
      echo "validation: scripts/${args[0]} failed: no document written" >&2
      exit 1
    }
  elif [[ $kind == tests ]]; then
    "$build"/bin/compasscal_tests "${args[@]}" >"$work/run$n.txt" || {
      tail -n 30 "$work/run$n.txt"
      echo "validation: the tests failed: no document written" >&2
      exit 1
    }
  else
    "$build"/bin/compasscal_bench "${args[@]}" --benchmark_repetitions=5 --benchmark_report_aggregates_only=true \
      --benchmark_format=json >"$work/bench$n.json"
  fi
done <"$template"
load_after=$(cut -d' ' -f1-3 /proc/loadavg)
commit=$(git describe --always --dirty 2>/dev/null || echo unknown)
python3 - "$template" "$out" "$work" "$commit" "$load_before" "$load_after" "$(nproc)" <<'PY'
import glob, json, re, sys, datetime
template, out, work, commit, load_before, load_after, cores = sys.argv[1:]
values, errors = {}, []
def put(key, value):
    if key in values and values[key] != value:
        errors.append(f"{key} printed as {values[key]} and as {value}")
    values[key] = value
for path in sorted(glob.glob(f"{work}/run*.txt")):
    for line in open(path, encoding="utf-8"):
        m = re.match(r"^VALIDATION ([a-z0-9_.-]+) (\S+)\s*$", line)
        if m:
            put(m.group(1), m.group(2))
def significant(x):
    return f"{x:.3g}" if x < 1000 else f"{x:.0f}"
for path in sorted(glob.glob(f"{work}/bench*.json")):
    for b in json.load(open(path))["benchmarks"]:
        if b.get("aggregate_name") != "median":
            continue
        # BM_EllipsoidMlAligned/5000 -> bench.BM_EllipsoidMlAligned.5000 (settings such as iterations:3 and
        # real_time left out)
        parts = [q for q in b["run_name"].split("/") if ":" not in q and q != "real_time"]
        name = "bench." + ".".join(parts)
        unit = {"ns": "ns", "us": "µs", "ms": "ms", "s": "s"}[b["time_unit"]]
        put(name, f"{significant(b['cpu_time'])} {unit}")
        put(name + ".real", f"{significant(b['real_time'])} {unit}")
        if "items_per_second" in b:  # the CPU time of one item (a reading, a row)
            put(name + ".per_item", f"{significant(1e9 / b['items_per_second'])} ns")
text = open(template, encoding="utf-8").read()
text = "\n".join(l for l in text.split("\n") if not re.match(r"^<!-- run: .* -->$", l))
when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
text = text.replace("{{generated}}",
                    f"Generated from commit `{commit}` on {when}, {cores} cores, load average {load_before} "
                    f"before the runs and {load_after} after them")
used = set()
def sub(m):
    key = m.group(1)
    used.add(key)
    if key not in values:
        errors.append(f"{{{{{key}}}}}: no run printed it")
        return m.group(0)
    return values[key]
text = re.sub(r"\{\{([A-Za-z0-9_.-]+)\}\}", sub, text)
if errors:
    sys.exit("validation: " + "; ".join(errors) + " (no document written)")
header = (f"<!-- Generated by scripts/validation.sh from docs/validation.md.in: edit the template, not this "
          f"file. -->\n")
open(out, "w", encoding="utf-8").write(header + text)
unused = sorted(set(values) - used)
print(f"validation: wrote {out}: {len(used)} figures; printed but not in the template: {len(unused)}")
PY
