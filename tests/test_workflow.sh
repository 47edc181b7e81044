#!/usr/bin/env bash
# The Snakemake workflow (tools/workflow/Snakefile) run locally on two small NIfTI (the bundled
# crop and a small phantom) and a corrupt file: two scans reconstructed, the corrupt one recorded
# as failed (exit 3) without failing the workflow, the summary's numbers equal to the reports, a
# re-run has nothing to do. Skipped (exit 77) when snakemake is missing (tools/deps.sh installs it).
# usage: test_workflow.sh AIRTREE_BINARY SOURCE_DIR
set -u
bin="$1"; src="$2"
sm=$(command -v snakemake) || { echo "skip: snakemake missing (tools/deps.sh installs it)"; exit 77; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
pass=0; failc=0
check() {  # check NAME EXPECTED ACTUAL
  if [ "$2" = "$3" ]; then pass=$((pass + 1)); else echo "FAIL: $1: got '$3', expected '$2'"; failc=$((failc + 1)); fi
}
mkdir -p "$tmp/scans"
cp "$src/tests/data/lidc0001_crop.nii.gz" "$tmp/scans/crop.nii.gz"
"$bin" phantom "$tmp/scans/phantom.nii.gz" --truth "$tmp/truth.json" --dims 120,108,98 --generations 5 >/dev/null 2>&1
check "phantom" 0 $?
head -c 4000 /dev/urandom >"$tmp/scans/corrupt.nii.gz"
cat >"$tmp/config.yaml" <<EOF
folder: $tmp/scans
outdir: $tmp/out
airtree: $bin
threads: 1
mem_mb: 2000
qc: true
options: "--rays 60"
EOF
# Snakemake keeps its state in .snakemake/ of --directory; the shell's python3 is not needed.
run() { "$sm" -s "$src/tools/workflow/Snakefile" --configfile "$tmp/config.yaml" --directory "$tmp" --cores 2 "$@"; }
run >"$tmp/log" 2>&1
rc=$?
check "snakemake exit 0" 0 $rc
[ $rc = 0 ] || tail -30 "$tmp/log"
/usr/bin/python3 - "$tmp/out" <<'EOF'
import csv, json, os, sys
out = sys.argv[1]
rows = {r["name"]: r for r in csv.DictReader(open(os.path.join(out, "summary.csv")))}
assert sorted(rows) == ["corrupt", "crop", "phantom"], rows
for s in ("crop", "phantom"):
    rep = json.load(open(os.path.join(out, s, "report.json")))
    r = rows[s]
    assert r["status"] == "done" and r["exit_code"] == "0", r
    assert abs(float(r["volume_ml"]) - rep["mesh"]["volume_ml"]) < 1e-3, (r, rep["mesh"])
    assert int(r["branches"]) == rep["tree"]["branch_count"] > 0, r
    for f in ("airway.ply", "airway_mask.nii.gz", "tree.json", "qc.png"):
        assert os.path.getsize(os.path.join(out, s, f)) > 0, f
c = rows["corrupt"]
assert c["status"] == "failed" and c["exit_code"] == "3" and "nifti: " in c["message"], c
assert not os.path.exists(os.path.join(out, "corrupt", "airway.ply"))
EOF
check "summary and outputs" 0 $?
before=$(stat -c %Y "$tmp/out/crop/airway.ply" "$tmp/out/summary.csv")
run >"$tmp/log2" 2>&1; check "re-run exit 0" 0 $?
grep -q "Nothing to be done" "$tmp/log2"; check "re-run: nothing to be done" 0 $?
check "re-run: outputs untouched" "$before" "$(stat -c %Y "$tmp/out/crop/airway.ply" "$tmp/out/summary.csv")"
# A scan that is missing fails the workflow up front (Snakemake: missing input), exit != 0.
printf 'scans:\n  ghost: %s/nowhere.nii.gz\noutdir: %s/out2\nairtree: %s\n' "$tmp" "$tmp" "$bin" >"$tmp/bad.yaml"
"$sm" -s "$src/tools/workflow/Snakefile" --configfile "$tmp/bad.yaml" --directory "$tmp" --cores 1 >/dev/null 2>&1
[ $? != 0 ]; check "missing input: workflow fails" 0 $?
echo "workflow: $pass passed, $failc failed"
[ "$failc" = 0 ]
