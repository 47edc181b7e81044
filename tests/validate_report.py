#!/usr/bin/python3
"""Validates airtree reports against docs/report.schema.json (python3-jsonschema), checks their
identity fields against the input itself and its `applied` record against the documented rules
on its own geometry and parameters, and checks that the schema is strict enough to fail:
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


def expected_applied(par, spacing, dims):
    """ReconstructResult::applied as docs/report.md states it, from the parameters and geometry."""
    ms, mn = max(spacing), min(spacing)
    f = 1.0
    if par["upsample"] > 1 and par["upsample_min_pixel_mm"] > 0 and ms <= par["upsample_max_spacing_mm"]:
        f = min([par["upsample"], 4.0, mn / par["upsample_min_pixel_mm"]] +
                [32767.0 / (d - 1) for d in dims if d > 1])
        if f < 1.05:
            f = 1.0
    scaled = lambda n: int(math.floor(n * f + 0.5)) if f != 1 else n
    n, m = scaled(par["streak_min_count"]), scaled(par["continue_min_count"])
    return {
        "upsample_factor": f,
        "streak_min_count": n,
        "continue_min_count": m,
        "min_area": par["min_component_area_mm2"] > 0 and ms <= par["min_area_max_spacing_mm"],
        "refine": bool(par["streak_refine"]) and ms <= par["refine_max_spacing_mm"],
        "band": 0 < par["band_share"] < 1 and ms <= par["band_max_spacing_mm"],
        "continuation": 0 < m < n and ms <= par["continue_max_spacing_mm"],
        "ridge_shift": par["ridge_shift"] > 0 and ms <= par["ridge_max_spacing_mm"],
        "lumen_seeds": par["lumen_seed_factor"] > 0 and ms <= par["lumen_seed_max_spacing_mm"],
        "limit_radius": par["limit_radius_mm"] > 0 and ms <= par["limit_max_spacing_mm"],
        "wall_face": par["wall_face_min_tets"] > 0 and ms <= par["wall_face_max_spacing_mm"],
        "surface_offset": par["surface_offset_mm"] != 0 and ms <= par["offset_max_spacing_mm"],
    }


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
        # What the scan's spacing made of the parameters, from the documented rules
        # (docs/report.md, `applied`) on the report's own geometry and parameters.
        want = expected_applied(rep["parameters"], inp.get("spacing", [1, 1, 1]), inp.get("dims", [2, 2, 2]))
        got = rep.get("applied", {})
        for key, value in want.items():
            if key == "upsample_factor":
                ok = math.isclose(got.get(key, 0), value, rel_tol=1e-8)
            else:
                ok = got.get(key) == value
            check(ok, "%s: applied.%s = %r, expected %r" % (path, key, got.get(key), value))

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
        for where in ([], ["input"], ["applied"], ["counts"], ["mesh"], ["carve"]):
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
        for key, value in (("upsample_factor", 0.5), ("min_area", 1), ("streak_min_count", 1.5)):
            bad = copy.deepcopy(rep)
            bad["applied"][key] = value
            check(not valid(bad), "%s: applied.%s = %r accepted" % (path, key, value))
        print("checked %s: valid, %d required fields each refused when removed" % (path, removed))
    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
