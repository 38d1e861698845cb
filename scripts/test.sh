#!/usr/bin/env bash
# The whole test suite, as CI runs it (.ci/run), in stages (docs/development.md, with their timings):
#   0. the Debian packages (scripts/install-deps.sh --tests), and the formatting of the C++ sources
#      (scripts/format.sh --check: clang-format-14, then `git diff --exit-code`);
#   1. the suite in a Debug build with ASan, UBSan and Eigen's assertions (scripts/sanitize.sh, build-asan/);
#   2. a 30 s smoke run of each fuzz harness (scripts/fuzz.sh 30, on build-asan/), so that they keep
#      building and running;
#   3. the Release build of everything (build/) and its ctest, last, so that the output ends with its summary.
# Each stage prints its wall and CPU time. With --quick, stages 0 and 3 only: the Release suite, for a
# developer who wants it alone. ccache, when installed, is shared between checkouts (CCACHE_BASEDIR is the
# checkout unless the caller set it), so a fresh clone reuses what a build of the same code compiled.
# The configure forces what the suite needs, whatever an earlier configure (scripts/demo.sh) left in the
# cache, and ctest fails when it finds no tests.
# Usage: scripts/test.sh [--quick]
set -euo pipefail
cd "$(dirname "$0")/.."
quick=0
case "${1:-}" in
  --quick) quick=1 ;;
  "") ;;
  *)
    echo "usage: scripts/test.sh [--quick]" >&2
    exit 2
    ;;
esac

# CPU seconds (user + system) of the finished children of this shell, from bash's `times`, into $cpu (no
# subshell: a subshell's `times` would not see this shell's children).
times_file=$(mktemp)
trap 'rm -f "$times_file"' EXIT
children_cpu() {
  times >"$times_file"
  cpu=$(awk 'NR == 2 { s = 0; for (i = 1; i <= 2; ++i) { split($i, p, /[ms]/); s += p[1] * 60 + p[2] }; printf "%.0f", s }' "$times_file")
}
# Runs a stage and says how long it took, in wall and CPU time.
stage() {
  local name=$1 t0=$SECONDS c0
  shift
  children_cpu
  c0=$cpu
  echo "test.sh: stage '$name'"
  "$@"
  children_cpu
  echo "test.sh: stage '$name' took $((SECONDS - t0)) s wall, $((cpu - c0)) s CPU (user + system)"
}

export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$PWD}
stage install-deps scripts/install-deps.sh --tests
stage format bash scripts/format.sh --check
if ((!quick)); then
  stage sanitizers bash scripts/sanitize.sh
  stage fuzz-smoke bash scripts/fuzz.sh "${COMPASSCAL_FUZZ_SECONDS:-30}"
fi
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
release_build() {
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release "${launcher[@]}" -DCOMPASSCAL_BUILD_TESTS=ON \
    -DCOMPASSCAL_BUILD_BENCH=ON -DCOMPASSCAL_BUILD_APPS=ON -DCOMPASSCAL_INSTALL=ON -DCOMPASSCAL_BUILD_FUZZERS=OFF \
    -DCOMPASSCAL_UNITY_BUILD=ON
  cmake --build build -j"$(nproc)"
}
stage release-build release_build
cd build
echo "test.sh: stage 'release-ctest' (ctest prints its own time)"
exec ctest --output-on-failure --no-tests=error -j"$(nproc)"
