#!/usr/bin/python3
"""Writes the DICOM fuzz seeds in fuzz/corpus/dicom/ with pydicom (2.x), a writer independent of
airtree's reader; tests/test_dicom.cpp also reads four of them back as an oracle.

Run from the repository root: /usr/bin/python3 fuzz/make_dicom_seeds.py [LIDC_FILE]
Stored pixel (i, j) = (7*i + 13*j) % 251, minus 100 for signed files; 16 columns x 12 rows;
Pixel Spacing 0.6\\0.8; IPP (-20, 10.5, -7); Slice Thickness 1.25; rescale 2 / -1000.
"""
import os
import sys

import numpy as np
import pydicom
from pydicom.encaps import encapsulate
from pydicom.dataset import Dataset, FileDataset, FileMetaDataset
from pydicom.sequence import Sequence
from pydicom.uid import ExplicitVRLittleEndian, ImplicitVRLittleEndian

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus", "dicom")
ROWS, COLS = 12, 16


def pattern(signed, dtype):
    j, i = np.mgrid[0:ROWS, 0:COLS]
    v = (7 * i + 13 * j) % 251 - (100 if signed else 0)
    return v.astype(dtype)


def make(ts, dtype, signed, sequences=False, ts_override=None):
    meta = FileMetaDataset()
    meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
    meta.MediaStorageSOPInstanceUID = "1.2.826.0.1.3680043.2.1143.7.1"
    meta.TransferSyntaxUID = ts_override or ts
    ds = FileDataset(None, {}, file_meta=meta, preamble=b"\0" * 128)
    ds.is_little_endian = True
    ds.is_implicit_VR = ts == ImplicitVRLittleEndian
    ds.SOPClassUID = meta.MediaStorageSOPClassUID
    ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
    ds.Modality = "CT"
    if sequences:
        inner = Dataset()
        inner.ReferencedSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
        inner.ReferencedSOPInstanceUID = "1.2.3.4"
        inner.Rows = 999  # decoy inside a sequence
        ds.ReferencedImageSequence = Sequence([inner, Dataset()])
    ds.SeriesInstanceUID = "1.2.826.0.1.3680043.2.1143.7"
    ds.SliceThickness = "1.25"
    ds.ImagePositionPatient = ["-20", "10.5", "-7"]
    ds.ImageOrientationPatient = ["1", "0", "0", "0", "1", "0"]
    ds.SamplesPerPixel = 1
    ds.PhotometricInterpretation = "MONOCHROME2"
    ds.Rows, ds.Columns = ROWS, COLS
    ds.PixelSpacing = ["0.6", "0.8"]
    bits = np.dtype(dtype).itemsize * 8
    ds.BitsAllocated = bits
    ds.BitsStored = bits
    ds.HighBit = bits - 1
    ds.PixelRepresentation = 1 if signed else 0
    ds.RescaleIntercept = "-1000"
    ds.RescaleSlope = "2"
    ds.PixelData = pattern(signed, dtype).tobytes()
    return ds


def save(ds, name, undefined_sequences=False):
    path = os.path.join(OUT, name)
    if undefined_sequences and "ReferencedImageSequence" in ds:
        ds["ReferencedImageSequence"].is_undefined_length = True
        for item in ds.ReferencedImageSequence:
            item.is_undefined_length_sequence_item = True
    ds.save_as(path, write_like_original=False)
    print(path, os.path.getsize(path))


def main():
    os.makedirs(OUT, exist_ok=True)
    save(make(ExplicitVRLittleEndian, np.int16, True), "explicit_i16.dcm")
    save(make(ImplicitVRLittleEndian, np.uint16, False), "implicit_u16.dcm")
    save(make(ExplicitVRLittleEndian, np.uint8, False), "explicit_u8.dcm")
    save(make(ExplicitVRLittleEndian, np.int16, True, sequences=True), "explicit_i16_sequences.dcm",
         undefined_sequences=True)
    save(make(ImplicitVRLittleEndian, np.int16, True, sequences=True), "implicit_i16_sequences.dcm",
         undefined_sequences=True)
    save(make(ExplicitVRLittleEndian, np.int32, True), "explicit_i32.dcm")
    # Header says JPEG 2000 (the reader must refuse it by name before looking at the pixels).
    j2k = make(ExplicitVRLittleEndian, np.int16, True, ts_override="1.2.840.10008.1.2.4.90")
    j2k.PixelData = encapsulate([b"\xff\x4f\xff\x51" + bytes(28)])  # a fake codestream
    j2k["PixelData"].is_undefined_length = True
    save(j2k, "jpeg2000_header.dcm")
    # A real LIDC header with the pixel data shrunk to 16 x 12.
    lidc = sys.argv[1] if len(sys.argv) > 1 else os.path.join(
        os.path.dirname(OUT), "..", "..", "..", "shared", "data", "lidc-idri-0001", "dicom", "1-001.dcm")
    if os.path.exists(lidc):
        ds = pydicom.dcmread(lidc)
        ds.Rows, ds.Columns = ROWS, COLS
        ds.PixelData = pattern(True, np.int16).tobytes()
        save(ds, "lidc_header_small.dcm")


if __name__ == "__main__":
    main()
