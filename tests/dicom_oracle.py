#!/usr/bin/python3
"""Independent decoding oracle for tests/test_dicom_oracles.cpp: decodes one DICOM file with
pydicom (GDCM handler for JPEG when python3-gdcm is installed) and writes OUT as one text line
"rows columns frames" followed by every stored value as little-endian int32, frame by frame.

Usage: /usr/bin/python3 tests/dicom_oracle.py IN OUT
"""
import sys

import numpy as np
import pydicom


def main():
    ds = pydicom.dcmread(sys.argv[1], force=True)
    a = ds.pixel_array
    frames = int(getattr(ds, "NumberOfFrames", 1) or 1)
    a = a.reshape(frames, int(ds.Rows), int(ds.Columns))
    with open(sys.argv[2], "wb") as f:
        f.write(("%d %d %d\n" % (ds.Rows, ds.Columns, frames)).encode())
        f.write(a.astype("<i4").tobytes())


if __name__ == "__main__":
    main()
