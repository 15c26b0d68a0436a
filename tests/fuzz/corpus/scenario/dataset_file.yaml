name: x
seed: 1
stages: [dataset]
dataset:
  source: file
  file: missing.mat
