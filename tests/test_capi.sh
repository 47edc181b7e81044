#!/usr/bin/env bash
# The example C host (tools/examples/host.c) against the C API: a reconstruction, a cancel in the
# Delaunay and in the carving, an out-of-memory limit and a bad file, each with its status and no
# partial output. CI also runs it on a build under ASan+UBSan.
# usage: test_capi.sh HOST_BINARY SOURCE_DIR
set -u
host=$1 src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
check() { if [ "$2" = "$3" ]; then echo "ok: $1"; else echo "FAIL: $1 (exit $3, expected $2)"; fail=1; fi; }
input="$src/tests/data/lidc0001_crop.nii.gz"

"$host" "$input" "$tmp/m.ply" >"$tmp/out" 2>"$tmp/err"; check "reconstruct" 0 $?
grep -q "^mesh: .* triangles" "$tmp/out"; check "mesh figures printed" 0 $?
grep -q "^refused: rays = 0: expected an integer in \[1, 100000\]$" "$tmp/out"; check "bad parameter detail" 0 $?
[ -s "$tmp/m.ply" ]; check "mesh written" 0 $?
for stage in delaunay carve; do
  "$host" "$input" "$tmp/c.ply" --cancel-at $stage >/dev/null 2>"$tmp/err"; check "cancel in $stage" 2 $?
  grep -q "cancelled: $stage: cancelled" "$tmp/err"; check "cancel detail names $stage" 0 $?
done
[ ! -e "$tmp/c.ply" ]; check "no output after a cancel" 0 $?
"$host" "$input" "$tmp/o.ply" --memory-mb 16 >/dev/null 2>"$tmp/err"; check "memory limit" 3 $?
grep -q "limit_exceeded: .*memory limit of 16 MB" "$tmp/err"; check "memory limit detail" 0 $?
printf 'not a scan' >"$tmp/bad.nii"
"$host" "$tmp/bad.nii" "$tmp/b.ply" >/dev/null 2>"$tmp/err"; check "bad file" 4 $?
[ "$(wc -l <"$tmp/err")" = 1 ]; check "bad file: one line" 0 $?
exit $fail
