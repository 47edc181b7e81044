#!/usr/bin/env bash
# Output formats and the report on the bundled CT (issue 15): the mesh as .vtk and .vtp read by
# VTK's own readers with the report's counts and volume (tests/vtk_mesh_oracle.py), render and
# analyze reading them, --smooth N, and every report validated against docs/report.schema.json
# with its identity fields and its applied record (tests/validate_report.py). Two reconstructions
# of the crop, and two quick ones of it relabelled to thin slices (the applied record).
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

# 5. Thin slices (the `applied` record): the crop relabelled to 0.65 and 0.55 mm voxels (the same
# voxels, a smaller body) resamples its slices by 1.3 and 1.1 (the 0.5 mm pixel floor) and gets
# the thin-slice rules; the crop itself (1.41 x 1.41 x 2.5 mm) got neither. Fewer points and rays
# than the defaults keep each run about 2 s.
for s in 0.65 0.55; do
  /usr/bin/python3 - "$crop" "$tmp/thin_$s.nii.gz" "$s" <<'PY'
import sys
try:
    import nibabel as nib, numpy as np
except ImportError:
    print("skip: nibabel missing"); sys.exit(77)
m = nib.load(sys.argv[1]); s = float(sys.argv[3])
a = m.affine.copy(); a[:3, :3] = a[:3, :3] / np.array(m.header.get_zooms()[:3]) * s
img = nib.Nifti1Image(np.asarray(m.dataobj), a, m.header.copy()); img.header.set_zooms((s, s, s))
nib.save(img, sys.argv[2])
PY
  rc=$?
  if [ $rc = 77 ]; then skips=$((skips + 1)); continue; fi
  check "crop relabelled to $s mm" 0 $rc
  "$bin" reconstruct "$tmp/thin_$s.nii.gz" -o "$tmp/thin_$s.ply" --report "$tmp/thin_$s.json" --quiet \
    --selected-count 2500 --rays 60 2>"$tmp/err"; check "reconstruct at $s mm" 0 $?
  oracle "$s mm report valid, applied as documented" "$src/tests/validate_report.py" \
    "$src/docs/report.schema.json" "$tmp/thin_$s.nii.gz" "$tmp/thin_$s.json"
done
if [ -f "$tmp/thin_0.65.json" ] && [ -f "$tmp/thin_0.55.json" ]; then
  /usr/bin/python3 - "$tmp/a.json" "$tmp/thin_0.65.json" "$tmp/thin_0.55.json" <<'PY'
import json, sys
coarse, t65, t55 = (json.load(open(p))["applied"] for p in sys.argv[1:4])
thin = ("min_area", "ridge_shift", "limit_radius", "wall_face", "surface_offset")
off = ("band", "continuation", "lumen_seeds")  # off by default
ok = (abs(t65["upsample_factor"] - 1.3) < 1e-6 and t65["streak_min_count"] == 10
      and abs(t55["upsample_factor"] - 1.1) < 1e-6 and t55["streak_min_count"] == 9
      and coarse["upsample_factor"] == 1 and coarse["streak_min_count"] == 8 and coarse["refine"]
      and all(t65[k] and t55[k] and not coarse[k] for k in thin)
      and not any(r[k] for r in (t65, t55, coarse) for k in off))
print("applied: 0.65 mm F %.4f N %d, 0.55 mm F %.4f N %d, crop F %g N %d"
      % (t65["upsample_factor"], t65["streak_min_count"], t55["upsample_factor"],
         t55["streak_min_count"], coarse["upsample_factor"], coarse["streak_min_count"]))
sys.exit(0 if ok else 1)
PY
  check "applied: 1.3 and 1.1 on thin slices with their rules, 1 and none on the crop" 0 $?
fi

echo "test_formats: $pass passed, $failc failed, $skips skipped"
[ $failc = 0 ]
