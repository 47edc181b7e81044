#!/usr/bin/env bash
# The main job: build airtree and reconstruct the airway tree of the bundled small real CT
# (tests/data/lidc0001_crop.nii.gz, LIDC-IDRI-0001) into out/airway.ply + out/report.json.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
bash tools/deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target airtree
mkdir -p out
input="${1:-tests/data/lidc0001_crop.nii.gz}"
./build/tools/airtree reconstruct "$input" -o out/airway.ply --mask out/airway_mask.nii.gz \
  --report out/report.json
echo "wrote out/airway.ply (LPS mm), out/airway_mask.nii.gz and out/report.json"
