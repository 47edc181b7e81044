#!/usr/bin/env bash
# The command line of ISSUE 15: per-command --help, "did you mean", "missing INPUT", one-line usage
# errors, every output path checked before work, a failing secondary output keeps the mesh, the
# hint of exit 4, progress (terminal and log), and the 3D Slicer CLI-module XML.
# usage: test_cli_usage.sh AIRTREE_BINARY SOURCE_DIR
set -u
bin="$1"; src="$2"
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
crop="$src/tests/data/lidc0001_crop.nii.gz"
pass=0; failc=0
ok() { pass=$((pass + 1)); }
bad() { echo "FAIL: $1"; failc=$((failc + 1)); }
check() {  # check NAME EXPECTED_RC ACTUAL_RC
  if [ "$2" = "$3" ]; then ok; else bad "$1: exit $3, expected $2"; [ -s "$tmp/err" ] && sed 's/^/  stderr: /' "$tmp/err" | head -5; fi
}
expect_line() {  # expect_line NAME FILE PATTERN: the file is exactly one line matching PATTERN (ERE)
  if [ "$(wc -l <"$2")" = 1 ] && grep -qE -- "$3" "$2"; then ok; else bad "$1: stderr was:"; cat "$2"; fi
}
py=/usr/bin/python3
have_py=0; [ -x "$py" ] && "$py" -c 'import xml.etree.ElementTree' 2>/dev/null && have_py=1

# A 32^3 int16 MetaImage of zeros: no airway, and fails fast after the whole command line is read.
printf 'ObjectType = Image\nNDims = 3\nDimSize = 32 32 32\nElementSpacing = 1 1 1\nElementType = MET_SHORT\nElementDataFile = c.raw\n' >"$tmp/c.mhd"
head -c $((32 * 32 * 32 * 2)) /dev/zero >"$tmp/c.raw"

commands="reconstruct info core-points wall-points phantom render analyze params"

# ---- --help and -h for every command: its usage on stdout, nothing on stderr ----
for c in $commands; do
  for h in --help -h; do
    "$bin" "$c" "$h" >"$tmp/out" 2>"$tmp/err"; check "$c $h" 0 $?
    { head -1 "$tmp/out" | grep -q "^usage: airtree $c" && [ ! -s "$tmp/err" ]; } && ok || bad "$c $h: usage line"
  done
  # Every option the help lists is one the command knows (never "unknown option").
  for f in $(grep -oP -- '--[a-z][a-z0-9-]*[a-z0-9](?![-A-Za-z])' "$tmp/out" | sort -u); do
    "$bin" "$c" "$f" >/dev/null 2>"$tmp/err"
    grep -q "unknown option" "$tmp/err" && bad "$c --help lists $f, which $c refuses: $(cat "$tmp/err")" || ok
  done
done
"$bin" help reconstruct >"$tmp/out" 2>&1; check "help COMMAND" 0 $?
head -1 "$tmp/out" | grep -q "^usage: airtree reconstruct" && ok || bad "help COMMAND prints the command's usage"
# reconstruct --help lists every engine parameter of the registry (airtree params).
"$bin" reconstruct --help >"$tmp/help"
for f in $("$bin" params | grep -oE '^--[a-z0-9-]+'); do
  grep -qE -- "^  $f " "$tmp/help" && ok || bad "reconstruct --help misses $f"
done

# ---- Did you mean, missing INPUT: exit 2, exactly one line ----
"$bin" reconstrct x.nii -o m.ply 2>"$tmp/err"; check "misspelled command" 2 $?
expect_line "misspelled command: suggestion" "$tmp/err" "unknown command 'reconstrct' \(did you mean 'reconstruct'\?\)"
"$bin" anlyze 2>"$tmp/err"; expect_line "misspelled analyze" "$tmp/err" "did you mean 'analyze'\?"
"$bin" frobnicate 2>"$tmp/err"; check "unknown command" 2 $?
expect_line "unknown command: no suggestion" "$tmp/err" "^airtree: unknown command 'frobnicate' \(run 'airtree help' for usage\)$"
"$bin" reconstruct "$tmp/c.mhd" -o "$tmp/m.ply" --rayss 3 2>"$tmp/err"; check "misspelled flag" 2 $?
expect_line "misspelled flag: suggestion" "$tmp/err" "unknown option --rayss \(did you mean '--rays'\?\) \(run 'airtree reconstruct --help' for usage\)$"
"$bin" reconstruct "$tmp/c.mhd" -o "$tmp/m.ply" --no-equalise 2>"$tmp/err"
expect_line "misspelled --no- flag" "$tmp/err" "did you mean '--no-equalize'\?"
"$bin" reconstruct "$tmp/c.mhd" -o "$tmp/m.ply" --rays=3 --airway-max-h=-400 2>"$tmp/err"
expect_line "misspelled --flag=value" "$tmp/err" "unknown option --airway-max-h=-400 \(did you mean '--airway-max-hu'\?\)"
"$bin" info "$tmp/c.mhd" --jsn 2>"$tmp/err"; expect_line "info --jsn" "$tmp/err" "did you mean '--json'\?"
"$bin" render m.ply -o v.png --sise 100 2>"$tmp/err"; expect_line "render --sise" "$tmp/err" "did you mean '--size'\?"
"$bin" phantom p.nii.gz --nosie 3 2>"$tmp/err"; expect_line "phantom --nosie" "$tmp/err" "did you mean '--noise'\?"
"$bin" reconstruct "$tmp/c.mhd" -o "$tmp/m.ply" --zzzzzz 2>"$tmp/err"
expect_line "far-off flag: no suggestion" "$tmp/err" "unknown option --zzzzzz \(run 'airtree reconstruct --help' for usage\)$"
for c in reconstruct info core-points wall-points analyze; do
  o=(-o "$tmp/x.ply"); [ "$c" = info ] && o=(--json)
  "$bin" "$c" "${o[@]}" 2>"$tmp/err"; check "$c without INPUT" 2 $?
  expect_line "$c: missing INPUT" "$tmp/err" "^airtree: $c: missing INPUT \(run 'airtree $c --help' for usage\)$"
done
"$bin" render -o "$tmp/x.png" 2>"$tmp/err"; expect_line "render: missing MESH" "$tmp/err" "render: missing MESH"
"$bin" phantom 2>"$tmp/err"; expect_line "phantom: missing OUT" "$tmp/err" "phantom: missing OUT"
"$bin" reconstruct "$tmp/c.mhd" 2>"$tmp/err"; expect_line "reconstruct: missing -o" "$tmp/err" "reconstruct: missing -o MESH"
"$bin" reconstruct "$tmp/c.mhd" "$tmp/c.raw" -o "$tmp/m.ply" 2>"$tmp/err"; check "two inputs" 2 $?
expect_line "two inputs: named" "$tmp/err" "one INPUT expected, also got '.*c.raw'"
"$bin" reconstruct "$tmp/c.mhd" -o "$tmp/m.ply" --rays 2>"$tmp/err"; expect_line "flag without value" "$tmp/err" "--rays needs a value"
[ -z "$(ls "$tmp" | grep -vE '^c\.(mhd|raw)$|^(err|out|help)$')" ] && ok || bad "usage errors wrote files: $(ls "$tmp")"

# ---- Every output path checked before any work: extension (any case), folder, not a folder ----
mkdir -p "$tmp/o" "$tmp/o/dir.ply"; : >"$tmp/o/file"
# outcheck NAME EXPECTED_RC PATTERN COMMAND...: one line matching PATTERN, nothing written in o/
outcheck() {
  local name=$1 want=$2 pat=$3; shift 3
  timeout 60 "$@" 2>"$tmp/err" >/dev/null; check "$name" "$want" $?
  expect_line "$name: message" "$tmp/err" "$pat"
  [ "$(ls -A "$tmp/o" | sort | tr '\n' ' ')" = "dir.ply file " ] && ok || bad "$name: left $(ls -A "$tmp/o")"
}
R=("$bin" reconstruct "$crop" -o "$tmp/o/m.ply" --quiet)
outcheck "-o .xyz" 2 "^airtree: -o '.*m.xyz': must end in .ply, .stl, .obj, .vtk or .vtp$" "$bin" reconstruct "$crop" -o "$tmp/o/m.xyz"
outcheck "-o no folder" 1 "^airtree: -o '.*/none/m.ply': folder '.*/none' does not exist$" "$bin" reconstruct "$crop" -o "$tmp/o/none/m.ply"
outcheck "-o under a file" 1 "-o '.*file/m.ply': '.*file' is not a folder" "$bin" reconstruct "$crop" -o "$tmp/o/file/m.ply"
outcheck "-o a folder" 2 "-o '.*dir.ply': is a folder, not a file" "$bin" reconstruct "$crop" -o "$tmp/o/dir.ply"
if [ -d /sys ] && ! touch /sys/airtree-probe 2>/dev/null; then
  outcheck "-o read-only folder" 1 "-o '/sys/m.ply': folder '/sys' is not writable" "$bin" reconstruct "$crop" -o /sys/m.ply
else
  echo "skip: no read-only folder to write into (/sys is writable here)"
fi
outcheck "--mask .png" 2 "^airtree: --mask '.*m.png': must end in .nii, .nii.gz, .nrrd, .seg.nrrd, .mha or .mhd$" "${R[@]}" --mask "$tmp/o/m.png"
outcheck "--mask no folder" 1 "^airtree: --mask '.*none/m.nii.gz': folder" "${R[@]}" --mask "$tmp/o/none/m.nii.gz"
outcheck "--report .txt" 2 "^airtree: --report '.*r.txt': must end in .json$" "${R[@]}" --report "$tmp/o/r.txt"
outcheck "--report no folder" 1 "^airtree: --report '.*none/r.json': folder" "${R[@]}" --report "$tmp/o/none/r.json"
outcheck "--tree .csv" 2 "^airtree: --tree '.*t.csv': must end in .json$" "${R[@]}" --tree "$tmp/o/t.csv"
outcheck "--tree-csv .json" 2 "^airtree: --tree-csv '.*t.json': must end in .csv$" "${R[@]}" --tree-csv "$tmp/o/t.json"
outcheck "--tree-vtk .vtp" 2 "^airtree: --tree-vtk '.*t.vtp': must end in .vtk$" "${R[@]}" --tree-vtk "$tmp/o/t.vtp"
outcheck "--tree-vtk no folder" 1 "^airtree: --tree-vtk '.*none/t.vtk': folder" "${R[@]}" --tree-vtk "$tmp/o/none/t.vtk"
outcheck "--dump under a file" 1 "^airtree: --dump '.*file/d': '.*file' is not a folder" "${R[@]}" --dump "$tmp/o/file/d"
outcheck "core-points -o .txt" 2 "^airtree: -o '.*c.txt': must end in .ply$" "$bin" core-points "$crop" -o "$tmp/o/c.txt"
outcheck "wall-points --filtered" 1 "^airtree: --filtered '.*none/f.ply': folder" "$bin" wall-points "$crop" -o "$tmp/o/w.ply" --filtered "$tmp/o/none/f.ply"
outcheck "phantom OUT .nrrd" 2 "^airtree: OUT '.*p.nrrd': must end in .nii or .nii.gz$" "$bin" phantom "$tmp/o/p.nrrd"
outcheck "phantom --truth" 1 "^airtree: --truth '.*none/t.json': folder" "$bin" phantom "$tmp/o/p.nii.gz" --truth "$tmp/o/none/t.json"
outcheck "render -o .jpg" 2 "^airtree: -o '.*v.jpg': must end in .png$" "$bin" render "$tmp/o/file" -o "$tmp/o/v.jpg"
outcheck "analyze -o .txt" 2 "^airtree: -o '.*t.txt': must end in .json$" "$bin" analyze "$crop" -o "$tmp/o/t.txt"
outcheck "analyze --csv" 1 "^airtree: --csv '.*none/b.csv': folder" "$bin" analyze "$crop" -o "$tmp/o/t.json" --csv "$tmp/o/none/b.csv"
outcheck "analyze --vtk .vtp" 2 "^airtree: --vtk '.*l.vtp': must end in .vtk$" "$bin" analyze "$tmp/o/file.ply" -o "$tmp/o/t.json" --vtk "$tmp/o/l.vtp"
# Upper-case extensions are the same formats.
"$bin" phantom "$tmp/P.NII.GZ" --truth "$tmp/T.JSON" --dims 16,16,16 2>/dev/null; check "phantom OUT.NII.GZ" 0 $?
[ "$(head -c 2 "$tmp/P.NII.GZ" | od -An -tx1 | tr -d ' ')" = 1f8b ] && ok || bad ".NII.GZ is gzip"
"$bin" info "$tmp/P.NII.GZ" >/dev/null 2>&1; check ".NII.GZ reads back" 0 $?

# ---- A secondary output failing at the end keeps the mesh and the other outputs: exit 1, one
# line naming it. The dump's wall.ply (about 6.4 MB) is over a 3 MB file-size limit (SIGXFSZ
# ignored, so the write fails with EFBIG); the mesh (0.7 MB), decimated.ply (1.25 MB), the mask
# and the report are under it.
# The extensions are upper case. Progress goes to a file: one line per stage, no \r.
mkdir "$tmp/s"
( trap '' XFSZ; ulimit -f 3072; exec "$bin" reconstruct "$crop" -o "$tmp/s/M.PLY" --mask "$tmp/s/M.NII.GZ" \
    --report "$tmp/s/R.JSON" --dump "$tmp/s/d" ) 2>"$tmp/s/err"
check "secondary output fails" 1 $?
grep '^airtree:' "$tmp/s/err" >"$tmp/err"
expect_line "secondary failure: one line naming it" "$tmp/err" "^airtree: --dump not written: .*wall.ply"
[ "$(head -c 3 "$tmp/s/M.PLY")" = ply ] && ok || bad "mesh kept"
"$bin" info "$tmp/s/M.NII.GZ" >/dev/null 2>&1; check "mask kept (.NII.GZ)" 0 $?
grep -q '"mesh"' "$tmp/s/R.JSON" && ok || bad "report written"
[ -s "$tmp/s/d/core.ply" ] && [ -s "$tmp/s/d/decimated.ply" ] && [ ! -e "$tmp/s/d/wall.ply" ] && ok || bad "dump: the others written, no partial wall.ply: $(ls "$tmp/s/d")"
left=$(find "$tmp/s" -mindepth 1 \( -name '*tmp*' -o -name '*probe*' \))
[ -z "$left" ] && ok || bad "temporary files left: $left"
# Log progress: each planned stage once, "[N/10] name", no carriage return; the outputs at the end.
for st in "1/10] read" "2/10] equalize" "3/10] core_points" "4/10] filter" "5/10] wall_points" \
          "6/10] decimate" "7/10] delaunay" "8/10] carve" "9/10] check" "10/10] output"; do
  [ "$(grep -c "^\[$st " "$tmp/s/err")" = 1 ] && ok || bad "log progress: '[$st' once"
done
grep -q $'\r' "$tmp/s/err" && bad "log progress has carriage returns" || ok
grep -qE "^\[7/10\] delaunay +[0-9.]+ s .*\(elapsed [0-9.]+ s\)$" "$tmp/s/err" && ok || bad "stage line with time and elapsed"
grep -qE "^wrote .*M.PLY \(mesh\), .*M.NII.GZ \(mask\), .*d/core.ply .*R.JSON \(report\)$" "$tmp/s/err" && ok || bad "output paths at the end: $(tail -1 "$tmp/s/err")"

# ---- Exit 4: one line with the hint (HU seen, whether it looks like CT, the flags) ----
"$bin" reconstruct "$tmp/c.mhd" -o "$tmp/m.ply" --quiet 2>"$tmp/err"; check "no airway" 4 $?
expect_line "no airway: hint" "$tmp/err" "^airtree: no core points: .*\(hint: HU seen 0 to 0, .*the volume does not look like CT in HU.*--airway-max-hu N \(default -500\).*\)$"
grep -q -- "--seed-point" "$tmp/err" && bad "no core points: --seed-point cannot help" || ok
# A ramp over the slices (HU -1024 + 31 k, each slice constant: no core point): the range is
# the volume's, and it looks like CT. The percentiles are checked against numpy when present.
{ printf 'ObjectType = Image\nNDims = 3\nDimSize = 32 32 32\nElementType = MET_SHORT\nElementDataFile = LOCAL\n'
  perl -e 'for $k (0..31) { print pack("s<", -1024 + 31 * $k) x 1024 }'; } >"$tmp/ramp.mha"
"$bin" reconstruct "$tmp/ramp.mha" -o "$tmp/m.ply" --quiet 2>"$tmp/err"; check "ramp: no airway" 4 $?
expect_line "ramp: HU range" "$tmp/err" "\(hint: HU seen -1024 to -63, 1st-99th percentile -1024 to -63; --airway-max-hu"
if "$py" -c 'import numpy' 2>/dev/null; then
  want=$("$py" -c 'import numpy as n; v = n.repeat(-1024 + 31 * n.arange(32), 1024); print("%d to %d" % (n.percentile(v, 1, method="lower"), n.percentile(v, 99, method="lower")))' 2>/dev/null ||
         "$py" -c 'import numpy as n; v = n.repeat(-1024 + 31 * n.arange(32), 1024); print("%d to %d" % (n.percentile(v, 1, interpolation="lower"), n.percentile(v, 99, interpolation="lower")))')
  grep -qF "percentile $want;" "$tmp/err" && ok || bad "ramp percentiles: numpy says $want: $(cat "$tmp/err")"
else
  echo "skip: numpy missing (tools/deps.sh installs python3-numpy)"
fi

# ---- The 3D Slicer CLI-module XML ----
"$bin" reconstruct --xml >"$tmp/module.xml" 2>"$tmp/err"; check "reconstruct --xml" 0 $?
[ ! -s "$tmp/err" ] && ok || bad "--xml printed on stderr"
"$bin" params --markdown >"$tmp/params.md"
if [ $have_py = 1 ]; then
  # Structure (SlicerExecutionModel's ModuleDescription.xsd: the header elements in order, then
  # parameter groups with label and description), every registry parameter exactly once with
  # its default (a boolean that defaults to on as its --no-NAME spelling, unchecked), the I/O
  # elements. Prints the command line Slicer would build from the defaults, one argument a line.
  "$py" - "$tmp/module.xml" "$tmp/params.md" "$tmp/slicer_args" <<'PY'
import sys, xml.etree.ElementTree as ET
root = ET.parse(sys.argv[1]).getroot()
fail = []
def need(cond, what):
    if not cond: fail.append(what)
need(root.tag == "executable", "root is <executable>")
head = [c.tag for c in root][:7]
need(head == ["category", "title", "description", "version", "documentation-url", "license", "contributor"], "header order: %s" % head)
groups = root.findall("parameters")
need(len(groups) >= 2 and all(c.tag == "parameters" for c in list(root)[7:]), "only <parameters> after the header")
scalar = {"integer", "double", "float", "boolean", "string-enumeration", "integer-enumeration", "double-enumeration"}
io = {"image", "geometry", "file", "point", "directory", "table", "transform"}
names, flags, params = [], [], {}
for g in groups:
    need(g.find("label") is not None and (g.find("label").text or "").strip(), "group label")
    need(g.find("description") is not None, "group description")
    for p in g:
        if p.tag in ("label", "description"): continue
        need(p.tag in scalar | io, "known element <%s>" % p.tag)
        name = p.findtext("name")
        need(name and name.replace("_", "").isalnum() and not name[0].isdigit(), "name is an identifier: %r" % name)
        need(p.findtext("label"), "%s has a label" % name)
        need(p.find("description") is not None, "%s has a description" % name)
        lf, idx = p.findtext("longflag"), p.findtext("index")
        need((lf is None) != (idx is None), "%s: a longflag or an index" % name)
        if lf is not None:
            need(not lf.startswith("-"), "%s: longflag without dashes" % name)
            flags.append(lf)
        if p.tag in scalar:
            need(p.findtext("default") is not None, "%s has a default" % name)
            c = p.find("constraints")
            if c is not None:
                need([e.tag for e in c] == ["minimum", "maximum", "step"], "%s constraints order" % name)
                lo, hi, d = float(c.findtext("minimum")), float(c.findtext("maximum")), float(p.findtext("default"))
                need(lo <= d <= hi and float(c.findtext("step")) > 0, "%s: default within constraints" % name)
        names.append(name)
        params[name] = p
need(len(names) == len(set(names)), "names unique")
need(len(flags) == len(set(flags)), "longflags unique")
inp = [p for p in params.values() if p.tag == "image" and p.findtext("channel") == "input"]
need(len(inp) == 1 and inp[0].findtext("index") == "0" and inp[0].get("type") in (None, "scalar"), "one input image, index 0")
geo = [p for p in params.values() if p.tag == "geometry"]
need(len(geo) == 1 and geo[0].get("type") == "model" and geo[0].findtext("channel") == "output" and geo[0].findtext("longflag") == "output", "model output --output")
need(geo and geo[0].get("fileExtensions", "").split(",")[0] in (".ply", ".stl", ".obj"), "model written in a format airtree writes")
lab = [p for p in params.values() if p.tag == "image" and p.get("type") == "label"]
need(len(lab) == 1 and lab[0].findtext("channel") == "output" and lab[0].findtext("longflag") == "mask", "label map output --mask")
rep = [p for p in params.values() if p.tag == "file" and p.findtext("longflag") == "report"]
need(len(rep) == 1 and rep[0].findtext("channel") == "output", "report file output")
# The registry (airtree params --markdown): name and default.
reg = {}
for line in open(sys.argv[2]):
    cols = [c.strip().strip("`") for c in line.strip().strip("|").split("|")]
    if len(cols) >= 8 and cols[0] not in ("name (report key)",) and not cols[0].startswith("---"):
        reg[cols[0]] = (cols[1], cols[3], cols[4], cols[2])
need(len(reg) > 30, "registry read (%d rows)" % len(reg))
need(any(f.startswith("tree.") for _, _, _, f in reg.values()), "the tree's parameters listed")
for n, (cli, default, rng, field) in reg.items():
    hits = [g for g in groups for p in g if p.findtext("name") == n]
    if field.startswith("tree."):  # the module has no tree output: left out
        need(len(hits) == 0, "tree parameter %s left out (%d)" % (n, len(hits)))
        continue
    need(len(hits) == 1, "registry parameter %s appears once (%d)" % (n, len(hits)))
    p = params.get(n)
    if p is None: continue
    if rng == "0, 1":
        on = default == "1"
        need(p.tag == "boolean" and p.findtext("default") == "false", "%s: an unchecked boolean" % n)
        need(p.findtext("longflag") == ("no-" if on else "") + cli[2:], "%s: longflag %s" % (n, p.findtext("longflag")))
    else:
        need(p.tag in ("integer", "double"), "%s: a number" % n)
        need(abs(float(p.findtext("default")) - float(default)) <= 1e-6 * max(1, abs(float(default))), "%s: default %s vs %s" % (n, p.findtext("default"), default))
        need(p.findtext("longflag") == cli[2:], "%s: longflag" % n)
        c = p.find("constraints")
        lo, hi = rng.split(" .. ")[0], rng.split(" .. ")[1].split(",")[0]
        need(c is not None and abs(float(c.findtext("minimum")) - float(lo)) < 1e-9 * max(1, abs(float(lo))), "%s: minimum %s" % (n, lo))
# The command line Slicer builds: every flagged scalar with its default, every boolean checked
# (to try each flag), the outputs by flag; the index argument (the input) last.
out = []
for g in groups:
    for p in g:
        lf = p.findtext("longflag")
        if p.tag in ("label", "description") or lf is None: continue
        if p.tag == "boolean": out += ["--" + lf]
        elif p.tag in scalar: out += ["--" + lf, p.findtext("default")]
        elif p.tag == "point": out += ["--" + lf, "1,2,3"]
        else: out += ["--" + lf, "@" + p.findtext("name")]
open(sys.argv[3], "w").write("\n".join(out) + "\n")
for f in fail: print("xml:", f)
sys.exit(1 if fail else 0)
PY
  check "Slicer XML structure and registry" 0 $?
  # Every longflag is accepted by reconstruct, as Slicer passes it: run on the constant volume,
  # which is read after the whole command line was parsed and fails with exit 4 (never 2).
  mapfile -t sargs <"$tmp/slicer_args"
  for i in "${!sargs[@]}"; do
    case "${sargs[$i]}" in
      @outputModel) sargs[$i]="$tmp/sl.ply" ;; @outputMask) sargs[$i]="$tmp/sl.nrrd" ;; @outputReport) sargs[$i]="$tmp/sl.json" ;;
    esac
  done
  "$bin" reconstruct "${sargs[@]}" "$tmp/c.mhd" >"$tmp/out" 2>"$tmp/err"; check "every longflag accepted (Slicer's spelling)" 4 $?
  grep -q "unknown option\|invalid value" "$tmp/err" && bad "slicer flags: $(cat "$tmp/err")" || ok
  # --slicer-progress (a hidden, checked box): Slicer's protocol on stdout, fractions rising in
  # [0, 1], a comment per stage, start and end.
  "$py" - "$tmp/out" <<'PY'
import re, sys
t = open(sys.argv[1]).read()
p = [float(x) for x in re.findall(r"<filter-progress>([^<]*)</filter-progress>", t)]
s = [float(x) for x in re.findall(r"<filter-stage-progress>([^<]*)</filter-stage-progress>", t)]
ok = (t.startswith("<filter-start>") and "<filter-name>airtree</filter-name>" in t and t.rstrip().endswith("</filter-end>")
      and len(p) >= 2 and p == sorted(p) and all(0 <= x <= 1 for x in p + s)
      and "core_points" in "".join(re.findall(r"<filter-comment>([^<]*)</filter-comment>", t)))
sys.exit(0 if ok else 1)
PY
  check "Slicer progress protocol" 0 $?
else
  echo "skip: /usr/bin/python3 with xml.etree missing: Slicer XML structure not checked"
fi

# ---- Progress on a terminal: the bar moves during the Delaunay and the carving ----
# The 48^3 phantom (4.2 mm voxels) runs through every stage in a few seconds; on a terminal
# (script(1) gives it one) each stage draws "[N/M] name [bar] P %  T s" and moves.
"$bin" phantom "$tmp/p.nii.gz" --dims 48,48,48 2>/dev/null
if command -v script >/dev/null; then
  script -qec "'$bin' reconstruct '$tmp/p.nii.gz' -o '$tmp/tty.ply' --force" "$tmp/tty.log" >/dev/null 2>&1
  check "terminal run" 0 $?
  tr '\r' '\n' <"$tmp/tty.log" | sed 's/\x1b\[K//g' >"$tmp/tty.txt"
  for st in delaunay carve; do
    n=$(grep -aoE "^.*\] $st +\[[# ]{30}\] +[0-9]+ %  [0-9.]+ s" "$tmp/tty.txt" | grep -oE '[0-9]+ %' | sort -u | wc -l)
    [ "$n" -ge 2 ] && ok || bad "terminal bar of $st moves ($n distinct percentages)"
  done
  grep -aqE "^\[8/10\] carve +[0-9.]+ s" "$tmp/tty.txt" && ok || bad "terminal: the bar replaced by the stage line"
  script -qec "'$bin' reconstruct '$tmp/p.nii.gz' -o '$tmp/tty2.ply' --force --quiet" "$tmp/tty2.log" >/dev/null 2>&1
  grep -aq "delaunay" "$tmp/tty2.log" && bad "--quiet on a terminal still shows progress" || ok
else
  echo "skip: script(1) missing (bsdutils): terminal progress not checked"
fi

echo "$pass passed, $failc failed"
[ "$failc" = 0 ]
