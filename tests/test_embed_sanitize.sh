#!/usr/bin/env bash
# Configures tests/embed (a host embedding airtree with add_subdirectory and
# AIRTREE_SANITIZE=ON), builds it and runs it under ASan/UBSan.
# usage: test_embed_sanitize.sh SOURCE_DIR BUILD_DIR [CXX_COMPILER]
set -eu
src="$1"; build="$2"; cxx="${3:-c++}"
rm -rf "$build"; mkdir -p "$build"
cmake -S "$src/tests/embed" -B "$build" -DAIRTREE_SOURCE_DIR="$src" -DCMAKE_CXX_COMPILER="$cxx" \
  -DCMAKE_BUILD_TYPE=Release >"$build/configure.log" 2>&1 || { tail -20 "$build/configure.log"; exit 1; }
cmake --build "$build" --target host -j2 >"$build/build.log" 2>&1 || { grep -E "error|undefined" "$build/build.log" | head -20; exit 1; }
ASAN_OPTIONS=detect_leaks=1 "$build/host" "$build"
