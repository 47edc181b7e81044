#!/usr/bin/python3
"""Builds one multi-frame Enhanced CT Image Storage object (PS3.3 A.38) from a single-frame CT
series, for tests/test_dicom_oracles.cpp: the frames in the given file order (so not sorted),
Plane Position per frame, Plane Orientation, Pixel Measures and Pixel Value Transformation shared.

Usage: /usr/bin/python3 tests/make_enhanced_ct.py OUT [--rle] FILE...
"""
import sys

import numpy as np
import pydicom
from pydicom.dataset import Dataset, FileDataset, FileMetaDataset
from pydicom.sequence import Sequence
from pydicom.uid import ExplicitVRLittleEndian, RLELossless, generate_uid

ENHANCED_CT = "1.2.840.10008.5.1.4.1.1.2.1"


def item(**kw):
    d = Dataset()
    for k, v in kw.items():
        setattr(d, k, v)
    return d


def main():
    out = sys.argv[1]
    rle = "--rle" in sys.argv
    files = [a for a in sys.argv[2:] if a != "--rle"]
    src = [pydicom.dcmread(f) for f in files]
    s0 = src[0]
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = ENHANCED_CT
    meta.MediaStorageSOPInstanceUID = generate_uid(entropy_srcs=["airtree-enhanced"])
    meta.TransferSyntaxUID = ExplicitVRLittleEndian
    ds = FileDataset(out, {}, file_meta=meta, preamble=b"\0" * 128)
    ds.is_little_endian = True
    ds.is_implicit_VR = False
    ds.SOPClassUID = ENHANCED_CT
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "CT"
    ds.ImageType = ["ORIGINAL", "PRIMARY", "AXIAL", "NONE"]
    ds.Manufacturer = s0.get("Manufacturer", "")
    ds.SeriesDescription = "enhanced from single-frame"
    ds.SeriesInstanceUID = generate_uid(entropy_srcs=["airtree-enhanced-series"])
    ds.Rows, ds.Columns = s0.Rows, s0.Columns
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.BitsAllocated, ds.BitsStored, ds.HighBit = s0.BitsAllocated, s0.BitsStored, s0.HighBit
    ds.PixelRepresentation = s0.PixelRepresentation
    ds.NumberOfFrames = len(src)
    shared = item(
        PlaneOrientationSequence=Sequence([item(ImageOrientationPatient=s0.ImageOrientationPatient)]),
        PixelMeasuresSequence=Sequence([item(PixelSpacing=s0.PixelSpacing,
                                             SliceThickness=s0.SliceThickness)]),
        PixelValueTransformationSequence=Sequence([item(RescaleIntercept=s0.RescaleIntercept,
                                                        RescaleSlope=s0.RescaleSlope,
                                                        RescaleType="HU")]))
    ds.SharedFunctionalGroupsSequence = Sequence([shared])
    ds.PerFrameFunctionalGroupsSequence = Sequence([
        item(PlanePositionSequence=Sequence([item(ImagePositionPatient=s.ImagePositionPatient)]),
             FrameContentSequence=Sequence([item(InStackPositionNumber=i + 1)]))
        for i, s in enumerate(src)])
    pixels = np.stack([s.pixel_array for s in src])
    ds.PixelData = pixels.tobytes()
    if rle:
        ds.compress(RLELossless)
    ds.save_as(out, write_like_original=False)


if __name__ == "__main__":
    main()
