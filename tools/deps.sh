#!/usr/bin/env bash
# Installs the Debian/Ubuntu packages airtree needs, if any is missing (needs root or sudo).
set -euo pipefail
pkgs=(cmake make g++ libqhull-dev zlib1g-dev doctest-dev pkg-config)
# Test oracles only (DICOM encoders/decoders independent of airtree); tests skip without them.
pkgs+=(dcmtk python3-pydicom python3-gdcm python3-numpy)
# Test-only: the CLI tests read the tree's .vtk back with VTK's own reader (skipped without it).
pkgs+=(python3-vtk9 python3-nibabel)
# Test-only: the cohort workflow test runs tools/workflow/Snakefile (skipped without it).
pkgs+=(snakemake)
# Test-only: tests/validate_report.py checks every report against docs/report.schema.json.
pkgs+=(python3-jsonschema)
[ "${AIRTREE_WITH_CLANG:-0}" = 1 ] && pkgs+=(clang libclang-rt-dev)
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
echo "installing: ${missing[*]}" >&2
sudo=""
[ "$(id -u)" -ne 0 ] && sudo="sudo"
$sudo apt-get update -qq
DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
