#!/usr/bin/env bash
# The test suite in a Debug build with AddressSanitizer and UndefinedBehaviorSanitizer (and Eigen's assertions
# on). Slower than scripts/test.sh (about 10 minutes on 2 cores); for developers, not CI.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh --tests
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=Debug -DCOMPASSCAL_BUILD_BENCH=OFF \
  -DCMAKE_CXX_FLAGS="-fsanitize=address,undefined -fno-omit-frame-pointer -O1"
cmake --build build-asan -j"$(nproc)"
cd build-asan
ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 exec ctest --output-on-failure -j"$(nproc)" -E "^package\."  # the consumer is built without the sanitizers
