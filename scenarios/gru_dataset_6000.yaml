# An 8-state GRU (docs/models.md#gru) trained with its δISS penalty (docs/models.md#gru-penalty) on the
# authors' external data set ../shared/data/Dataset_6000.mat (its own train / validation / test
# splits), certified (ν_δISS < 0) and scored by its test FIT. Run from the project root:
#   scripts/run scenarios/gru_dataset_6000.yaml
# What it reached and how long it took: docs/models.md#training-a-gru.
name: gru_dataset_6000
description: GRU n_x = 8 trained on Dataset_6000.mat with the deltaISS penalty, certified, FIT on its test split
seed: 1
stages: [dataset, identification]
plant:
  name: ph_reactor
  sample_time_s: 10
dataset:
  source: file
  file: ../shared/data/Dataset_6000.mat
  save: []
identification:
  model: gru
  layers: [8]
  washout_steps: 50
  max_iterations: 100000   # L-BFGS with the smoothed penalty runs to the wall-clock budget
  max_wall_time_s: 60       # the budget of the issue's acceptance; the run is then not reproducible bit for bit
  fit_initial_state: random
trainer:
  name: ceres
  options:
    # With the exact penalty L-BFGS stops on the kink ν_δISS = −ε after about 300 iterations (test FIT
    # about 94 %); the smoothed penalty (a smooth upper bound of ν_δISS, so still certifying) does not.
    smoothing: 0.001
