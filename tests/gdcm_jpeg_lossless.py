#!/usr/bin/python3
"""Re-encodes one DICOM file as JPEG Lossless with GDCM (python3-gdcm), an encoder independent of
dcmtk, for tests/test_dicom_oracles.cpp.

Usage: /usr/bin/python3 tests/gdcm_jpeg_lossless.py IN OUT 57|70
"""
import sys

import gdcm

r = gdcm.ImageReader()
r.SetFileName(sys.argv[1])
if not r.Read():
    sys.exit("cannot read " + sys.argv[1])
change = gdcm.ImageChangeTransferSyntax()
ts = gdcm.TransferSyntax.JPEGLosslessProcess14_1 if sys.argv[3] == "70" else \
    gdcm.TransferSyntax.JPEGLosslessProcess14
change.SetTransferSyntax(gdcm.TransferSyntax(ts))
change.SetInput(r.GetImage())
if not change.Change():
    sys.exit("cannot change the transfer syntax")
w = gdcm.ImageWriter()
w.SetFileName(sys.argv[2])
w.SetFile(r.GetFile())
w.SetImage(change.GetOutput())
if not w.Write():
    sys.exit("cannot write " + sys.argv[2])
