#!/usr/bin/env bash
# The benchmark (issue 6): builds in Release and prints the per-stage tables, scaling, thread
# scaling and the Delaunay comparison with qdelaunay. Takes several minutes; phantoms are cached
# in /tmp/airtree-bench. Pass --runs, --sizes, --threads, --lidc to change the plan.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
bash tools/deps.sh
command -v qdelaunay >/dev/null || echo "note: qdelaunay (Debian qhull-bin) not installed; the side-by-side is skipped" >&2
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DAIRTREE_BUILD_BENCHMARKS=ON >/dev/null
cmake --build build -j"$(nproc)" --target bench_pipeline
./build/tools/bench_pipeline "$@"

# The block-parallel Delaunay (issue 12; docs/delaunay.md): threads 1/2/4/8 and block counts on
# LIDC-IDRI-0001 with the carved mesh compared to the one-call mesh, then the scaling table on
# uniform random points up to 10^6. Skip with AIRTREE_BENCH_DELAUNAY=0.
if [ "${AIRTREE_BENCH_DELAUNAY:-1}" != 0 ]; then
  cmake --build build -j"$(nproc)" --target bench_delaunay_blocks
  lidc="$root/../shared/data/lidc-idri-0001/dicom"
  if [ -d "$lidc" ]; then
    ./build/tools/bench_delaunay_blocks "$lidc" --threads 1,2,4,8 --blocks 2,4,8,16
    ./build/tools/bench_delaunay_blocks "$lidc" --only-blocks --threads 2
  fi
  ./build/tools/bench_delaunay_blocks --random 100000,300000,1000000 --threads 1,2,4,8
fi
