#!/usr/bin/python3
"""Independent oracle for airtree's VTK mesh files (.vtk legacy, .vtp XML): reads MESH with VTK's
own reader and checks it against a reference read by VTK from a format tested elsewhere (a PLY of
the same mesh) or against the numbers of a report. Exit 0 when every check holds, 1 otherwise
(each failure printed), 77 when the vtk module is missing.

Usage: vtk_mesh_oracle.py MESH (--ply REF.ply | --report REPORT.json) [--volume-ml V]
                          [--space LPS|none]
"""
import argparse
import json
import sys

try:
    import vtk
    from vtk.util.numpy_support import vtk_to_numpy
except ImportError:
    print("skip: python3 vtk module missing (tools/deps.sh installs python3-vtk9)")
    sys.exit(77)


def read(path):
    if path.lower().endswith(".vtp"):
        r = vtk.vtkXMLPolyDataReader()
    elif path.lower().endswith(".vtk"):
        r = vtk.vtkPolyDataReader()
        r.ReadAllNormalsOn()
    else:
        r = vtk.vtkPLYReader()
    r.SetFileName(path)
    r.Update()
    return r, r.GetOutput()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mesh")
    ap.add_argument("--ply")
    ap.add_argument("--report")
    ap.add_argument("--volume-ml", type=float)
    ap.add_argument("--space", default="LPS")
    a = ap.parse_args()
    failures = []

    def check(cond, what):
        if not cond:
            failures.append(what)

    reader, pd = read(a.mesh)
    n_pts, n_cells = pd.GetNumberOfPoints(), pd.GetNumberOfCells()
    check(n_pts > 0 and n_cells > 0, "VTK read %d points, %d cells" % (n_pts, n_cells))
    check(pd.GetNumberOfPolys() == n_cells, "cells other than polygons")
    tri = all(pd.GetCell(c).GetNumberOfPoints() == 3 for c in range(n_cells))
    check(tri, "a polygon is not a triangle")
    normals = pd.GetPointData().GetNormals()
    check(normals is not None and normals.GetName() == "Normals", "no point normals 'Normals'")
    if normals is not None:
        import numpy as np
        nrm = vtk_to_numpy(normals)
        lens = np.linalg.norm(nrm, axis=1)
        check(nrm.shape == (n_pts, 3), "normals shape %s" % (nrm.shape,))
        check(np.all(np.abs(lens - 1) < 1e-5), "normals not unit length")
        # Outward: VTK's own normals of the same triangles agree in direction.
        f = vtk.vtkPolyDataNormals()
        f.SetInputData(pd)
        f.ComputePointNormalsOn()
        f.SplittingOff()
        f.ConsistencyOff()
        f.AutoOrientNormalsOff()
        f.Update()
        ref = vtk_to_numpy(f.GetOutput().GetPointData().GetNormals())
        agree = np.mean(np.sum(ref * nrm, axis=1) > 0.5)
        check(agree > 0.99, "normals agree with VTK's for only %.3f of the points" % agree)
    mp = vtk.vtkMassProperties()
    mp.SetInputData(pd)
    mp.Update()
    volume_ml = mp.GetVolume() / 1000.0
    # vtkMassProperties gives |volume|; the sign comes from the orientation (outward: > 0).
    signed = 0.0
    pts = vtk_to_numpy(pd.GetPoints().GetData()).astype("float64")
    import numpy as np
    conn = vtk_to_numpy(pd.GetPolys().GetConnectivityArray()).reshape(-1, 3)
    p0, p1, p2 = pts[conn[:, 0]], pts[conn[:, 1]], pts[conn[:, 2]]
    signed = np.sum(np.einsum("ij,ij->i", p0, np.cross(p1, p2))) / 6.0 / 1000.0
    check(signed > 0, "triangles oriented inward (signed volume %.6g mL)" % signed)

    # Coordinate system token where 3D Slicer reads it.
    if a.mesh.lower().endswith(".vtp"):
        arr = pd.GetFieldData().GetAbstractArray("SPACE")
        space = arr.GetValue(0) if arr is not None and arr.GetNumberOfValues() > 0 else "none"
    else:
        header = reader.GetHeader() or ""
        space = "LPS" if "SPACE=LPS" in header else ("RAS" if "SPACE=RAS" in header else "none")
    check(space == a.space, "SPACE %s, expected %s" % (space, a.space))

    if a.ply:
        _, ref = read(a.ply)
        check(ref.GetNumberOfPoints() == n_pts,
              "points %d, PLY %d" % (n_pts, ref.GetNumberOfPoints()))
        check(ref.GetNumberOfCells() == n_cells,
              "triangles %d, PLY %d" % (n_cells, ref.GetNumberOfCells()))
        b, rb = pd.GetBounds(), ref.GetBounds()
        check(all(abs(x - y) <= 1e-6 * max(1.0, abs(y)) for x, y in zip(b, rb)),
              "bounds %s, PLY %s" % (b, rb))
        rp = vtk_to_numpy(ref.GetPoints().GetData())
        check(rp.shape == pts.shape and np.array_equal(rp.astype("float64"), pts),
              "points differ from the PLY's")
    if a.report:
        rep = json.load(open(a.report))["mesh"]
        check(rep["vertices"] == n_pts, "points %d, report %d" % (n_pts, rep["vertices"]))
        check(rep["triangles"] == n_cells, "triangles %d, report %d" % (n_cells, rep["triangles"]))
        if a.volume_ml is None:
            a.volume_ml = rep["volume_ml"]
    if a.volume_ml is not None:
        rel = abs(volume_ml - a.volume_ml) / abs(a.volume_ml)
        check(rel < 1e-6, "vtkMassProperties volume %.9g mL, airtree %.9g mL (relative %.2g)"
              % (volume_ml, a.volume_ml, rel))
    for f in failures:
        print("FAIL: %s: %s" % (a.mesh, f))
    if not failures:
        print("ok: %s: %d points, %d triangles, %.6f mL, SPACE %s"
              % (a.mesh, n_pts, n_cells, volume_ml, space))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
