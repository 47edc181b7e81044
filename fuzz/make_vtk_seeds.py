#!/usr/bin/env python3
"""Writes the seed corpus of fuzz_vtk (first byte: 0 legacy .vtk, 1 XML .vtp).

A tetrahedron as airtree writes it (legacy BINARY big endian with normals; VTP appended raw with
UInt64 headers), a VTP with UInt32 headers and Int32 connectivity, an empty mesh, and an ASCII
legacy file (refused as unsupported)."""
import os, struct

here = os.path.dirname(os.path.abspath(__file__))
V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
N = [(-0.577, -0.577, -0.577), (1, 0, 0), (0, 1, 0), (0, 0, 1)]


def legacy(vs, fs, ns):
    b = b"# vtk DataFile Version 4.2\nairtree airway mesh SPACE=LPS\nBINARY\nDATASET POLYDATA\n"
    b += b"POINTS %d float\n" % len(vs) + b"".join(struct.pack(">3f", *v) for v in vs)
    b += b"\nPOLYGONS %d %d\n" % (len(fs), 4 * len(fs))
    b += b"".join(struct.pack(">4i", 3, *f) for f in fs)
    b += b"\nPOINT_DATA %d\nNORMALS Normals float\n" % len(vs)
    b += b"".join(struct.pack(">3f", *n) for n in ns) + b"\n"
    return b


def vtp(vs, fs, header="UInt64", itype="Int64"):
    hf, isz = ("<Q", 8) if header == "UInt64" else ("<I", 4), (8 if itype == "Int64" else 4)
    ic = "<q" if itype == "Int64" else "<i"
    blocks = [b"".join(struct.pack("<3f", *v) for v in vs),
              b"".join(struct.pack(ic, i) for f in fs for i in f),
              b"".join(struct.pack(ic, 3 * (k + 1)) for k in range(len(fs)))]
    offs, at = [], 0
    for blk in blocks:
        offs.append(at)
        at += hf[1] + len(blk)
    x = ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
         'header_type="%s">\n<PolyData>\n<FieldData><Array type="String" Name="SPACE" '
         'NumberOfTuples="1" format="ascii">76 80 83 0</Array></FieldData>\n'
         '<Piece NumberOfPoints="%d" NumberOfVerts="0" NumberOfLines="0" NumberOfStrips="0" '
         'NumberOfPolys="%d">\n<Points><DataArray type="Float32" Name="Points" NumberOfComponents="3" '
         'format="appended" offset="%d"/></Points>\n<Polys><DataArray type="%s" Name="connectivity" '
         'format="appended" offset="%d"/><DataArray type="%s" Name="offsets" format="appended" '
         'offset="%d"/></Polys>\n</Piece>\n</PolyData>\n<AppendedData encoding="raw">\n_'
         % (header, len(vs), len(fs), offs[0], itype, offs[1], itype, offs[2]))
    b = x.encode()
    for blk in blocks:
        b += struct.pack(hf[0], len(blk)) + blk
    return b + b"\n</AppendedData>\n</VTKFile>\n"


seeds = {
    "vtk_tetra": b"\x00" + legacy(V, F, N),
    "vtk_empty": b"\x00" + legacy([], [], []),
    "vtk_ascii": b"\x00# vtk DataFile Version 4.2\nx\nASCII\nDATASET POLYDATA\nPOINTS 1 float\n0 0 0\n",
    "vtp_tetra": b"\x01" + vtp(V, F),
    "vtp_u32_int32": b"\x01" + vtp(V, F, "UInt32", "Int32"),
    "vtp_empty": b"\x01" + vtp([], []),
}
out = os.path.join(here, "corpus", "vtk")
os.makedirs(out, exist_ok=True)
for name, data in seeds.items():
    with open(os.path.join(out, name), "wb") as f:
        f.write(data)
