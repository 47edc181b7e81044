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
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/no/such/dir/m.ply" --quiet 2>"$tmp/err"; check "unwritable output" 1 $?
expect_line "unwritable output message" "$tmp/err" "m.ply"
[ -z "$(ls "$tmp" | grep -E 'tmp|\.ply$')" ]; check "no temporary or partial file" 0 $?

# Out-of-range tuning values are usage errors (exit 2): a line naming the option and its value,
# then the hint to run 'airtree help'.
for bad in "--edge-window -1" "--decimate-feature x" "--cavity-ratio -2" "--max-tet-radius -1"; do
  # shellcheck disable=SC2086
  "$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/u.ply" $bad --quiet 2>"$tmp/err"; check "usage: $bad" 2 $?
  head -1 "$tmp/err" | grep -qF -- "invalid value for ${bad%% *}: '${bad#* }'"; check "usage message: $bad" 0 $?
done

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

# The airway tree: reconstruct --tree, analyze MESH, render --tree, and bad meshes.
"$bin" phantom "$tmp/tp.nii.gz" --truth "$tmp/tt.json" --dims 64,58,64 >/dev/null 2>&1; check "tree phantom" 0 $?
"$bin" reconstruct "$tmp/tp.nii.gz" -o "$tmp/tp.ply" --tree "$tmp/tree.json" --tree-csv "$tmp/tree.csv" \
  --tree-vtk "$tmp/tree.vtk" --report "$tmp/trep.json" --quiet 2>"$tmp/err"; check "reconstruct --tree" 0 $?
for k in '"tree"' '"generation_counts"' '"total_length_mm"' '"name": "tree"'; do
  grep -q "$k" "$tmp/trep.json"; check "report has $k" 0 $?
done
grep -q '"branches"' "$tmp/tree.json"; check "tree json has branches" 0 $?
head -1 "$tmp/tree.csv" | grep -qx 'id,label,parent,generation,side,children,terminal,length_mm,chord_mm,tortuosity,mean_diameter_mm,min_diameter_mm,mean_area_mm2,direction_x,direction_y,direction_z,start_x,start_y,start_z,end_x,end_y,end_z,points'
check "tree csv header (docs/tree.md)" 0 $?
"$bin" analyze "$tmp/tp.ply" -o "$tmp/mt.json" --csv "$tmp/mt.csv" --vtk "$tmp/mt.vtk" --quiet 2>"$tmp/err"; check "analyze mesh" 0 $?
py=python3  # the distribution's python holds python3-vtk9 when a pyenv python3 comes first
python3 -c 'import vtk' 2>/dev/null || py=/usr/bin/python3
if "$py" -c 'import vtk' 2>/dev/null; then
  # VTK's own legacy reader: one line per CSV row, radius and generation point data.
  "$py" - "$tmp/mt.vtk" "$tmp/mt.csv" <<'PY'
import sys, vtk
r = vtk.vtkPolyDataReader(); r.SetFileName(sys.argv[1]); r.Update()
pd = r.GetOutput()
rows = sum(1 for _ in open(sys.argv[2])) - 1
pt = pd.GetPointData()
ok = (r.GetErrorCode() == 0 and pd.GetNumberOfLines() == rows and rows >= 3 and pt.GetArray("radius_mm") is not None
      and pt.GetArray("generation") is not None and pd.GetNumberOfPoints() > rows)
rng = pt.GetArray("radius_mm").GetRange() if pt.GetArray("radius_mm") else (0, 0)
sys.exit(0 if ok and rng[1] > 0 else 1)
PY
  check "vtk reads the centrelines" 0 $?
else
  echo "skip: python3 vtk module missing (tools/deps.sh installs python3-vtk9)"
fi
"$bin" render "$tmp/tp.ply" -o "$tmp/tree.png" --tree --size 128 2>"$tmp/err"; check "render --tree" 0 $?
[ -s "$tmp/tree.png" ]; check "render --tree png" 0 $?
printf 'v 0 0 0\nv 10 0 0\nv 0 10 0\nf 1 2 3\n' >"$tmp/open.obj"
"$bin" analyze "$tmp/open.obj" -o "$tmp/o.json" 2>"$tmp/err"; check "analyze open mesh" 3 $?
expect_line "open mesh message" "$tmp/err" "open.obj: the mesh is not closed"
printf 'v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nv 0 0 0.1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n' >"$tmp/tiny.obj"
"$bin" analyze "$tmp/tiny.obj" -o "$tmp/o.json" 2>"$tmp/err"; check "analyze tiny fragment" 4 $?
expect_line "tiny fragment message" "$tmp/err" "tiny.obj: .*fragment"
printf 'v 20 0 0\nv -20 0 0\nv 0 20 0\nv 0 -20 0\nv 0 0 20\nv 0 0 -20\nf 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6\n' >"$tmp/blob.obj"
"$bin" analyze "$tmp/blob.obj" -o "$tmp/o.json" 2>"$tmp/err"; check "analyze blob" 4 $?
expect_line "blob message" "$tmp/err" "blob.obj: no branch point"
[ ! -e "$tmp/o.json" ]; check "no tree output on failure" 0 $?

echo "$pass passed, $failc failed"
[ "$failc" = 0 ]
