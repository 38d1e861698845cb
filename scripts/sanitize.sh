#!/usr/bin/env bash
# The test suite in a Debug build with AddressSanitizer, UndefinedBehaviorSanitizer and Eigen's assertions
# (no NDEBUG), built by clang at -O1 into build-asan/. Only what the tests need is built (the library, the
# CLI, the test program and, for scripts/fuzz.sh, the fuzz harnesses, which share this build: the library
# carries libFuzzer's coverage instrumentation, which the tests do not notice). No benchmarks, no install.
# Usage: scripts/sanitize.sh [--build-only]
set -euo pipefail
cd "$(dirname "$0")/.."
CXX_SAN=${CXX_SAN:-clang++-14}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_COMPILER="$CXX_SAN" "${launcher[@]}" \
  -DCOMPASSCAL_BUILD_TESTS=ON -DCOMPASSCAL_BUILD_APPS=ON -DCOMPASSCAL_BUILD_BENCH=OFF -DCOMPASSCAL_INSTALL=OFF \
  -DCOMPASSCAL_BUILD_FUZZERS=ON \
  -DCMAKE_CXX_FLAGS="-O1 -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -fsanitize=fuzzer-no-link" \
  >/dev/null
cmake --build build-asan -j"$(nproc)" --target compasscal_tests compasscal_cli fuzz_session_csv fuzz_compass_json \
  fuzz_options
[[ "${1:-}" == "--build-only" ]] && exit 0
cd build-asan
# The subdirectory consumer test builds a project of its own, without the sanitizers: left to the Release run.
ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --output-on-failure --no-tests=error -j"$(nproc)" -E "^package\."
