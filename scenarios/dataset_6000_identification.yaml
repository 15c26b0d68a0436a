# The same model trained on the authors' external data set ../shared/data/Dataset_6000.mat
# (its own train / validation / test splits: 6000 / 2500 / 2500 samples). Run from the project root.
# For scale (docs/paper-notes.md#fit-target): the Hall–Seborg plant itself, replayed on this input, scores about 93.6 % FIT.
name: dataset_6000_identification
description: LSTM n_x = 7 trained on Dataset_6000.mat, certified, FIT on its test split
seed: 1
stages: [dataset, identification, mismatch]
plant:
  name: ph_reactor
  sample_time_s: 10
dataset:
  source: file
  file: ../shared/data/Dataset_6000.mat
  save: []
identification:
  nx: 7
  washout_steps: 50
  max_iterations: 100000   # ceres (exact δISS penalty, the default) stops on its own convergence test after about 1000-1500 iterations (20-45 s), reproducibly; rmsprop runs to its early stop or the wall-clock budget
  max_wall_time_s: 600      # a safety net only
  fit_initial_state: random
trainer:
  name: ceres
mismatch:
  epsilon: 0.01
  beta: 0.000001
  horizon_steps: 300
