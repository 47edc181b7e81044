#!/usr/bin/python3
"""Validates airtree reports against docs/report.schema.json (python3-jsonschema), checks their
identity fields against the input itself, and checks that the schema is strict enough to fail:
every required field removed, an unknown field added and a wrong type must each be rejected.
Exit 0 when all holds, 1 otherwise (each failure printed), 77 when jsonschema is missing.

Usage: validate_report.py SCHEMA INPUT [--series-uid UID] REPORT.json...
(INPUT a file, or a DICOM folder whose Series Instance UID is UID.)
"""
import copy
import datetime
import json
import math
import os
import sys

try:
    import jsonschema
except ImportError:
    print("skip: python3 jsonschema module missing (tools/deps.sh installs python3-jsonschema)")
    sys.exit(77)


def main():
    schema_path, input_path, reports = sys.argv[1], sys.argv[2], sys.argv[3:]
    series_uid = None
    if reports[:1] == ["--series-uid"]:
        series_uid, reports = reports[1], reports[2:]
    schema = json.load(open(schema_path))
    jsonschema.Draft202012Validator.check_schema(schema)
    v = jsonschema.Draft202012Validator(schema)
    failures = []

    def check(cond, what):
        if not cond:
            failures.append(what)

    def valid(doc):
        return not list(v.iter_errors(doc))

    for path in reports:
        rep = json.load(open(path))
        for e in v.iter_errors(rep):
            failures.append("%s: %s at %s" % (path, e.message, "/".join(map(str, e.path))))
        # Identity: the input as it is on disk, a timestamp of this run, K as the paper's rule.
        inp = rep.get("input", {})
        check(inp.get("path") == input_path, "%s: input path %r" % (path, inp.get("path")))
        if os.path.isdir(input_path):
            files = [os.path.join(input_path, n) for n in os.listdir(input_path)]
            files = [f for f in files if os.path.isfile(f)]
            size, kind = sum(os.path.getsize(f) for f in files), "folder"
            check(inp.get("file_count") == len(files), "%s: file_count %r" % (path, inp.get("file_count")))
        else:
            size, kind = os.path.getsize(input_path), "file"
        check(inp.get("kind") == kind, "%s: kind %r, expected %s" % (path, inp.get("kind"), kind))
        check(inp.get("size_bytes") == size,
              "%s: size_bytes %r, on disk %d" % (path, inp.get("size_bytes"), size))
        check(inp.get("dicom_series_uid") == series_uid,
              "%s: dicom_series_uid %r, expected %r" % (path, inp.get("dicom_series_uid"), series_uid))
        t = datetime.datetime.strptime(rep.get("created_utc", ""), "%Y-%m-%dT%H:%M:%SZ")
        age = datetime.datetime.utcnow() - t
        check(datetime.timedelta(0) <= age < datetime.timedelta(hours=1),
              "%s: created_utc %s is not this run's" % (path, rep.get("created_utc")))
        voxels = math.prod(inp.get("dims", [0]))
        k = rep["parameters"]["selected_count"] or max(100, round(15000 * (voxels / 80e6) ** (1 / 3)))
        check(rep["counts"]["selected_count"] == k,
              "%s: counts.selected_count %r, expected %d" % (path, rep["counts"]["selected_count"], k))
        check(rep["counts"]["core_points"] <= k, "%s: more core points than K" % path)

        # Strictness: each required field removed, at every level, must fail.
        def required_paths(sch, doc, prefix):
            for key in sch.get("required", []):
                yield prefix + [key]
            for key in sch.get("properties", {}):
                if key not in doc:
                    continue
                sub = sch["properties"][key]
                if "$ref" in sub:
                    sub = schema["$defs"][sub["$ref"].split("/")[-1]]
                if isinstance(doc.get(key), dict) and sub.get("type") == "object":
                    yield from required_paths(sub, doc[key], prefix + [key])
        removed = 0
        for p in required_paths(schema, rep, []):
            bad = copy.deepcopy(rep)
            node = bad
            for key in p[:-1]:
                node = node[key]
            del node[p[-1]]
            check(not valid(bad), "%s: still valid without %s" % (path, "/".join(p)))
            removed += 1
        check(removed >= 40, "%s: only %d required fields" % (path, removed))
        for where in ([], ["input"], ["counts"], ["mesh"], ["carve"]):
            bad = copy.deepcopy(rep)
            node = bad
            for key in where:
                node = node[key]
            node["surprise"] = 1
            check(not valid(bad), "%s: an unknown field in /%s is accepted" % (path, "/".join(where)))
        for key, value in (("schema_version", 1), ("created_utc", "yesterday"),
                           ("total_seconds", "fast")):
            bad = copy.deepcopy(rep)
            bad[key] = value
            check(not valid(bad), "%s: %s = %r accepted" % (path, key, value))
        bad = copy.deepcopy(rep)
        bad["mesh"]["triangles"] = -1
        check(not valid(bad), "%s: a negative triangle count accepted" % path)
        print("checked %s: valid, %d required fields each refused when removed" % (path, removed))
    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
