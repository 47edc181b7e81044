# airtree cohort workflow config: snakemake -s tools/workflow/Snakefile --configfile THIS --cores N
outdir: airtree-out            # one folder per scan + summary.csv
airtree: build/tools/airtree   # the binary (an absolute path on a cluster's shared file system)
# Either a folder (its .nii/.nii.gz/.mha/.mhd/.nrrd/.nhdr/.hdr files and DICOM subfolders) ...
folder: /data/cohort
# ... and/or scans by name (added to the folder's):
scans:
  lidc0001: tests/data/lidc0001_crop.nii.gz
threads: 2          # per scan
mem_mb: 4000        # per scan: the scheduler's request and airtree's --memory-mb
runtime: 60         # minutes per scan, the scheduler's time limit
qc: false           # true: NAME/qc.png (airtree qc) for every reconstructed scan
options: ""         # more `airtree reconstruct` options, e.g. "--rays 300 --seed 7"
