#!/usr/bin/env bash
# The rooms of the house, checked on the sources: engine knows nothing of files (no io header),
# io knows nothing of the algorithm (only the shared type headers), only delaunay.cpp includes
# Qhull, tools use only public headers (benchmarks excepted, on purpose), and carve.h does not
# depend on the self-check.
set -u
root=$1
cd "$root" || exit 1
fail=0
bad() { echo "FAIL: $*"; fail=1; }
types='airtree/(status|progress|volume|points|mesh|version|tree_types)\.h'
while IFS= read -r line; do bad "io includes an engine stage header: $line"; done < <(
  grep -rnE '#include "airtree/[a-z_]+\.h"' io | grep -vE "#include \"$types\"")
while IFS= read -r line; do bad "engine includes io: $line"; done < <(grep -rn '#include "airtree/io/' engine)
while IFS= read -r line; do bad "Qhull outside delaunay.cpp: $line"; done < <(
  grep -rlE '#include <libqhull' engine io tools tests fuzz --include=*.cpp --include=*.h | grep -v '^engine/src/delaunay.cpp$')
while IFS= read -r line; do bad "a tool includes engine internals: $line"; done < <(
  grep -rn '#include "\.\./' tools --include=*.cpp --include=*.h | grep -v '^tools/bench/')
[ "$(grep -c 'airtree::types' io/CMakeLists.txt)" -ge 1 ] || bad "io does not link airtree::types"
grep -q 'airtree::engine' io/CMakeLists.txt && bad "io links the engine"
# The carving reads the image classes, not the self-check: carve.h stands alone and pulls in
# intensity_classes.h, never self_check.h (checked on the preprocessor's dependency list).
deps=$(printf '#include "airtree/carve.h"\n' | c++ -std=c++17 -MM -I engine/include -x c++ - 2>&1) ||
  bad "carve.h does not compile on its own: $deps"
grep -q 'intensity_classes\.h' <<<"$deps" || bad "carve.h does not include intensity_classes.h"
grep -q 'self_check\.h' <<<"$deps" && bad "carve.h depends on self_check.h"
[ $fail = 0 ] && echo "layering: ok"
exit $fail
