#!/usr/bin/python3
"""Thick-slice versions of a thin-slice CT: consecutive slices averaged into slabs (issue 17).

    make_thick.py INPUT N OUT.nii.gz [--labels LABELS.nii.gz OUT_LABELS.nii.gz]

INPUT is a folder of single-frame DICOM files of one series (sorted along the slice normal by
ImagePositionPatient) or a NIfTI volume. Every N consecutive slices (along the slice axis: the
DICOM normal, or NIfTI's third axis) become one slab, the mean of their HU values, centred at the
mean of their positions, so the slab spacing is N times the slice spacing and the in-plane
geometry is kept; the last len % N slices, which do not fill a slab, are dropped. This is what a
scanner's thick reconstruction from the same projections approximates (a box slice profile).

OUT.nii.gz is float32 HU with the geometry in its sform and qform (NIfTI RAS, from the DICOM's
LPS). --labels resamples a label volume (given on any grid that holds the same slices: each thin
slice is found in it through its affine) the same way: per voxel the label most of the slab's
slices carry, ties to the slice nearest the slab's centre, so it stays on the thick grid.

Needs pydicom (DICOM input), nibabel and numpy; run with /usr/bin/python3 (Debian packages).
Exit 0 on success, 2 on usage errors, 3 on an input it cannot read; one line on stderr.
"""
import os
import sys

try:
    import nibabel as nib
    import numpy as np
except ImportError as e:  # the tests skip on this message
    print("make_thick.py: missing python module: %s" % e.name, file=sys.stderr)
    sys.exit(4)


def fail(code, msg):
    print("make_thick.py: " + msg, file=sys.stderr)
    sys.exit(code)


LPS_TO_RAS = np.diag([-1.0, -1.0, 1.0, 1.0])


def read_dicom(folder):
    try:
        import pydicom
    except ImportError:
        print("make_thick.py: missing python module: pydicom", file=sys.stderr)
        sys.exit(4)
    slices = []
    for name in sorted(os.listdir(folder)):
        path = os.path.join(folder, name)
        if not os.path.isfile(path):
            continue
        try:
            d = pydicom.dcmread(path)
        except Exception:
            continue
        if "PixelData" not in d or "ImagePositionPatient" not in d:
            continue
        slices.append(d)
    if len(slices) < 2:
        fail(3, "%s: fewer than two DICOM slices" % folder)
    iop = np.array([float(x) for x in slices[0].ImageOrientationPatient])
    row, col = iop[:3], iop[3:]  # direction of increasing column index (i), of row index (j)
    normal = np.cross(row, col)
    slices.sort(key=lambda d: float(np.dot(normal, [float(x) for x in d.ImagePositionPatient])))
    pos = np.array([[float(x) for x in d.ImagePositionPatient] for d in slices])
    dz = np.diff(pos @ normal)
    if np.any(dz <= 0) or np.ptp(dz) > 0.01 * np.mean(dz):
        fail(3, "%s: slices not uniformly spaced" % folder)
    ps = [float(x) for x in slices[0].PixelSpacing]  # row spacing (between rows: j), column (i)
    vol = np.stack(
        [d.pixel_array.astype(np.float32) * float(getattr(d, "RescaleSlope", 1)) +
         float(getattr(d, "RescaleIntercept", 0)) for d in slices], axis=-1)  # [j, i, k]
    vol = np.transpose(vol, (1, 0, 2))  # [i, j, k]
    lps = np.eye(4)
    lps[:3, 0] = row * ps[1]
    lps[:3, 1] = col * ps[0]
    lps[:3, 2] = normal * float(np.mean(dz))
    lps[:3, 3] = pos[0]
    return vol, LPS_TO_RAS @ lps


def read_nifti(path):
    img = nib.load(path)
    vol = np.asarray(img.dataobj, dtype=np.float32)
    if vol.ndim != 3:
        fail(3, "%s: not a 3D volume" % path)
    return vol, img.affine


def slab_affine(affine, n):
    a = affine.copy()
    a[:3, 3] = affine[:3, 3] + affine[:3, 2] * (n - 1) / 2.0  # centre of the first slab
    a[:3, 2] = affine[:3, 2] * n
    return a


def average(vol, n):
    m = vol.shape[2] // n
    return vol[:, :, :m * n].reshape(vol.shape[0], vol.shape[1], m, n).mean(axis=3)


def labels_on(vol_affine, shape, labels_path):
    """The label slices at the world positions of the thin grid's slices (same in-plane grid)."""
    img = nib.load(labels_path)
    lab = np.asarray(img.dataobj)
    to_lab = np.linalg.inv(img.affine) @ vol_affine
    if not np.allclose(to_lab[:3, :3], np.diag(np.diag(to_lab[:3, :3])), atol=1e-3):
        fail(3, "%s: labels not on the CT's grid axes" % labels_path)
    out = np.zeros(shape, dtype=lab.dtype)
    for k in range(shape[2]):
        c = to_lab @ np.array([0.0, 0.0, k, 1.0])
        lk = int(round(c[2]))
        s = np.diag(to_lab)[:3]
        if abs(abs(s[0]) - 1) > 1e-3 or abs(abs(s[1]) - 1) > 1e-3 or abs(abs(s[2]) - 1) > 1e-3:
            fail(3, "%s: labels not on the CT's grid" % labels_path)
        if not 0 <= lk < lab.shape[2]:
            continue
        sl = lab[:, :, lk]
        if s[0] < 0:  # index axes reversed against the CT's
            sl = sl[::-1, :]
        if s[1] < 0:
            sl = sl[:, ::-1]
        i0, j0 = int(round(c[0])), int(round(c[1]))
        i0 = i0 - (shape[0] - 1) if s[0] < 0 else i0
        j0 = j0 - (shape[1] - 1) if s[1] < 0 else j0
        if i0 != 0 or j0 != 0 or sl.shape != shape[:2]:
            fail(3, "%s: labels not on the CT's grid" % labels_path)
        out[:, :, k] = sl
    return out


def mode_slabs(lab, n):
    m = lab.shape[2] // n
    g = lab[:, :, :m * n].reshape(lab.shape[0], lab.shape[1], m, n)
    order = sorted(range(n), key=lambda s: abs(s - (n - 1) / 2.0))  # centre first
    best = g[:, :, :, order[0]].copy()
    best_count = np.zeros(best.shape, dtype=np.int32)
    for s in order:
        cand = g[:, :, :, s]
        count = sum((g[:, :, :, t] == cand).astype(np.int32) for t in range(n))
        better = count > best_count
        best[better] = cand[better]
        best_count[better] = count[better]
    return best


def main(argv):
    if len(argv) not in (4, 7) or (len(argv) == 7 and argv[4] != "--labels"):
        fail(2, "usage: make_thick.py INPUT N OUT.nii.gz [--labels LABELS.nii.gz OUT_LABELS.nii.gz]")
    src, out = argv[1], argv[3]
    try:
        n = int(argv[2])
    except ValueError:
        n = 0
    if n < 1:
        fail(2, "N must be a positive number of slices, got '%s'" % argv[2])
    vol, affine = read_dicom(src) if os.path.isdir(src) else read_nifti(src)
    if vol.shape[2] < n:
        fail(3, "%s: fewer than %d slices" % (src, n))
    thick = slab_affine(affine, n)
    img = nib.Nifti1Image(average(vol, n).astype(np.float32), thick)
    img.set_qform(thick, code=1)
    img.set_sform(thick, code=1)
    img.header.set_xyzt_units("mm")
    nib.save(img, out)
    if len(argv) == 7:
        lab = mode_slabs(labels_on(affine, vol.shape, argv[5]), n)
        li = nib.Nifti1Image(lab, thick)
        li.set_qform(thick, code=1)
        li.set_sform(thick, code=1)
        li.header.set_xyzt_units("mm")
        nib.save(li, argv[6])


if __name__ == "__main__":
    main(sys.argv)
