#!/usr/bin/env bash
# Installs the Debian/Ubuntu packages airtree needs, if any is missing (needs root or sudo).
set -euo pipefail
pkgs=(cmake make g++ libqhull-dev zlib1g-dev doctest-dev)
# Test-only: the CLI tests read the tree's .vtk back with VTK's own reader and the masks with
# nibabel (each check is skipped when its module is missing).
pkgs+=(python3-vtk9 python3-nibabel)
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
