# The paper's identification data set (Section "Identification"; docs/paper-notes.md#noise-variance, docs/paper-notes.md#mprs-holds):
# 15 training, 4 validation and 1 test experiment of 2000 samples at Ts = 10 s, MPRS excitation of
# q3 in [12.5, 17] mL/s with holds of 30-100 samples, Gaussian noise of std 0.02 on the recorded
# input and on the measured pH, each experiment from the steady state of a random input.
name: ph_dataset
description: Paper identification data set of the Hall-Seborg pH reactor
seed: 1
stages: [dataset]
plant:
  name: ph_reactor
  sample_time_s: 10
  input_noise_std: [0.02]
  output_noise_std: [0.02]
dataset:
  source: generate
  train_experiments: 15
  validation_experiments: 4
  test_experiments: 1
  samples_per_experiment: 2000
  excitation: mprs
  hold_min_samples: 30
  hold_max_samples: 100
  initial_state: random_steady_state
  save: [mat, csv]
  figure_split: test
  figure_experiment: 0
