#!/usr/bin/env bash
# The example C host (tools/examples/host.c) against the C API: a reconstruction, a cancel in the
# Delaunay and in the carving, an out-of-memory limit and a bad file, each with its status and no
# partial output. CI also runs it on a build under ASan+UBSan.
# usage: test_capi.sh HOST_BINARY SOURCE_DIR [AIRTREE_CLI]
set -u
host=$1 src=$2 cli=${3:-}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail=0
check() { if [ "$2" = "$3" ]; then echo "ok: $1"; else echo "FAIL: $1 (exit $3, expected $2)"; fail=1; fi; }
input="$src/tests/data/lidc0001_crop.nii.gz"

"$host" "$input" "$tmp/m.ply" >"$tmp/out" 2>"$tmp/err"; check "reconstruct" 0 $?
grep -q "^mesh: .* triangles" "$tmp/out"; check "mesh figures printed" 0 $?
grep -q "^refused: rays = 0: expected an integer in \[1, 100000\]$" "$tmp/out"; check "bad parameter detail" 0 $?
[ -s "$tmp/m.ply" ]; check "mesh written" 0 $?
grep -q "^self-check: passed, dark share 0\.[0-9]*, [0-9.]* mL, runs 1, upsample 1$" "$tmp/out"
check "self-check and applied values by name" 0 $?
if [ -n "$cli" ]; then
  # The same values as the CLI's report (its own JSON writer) for the same input and seed.
  # One CLI run gives the report and the tree both comparisons below use.
  "$cli" reconstruct "$input" -o "$tmp/cli.ply" --report "$tmp/r.json" --tree "$tmp/clitree.json" \
    --seed 1 --seed-count 100 --quiet
  want=$(python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); c=r["self_check"]
print("self-check: passed, dark share %.4f, %.3f mL, runs %d, upsample %g" % (c["dark_share"],
      c["volume_ml"], r["carve"]["runs"], r["applied"]["upsample_factor"]))' "$tmp/r.json")
  grep -qxF "$want" "$tmp/out"; check "values equal the CLI report's ($want)" 0 $?
fi
# The airway tree in the same run: its branch count and the JSON as the CLI's reconstruct --tree
# gives them for the same input and seed; a CSV and a VTK by extension, a bad extension refused.
"$host" "$input" "$tmp/tr.ply" --tree "$tmp/tree.json" --tree "$tmp/tree.csv" --tree "$tmp/tree.vtk" \
  >"$tmp/out" 2>"$tmp/err"
check "reconstruct with the tree" 0 $?
grep -q "^tree: [1-9][0-9]* branches, [0-9.]* mm$" "$tmp/out"; check "tree figures printed" 0 $?
head -1 "$tmp/tree.csv" | grep -q "^id,label,parent,generation,"; check "tree .csv written" 0 $?
head -2 "$tmp/tree.vtk" | grep -q "vtk DataFile"; check "tree .vtk written" 0 $?
if [ -n "$cli" ]; then
  cmp -s "$tmp/tree.json" "$tmp/clitree.json"; check "tree JSON equals the CLI's" 0 $?
  n=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["summary"]["branch_count"])' \
    "$tmp/clitree.json")
  grep -q "^tree: $n branches," "$tmp/out"; check "branch count equals the CLI's ($n)" 0 $?
fi
# (rays 60: a cheaper run where only the refusal matters; also under the sanitizers in CI)
"$host" "$input" "$tmp/tr.ply" --set rays 60 --tree "$tmp/tree.txt" >/dev/null 2>"$tmp/err"
check "tree .txt" 4 $?
grep -q "write_tree: the path must end in .json, .csv or .vtk" "$tmp/err"; check "its detail" 0 $?
[ ! -e "$tmp/tree.txt" ]; check "no tree file for a bad extension" 0 $?
# The runs (issue 17) counted by name: the crop's 2.5 mm slices are "thick" with the gate at 1 mm.
"$host" "$input" "$tmp/t.ply" --set runs_min_spacing_mm 1 --set rays 60 >"$tmp/out" 2>"$tmp/err"
check "reconstruct with runs" 0 $?
grep -q "^self-check: passed, .*, runs 3, upsample 1$" "$tmp/out"; check "three runs by name" 0 $?
# A result the self-check refuses: its measurements and reason are still there by name.
"$host" "$input" "$tmp/x.ply" --set check_min_volume_ml 100 --set rays 60 >"$tmp/out" 2>"$tmp/err"
check "refused by the self-check" 4 $?
grep -q "^self-check: refused: .*mL.*, dark share 0\.[0-9]*, [0-9.]* mL, runs 1, upsample 1$" \
  "$tmp/out"
check "refusal reason and values by name" 0 $?
grep -q "no_airway: self-check: " "$tmp/err"; check "refusal status detail" 0 $?
[ ! -e "$tmp/x.ply" ]; check "no output after a refusal" 0 $?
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
