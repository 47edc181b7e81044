#!/usr/bin/env python3
"""Regenerates the README's parameter table from the registry: tools/readme_params.py BUILD_DIR.

The table sits in the "## Parameters" section, from its header row to the first blank line after
it; `airtree params --markdown` prints it (tests/test_parameters.cpp checks the two agree)."""
import pathlib, subprocess, sys

root = pathlib.Path(__file__).resolve().parent.parent
build = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else root / "build")
table = subprocess.run([str(build / "tools" / "airtree"), "params", "--markdown"],
                       check=True, capture_output=True, text=True).stdout
readme = root / "README.md"
text = readme.read_text()
section = text.index("\n## Parameters\n")
start = text.index("\n| name (report key)", section) + 1
end = text.index("\n\n", start) + 1
readme.write_text(text[:start] + table + text[end:])
