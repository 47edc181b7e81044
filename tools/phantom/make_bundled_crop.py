#!/usr/bin/python3
"""Make the bundled small real CT in tests/data/ from ../shared/data/lidc-idri-0001.

Run from the project root with the system Python (it has numpy and nibabel):

    /usr/bin/python3 tools/phantom/make_bundled_crop.py [--preview DIR]

Input : ../shared/data/lidc-idri-0001/ct_small.nii.gz  (197x153x118, 1.40625x1.40625x2.5 mm, int16 HU)
        ../shared/data/lidc-idri-0001/labels_small.nii.gz (same grid; 16 = trachea, 10-14 lung lobes)
Output: tests/data/lidc0001_crop.nii.gz         (int16 HU, same spacing and direction)
        tests/data/lidc0001_crop_labels.nii.gz  (uint8, the labels on the cropped grid)

The crop is a fixed index box (CROP below) around the trachea (label 16 spans i 67-114,
j 49-94, k 67-109 in the input; the box keeps it whole with a margin), the carina and the
main and lobar bronchi, i.e. both lungs' hilar regions. Voxel values are copied unchanged.
The geometry stays exact: the affine's linear part is kept and its translation becomes
affine @ [i0, j0, k0, 1], so every cropped voxel has the same world position as before.
Both sform and qform are written with code 1 (scanner), as in the input.
"""
import os
import sys

import nibabel as nib
import numpy as np

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
SRC = os.path.join(ROOT, "..", "shared", "data", "lidc-idri-0001")
DST = os.path.join(ROOT, "tests", "data")

# Half-open index box [lo, hi) per axis on the 197x153x118 grid.
CROP = ((35, 156), (25, 116), (40, 118))


def crop(img, dtype):
    data = np.asarray(img.dataobj)
    (i0, i1), (j0, j1), (k0, k1) = CROP
    sub = np.ascontiguousarray(data[i0:i1, j0:j1, k0:k1]).astype(dtype, copy=False)
    aff = img.affine.copy()
    aff[:3, 3] = (img.affine @ np.array([i0, j0, k0, 1.0]))[:3]
    out = nib.Nifti1Image(sub, aff)
    out.header.set_data_dtype(dtype)
    out.header.set_xyzt_units("mm", "sec")
    out.set_sform(aff, code=1)
    out.set_qform(aff, code=1)
    return out, sub


def write_pgm(path, a):
    a = np.clip((a.astype(np.float64) + 1000.0) / 1400.0 * 255.0, 0, 255).astype(np.uint8)
    with open(path, "wb") as f:
        f.write(b"P5\n%d %d\n255\n" % (a.shape[1], a.shape[0]))
        f.write(a.tobytes())


def main():
    ct = nib.load(os.path.join(SRC, "ct_small.nii.gz"))
    lab = nib.load(os.path.join(SRC, "labels_small.nii.gz"))
    assert ct.shape == lab.shape and np.allclose(ct.affine, lab.affine)
    ct_out, ct_sub = crop(ct, np.int16)
    lab_out, lab_sub = crop(lab, np.uint8)
    # The whole labelled trachea must survive the crop.
    full_trachea = int((np.asarray(lab.dataobj) == 16).sum())
    assert int((lab_sub == 16).sum()) == full_trachea, "crop cuts the trachea"
    os.makedirs(DST, exist_ok=True)
    nib.save(ct_out, os.path.join(DST, "lidc0001_crop.nii.gz"))
    nib.save(lab_out, os.path.join(DST, "lidc0001_crop_labels.nii.gz"))
    print("crop", ct_sub.shape, "origin (RAS)", ct_out.affine[:3, 3], "trachea voxels", full_trachea)
    if len(sys.argv) == 3 and sys.argv[1] == "--preview":
        d = sys.argv[2]
        os.makedirs(d, exist_ok=True)
        nz = ct_sub.shape[2]
        for k in (nz - 5, nz // 2 + 10, nz // 2, nz // 3, 5):
            # Axial slice, rows = j, flipped so anterior is up in the image.
            write_pgm(os.path.join(d, "axial_%03d.pgm" % k), ct_sub[:, :, k].T)
        j = int(np.argwhere(lab_sub == 16)[:, 1].mean())
        write_pgm(os.path.join(d, "coronal_%03d.pgm" % j), ct_sub[:, j, ::-1].T)
        i = int(np.argwhere(lab_sub == 16)[:, 0].mean())
        write_pgm(os.path.join(d, "sagittal_%03d.pgm" % i), ct_sub[i, :, ::-1].T)


if __name__ == "__main__":
    main()
