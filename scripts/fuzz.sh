#!/usr/bin/env bash
# Runs each libFuzzer harness (fuzz/) for SECONDS (default 30), with ASan and UBSan, inputs up to 1 MB, the
# seed corpus of fuzz/corpus/<harness>/ and the dictionary fuzz/dict/<harness>.dict. New inputs go to
# build-asan/fuzz-corpus/<harness>/ (the seeds in the repository are not changed); a crash leaves its input
# in build-asan/fuzz-crashes/ and fails the script. The harnesses are built in build-asan/ (configured by
# scripts/sanitize.sh --configure-only), on the library objects the sanitizer suite built.
# The harnesses run at the same time, so the smoke takes SECONDS of wall time whatever their number.
# Usage: scripts/fuzz.sh [SECONDS] [HARNESS...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}
shift || true
harnesses=("$@")
((${#harnesses[@]})) || harnesses=(session_csv compass_json options export)
scripts/sanitize.sh --configure-only
cmake --build build-asan -j"$(nproc)" --target "${harnesses[@]/#/fuzz_}"
# First each harness over its seed corpus once (ctest, label fuzz: fuzz/CMakeLists.txt).
(cd build-asan && ctest --output-on-failure --no-tests=error -L "^fuzz$" -R "^fuzz\.($(IFS='|'; echo "${harnesses[*]}"))\.seeds$")
mkdir -p build-asan/fuzz-crashes
# The harnesses run side by side (they share the machine's cores), each for SECONDS.
run_one() {
  local h=$1 corpus=build-asan/fuzz-corpus/$1
  mkdir -p "$corpus"
  ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    build-asan/bin/fuzz_"$h" "$corpus" fuzz/corpus/"$h" -dict=fuzz/dict/"$h".dict -max_len=1048576 \
    -max_total_time="$seconds" -timeout=20 -rss_limit_mb=2560 -print_final_stats=1 \
    -artifact_prefix=build-asan/fuzz-crashes/"$h"- >build-asan/fuzz-"$h".log 2>&1
}
declare -A pids
for h in "${harnesses[@]}"; do
  echo "fuzz: $h for ${seconds} s"
  run_one "$h" &
  pids[$h]=$!
done
status=0
for h in "${harnesses[@]}"; do
  if ! wait "${pids[$h]}"; then
    echo "fuzz: $h FAILED (log: build-asan/fuzz-$h.log)"
    tail -n 40 build-asan/fuzz-"$h".log
    status=1
  fi
  grep -E "^(#[0-9]+.*DONE|stat::number_of_executed_units|stat::peak_rss_mb)" build-asan/fuzz-"$h".log |
    sed "s/^/fuzz: $h: /" || true
done
exit $status
