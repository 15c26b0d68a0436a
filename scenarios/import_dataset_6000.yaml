# Imports the authors' external pH data set (../shared/data/Dataset_6000.mat, docs/paper-notes.md#dataset-6000):
# one training experiment of 6000 samples, validation and test of 2500, q3 in [12.5, 17] mL/s.
# Run from the project root (relative paths are taken from the working directory).
name: import_dataset_6000
description: External pH data set of the paper's authors (Dataset_6000.mat)
seed: 1
stages: [dataset]
plant:
  name: ph_reactor
  sample_time_s: 10
dataset:
  source: file
  file: ../shared/data/Dataset_6000.mat
  save: [csv]
  figure_split: test
  figure_experiment: 0
