#!/usr/bin/python3
"""airtree qc against an independent oracle: a synthetic CT and a box-shaped airway written with
nibabel (a mask file) and as an OBJ mesh (world LPS mm), the PNG decoded here (zlib + our own
chunk and filter parser), the outline's extent in each slice panel compared with the box's, placed
by the radiological convention (patient's right on the image's left, anterior up in axial,
anterior left in sagittal, superior up) and by the spacing (square pixels in mm).

usage: test_qc.py AIRTREE_BINARY       exit 0 pass, 1 fail, 77 skip (nibabel or numpy missing)
"""
import os
import struct
import subprocess
import sys
import tempfile
import zlib

try:
    import nibabel as nib
    import numpy as np
except ImportError as e:
    print("skip: %s (tools/deps.sh installs python3-nibabel, python3-numpy)" % e)
    sys.exit(77)

BIN = sys.argv[1]
P = 256  # --size: each panel P x P, the page 3P x (28 + 2P)
HEADER = 28
OUTLINE = (40, 255, 40)
failures = []


def check(name, ok, detail=""):
    if not ok:
        failures.append(name)
        print("FAIL: %s %s" % (name, detail))


def decode_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG signature"
    pos, idat, w = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])
        assert zlib.crc32(kind + body) & 0xFFFFFFFF == crc, "bad CRC in " + kind.decode()
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and colour == 2, "expected 8-bit RGB"
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw = zlib.decompress(idat)
    stride = 3 * w
    img = np.zeros((h, stride), np.int32)
    prev = np.zeros(stride, np.int32)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw, np.uint8, stride, y * (stride + 1) + 1).astype(np.int32)
        if f == 0:
            out = line
        elif f == 2:
            out = (line + prev) & 255
        else:  # sub, average, Paeth: byte by byte
            out = np.zeros(stride, np.int32)
            for x in range(stride):
                a = int(out[x - 3]) if x >= 3 else 0
                b, c = int(prev[x]), (int(prev[x - 3]) if x >= 3 else 0)
                if f == 1:
                    pred = a
                elif f == 3:
                    pred = (a + b) // 2
                else:
                    pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                    pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                out[x] = (line[x] + pred) & 255
        img[y] = out
        prev = out
    return img.reshape(h, w, 3)


tmp = tempfile.mkdtemp()
dims = (60, 40, 30)
spacing = (1.0, 1.0, 2.0)
# RAS affine: i runs to the patient's right-to-left... x_RAS = +i, so x_LPS = -i (i towards the
# patient's right), y_RAS = -j so y_LPS = +j (j towards posterior), z = 2k (superior).
affine = np.array([[1.0, 0, 0, -30], [0, -1.0, 0, 20], [0, 0, 2.0, -200], [0, 0, 0, 1]])
ct = np.full(dims, -850, np.int16)  # lung
box = (slice(10, 25), slice(5, 20), slice(8, 20))  # the airway: i 10..24, j 5..19, k 8..19
ct[box] = -1000
mask = np.zeros(dims, np.uint8)
mask[box] = 1
# One slice of each view holds the most airway voxels: a thicker layer in k, j and i.
ct[10:25, 5:20, 12] = -1000
nib.save(nib.Nifti1Image(ct, affine), os.path.join(tmp, "ct.nii.gz"))
nib.save(nib.Nifti1Image(mask, affine), os.path.join(tmp, "mask.nii.gz"))


def lps(i, j, k):
    x, y, z, _ = affine @ np.array([i, j, k, 1.0])
    return (-x, -y, z)


# The same box as a closed mesh at the voxel faces (OBJ, world LPS mm, outward normals).
lo, hi = (9.5, 4.5, 7.5), (24.5, 19.5, 19.5)
corners = [lps(*(hi[d] if (c >> d) & 1 else lo[d] for d in range(3))) for c in range(8)]
quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
with open(os.path.join(tmp, "box.obj"), "w") as f:
    for c in corners:
        f.write("v %.6f %.6f %.6f\n" % c)
    for q in quads:
        f.write("f %d %d %d\nf %d %d %d\n" % (q[0] + 1, q[1] + 1, q[2] + 1, q[0] + 1, q[2] + 1,
                                                q[3] + 1))


def expected_span(n_index, spacing_mm, inside_lo, inside_hi, flip, panel_len_px, scale):
    """Pixel span [first, last] of voxel indices inside_lo..inside_hi (nearest voxel) along a
    panel axis of n_index voxels, drawn at scale px/mm, centred, flipped or not."""
    length = int(round(n_index * spacing_mm * scale))
    off = (panel_len_px - length) // 2
    px = []
    for x in range(length):
        u = (x + 0.5) / length * n_index - 0.5
        if flip:
            u = n_index - 1 - u
        if inside_lo <= int(np.floor(u + 0.5)) <= inside_hi:
            px.append(off + x)
    return min(px), max(px)


def outline_span(img, panel):
    x0, y0 = panel * P, HEADER
    sub = img[y0:y0 + P, x0:x0 + P]
    hit = np.all(sub == OUTLINE, axis=2)
    ys, xs = np.nonzero(hit)
    if len(xs) == 0:
        return None
    return (xs.min(), xs.max()), (ys.min(), ys.max())


# Panels: axial (right = +x_LPS = -i: flipped; down = +y_LPS = +j), coronal (right = -i flipped;
# down = -z = -k: flipped), sagittal (right = +y_LPS = +j; down = -k: flipped).
ext_mm = [d * s for d, s in zip(dims, spacing)]
panels = [  # (axis right, flip right, axis down, flip down)
    (0, True, 1, False), (0, True, 2, True), (1, False, 2, True)]
inside = [(10, 24), (5, 19), (8, 19)]
for overlay in ("mask.nii.gz", "box.obj"):
    png = os.path.join(tmp, "qc_%s.png" % overlay.split(".")[0])
    r = subprocess.run([BIN, "qc", os.path.join(tmp, "ct.nii.gz"), os.path.join(tmp, overlay),
                        "-o", png, "--size", str(P)], capture_output=True, text=True)
    check("qc %s exit 0" % overlay, r.returncode == 0, r.stderr)
    if r.returncode != 0:
        continue
    img = decode_png(png)
    check("qc %s size" % overlay, img.shape == (HEADER + 2 * P, 3 * P, 3), str(img.shape))
    for v, (ar, fr, ad, fd) in enumerate(panels):
        scale = min((P - 4) / ext_mm[ar], (P - 4) / ext_mm[ad])
        ex = expected_span(dims[ar], spacing[ar], *inside[ar], fr, P, scale)
        ey = expected_span(dims[ad], spacing[ad], *inside[ad], fd, P, scale)
        got = outline_span(img, v)
        ok = got is not None and all(abs(g - e) <= 1 for g, e in zip(got[0] + got[1], ex + ey))
        check("qc %s panel %d outline at the box" % (overlay, v), ok,
              "got %s, expected x %s y %s" % (got, ex, ey))
    # Nothing outline-coloured in the 3D views (the outline is a slice overlay only).
    check("qc %s no outline in 3D row" % overlay,
          not np.any(np.all(img[HEADER + P:] == OUTLINE, axis=2)))

# Errors: one line on stderr, no PNG left.
r = subprocess.run([BIN, "qc", os.path.join(tmp, "ct.nii.gz"), os.path.join(tmp, "mask.nii.gz"),
                    "-o", os.path.join(tmp, "x.jpg")], capture_output=True, text=True)
check("qc non-png output: exit 2", r.returncode == 2, str(r.returncode))
far = os.path.join(tmp, "far.obj")
with open(far, "w") as f:
    f.write("v 1000 1000 1000\nv 1001 1000 1000\nv 1000 1001 1000\nv 1000 1000 1001\n"
            "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
r = subprocess.run([BIN, "qc", os.path.join(tmp, "ct.nii.gz"), far, "-o",
                    os.path.join(tmp, "far.png")], capture_output=True, text=True)
check("qc mesh outside the scan: exit 3, one line", r.returncode == 3 and
      r.stderr.count("\n") == 1 and "does not overlap" in r.stderr, r.stderr)
check("qc failure leaves no PNG", not os.path.exists(os.path.join(tmp, "far.png")))

subprocess.run(["rm", "-rf", tmp])
if failures:
    print("%d failure(s)" % len(failures))
    sys.exit(1)
print("qc: all checks passed")
