#!/usr/bin/env bash
# The test suite in a Debug build with AddressSanitizer, UndefinedBehaviorSanitizer and Eigen's assertions
# (no NDEBUG), built by clang into build-asan/ and run by ctest there. Part of scripts/test.sh's default run.
#
# What keeps its build short (it is most of CI's time; figures in docs/development.md, "Build time"):
#   - only what the tests need is built: the library, the tool and the test program (no benchmarks, no
#     install, no consumer projects); scripts/fuzz.sh builds its harnesses in the same tree afterwards, on the
#     same library objects, which carry libFuzzer's coverage instrumentation (-fsanitize=fuzzer-no-link; the
#     tests do not notice it, and it costs a few per cent of the compile, against a second library build);
#   - -O1 (ASan's recommended level: the tests run at a usable speed) with -g1, line tables only, so that
#     reports still name file and line; -fno-omit-frame-pointer for ASan's fast stack unwinder;
#   - the tests compiled in groups (COMPASSCAL_UNITY_BUILD, cmake/unity.cmake), each header and shared
#     template once per group, and at -O0 (COMPASSCAL_TEST_COMPILE_OPTIONS): half the compile time of -O1
#     under the sanitizers, with every check kept; the library, the tool and the harnesses stay at -O1;
#   - ccache when it is installed, shared between checkouts: CCACHE_BASEDIR is the checkout unless the caller
#     set it, and -fdebug-prefix-map makes the debug information's paths relative, so that a fresh clone in
#     another folder finds what an earlier build of the same code compiled (docs/development.md);
# and ctest leaves out what would only repeat the Release run (labels, tests/CMakeLists.txt): the statistical
# tests over many seeds (label `seeds`: the same code paths as their single-seed tests, 50 times), the
# end-to-end runs at acceptance scale (label `heavy`: code paths smaller tests run here, 50-200 times slower
# under the sanitizers than in Release; tests/CMakeLists.txt lists them), the package
# consumers (label `package`: separate projects built without the sanitizers) and the Python derivation of
# the published figures (label `docs`: no compiled code); the fuzz harnesses' runs over their seeds (label
# `fuzz`) belong to scripts/fuzz.sh, which builds the harnesses; the examples (label `examples`: small
# programs of the library's public API, not built here) run in the Release suite.
# Usage: scripts/sanitize.sh [--configure-only]
set -euo pipefail
cd "$(dirname "$0")/.."
CXX_SAN=${CXX_SAN:-clang++-14}
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$PWD}
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DCMAKE_CXX_COMPILER="$CXX_SAN" "${launcher[@]}" \
  -DCOMPASSCAL_BUILD_TESTS=ON -DCOMPASSCAL_BUILD_APPS=ON -DCOMPASSCAL_BUILD_BENCH=OFF -DCOMPASSCAL_INSTALL=OFF \
  -DCOMPASSCAL_BUILD_FUZZERS=ON -DCOMPASSCAL_UNITY_BUILD=ON -DCOMPASSCAL_TEST_COMPILE_OPTIONS=-O0 -DCMAKE_CXX_FLAGS_DEBUG="-g1 -fdebug-prefix-map=$PWD=." \
  -DCMAKE_CXX_FLAGS="-O1 -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -fsanitize=fuzzer-no-link" \
  >/dev/null
[[ "${1:-}" == "--configure-only" ]] && exit 0
cmake --build build-asan -j"$(nproc)" --target compasscal_tests compasscal_cli
cd build-asan
ASAN_OPTIONS=detect_leaks=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
  ctest --output-on-failure --no-tests=error -j"$(nproc)" -LE "^(seeds|heavy|package|docs|fuzz|examples)$"
