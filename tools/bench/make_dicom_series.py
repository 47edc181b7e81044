#!/usr/bin/python3
"""Writes a long uncompressed CT series for tools/bench/bench_dicom.cpp: COUNT slices of 512 x 512
cycling through the LIDC-IDRI-0001 slices, positions 2.5 mm apart, one new series UID. Compress it
afterwards with dcmtk, e.g. for f in OUT/*; do dcmcjpeg +e1 $f JPEG/$(basename $f); done.

Usage: /usr/bin/python3 tools/bench/make_dicom_series.py LIDC_DIR OUT_DIR [COUNT=400]
"""
import glob
import os
import sys

import pydicom
from pydicom.uid import generate_uid


def main():
    src = sorted(glob.glob(os.path.join(sys.argv[1], "*.dcm")))
    out = sys.argv[2]
    count = int(sys.argv[3]) if len(sys.argv) > 3 else 400
    os.makedirs(out, exist_ok=True)
    series = generate_uid(entropy_srcs=["airtree-bench-series"])
    for k in range(count):
        ds = pydicom.dcmread(src[k % len(src)])
        ds.SeriesInstanceUID = series
        ds.SOPInstanceUID = generate_uid(entropy_srcs=["airtree-bench", str(k)])
        ds.file_meta.MediaStorageSOPInstanceUID = ds.SOPInstanceUID
        x, y, _ = ds.ImagePositionPatient
        ds.ImagePositionPatient = [x, y, "%.2f" % (-1000 + 2.5 * k)]
        ds.InstanceNumber = k + 1
        ds.save_as(os.path.join(out, "IM%04d" % k))


if __name__ == "__main__":
    main()
