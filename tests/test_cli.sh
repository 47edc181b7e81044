#!/usr/bin/env bash
# CLI contract tests: exit codes, one-line errors, no partial outputs, outputs that parse.
# usage: test_cli.sh AIRTREE_BINARY SOURCE_DIR
set -u
bin="$1"; src="$2"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
pass=0; failc=0
check() {  # check NAME EXPECTED_RC ACTUAL_RC
  if [ "$2" = "$3" ]; then pass=$((pass + 1)); else echo "FAIL: $1: exit $3, expected $2"; failc=$((failc + 1)); fi
}
expect_line() {  # expect_line NAME FILE PATTERN: stderr is exactly one line matching PATTERN
  if [ "$(wc -l <"$2")" = 1 ] && grep -qE "$3" "$2"; then pass=$((pass + 1));
  else echo "FAIL: $1: stderr was:"; cat "$2"; failc=$((failc + 1)); fi
}

"$bin" >/dev/null 2>&1; check "no command" 2 $?
"$bin" frobnicate >/dev/null 2>&1; check "unknown command" 2 $?
"$bin" help >/dev/null 2>&1; check "help" 0 $?
"$bin" reconstruct >/dev/null 2>&1; check "reconstruct without -o" 2 $?
"$bin" reconstruct x.nii -o out.xyz >/dev/null 2>&1; check "bad mesh extension" 2 $?
"$bin" info a.nii --bogus >/dev/null 2>&1; check "unknown option" 2 $?

# Unreadable and malformed inputs: exit 3 with one line "FILE: FORMAT: what".
"$bin" info "$tmp/missing.nii" 2>"$tmp/err"; check "missing file" 3 $?
expect_line "missing file message" "$tmp/err" "missing.nii"
head -c 100 /dev/urandom >"$tmp/garbage.nii"
"$bin" info "$tmp/garbage.nii" 2>"$tmp/err"; check "garbage nifti" 3 $?
expect_line "garbage nifti message" "$tmp/err" "garbage.nii: nifti: "
printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 10 10 -3\nencoding: raw\n\n' >"$tmp/bad.nrrd"
"$bin" info "$tmp/bad.nrrd" 2>"$tmp/err"; check "negative nrrd size" 3 $?
expect_line "negative nrrd size message" "$tmp/err" "bad.nrrd: nrrd: "
printf 'ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_SHORT\nElementDataFile = nothere.raw\n' >"$tmp/a.mhd"
"$bin" reconstruct "$tmp/a.mhd" -o "$tmp/m.ply" 2>"$tmp/err"; check "missing raw file" 3 $?
expect_line "missing raw file message" "$tmp/err" "metaimage: "
[ ! -e "$tmp/m.ply" ]; check "no partial output" 0 $?

# A constant volume has no airway: exit 4, no output file.
"$bin" phantom "$tmp/p.nii.gz" --truth "$tmp/t.json" --dims 48,48,48 >/dev/null 2>&1; check "small phantom" 0 $?
python_free_constant() {  # a 32^3 int16 NIfTI of zeros, written with the tool's own MetaImage reader path
  printf 'ObjectType = Image\nNDims = 3\nDimSize = 32 32 32\nElementSpacing = 1 1 1\nElementType = MET_SHORT\nElementDataFile = c.raw\n' >"$tmp/c.mhd"
  head -c $((32 * 32 * 32 * 2)) /dev/zero >"$tmp/c.raw"
}
python_free_constant
"$bin" reconstruct "$tmp/c.mhd" -o "$tmp/c.ply" 2>"$tmp/err"; check "constant volume: no airway" 4 $?
[ ! -e "$tmp/c.ply" ]; check "no output without airway" 0 $?

# An output that cannot be written: exit 1, nothing left behind.
# The 48^3 phantom (4.2 mm voxels) leaks into the lung: the self-check refuses it (exit 4, one
# line naming the rule), and --force writes it with a warning.
mkdir -p "$tmp/sc"
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/sc/s.ply" --quiet 2>"$tmp/err"; check "self-check refuses a leak" 4 $?
[ "$(wc -l <"$tmp/err")" = 1 ] && grep -q "^airtree: self-check: 4.17 mm slices: .*parenchyma" "$tmp/err"; check "self-check reason" 0 $?
[ ! -e "$tmp/sc/s.ply" ]; check "no output when refused" 0 $?
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/sc/s.ply" --quiet --force 2>"$tmp/err"; check "--force writes it" 0 $?
grep -q "^airtree: warning: self-check: " "$tmp/err" && [ -s "$tmp/sc/s.ply" ]; check "--force warns" 0 $?

"$bin" reconstruct "$src/tests/data/lidc0001_crop.nii.gz" -o "$tmp/no/such/dir/m.ply" --quiet 2>"$tmp/err"; check "unwritable output" 1 $?
expect_line "unwritable output message" "$tmp/err" "m.ply"
[ -z "$(ls "$tmp" | grep -E 'tmp|\.ply$')" ]; check "no temporary or partial file" 0 $?

# Out-of-range tuning values are usage errors (exit 2): a line naming the option and its value,
# then the hint to run 'airtree help'.
for bad in "--edge-window -1" "--feature-fraction x" "--cavity-ratio -2" "--max-tet-radius-mm -1" "--rays 0" "--equalize 2"; do
  # shellcheck disable=SC2086
  "$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/u.ply" $bad --quiet 2>"$tmp/err"; check "usage: $bad" 2 $?
  head -1 "$tmp/err" | grep -qF -- "invalid value for ${bad%% *}: '${bad#* }'"; check "usage message: $bad" 0 $?
done

# A flag renamed when every parameter got one name says its new name.
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/u.ply" --seeds 5 --quiet 2>"$tmp/err"; check "renamed flag" 2 $?
head -1 "$tmp/err" | grep -qF -- "unknown option --seeds (renamed --seed-count)"; check "renamed flag message" 0 $?

# A volume one voxel thick cannot hold an airway tree: exit 4.
printf 'ObjectType = Image\nNDims = 3\nDimSize = 1 16 16\nElementType = MET_SHORT\nElementDataFile = f.raw\n' >"$tmp/f.mhd"
head -c $((16 * 16 * 2)) /dev/zero >"$tmp/f.raw"
"$bin" reconstruct "$tmp/f.mhd" -o "$tmp/f.ply" 2>"$tmp/err"; check "one voxel thick" 4 $?

# info --json is one JSON object with the documented keys.
"$bin" info "$tmp/c.mhd" --json >"$tmp/info.json"; check "info json" 0 $?
for k in '"dims"' '"spacing"' '"origin"' '"direction"' '"type": "int16"' '"rescale"' '"hu"'; do
  grep -q "$k" "$tmp/info.json"; check "info json has $k" 0 $?
done

# A tight memory limit: exit 5.
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/q.ply" --memory-mb 16 --quiet 2>"$tmp/err"; rc=$?
check "memory limit" 5 $rc

echo "$pass passed, $failc failed"
[ "$failc" = 0 ]
