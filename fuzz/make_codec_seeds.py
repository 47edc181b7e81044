#!/usr/bin/python3
"""Writes the seed corpora of the DICOM pixel decoders and adds compressed, Big Endian, Deflated
and multi-frame files to the DICOM corpus. Encoders independent of airtree: dcmtk (dcmcjpeg,
dcmcrle, dcmconv) and pydicom (Enhanced CT, RLE). Small images: 16 x 12 (pattern of
make_dicom_seeds.py), 3 frames for the multi-frame file.

Run from the repository root after make_dicom_seeds.py: /usr/bin/python3 fuzz/make_codec_seeds.py
  fuzz/corpus/jpeg_lossless/*.jls  raw JPEG streams (one fragment each)
  fuzz/corpus/rle/*.rle            3 shape bytes (bytes-per-sample selector, rows-1, columns-1)
                                   then one RLE frame
  fuzz/corpus/dicom/*.dcm          whole files in the new transfer syntaxes
"""
import os
import subprocess
import tempfile

import numpy as np
import pydicom
from pydicom.encaps import generate_pixel_data_frame
from pydicom.sequence import Sequence
from pydicom.dataset import Dataset
from pydicom.uid import ExplicitVRLittleEndian, RLELossless

import make_dicom_seeds as base

HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.join(HERE, "corpus")


def frames_of(path):
    ds = pydicom.dcmread(path)
    n = int(getattr(ds, "NumberOfFrames", 1) or 1)
    return list(generate_pixel_data_frame(ds.PixelData, n))


def write(sub, name, data):
    os.makedirs(os.path.join(CORPUS, sub), exist_ok=True)
    path = os.path.join(CORPUS, sub, name)
    with open(path, "wb") as f:
        f.write(data)
    print(path, len(data))


def main():
    tmp = tempfile.mkdtemp()
    src = os.path.join(tmp, "src.dcm")
    base.make(ExplicitVRLittleEndian, np.int16, True).save_as(src, write_like_original=False)
    src8 = os.path.join(tmp, "src8.dcm")
    base.make(ExplicitVRLittleEndian, np.uint8, False).save_as(src8, write_like_original=False)
    jobs = [("sv1", ["dcmcjpeg", "+e1"], src), ("sv7", ["dcmcjpeg", "+el", "+sv", "7"], src),
            ("sv4_pt2", ["dcmcjpeg", "+el", "+sv", "4", "+pt", "2"], src),
            ("sv1_u8", ["dcmcjpeg", "+e1"], src8)]
    for name, cmd, inp in jobs:
        out = os.path.join(tmp, name + ".dcm")
        subprocess.run(cmd + [inp, out], check=True)
        write("jpeg_lossless", name + ".jls", frames_of(out)[0])
        if name in ("sv1", "sv7"):
            write("dicom", "jpeg_" + name + ".dcm", open(out, "rb").read())
    for name, inp, sel in (("rle16", src, 1), ("rle8", src8, 0)):
        out = os.path.join(tmp, name + ".dcm")
        subprocess.run(["dcmcrle", inp, out], check=True)
        write("rle", name + ".rle", bytes([sel, base.ROWS - 1, base.COLS - 1]) + frames_of(out)[0])
        if name == "rle16":
            write("dicom", "rle16.dcm", open(out, "rb").read())
    src32 = os.path.join(tmp, "src32.dcm")
    base.make(ExplicitVRLittleEndian, np.int32, True).save_as(src32, write_like_original=False)
    out = os.path.join(tmp, "rle32.dcm")
    subprocess.run(["dcmcrle", src32, out], check=True)
    write("rle", "rle32.rle", bytes([2, base.ROWS - 1, base.COLS - 1]) + frames_of(out)[0])
    for name, flag in (("big_endian", "+tb"), ("deflated", "+td")):
        out = os.path.join(tmp, name + ".dcm")
        subprocess.run(["dcmconv", flag, src, out], check=True)
        write("dicom", name + ".dcm", open(out, "rb").read())
    # A 3-frame Enhanced CT, RLE, positions per frame, the rest shared.
    ds = base.make(ExplicitVRLittleEndian, np.int16, True)
    ds.SOPClassUID = ds.file_meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2.1"
    ds.NumberOfFrames = 3
    pos, iop, spacing = ds.ImagePositionPatient, ds.ImageOrientationPatient, ds.PixelSpacing
    del ds.ImagePositionPatient, ds.ImageOrientationPatient, ds.PixelSpacing
    del ds.RescaleSlope, ds.RescaleIntercept

    def item(**kw):
        d = Dataset()
        for k, v in kw.items():
            setattr(d, k, v)
        return d
    ds.SharedFunctionalGroupsSequence = Sequence([item(
        PlaneOrientationSequence=Sequence([item(ImageOrientationPatient=iop)]),
        PixelMeasuresSequence=Sequence([item(PixelSpacing=spacing, SliceThickness="1.25")]),
        PixelValueTransformationSequence=Sequence([item(RescaleSlope="2", RescaleIntercept="-1000")]))])
    ds.PerFrameFunctionalGroupsSequence = Sequence([
        item(PlanePositionSequence=Sequence([item(ImagePositionPatient=[pos[0], pos[1], str(-7 + 1.25 * k)])]))
        for k in (2, 0, 1)])
    ds.PixelData = np.stack([base.pattern(True, np.int16) + k for k in range(3)]).astype(np.int16).tobytes()
    ds.compress(RLELossless)
    path = os.path.join(tmp, "enhanced.dcm")
    ds.save_as(path, write_like_original=False)
    write("dicom", "enhanced_rle_3frames.dcm", open(path, "rb").read())


if __name__ == "__main__":
    main()
