#!/usr/bin/env bash
# The main job: install what is needed, build, and run `compasscal demo` on the built-in paper compass.
# Usage: scripts/demo.sh [demo options...]   (e.g. --out DIR --seed N)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DCOMPASSCAL_BUILD_TESTS=OFF -DCOMPASSCAL_BUILD_BENCH=OFF >/dev/null
cmake --build build -j"$(nproc)" --target compasscal_cli
exec build/bin/compasscal demo "$@"
