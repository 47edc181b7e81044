#!/usr/bin/env bash
# Builds everything and runs every test (unit, e2e on phantoms and real scans, fuzz-corpus replay).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
bash tools/deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DAIRTREE_BUILD_TESTS=ON >/dev/null
cmake --build build -j"$(nproc)"
ctest --test-dir build --output-on-failure -j"$(nproc)"
