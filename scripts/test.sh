#!/usr/bin/env bash
# The whole test suite, as CI runs it (.ci/run): the Release build of everything (build/) and its ctest.
# With --full, first also
#   1. the suite in a Debug build with ASan, UBSan and Eigen's assertions (scripts/sanitize.sh, build-asan/);
#   2. a 30 s smoke run of each fuzz harness (scripts/fuzz.sh 30), so that they keep building and running;
# and the Release ctest last, so that the output ends with its summary. (--full is not yet CI's default: its
# time on CI's two cores has not been measured end to end.)
# The configure forces what the suite needs, whatever an earlier configure (scripts/demo.sh) left in the
# cache, and ctest fails when it finds no tests.
# Usage: scripts/test.sh [--full]
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --tests
if [[ "${1:-}" == "--full" ]]; then
  scripts/sanitize.sh
  scripts/fuzz.sh "${COMPASSCAL_FUZZ_SECONDS:-30}"
fi
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" -DCOMPASSCAL_BUILD_TESTS=ON \
  -DCOMPASSCAL_BUILD_BENCH=ON -DCOMPASSCAL_BUILD_APPS=ON -DCOMPASSCAL_INSTALL=ON -DCOMPASSCAL_BUILD_FUZZERS=OFF
cmake --build build -j"$(nproc)"
cd build
exec ctest --output-on-failure --no-tests=error -j"$(nproc)"
