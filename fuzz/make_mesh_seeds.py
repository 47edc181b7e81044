#!/usr/bin/env python3
"""Writes the seed corpora of fuzz_mesh (first byte: 0 PLY, 1 STL, 2 OBJ) and fuzz_points.

Small meshes in the formats airtree writes (a tetrahedron, one triangle, an empty mesh) and
point files with the writer's properties and with other scalar types and extra elements."""
import os, struct

here = os.path.dirname(os.path.abspath(__file__))
V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def ply(vs, fs, list_type="uchar int"):
    h = ("ply\nformat binary_little_endian 1.0\ncomment airtree airway mesh\n"
         "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
         "element face %d\nproperty list %s vertex_indices\nend_header\n" % (len(vs), len(fs), list_type))
    b = h.encode()
    for v in vs:
        b += struct.pack("<3f", *v)
    cnt, idx = list_type.split()
    cf = {"uchar": "B", "int": "i", "uint": "I"}
    for f in fs:
        b += struct.pack("<" + cf[cnt], 3) + struct.pack("<3" + cf[idx], *f)
    return b


def stl(vs, fs):
    b = b"airtree airway mesh".ljust(80, b" ") + struct.pack("<I", len(fs))
    for f in fs:
        b += struct.pack("<3f", 0, 0, 0)
        for i in f:
            b += struct.pack("<3f", *vs[i])
        b += struct.pack("<H", 0)
    return b


def obj(vs, fs, style=0):
    s = "# airtree airway mesh\n"
    s += "".join("v %g %g %g\n" % v for v in vs)
    for f in fs:
        if style == 0:
            s += "f %d %d %d\n" % tuple(i + 1 for i in f)
        elif style == 1:
            s += "f %d/%d/%d %d//%d %d\n" % (f[0] + 1, 1, 1, f[1] + 1, 1, f[2] + 1)
        else:
            s += "f %d %d %d\n" % tuple(i - len(vs) for i in f)
    return s.encode()


def put(d, name, data):
    with open(os.path.join(here, "corpus", d, name), "wb") as f:
        f.write(data)


put("mesh", "ply_tetra", b"\0" + ply(V, F))
put("mesh", "ply_uint_list", b"\0" + ply(V, F, "uchar uint"))
put("mesh", "ply_empty", b"\0" + ply([], []))
put("mesh", "stl_tetra", b"\1" + stl(V, F))
put("mesh", "stl_one", b"\1" + stl(V, F[:1]))
put("mesh", "obj_tetra", b"\2" + obj(V, F))
put("mesh", "obj_slashes", b"\2" + obj(V, F, 1))
put("mesh", "obj_negative", b"\2" + obj(V, F, 2))

P = [(1.5, 2.5, 3.5, 0.25, -600.0, 2, 40), (4.0, 5.0, 6.0, 1.0, -700.0, 0, 3)]
h = ("ply\nformat binary_little_endian 1.0\ncomment airtree points, ijk coordinates\n"
     "element vertex %d\nproperty float x\nproperty float y\nproperty float z\n"
     "property float uncertainty\nproperty float threshold\nproperty uchar orientation\n"
     "property uint size\nend_header\n" % len(P)).encode()
put("points", "core", h + b"".join(struct.pack("<5fBI", *p) for p in P))
h = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
     "property float z\nproperty float uncertainty\nend_header\n" % len(P)).encode()
put("points", "wall", h + b"".join(struct.pack("<4f", *p[:4]) for p in P))
h = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty double x\nproperty short y\n"
     "property int z\nproperty ushort extra\nelement face 1\nproperty list uchar int vertex_indices\n"
     "end_header\n" % len(P)).encode()
put("points", "mixed_types", h + b"".join(struct.pack("<dhiH", p[0], int(p[1]), int(p[2]), 7) for p in P)
    + struct.pack("<B3i", 3, 0, 1, 0))
put("points", "ascii", b"ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
    b"property float z\nend_header\n1 2 3\n")
