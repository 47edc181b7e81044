#!/usr/bin/env bash
# An installed airtree works for a consumer: `cmake --install` into a fresh prefix, then a tiny
# project finds it with find_package(airtree 0.2 REQUIRED) (C++ and C targets), and a C program
# builds with pkg-config alone; each reconstructs the bundled crop.
# usage: test_install.sh BUILD_DIR SOURCE_DIR
set -u
build=$1 src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
check() { if [ "$2" = "$3" ]; then echo "ok: $1"; else echo "FAIL: $1 (exit $3, expected $2)"; fail=1; fi; }
input="$src/tests/data/lidc0001_crop.nii.gz"

cmake --install "$build" --prefix "$tmp/prefix" >"$tmp/install.log" 2>&1; check "cmake --install" 0 $?
for f in include/airtree/airtree.h include/airtree/pipeline.h include/airtree/version.h include/airtree/io/volume_file.h include/airtree/intensity_classes.h \
         lib/cmake/airtree/airtreeConfig.cmake lib/cmake/airtree/airtreeConfigVersion.cmake lib/pkgconfig/airtree.pc; do
  [ -f "$tmp/prefix/$f" ] || [ -f "$tmp/prefix/${f/lib\//lib/x86_64-linux-gnu/}" ]; check "installed $f" 0 $?
done
# Internal headers stay private.
[ -z "$(find "$tmp/prefix/include" -name 'kdtree.h' -o -name 'random.h' -o -name 'thin_slice.h' -o -name '*.in')" ]; check "no internal header installed" 0 $?

cmake -S "$src/tests/consumer" -B "$tmp/consumer" -DCMAKE_PREFIX_PATH="$tmp/prefix" -DCMAKE_BUILD_TYPE=Release \
  >"$tmp/configure.log" 2>&1; rc=$?; check "find_package(airtree 0.2 REQUIRED)" 0 $rc
[ $rc = 0 ] || cat "$tmp/configure.log"
cmake --build "$tmp/consumer" -j2 >"$tmp/build.log" 2>&1; rc=$?; check "consumer builds" 0 $rc
[ $rc = 0 ] || tail -20 "$tmp/build.log"
"$tmp/consumer/consumer_cpp" "$input"; check "C++ consumer reconstructs" 0 $?
"$tmp/consumer/consumer_c" "$input"; check "C consumer reconstructs" 0 $?

# A version the package does not satisfy is refused.
mkdir -p "$tmp/v9"
printf 'cmake_minimum_required(VERSION 3.25)\nproject(v LANGUAGES CXX)\nfind_package(airtree 9.0 REQUIRED)\n' >"$tmp/v9/CMakeLists.txt"
cmake -S "$tmp/v9" -B "$tmp/v9/b" -DCMAKE_PREFIX_PATH="$tmp/prefix" >/dev/null 2>&1; check "find_package(airtree 9.0) refused" 1 $?

# pkg-config alone (static libraries need --static for the private dependencies).
pcdir=$(dirname "$(find "$tmp/prefix" -name airtree.pc | head -1)")
flags=$(PKG_CONFIG_PATH="$pcdir" pkg-config --cflags --libs --static airtree); check "pkg-config airtree" 0 $?
cc -o "$tmp/pc_consumer" "$src/tests/consumer/consumer.c" $flags >"$tmp/cc.log" 2>&1; rc=$?; check "pkg-config build" 0 $rc
[ $rc = 0 ] || tail -20 "$tmp/cc.log"
LD_LIBRARY_PATH="$(dirname "$pcdir")" "$tmp/pc_consumer" "$input"; check "pkg-config consumer reconstructs" 0 $?
exit $fail
