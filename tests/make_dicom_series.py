#!/usr/bin/python3
"""Writes a NIfTI volume as a single-frame CT DICOM series (pydicom; one file per axial slice,
Explicit VR Little Endian, int16 with rescale 1/0) with a given Series Instance UID, so that a
test can run airtree on a DICOM folder whose identity it knows. Exit 77 without pydicom/nibabel.

Usage: make_dicom_series.py IN.nii.gz OUTDIR SERIES_UID
"""
import os
import sys

try:
    import nibabel as nib
    import numpy as np
    import pydicom
    from pydicom.dataset import Dataset, FileMetaDataset
    from pydicom.uid import ExplicitVRLittleEndian, generate_uid
except ImportError:
    print("skip: python3 pydicom/nibabel missing (tools/deps.sh installs them)")
    sys.exit(77)


def main():
    src, out, series_uid = sys.argv[1:4]
    img = nib.load(src)
    data = np.asarray(img.dataobj).astype(np.int16)
    lps = np.diag([-1.0, -1.0, 1.0, 1.0]) @ img.affine
    spacing = np.linalg.norm(lps[:3, :3], axis=0)
    row_dir = lps[:3, 0] / spacing[0]  # along i, the columns of an image
    col_dir = lps[:3, 1] / spacing[1]  # along j, its rows
    study_uid, frame_uid = generate_uid(), generate_uid()
    os.makedirs(out, exist_ok=True)
    for k in range(data.shape[2]):
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = "1.2.840.10008.5.1.4.1.1.2"
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.SOPClassUID = meta.MediaStorageSOPClassUID
        ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
        ds.Modality = "CT"
        ds.StudyInstanceUID, ds.SeriesInstanceUID = study_uid, series_uid
        ds.FrameOfReferenceUID = frame_uid
        ds.SeriesNumber, ds.InstanceNumber = 1, k + 1
        ds.ImageType = ["ORIGINAL", "PRIMARY", "AXIAL"]
        ds.ImagePositionPatient = [float(x) for x in (lps @ [0, 0, k, 1])[:3]]
        ds.ImageOrientationPatient = [float(x) for x in list(row_dir) + list(col_dir)]
        ds.PixelSpacing = [float(spacing[1]), float(spacing[0])]
        ds.SliceThickness = float(spacing[2])
        ds.Rows, ds.Columns = data.shape[1], data.shape[0]
        ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
        ds.RescaleSlope, ds.RescaleIntercept = 1, 0
        ds.PixelData = np.ascontiguousarray(data[:, :, k].T).tobytes()
        ds.is_little_endian, ds.is_implicit_VR = True, False
        pydicom.dcmwrite(os.path.join(out, "slice%03d.dcm" % k), ds, write_like_original=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
