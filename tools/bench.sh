#!/usr/bin/env bash
# The benchmark (issue 6): builds in Release and prints the per-stage tables, scaling, thread
# scaling and the Delaunay comparison with qdelaunay. Takes several minutes; phantoms are cached
# in /tmp/airtree-bench. Pass --runs, --sizes, --threads, --lidc to change the plan.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
bash tools/deps.sh
command -v qdelaunay >/dev/null || echo "note: qdelaunay (Debian qhull-bin) not installed; the side-by-side is skipped" >&2
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target bench_pipeline
./build/tools/bench_pipeline "$@"
