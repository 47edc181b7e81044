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
# info warns about slices above 3 mm (issue 17), and only then.
"$bin" info "$tmp/p.nii.gz" >/dev/null 2>"$tmp/err"; check "info on 4.17 mm slices" 0 $?
[ "$(wc -l <"$tmp/err")" = 1 ] && grep -q "^airtree: warning: 4.17 mm slices: " "$tmp/err"; check "info warns above 3 mm" 0 $?
"$bin" info "$tmp/c.mhd" >/dev/null 2>"$tmp/err" && [ ! -s "$tmp/err" ]; check "info: no warning at 1 mm" 0 $?

# Runs on thick slices (here the 2.5 mm crop with the gate lowered): one stderr line says which run
# was kept and each run's air; the report's carve object has them and the lumen; --runs 1 makes
# one run.
"$bin" reconstruct "$src/tests/data/lidc0001_crop.nii.gz" -o "$tmp/r.ply" --report "$tmp/r.json" --runs-min-spacing-mm 2 \
  --selected-count 2500 --rays 60 2>"$tmp/err"; check "runs" 0 $?
grep -Eq "^runs: 3 \(thick slices\), kept run [123] \(seed [123]\); air per run:( [0-9.]+ mL| refused){3}$" "$tmp/err"; check "runs line" 0 $?
tr -d ' \n' <"$tmp/r.json" | grep -q '"runs":3,"kept_run":[012],"run_air_ml":\[[0-9.-]*,[0-9.-]*,[0-9.-]*\],"run_lumen_ml":\[[0-9.-]*,[0-9.-]*,[0-9.-]*\]'; check "runs in the report" 0 $?
"$bin" reconstruct "$src/tests/data/lidc0001_crop.nii.gz" -o "$tmp/r.ply" --runs-min-spacing-mm 2 --runs 1 \
  --selected-count 2500 --rays 60 2>"$tmp/err"; check "--runs 1" 0 $?
! grep -q "^runs:" "$tmp/err"; check "--runs 1: no runs line" 0 $?
rm -f "$tmp/r.ply" "$tmp/r.json"

"$bin" reconstruct "$src/tests/data/lidc0001_crop.nii.gz" -o "$tmp/no/such/dir/m.ply" --quiet 2>"$tmp/err"; check "unwritable output" 1 $?
expect_line "unwritable output message" "$tmp/err" "m.ply"
[ -z "$(ls "$tmp" | grep -E 'tmp|\.ply$')" ]; check "no temporary or partial file" 0 $?

# Masks in every format the writers have, by extension (a .seg.nrrd is a Slicer segmentation).
mkdir -p "$tmp/masks"
"$bin" reconstruct "$src/tests/data/lidc0001_crop.nii.gz" -o "$tmp/masks/m.ply" --mask "$tmp/masks/m.seg.nrrd" --quiet 2>"$tmp/err"; check "--mask .seg.nrrd" 0 $?
grep -aq "^Segment0_Name:=airway$" "$tmp/masks/m.seg.nrrd"; check "segment name in the .seg.nrrd" 0 $?
"$bin" info "$tmp/masks/m.seg.nrrd" >/dev/null 2>&1; check "the .seg.nrrd reads back" 0 $?
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/masks/x.ply" --mask "$tmp/masks/m.png" --quiet 2>"$tmp/err"; check "--mask bad extension" 2 $?

# Out-of-range tuning values are usage errors (exit 2): one line naming the option and its value,
# with the hint to run 'airtree help'.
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
for k in '"dims"' '"spacing"' '"origin"' '"direction"' '"type": "int16"' '"rescale"' '"hu"' '"slice_spacing_mm"' '"slice_thickness_mm": null'; do
  grep -q "$k" "$tmp/info.json"; check "info json has $k" 0 $?
done

# A tight memory limit: exit 5.
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/q.ply" --memory-mb 16 --quiet 2>"$tmp/err"; rc=$?
check "memory limit" 5 $rc

# ---- Hostile files and surroundings (ISSUE 16) ----
one_line() {  # one_line NAME FILE: stderr is exactly one line
  if [ "$(wc -l <"$2")" = 1 ]; then pass=$((pass + 1)); else echo "FAIL: $1: stderr was:"; cat "$2"; failc=$((failc + 1)); fi
}
# Usage errors are one line (the message and the help hint together).
"$bin" 2>"$tmp/err"; check "no command: usage" 2 $?; one_line "no command: one line" "$tmp/err"
"$bin" reconstruct 2>"$tmp/err"; one_line "missing -o: one line" "$tmp/err"
"$bin" info a.nii --bogus 2>"$tmp/err"; one_line "unknown option: one line" "$tmp/err"
expect_line "usage hint on the same line" "$tmp/err" "unknown option --bogus \(run 'airtree info --help' for usage\)$"

# 1. A FIFO is refused at once (exit 3), as the input and as a detached data file.
mkfifo "$tmp/fifo.nii"
timeout 20 "$bin" info "$tmp/fifo.nii" 2>"$tmp/err"; check "fifo input" 3 $?
expect_line "fifo input message" "$tmp/err" "fifo.nii: nifti: not a regular file \(a FIFO\)"
mkfifo "$tmp/fifo.raw"
printf 'ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_SHORT\nElementDataFile = fifo.raw\n' >"$tmp/fifo.mhd"
timeout 20 "$bin" info "$tmp/fifo.mhd" 2>"$tmp/err"; check "fifo ElementDataFile" 3 $?
expect_line "fifo ElementDataFile message" "$tmp/err" "ElementDataFile 'fifo.raw' cannot be opened: not a regular file \(a FIFO\)"
printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw\ndata file: fifo.raw\n' >"$tmp/fifo.nhdr"
timeout 20 "$bin" info "$tmp/fifo.nhdr" 2>"$tmp/err"; check "fifo NRRD data file" 3 $?

# 2. A link planted at the report's old fixed temporary name is never written through.
echo precious >"$tmp/victim"
ln -s "$tmp/victim" "$tmp/r.json.tmp-airtree"
ln -s "$tmp/victim" "$tmp/r.json.tmp"
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/r.ply" --report "$tmp/r.json" --quiet --force 2>"$tmp/err"; check "report beside planted links" 0 $?
[ "$(cat "$tmp/victim")" = precious ]; check "planted link target untouched" 0 $?
grep -q '"mesh"' "$tmp/r.json"; check "report written" 0 $?
# The report records the slice spacing and the slice thickness (null: NIfTI does not say).
grep -q '"slice_thickness_mm": null' "$tmp/r.json" && grep -q '"slice_spacing_mm": ' "$tmp/r.json"
check "report has slice spacing and thickness" 0 $?
# A link at the output name itself is replaced by the file, never followed.
ln -s "$tmp/victim" "$tmp/l.ply"
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/l.ply" --quiet --force 2>"$tmp/err"; check "output over a link" 0 $?
[ "$(cat "$tmp/victim")" = precious ] && [ ! -L "$tmp/l.ply" ]; check "link replaced, target untouched" 0 $?
rm -f "$tmp/r.json.tmp-airtree" "$tmp/r.json.tmp" "$tmp/r.ply" "$tmp/r.json" "$tmp/l.ply"

# 3. A decompression bomb of 4 MB (a gzip NRRD declaring 1024 x 1024 x 2047 int16 = 4 GB, as 64
# concatenated gzip members of 64 MB of zeros) is refused from its declared size, in MB.
head -c 67108864 /dev/zero | gzip -9 >"$tmp/zeros.gz"
{ printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 1024 1024 2047\nendian: little\nencoding: gzip\n\n'
  for _ in $(seq 64); do cat "$tmp/zeros.gz"; done; } >"$tmp/bomb.nrrd"
rm -f "$tmp/zeros.gz"
[ "$(stat -c %s "$tmp/bomb.nrrd")" -lt 8000000 ]; check "bomb is small" 0 $?
"$bin" info "$tmp/bomb.nrrd" 2>"$tmp/err"; check "bomb: info" 5 $?
expect_line "bomb: info message" "$tmp/err" "bomb.nrrd: nrrd: the compressed voxels inflate to 4094 MB, over the limit of 2048 MB"
"$bin" reconstruct "$tmp/bomb.nrrd" -o "$tmp/b.ply" --memory-mb 64 2>"$tmp/err"; check "bomb: reconstruct --memory-mb 64" 5 $?
expect_line "bomb: limit in MB" "$tmp/err" "over the limit of 64 MB"
grep -q 16777216 "$tmp/err"; check "bomb: no byte counts" 1 $?
rm -f "$tmp/bomb.nrrd"
# The inflated copy of a real compressed input counts against --memory-mb.
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/q.ply" --memory-mb 16 --quiet 2>"$tmp/err"; check "inflated copy counted" 5 $?
expect_line "inflated copy message" "$tmp/err" "MB inflated input \+ [0-9]+ MB engine\), over --memory-mb 16"

# 4. A 100 MB header line is refused without reading it.
{ printf 'NRRD0004\n# '; head -c 104857600 /dev/zero | tr '\0' x; printf '\ntype: short\n\n'; } >"$tmp/long.nrrd"
"$bin" info "$tmp/long.nrrd" 2>"$tmp/err"; check "100 MB header line" 3 $?
expect_line "100 MB header line message" "$tmp/err" "long.nrrd: nrrd: header line 2 is longer than 65536 bytes"
rm -f "$tmp/long.nrrd"

# 5. SIGINT, SIGTERM, SIGHUP during output: exit 130, 143, 129 and nothing left behind. The child
# is stopped (SIGSTOP) as soon as its temporary output exists, signalled, then continued, so the
# signal always lands while the temporary is live. A background child of a script starts with
# SIGINT ignored, and airtree keeps an inherited SIG_IGN (as nohup and shells expect): perl
# (Debian's essential perl-base) restores the default before exec.
mkdir "$tmp/sig"
for spec in INT:130 TERM:143 HUP:129; do
  sig=${spec%%:*}; want=${spec#*:}
  rm -f "$tmp/sig"/*
  perl -e '$SIG{INT} = "DEFAULT"; exec @ARGV' "$bin" phantom "$tmp/sig/s.nii.gz" --truth "$tmp/sig/s.json" 2>/dev/null &
  pid=$!
  seen=0
  for _ in $(seq 12000); do  # up to 60 s
    if compgen -G "$tmp/sig/s.nii.gz.tmp-*" >/dev/null; then kill -STOP $pid; seen=1; break; fi
    kill -0 $pid 2>/dev/null || break
    sleep 0.005
  done
  check "SIG$sig: temporary seen" 1 $seen
  kill -"$sig" $pid; kill -CONT $pid
  wait $pid; check "SIG$sig exit code" "$want" $?
  [ -z "$(ls -A "$tmp/sig")" ]; check "SIG$sig: nothing left" 0 $?
done

# 6. Outputs that are the same file as each other or as the input are refused before any work.
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/x.ply" --report "$tmp/x.json" --tree "$tmp/x.json" 2>"$tmp/err"; check "--report = --tree" 2 $?
expect_line "--report = --tree message" "$tmp/err" "are the same file"
[ ! -e "$tmp/x.ply" ] && [ ! -e "$tmp/x.json" ]; check "--report = --tree: nothing written" 0 $?
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/x.ply" --report "$tmp/x.json" --tree "$tmp/./x.json" 2>/dev/null; check "--report = --tree via ./" 2 $?
cp "$tmp/p.nii.gz" "$tmp/p_copy.nii.gz"
"$bin" reconstruct "$tmp/p.nii.gz" -o "$tmp/x.ply" --mask "$tmp/p.nii.gz" 2>"$tmp/err"; check "--mask = input" 2 $?
expect_line "--mask = input message" "$tmp/err" "is the input file"
cmp -s "$tmp/p.nii.gz" "$tmp/p_copy.nii.gz"; check "input untouched" 0 $?
ln -s "$tmp/p.nii.gz" "$tmp/alias.nii.gz"
"$bin" reconstruct "$tmp/alias.nii.gz" -o "$tmp/x.ply" --mask "$tmp/p.nii.gz" 2>/dev/null; check "--mask = input via a link" 2 $?
# A detached data file is input too: a MetaImage whose voxels are in a file named like a mask.
printf 'ObjectType = Image\nNDims = 3\nDimSize = 32 32 32\nElementType = MET_SHORT\nElementDataFile = c2.nii\n' >"$tmp/c2.mhd"
cp "$tmp/c.raw" "$tmp/c2.nii"
"$bin" reconstruct "$tmp/c2.mhd" -o "$tmp/x.ply" --mask "$tmp/c2.nii" 2>"$tmp/err"; check "--mask = detached data file" 2 $?
expect_line "--mask = detached data file message" "$tmp/err" "is the input file"
cmp -s "$tmp/c.raw" "$tmp/c2.nii"; check "detached data file untouched" 0 $?
"$bin" phantom "$tmp/ph.nii.gz" --truth "$tmp/ph.nii.gz" 2>/dev/null; check "phantom OUT = --truth" 2 $?
rm -f "$tmp/p_copy.nii.gz" "$tmp/alias.nii.gz"

# 7. Detached data files are confined to the header's folder unless --allow-external-data.
mkdir -p "$tmp/hdr"
head -c 128 /dev/zero >"$tmp/outside.raw"
for df in /etc/passwd ../outside.raw; do
  printf 'ObjectType = Image\nNDims = 3\nDimSize = 4 4 4\nElementType = MET_SHORT\nElementDataFile = %s\n' "$df" >"$tmp/hdr/e.mhd"
  "$bin" info "$tmp/hdr/e.mhd" 2>"$tmp/err"; check "ElementDataFile $df refused" 3 $?
  expect_line "ElementDataFile $df message" "$tmp/err" "is outside the header's folder"
  printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: raw\ndata file: %s\n' "$df" >"$tmp/hdr/e.nhdr"
  "$bin" info "$tmp/hdr/e.nhdr" 2>"$tmp/err"; check "NRRD data file $df refused" 3 $?
done
"$bin" info "$tmp/hdr/e.mhd" --allow-external-data >/dev/null 2>"$tmp/err"; check "--allow-external-data" 0 $?

# 8. Absurd geometry: exit 3, the accepted range stated. NaN voxels: counted by info, refused by
# reconstruct.
meta() {  # meta FILE EXTRA_LINES: a 16^3 MetaImage of zeros with extra header lines
  printf 'ObjectType = Image\nNDims = 3\nDimSize = 16 16 16\n%bElementType = MET_SHORT\nElementDataFile = LOCAL\n' "$2" >"$1"
  head -c 8192 /dev/zero >>"$1"
}
meta "$tmp/far.mha" 'Offset = 3e38 0 0\n'
"$bin" reconstruct "$tmp/far.mha" -o "$tmp/far.ply" 2>"$tmp/err"; check "origin 3e38" 3 $?
expect_line "origin 3e38 message" "$tmp/err" "origin\[0\] = 3e\+38 mm \(accepted: \|origin\| <= 1000000 mm\)"
meta "$tmp/tiny.mha" 'ElementSpacing = 1e-30 1 1\n'
"$bin" info "$tmp/tiny.mha" 2>"$tmp/err"; check "spacing 1e-30" 3 $?
expect_line "spacing 1e-30 message" "$tmp/err" "spacing of axis 0 = 1e-30 mm \(accepted: 0.001 to 100 mm\)"
meta "$tmp/skew.mha" 'TransformMatrix = 1 0 0 0.5 0.866 0 0 0 1\n'
"$bin" info "$tmp/skew.mha" 2>"$tmp/err"; check "non-orthogonal direction" 3 $?
{ printf 'ObjectType = Image\nNDims = 3\nDimSize = 16 16 16\nElementType = MET_FLOAT\nElementDataFile = LOCAL\n'
  for _ in $(seq 4096); do printf '\x00\x00\xc0\x7f'; done; } >"$tmp/nan.mha"
"$bin" info "$tmp/nan.mha" >"$tmp/out" 2>"$tmp/err"; check "all-NaN info" 0 $?
grep -q "non-finite 4096 NaN, 0 infinite voxels" "$tmp/out"; check "info counts NaN" 0 $?
grep -qE "inf|nan" "$tmp/out" && ! grep -q "non-finite" "$tmp/out"; check "info prints no inf/nan statistics" 1 $?
"$bin" reconstruct "$tmp/nan.mha" -o "$tmp/nan.ply" 2>"$tmp/err"; check "NaN reconstruct" 3 $?
expect_line "NaN reconstruct message" "$tmp/err" "4096 NaN and 0 infinite voxels"

# 9. Bytes >= 0x80 and control bytes from a file are escaped in the message.
printf 'NRRD0004\ntype: short\ndimension: 3\nsizes: 4 4 4\nendian: little\nencoding: \xff\x9b[2J\x1b]0;owned\x07\n\n' >"$tmp/esc.nrrd"
"$bin" info "$tmp/esc.nrrd" 2>"$tmp/err"; check "escaped bytes: exit" 3 $?
one_line "escaped bytes message: one line" "$tmp/err"
grep -qF "encoding '\\xff\\x9b[2J\\x1b]0;owned\\x07' is not supported" "$tmp/err"; check "escaped bytes message" 0 $?
LC_ALL=C grep -q $'[\x80-\xff\x01-\x09\x0b-\x1f]' "$tmp/err"; check "no raw bytes in the message" 1 $?
# The airway tree: reconstruct --tree, analyze MESH, render --tree, and bad meshes.
"$bin" phantom "$tmp/tp.nii.gz" --truth "$tmp/tt.json" --dims 64,58,64 >/dev/null 2>&1; check "tree phantom" 0 $?
"$bin" reconstruct "$tmp/tp.nii.gz" -o "$tmp/tp.ply" --tree "$tmp/tree.json" --tree-csv "$tmp/tree.csv" \
  --tree-vtk "$tmp/tree.vtk" --report "$tmp/trep.json" --force --quiet 2>"$tmp/err"; check "reconstruct --tree" 0 $?
for k in '"tree"' '"generation_counts"' '"total_length_mm"' '"name": "tree"'; do
  grep -q "$k" "$tmp/trep.json"; check "report has $k" 0 $?
done
grep -q '"branches"' "$tmp/tree.json"; check "tree json has branches" 0 $?
head -1 "$tmp/tree.csv" | grep -qx 'id,label,parent,generation,side,children,terminal,length_mm,chord_mm,tortuosity,mean_diameter_mm,min_diameter_mm,mean_area_mm2,direction_x,direction_y,direction_z,start_x,start_y,start_z,end_x,end_y,end_z,points'
check "tree csv header (docs/tree.md)" 0 $?
"$bin" analyze "$tmp/tp.ply" -o "$tmp/mt.json" --csv "$tmp/mt.csv" --vtk "$tmp/mt.vtk" --quiet 2>"$tmp/err"; check "analyze mesh" 0 $?
"$bin" analyze "$tmp/tp.ply" -o "$tmp/mt0.json" --stub-fold-factor 0 --child-axis-min-span 0 --quiet 2>"$tmp/err"
check "analyze with tree8's rules off" 0 $?
"$bin" analyze "$tmp/tp.ply" -o "$tmp/mt0.json" --child-axis-min-span -1 2>"$tmp/err"; check "analyze bad --child-axis-min-span" 2 $?
[ "$(wc -l <"$tmp/err")" -eq 1 ] && grep -q "^airtree: invalid value for --child-axis-min-span: '-1'" "$tmp/err"; check "its one-line error" 0 $?
# The tree's parameters are registry parameters: the same flags for reconstruct --tree, recorded
# in the report; --grid is analyze's short spelling of --grid-mm.
"$bin" reconstruct "$tmp/tp.nii.gz" -o "$tmp/tp8.ply" --tree "$tmp/tree8.json" --section-rays 8 \
  --report "$tmp/trep8.json" --force --quiet 2>"$tmp/err"; check "reconstruct --tree --section-rays" 0 $?
grep -q '"section_rays": 8,' "$tmp/trep8.json"; check "report records section_rays" 0 $?
grep -q '"section_rays": 64,' "$tmp/trep.json"; check "report records the default section_rays" 0 $?
cmp -s "$tmp/tree8.json" "$tmp/tree.json"; check "8 rays per section: other calibres" 1 $?
# This phantom's tree is the trachea and two main bronchi: 20 radii prune one, and no split is left.
"$bin" reconstruct "$tmp/tp.nii.gz" -o "$tmp/tp20.ply" --tree "$tmp/tree20.json" --spur-factor 20 \
  --force --quiet 2>"$tmp/err"; check "reconstruct --tree --spur-factor 20" 4 $?
grep -q "no branch point" "$tmp/err"; check "the spur factor reached the tree" 0 $?
"$bin" analyze "$tmp/tp.ply" -o "$tmp/g1.json" --grid 0.5 --quiet 2>"$tmp/err"; check "analyze --grid" 0 $?
"$bin" analyze "$tmp/tp.ply" -o "$tmp/g2.json" --grid-mm 0.5 --quiet 2>"$tmp/err"; check "analyze --grid-mm" 0 $?
cmp -s "$tmp/g1.json" "$tmp/g2.json"; check "--grid and --grid-mm: the same tree" 0 $?
"$bin" analyze "$tmp/tp.ply" -o "$tmp/g3.json" --section-rays 4 2>"$tmp/err"; check "analyze bad --section-rays" 2 $?
grep -q "^airtree: invalid value for --section-rays: '4' (expected an integer in \[8, 4096\])" "$tmp/err"
check "its one-line error names the range" 0 $?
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
