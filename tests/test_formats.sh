#!/usr/bin/env bash
# Output formats and the report on the bundled CT (issue 15): the mesh as .vtk and .vtp read by
# VTK's own readers with the report's counts and volume (tests/vtk_mesh_oracle.py), render and
# analyze reading them, --smooth N, and every report validated against docs/report.schema.json
# with its identity fields (tests/validate_report.py). Two reconstructions of the crop.
# usage: test_formats.sh AIRTREE_BINARY SOURCE_DIR
set -u
bin="$1"; src="$2"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
pass=0; failc=0; skips=0
check() {  # check NAME EXPECTED_RC ACTUAL_RC
  if [ "$2" = "$3" ]; then pass=$((pass + 1)); else echo "FAIL: $1: exit $3, expected $2"; failc=$((failc + 1)); fi
}
oracle() {  # oracle NAME SCRIPT ARGS...: exit 77 is a skip (a module missing)
  local name="$1"; shift
  /usr/bin/python3 "$@"; local rc=$?
  if [ $rc = 77 ]; then skips=$((skips + 1)); else check "$name" 0 $rc; fi
}
crop="$src/tests/data/lidc0001_crop.nii.gz"
in="$tmp/crop.nii.gz"; cp "$crop" "$in"

"$bin" reconstruct "$in" -o "$tmp/m.xyz" 2>"$tmp/err"; check "unknown mesh extension refused" 2 $?
grep -q "\.vtk or \.vtp" "$tmp/err"; check "the message lists vtk and vtp" 0 $?

# 1. Legacy VTK with a report.
"$bin" reconstruct "$in" -o "$tmp/a.VTK" --report "$tmp/a.json" --quiet 2>"$tmp/err"; check "reconstruct -o .VTK" 0 $?
head -c 64 "$tmp/a.VTK" | grep -q "SPACE=LPS"; check "legacy header SPACE=LPS" 0 $?
cp "$tmp/a.VTK" "$tmp/a.vtk"
oracle "VTK reads the .vtk" "$src/tests/vtk_mesh_oracle.py" "$tmp/a.vtk" --report "$tmp/a.json"
"$bin" render "$tmp/a.vtk" -o "$tmp/a.png" --size 128 2>"$tmp/err"; check "render .vtk" 0 $?
[ -s "$tmp/a.png" ]; check "render wrote the picture" 0 $?

# 2. XML VTK, smoothed, with the tree and a mask.
"$bin" reconstruct "$in" -o "$tmp/b.vtp" --smooth 5 --tree "$tmp/t.json" --mask "$tmp/b.seg.nrrd" \
  --report "$tmp/b.json" --quiet 2>"$tmp/err"; check "reconstruct -o .vtp --smooth 5 --tree" 0 $?
oracle "VTK reads the .vtp" "$src/tests/vtk_mesh_oracle.py" "$tmp/b.vtp" --report "$tmp/b.json"
/usr/bin/python3 - "$tmp/a.json" "$tmp/b.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
ok = (b["parameters"]["smooth_iterations"] == 5 and b["mesh"]["smooth_iterations"] == 5
      and "unsmoothed_volume_ml" in b["mesh"] and a["mesh"]["smooth_iterations"] == 0
      and "unsmoothed_volume_ml" not in a["mesh"] and b["mesh"]["closed"] and b["mesh"]["manifold"])
# The unsmoothed surface is the surface of run 1; smoothing moves the volume by well under 2 %.
ok = ok and abs(b["mesh"]["unsmoothed_volume_ml"] - a["mesh"]["volume_ml"]) < 1e-9
change = b["mesh"]["volume_ml"] / b["mesh"]["unsmoothed_volume_ml"] - 1
print("smooth 5: %.4f -> %.4f mL (%+.2f %%)" % (b["mesh"]["unsmoothed_volume_ml"], b["mesh"]["volume_ml"], 100 * change))
sys.exit(0 if ok and abs(change) < 0.02 else 1)
PY
check "--smooth 5 in the report, volume kept within 2 %" 0 $?
"$bin" analyze "$tmp/b.vtp" -o "$tmp/bt.json" --quiet 2>"$tmp/err"; check "analyze .vtp" 0 $?
"$bin" reconstruct "$in" -o "$tmp/c.ply" --smooth -1 2>/dev/null; check "--smooth -1 refused" 2 $?
"$bin" reconstruct "$in" -o "$tmp/c.ply" --smooth-mu 0.2 2>/dev/null; check "--smooth-mu 0.2 refused" 2 $?

# 3. The reports against the schema, strictness included.
oracle "reports valid and the schema strict" "$src/tests/validate_report.py" \
  "$src/docs/report.schema.json" "$in" "$tmp/a.json" "$tmp/b.json"
grep -q '"tree"' "$tmp/b.json"; check "the --tree report has its tree object" 0 $?

# 4. A DICOM folder (the crop written as a series by pydicom): the report names the series.
uid=1.2.826.0.1.3680043.8.498.15015
/usr/bin/python3 "$src/tests/make_dicom_series.py" "$crop" "$tmp/dcm" "$uid" >/dev/null; rc=$?
if [ $rc = 77 ]; then
  skips=$((skips + 1))
else
  check "DICOM series written" 0 $rc
  "$bin" reconstruct "$tmp/dcm" -o "$tmp/d.ply" --report "$tmp/d.json" --quiet 2>"$tmp/err"; check "reconstruct a DICOM folder" 0 $?
  oracle "DICOM report valid, with its series UID" "$src/tests/validate_report.py" \
    "$src/docs/report.schema.json" "$tmp/dcm" --series-uid "$uid" "$tmp/d.json"
fi

echo "test_formats: $pass passed, $failc failed, $skips skipped"
[ $failc = 0 ]
