#!/usr/bin/env bash
# airtree batch: a folder with two good small inputs (the bundled crop, a small phantom) and a
# corrupt file -> two done, one failed row, exit 1; a re-run skips the done scans (their outputs
# untouched); a list file (comments, relative paths, a missing file); usage errors.
# The summary's numbers are checked against each scan's report.json (Python's csv and json).
# usage: test_batch.sh AIRTREE_BINARY SOURCE_DIR
set -u
bin="$1"; src="$2"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
py=/usr/bin/python3
pass=0; failc=0
check() {  # check NAME EXPECTED ACTUAL
  if [ "$2" = "$3" ]; then pass=$((pass + 1)); else echo "FAIL: $1: got '$3', expected '$2'"; failc=$((failc + 1)); fi
}
# field NAME COLUMN: a column of the summary row of scan NAME
field() { "$py" -c 'import csv,sys; print(next(r[sys.argv[3]] for r in csv.DictReader(open(sys.argv[1])) if r["name"] == sys.argv[2]))' "$out/summary.csv" "$1" "$2"; }

mkdir -p "$tmp/in"
cp "$src/tests/data/lidc0001_crop.nii.gz" "$tmp/in/crop.nii.gz"
"$bin" phantom "$tmp/in/phantom.nii.gz" --truth "$tmp/truth.json" --dims 120,108,98 --generations 5 >/dev/null 2>&1
check "phantom" 0 $?
head -c 4000 /dev/urandom >"$tmp/in/corrupt.nii.gz"
echo "not a scan" >"$tmp/in/notes.txt"   # ignored: not a volume extension
out="$tmp/out"
# --rays 60: a cheaper reconstruction (the test is about the batch, not the quality).
"$bin" batch "$tmp/in" -o "$out" --jobs 2 --qc --rays 60 2>"$tmp/err"
check "batch exit code with one failed scan" 1 $?
check "summary rows" 4 "$(wc -l <"$out/summary.csv")"
check "crop done" done "$(field crop status)"
check "phantom done" done "$(field phantom status)"
check "corrupt failed" failed "$(field corrupt status)"
check "corrupt exit code" 3 "$(field corrupt exit_code)"
grep -q "corrupt.nii.gz: nifti: " <<<"$(field corrupt message)"; check "corrupt message" 0 $?
for s in crop phantom; do
  for f in airway.ply airway_mask.nii.gz report.json tree.json qc.png log.txt; do
    [ -s "$out/$s/$f" ]; check "$s/$f written" 0 $?
  done
  # The summary's volume, branch counts and time are the report's.
  "$py" - "$out/summary.csv" "$out/$s/report.json" "$s" <<'EOF'
import csv, json, sys
row = next(r for r in csv.DictReader(open(sys.argv[1])) if r["name"] == sys.argv[3])
rep = json.load(open(sys.argv[2]))
assert abs(float(row["volume_ml"]) - rep["mesh"]["volume_ml"]) < 1e-3, (row, rep["mesh"])
assert int(row["branches"]) == rep["tree"]["branch_count"] > 0, row
assert row["branches_per_generation"] == ";".join(map(str, rep["tree"]["generation_counts"]))
assert float(row["seconds"]) > 0 and row["exit_code"] == "0" and row["message"] == ""
# Thick slices, the resampling and the runs, as the report has them.
assert abs(float(row["slice_spacing_mm"]) - rep["self_check"]["slice_spacing_mm"]) < 1e-3, row
assert abs(float(row["upsample_factor"]) - rep["applied"]["upsample_factor"]) < 1e-3, row
assert int(row["runs"]) == rep["carve"]["runs"] >= 1, row
EOF
  check "$s summary matches its report" 0 $?
  head -c 8 "$out/$s/qc.png" | od -An -c | grep -q "P   N   G"; check "$s qc.png is a PNG" 0 $?
done
[ ! -e "$out/corrupt/airway.ply" ] && [ -s "$out/corrupt/log.txt" ]; check "failed scan: log only" 0 $?
[ ! -e "$out/notes" ]; check "non-volume file ignored" 0 $?

# Re-run: the done scans are skipped (nothing rewritten), the failed one tried again.
before=$(stat -c %Y.%i "$out/crop/airway.ply" "$out/phantom/report.json")
"$bin" batch "$tmp/in" -o "$out" --jobs 2 --qc --rays 60 2>"$tmp/err"
check "re-run exit code" 1 $?
check "re-run: crop skipped" skipped "$(field crop status)"
check "re-run: phantom skipped" skipped "$(field phantom status)"
check "re-run: corrupt failed again" failed "$(field corrupt status)"
check "re-run: outputs untouched" "$before" "$(stat -c %Y.%i "$out/crop/airway.ply" "$out/phantom/report.json")"
"$py" -c 'import csv,sys; r=next(r for r in csv.DictReader(open(sys.argv[1])) if r["name"]=="crop"); assert float(r["volume_ml"]) > 1' "$out/summary.csv"
check "re-run: skipped rows keep their volume" 0 $?

# A list file: comments, blank lines, paths relative to the list's folder, a missing file.
printf '# cohort\n\n  in/crop.nii.gz  \nin/corrupt.nii.gz\n# in/phantom.nii.gz\nnowhere.nii.gz\n' >"$tmp/list.txt"
"$bin" batch "$tmp/list.txt" -o "$out" --quiet 2>"$tmp/err"
check "list: exit code" 1 $?
check "list: quiet" 0 "$(wc -l <"$tmp/err")"
check "list: rows" 4 "$(wc -l <"$out/summary.csv")"
check "list: crop skipped" skipped "$(field crop status)"
check "list: missing file failed" 3 "$(field nowhere exit_code)"

# All done: exit 0.
printf 'in/crop.nii.gz\nin/phantom.nii.gz\n' >"$tmp/good.txt"
"$bin" batch "$tmp/good.txt" -o "$out" --quiet; check "all done: exit 0" 0 $?

# Usage and input errors: one line, nothing started.
cp "$out/summary.csv" "$tmp/summary.before"
"$bin" batch "$tmp/in" -o "$out" --frobnicate 3 2>"$tmp/err"; check "bad reconstruct option: exit 2" 2 $?
check "bad option: one line" 1 "$(wc -l <"$tmp/err")"
cmp -s "$out/summary.csv" "$tmp/summary.before"; check "bad option: summary kept" 0 $?
"$bin" batch "$tmp/in" 2>"$tmp/err"; check "no -o: exit 2" 2 $?
"$bin" batch "$tmp/in" -o "$out" --mask m.nii.gz 2>"$tmp/err"; check "--mask refused: exit 2" 2 $?
"$bin" batch "$tmp/in" -o "$out" --jobs 0 2>"$tmp/err"; check "--jobs 0: exit 2" 2 $?
mkdir -p "$tmp/empty"
"$bin" batch "$tmp/empty" -o "$tmp/o2" 2>"$tmp/err"; check "empty folder: exit 3" 3 $?
check "empty folder: one line" 1 "$(wc -l <"$tmp/err")"
"$bin" batch "$tmp/none" -o "$tmp/o3" 2>"$tmp/err"; check "missing folder: exit 3" 3 $?

echo "batch: $pass passed, $failc failed"
[ "$failc" = 0 ]
